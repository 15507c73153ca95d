//! A short, bounded learning check (release build: about 35 s): PPO on
//! `hover3d` with the shipped config, cut to 350k env steps, must clearly beat both a uniformly
//! random policy and the untrained policy on held-out ground starts.

mod common;

use flightschool::eval::{evaluate, run_random_episodes, summarise, EvalOptions};
use flightschool::train::build;

#[test]
fn ppo_learns_to_take_off_in_hover3d() {
    let config = common::shipped_config("hover3d-ppo.toml", 350_000, 32);
    let opts = EvalOptions {
        episodes: 32,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: 16,
        lanes: None,
        progress: None,
    };
    let (mut untrained, _, _) = build(&config).unwrap();
    let before = evaluate(&mut untrained, &config, &opts).unwrap();
    let random = summarise(&run_random_episodes(&config, &opts).unwrap(), &opts).mean_return;
    let report = common::train_in_temp(&config, "hover3d");
    let after = report.final_eval.mean_return;
    println!(
        "random {random:.1}, untrained {:.1}, trained {after:.1} (success {:.0}%)",
        before.mean_return,
        100.0 * report.final_eval.success_rate
    );
    assert!(after > 2.0 * random, "trained {after} vs random {random}");
    assert!(
        after > before.mean_return + 20.0,
        "trained {after} vs untrained {}",
        before.mean_return
    );
}
