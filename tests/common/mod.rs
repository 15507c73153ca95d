//! Helpers the learning tests share: a shipped config cut to a bounded run, and a training run
//! in a temporary directory.

use flightschool::config::Config;
use flightschool::train::{train, TrainOptions, TrainReport};
use std::path::Path;

/// `configs/<file>` cut to `steps` env steps, no evaluation during training, and
/// `eval_episodes` held-out episodes at the end.
pub fn shipped_config(file: &str, steps: u64, eval_episodes: usize) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(file);
    let overrides = [
        format!("train.total_steps={steps}"),
        "train.eval_every=0".to_string(),
        format!("train.eval_episodes={eval_episodes}"),
    ];
    Config::load(Some(&path), &overrides).unwrap()
}

/// Trains `config` in a temporary run directory (removed afterwards) and returns the report.
pub fn train_in_temp(config: &Config, tag: &str) -> TrainReport {
    let dir = std::env::temp_dir().join(format!("flightschool-{tag}-{}", std::process::id()));
    let report = train(
        config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    report
}
