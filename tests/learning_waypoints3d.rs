//! A short, bounded learning check (release build: about 40 s): PPO on `waypoints3d` with the
//! quadrotor and the shipped config, cut to 400k env steps, must pick up targets on held-out
//! episodes where a uniformly random policy crashes within about a second and picks up none.

use flightschool::config::Config;
use flightschool::eval::{run_random_episodes, summarise, EvalOptions};
use flightschool::train::{train, TrainOptions};
use std::path::Path;

#[test]
fn ppo_learns_to_pick_up_targets_with_the_quadrotor() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/waypoints3d-quad-ppo.toml");
    let config = Config::load(
        Some(&path),
        &[
            "train.total_steps=400000".into(),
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
    let random = summarise(&run_random_episodes(&config, &opts).unwrap(), &opts);
    let dir = std::env::temp_dir().join(format!("flightschool-waypoints-{}", std::process::id()));
    let report = train(
        &config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let after = &report.final_eval;
    println!(
        "random: {:.2} targets, return {:.1}, length {:.0}; trained: {:.2} targets, return {:.1}, \
         length {:.0}, {:.0}% with ≥ 5",
        random.mean_targets,
        random.mean_return,
        random.mean_length,
        after.mean_targets,
        after.mean_return,
        after.mean_length,
        100.0 * after.success_rate
    );
    assert_eq!(random.mean_targets, 0.0, "random policy picked up targets");
    assert!(
        after.mean_targets >= 2.0,
        "trained policy picks up {:.2} targets per episode",
        after.mean_targets
    );
    assert!(
        after.mean_length > 5.0 * random.mean_length,
        "trained flies {:.0} steps, random {:.0}",
        after.mean_length,
        random.mean_length
    );
}
