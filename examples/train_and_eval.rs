//! Trains a policy and evaluates it through the library API, without the command line.
//!
//! ```sh
//! cargo run --release --example train_and_eval                      # hover3d PPO, ~10 s
//! cargo run --release --example train_and_eval -- configs/landing2d-ppo.toml 500000
//! ```
//!
//! It loads a shipped config (default `configs/hover3d-ppo.toml`) with an env-step budget,
//! trains it into a run directory under `checkpoints/`, then flies the final policy on 200
//! held-out episodes and prints the report.

use anyhow::Result;
use flightschool::checkpoint::load_policy;
use flightschool::eval::{evaluate, EvalOptions};
use flightschool::train::{train, TrainOptions};
use std::path::{Path, PathBuf};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let config_path = args
        .next()
        .unwrap_or_else(|| "configs/hover3d-ppo.toml".to_string());
    let steps = args.next().unwrap_or_else(|| "500000".to_string());

    // A config file plus `section.key=value` overrides, checked as `train --set` checks them.
    let config = flightschool::memory::load_config(
        Some(Path::new(&config_path)),
        &[format!("train.total_steps={steps}")],
    )?;
    let run_dir = PathBuf::from("checkpoints").join(format!(
        "example-{}-{}",
        config.world_label(),
        config.train.algo.as_str()
    ));
    let report = train(
        &config,
        &TrainOptions {
            run_dir: Some(run_dir.clone()),
            force: true, // the example overwrites its own previous run
            progress: true,
            ..TrainOptions::default()
        },
    )?;
    println!(
        "trained {} env steps in {:.1} s into {}",
        report.env_steps,
        report.wall_s,
        report.run_dir.display()
    );

    // The saved policy, loaded back as `eval` loads it, on held-out episodes.
    let (mut policy, config, _) = load_policy(&run_dir.join("final.safetensors"))?;
    let opts = EvalOptions {
        episodes: 200,
        ..EvalOptions::default()
    }
    .on_threads(2)?;
    let eval = evaluate(&mut policy, &config, &opts)?;
    println!(
        "held-out: success {:.1}% over {} episodes, mean return {:.2}",
        100.0 * eval.success_rate,
        eval.episodes,
        eval.mean_return
    );
    Ok(())
}
