//! Helpers the learning tests share: a shipped config cut to a bounded run, a training run in a
//! temporary directory, and the three policies a learning check compares.

use flightschool::config::Config;
use flightschool::eval::{evaluate, run_random_episodes, summarise, EvalOptions, EvalReport};
use flightschool::train::{build, train, TrainOptions, TrainReport};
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

/// A random policy's, the untrained policy's and the trained policy's reports on the same
/// held-out episodes.
#[allow(dead_code)] // not every learning test compares all three
pub struct Compared {
    pub random: EvalReport,
    pub untrained: EvalReport,
    pub trained: EvalReport,
}

/// Evaluates a random and the untrained policy on `episodes` held-out episodes (the seed after
/// the run's), then trains `config` (see [`train_in_temp`]) and evaluates it on them too.
#[allow(dead_code)] // not every learning test compares all three
pub fn train_and_compare(config: &Config, tag: &str, episodes: usize) -> Compared {
    let opts = EvalOptions {
        episodes,
        seed: config.train.seed.wrapping_add(1),
        ..EvalOptions::default()
    };
    let random = summarise(&run_random_episodes(config, &opts).unwrap(), &opts);
    let (mut policy, _, _) = build(config).unwrap();
    let untrained = evaluate(&mut policy, config, &opts).unwrap();
    let trained = train_in_temp(config, tag).final_eval;
    Compared {
        random,
        untrained,
        trained,
    }
}
