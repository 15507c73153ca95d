//! Learning tests: small seeded runs of bounded length must land the drone on held-out
//! episodes (deterministic actions) far more often than a uniformly random policy does.
//! Measured when written (random policy 0.6% on these episodes): REINFORCE 11.5% after 200k
//! steps, PPO 70% after 400k (its learning rate decays to 0 over those 400k), A2C 31.5% after 700k.

mod common;

use flightschool::config::Config;
use flightschool::eval::{run_random_episodes, EvalOptions};

/// Held-out landing rate of a uniformly random policy on the episodes `train` evaluates on.
fn random_rate(config: &Config) -> f64 {
    let opts = EvalOptions {
        episodes: 1000,
        seed: config.train.seed.wrapping_add(1),
        stochastic: true,
        num_envs: 16,
    };
    let results = run_random_episodes(config, &opts).unwrap();
    results.iter().filter(|r| r.success).count() as f64 / results.len() as f64
}

/// Trains `file` (under `configs/`) for `steps` env steps and returns (trained, random) rates.
fn trained_and_random(file: &str, steps: u64) -> (f64, f64) {
    let config = common::shipped_config(file, steps, 200);
    let report = common::train_in_temp(&config, &format!("learn-{file}"));
    let random = random_rate(&config);
    let trained = report.final_eval.success_rate;
    eprintln!("{file}: {steps} env steps → held-out landing {trained:.3}, random {random:.3}");
    (trained, random)
}

#[test]
fn reinforce_lands_five_times_as_often_as_random() {
    let (trained, random) = trained_and_random("landing2d-reinforce.toml", 200_000);
    assert!(
        trained >= (5.0 * random).max(0.02),
        "REINFORCE landed {trained}, random {random}"
    );
}

#[test]
fn ppo_clearly_beats_random() {
    let (trained, random) = trained_and_random("landing2d-ppo.toml", 400_000);
    assert!(
        trained >= (10.0 * random).max(0.10),
        "PPO landed {trained}, random {random}"
    );
}

#[test]
fn a2c_clearly_beats_random() {
    let (trained, random) = trained_and_random("landing2d-a2c.toml", 700_000);
    assert!(
        trained >= (10.0 * random).max(0.05),
        "A2C landed {trained}, random {random}"
    );
}
