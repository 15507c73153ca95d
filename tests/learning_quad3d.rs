//! A short, bounded learning check (release build: about 35 s): PPO on
//! `hover3d` with the shipped config, cut to 350k env steps, must clearly beat both a uniformly
//! random policy and the untrained policy on held-out ground starts.

use flightschool::config::Config;
use flightschool::eval::{evaluate, run_random_episodes, summarise, EvalOptions};
use flightschool::train::{build, train, TrainOptions};
use std::path::Path;

#[test]
fn ppo_learns_to_take_off_in_hover3d() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hover3d-ppo.toml");
    let config = Config::load(
        Some(&path),
        &[
            "train.total_steps=350000".into(),
            "train.eval_every=0".into(),
            "train.eval_episodes=32".into(),
        ],
    )
    .unwrap();
    let opts = EvalOptions {
        episodes: 32,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: 16,
    };
    let (mut untrained, _, _) = build(&config).unwrap();
    let before = evaluate(&mut untrained, &config, &opts).unwrap();
    let random = summarise(&run_random_episodes(&config, &opts).unwrap(), &opts).mean_return;
    let dir = std::env::temp_dir().join(format!("flightschool-hover3d-{}", std::process::id()));
    let report = train(
        &config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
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
