//! The progress bar every long command shows.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar counting `total` `unit`s (e.g. "steps", "episodes") with rate and a message, or a
/// hidden one when `enabled` is false.
pub fn bar(total: u64, unit: &str, enabled: bool) -> ProgressBar {
    if !enabled {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let template = format!(
        "{{elapsed_precise}} [{{bar:30}}] {{human_pos}}/{{human_len}} {unit}  {{per_sec}}  {{msg}}"
    );
    bar.set_style(
        ProgressStyle::with_template(&template)
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}
