//! The progress every long command shows: a live bar on a terminal, plain lines every few
//! seconds otherwise (a Slurm or CI log, a file), nothing with `--quiet`. Rates are whole
//! numbers with their unit, and an ETA is given; the last line stays on screen.

use indicatif::{HumanCount, ProgressBar, ProgressState, ProgressStyle};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds between plain progress lines when a command has no config to say
/// (`train.progress_every_s` sets it for training).
pub const DEFAULT_EVERY_S: f64 = 10.0;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Nothing (`--quiet`).
    Hidden,
    /// A live bar on stderr (a terminal).
    Bar,
    /// A plain line on stderr every so often (not a terminal).
    Lines,
}

impl Mode {
    /// The mode for stderr as it is: a bar on a terminal, lines otherwise, nothing when not
    /// `enabled`.
    pub fn detect(enabled: bool) -> Mode {
        if !enabled {
            Mode::Hidden
        } else if std::io::stderr().is_terminal() {
            Mode::Bar
        } else {
            Mode::Lines
        }
    }
}

/// What plain-line progress keeps between lines.
#[derive(Debug)]
struct Lines {
    total: u64,
    unit: String,
    every: Duration,
    start: Instant,
    last_line: Instant,
    start_pos: u64,
    pos: u64,
    message: String,
    /// Whether a line was printed (a display that never printed one stays silent at the end).
    printed: bool,
    finished: bool,
}

/// A progress display counting `total` `unit`s (steps, episodes, conditions). Cloning shares
/// it (a sweep's threads report into one).
#[derive(Debug, Clone)]
pub struct Progress {
    bar: Option<ProgressBar>,
    lines: Option<Arc<Mutex<Lines>>>,
}

/// `n` with thousands separators.
pub fn count(n: u64) -> String {
    HumanCount(n).to_string()
}

/// A duration as `1h02m`, `3m07s` or `12s`.
pub fn duration(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

impl Progress {
    /// Progress over `total` `unit`s shown as `mode` says, plain lines every `every_s` seconds.
    pub fn new(total: u64, unit: &str, mode: Mode, every_s: f64) -> Progress {
        match mode {
            Mode::Hidden => Progress {
                bar: None,
                lines: None,
            },
            Mode::Bar => Progress {
                bar: Some(live_bar(total, unit)),
                lines: None,
            },
            Mode::Lines => {
                let now = Instant::now();
                Progress {
                    bar: None,
                    lines: Some(Arc::new(Mutex::new(Lines {
                        total,
                        unit: unit.to_string(),
                        every: Duration::from_secs_f64(every_s.max(0.01)),
                        start: now,
                        last_line: now,
                        start_pos: 0,
                        pos: 0,
                        message: String::new(),
                        printed: false,
                        finished: false,
                    }))),
                }
            }
        }
    }

    /// [`Progress::new`] for stderr as it is ([`Mode::detect`]).
    pub fn detect(total: u64, unit: &str, enabled: bool, every_s: f64) -> Progress {
        Progress::new(total, unit, Mode::detect(enabled), every_s)
    }

    /// The plain-line state, locked.
    fn lines(&self) -> Option<std::sync::MutexGuard<'_, Lines>> {
        self.lines
            .as_ref()
            .map(|l| l.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Where the count starts (a resumed run's steps so far): rates and the ETA count from it.
    pub fn start_at(&self, pos: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(pos);
            bar.reset_eta();
        }
        if let Some(mut l) = self.lines() {
            l.start_pos = pos;
            l.pos = pos;
        }
    }

    /// Sets the count, printing a plain line when one is due.
    pub fn set_position(&self, pos: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(pos);
        }
        if let Some(mut l) = self.lines() {
            l.pos = pos;
            if l.last_line.elapsed() >= l.every {
                l.last_line = Instant::now();
                l.printed = true;
                eprintln!("{}", l.line(false));
            }
        }
    }

    /// Adds `n` to the count.
    pub fn inc(&self, n: u64) {
        let pos = match &self.bar {
            Some(bar) => bar.position(),
            None => match self.lines() {
                Some(l) => l.pos,
                None => return,
            },
        };
        self.set_position(pos + n);
    }

    /// Sets what follows the count (mean return, success rate, the condition flown).
    pub fn set_message(&self, message: String) {
        if let Some(bar) = &self.bar {
            bar.set_message(message.clone());
        }
        if let Some(mut l) = self.lines() {
            l.message = message;
        }
    }

    /// Prints a line above the live bar, or on stdout when there is none.
    pub fn println(&self, line: impl AsRef<str>) {
        match &self.bar {
            Some(bar) => bar.println(line.as_ref()),
            None => println!("{}", line.as_ref()),
        }
    }

    /// Ends the display, leaving its final state on screen: the bar's last frame, or one last
    /// plain line marked `done` (when any line was printed: a display shorter than one interval
    /// stays silent).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
        if let Some(mut l) = self.lines() {
            if !l.finished && l.printed {
                l.finished = true;
                eprintln!("{}", l.line(true));
            }
        }
    }
}

impl Lines {
    /// One plain progress line: elapsed, count of total (percent), rate, ETA, message.
    fn line(&self, done: bool) -> String {
        let elapsed = self.start.elapsed();
        let counted = self.pos.saturating_sub(self.start_pos);
        let rate = counted as f64 / elapsed.as_secs_f64().max(1e-9);
        let mut out = format!(
            "[{:>6}] {}/{} {} ({:.0}%)  {} {}/s",
            duration(elapsed),
            count(self.pos),
            count(self.total),
            self.unit,
            100.0 * self.pos as f64 / self.total.max(1) as f64,
            count(rate.round() as u64),
            self.unit
        );
        if done {
            out.push_str("  done");
        } else if rate > 0.0 {
            let left = self.total.saturating_sub(self.pos) as f64 / rate;
            let _ = write!(out, "  ETA {}", duration(Duration::from_secs_f64(left)));
        }
        if !self.message.is_empty() {
            let _ = write!(out, "  {}", self.message);
        }
        out
    }
}

/// The live bar: elapsed, bar, count of total, whole-number rate with its unit, ETA, message.
fn live_bar(total: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(total);
    let rate_unit = unit.to_string();
    let template = format!(
        "{{elapsed_precise}} [{{bar:30}}] {{human_pos}}/{{human_len}} {unit}  {{rate}}  ETA {{eta}}  {{msg}}"
    );
    bar.set_style(
        ProgressStyle::with_template(&template)
            .expect("a valid template")
            .with_key(
                "rate",
                move |state: &ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{} {rate_unit}/s", count(state.per_sec().round() as u64));
                },
            )
            .progress_chars("=> "),
    );
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_and_counts_read_as_people_write_them() {
        assert_eq!(duration(Duration::from_secs(12)), "12s");
        assert_eq!(duration(Duration::from_secs(187)), "3m07s");
        assert_eq!(duration(Duration::from_secs(3720)), "1h02m");
        assert_eq!(count(17_221), "17,221");
    }

    #[test]
    fn a_plain_line_has_whole_rates_an_eta_and_the_message() {
        let l = Lines {
            total: 1000,
            unit: "steps".into(),
            every: Duration::from_secs(1),
            start: Instant::now() - Duration::from_secs(2),
            last_line: Instant::now(),
            start_pos: 0,
            pos: 500,
            message: "success 50.0%".into(),
            printed: true,
            finished: false,
        };
        let line = l.line(false);
        assert!(line.contains("500/1,000 steps (50%)"), "{line}");
        assert!(line.contains(" steps/s"), "{line}");
        assert!(!line.contains('.') || line.contains("50.0%"), "{line}");
        assert!(line.contains("ETA "), "{line}");
        assert!(line.ends_with("success 50.0%"), "{line}");
        assert!(l.line(true).contains("done"));
    }
}
