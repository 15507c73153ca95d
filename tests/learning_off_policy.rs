//! SAC and TD3 learn: a short seeded hover3d run of each (80k env steps, its shipped config with
//! an earlier start) must fly far better than the random actions it starts with. The full
//! figures (held-out success over 5 seeds) are in docs/results.md.

use flightschool::memory::load_config;
use flightschool::train::{train, TrainOptions};
use std::path::Path;

/// Trains `configs/hover3d-<algo>.toml` for 80k steps with learning from 5k (actor from 10k)
/// and returns the mean return of the last episodes and of the random warm-up's first ones.
fn short_run(algo: &str) -> (f32, f32) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/hover3d-{algo}.toml"));
    let sets: Vec<String> = vec![
        "train.total_steps=80000".into(),
        "train.eval_every=0".into(),
        "train.eval_episodes=20".into(),
        format!("{algo}.learning_starts=5000"),
        format!("{algo}.actor_starts=10000"),
    ];
    let config = load_config(Some(&path), &sets).unwrap();
    let dir = std::env::temp_dir().join(format!(
        "flightschool-learning-{algo}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let report = train(
        &config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let first = report
        .rows
        .iter()
        .find(|r| r.episodes > 0)
        .unwrap()
        .mean_return;
    let last = report.rows.last().unwrap().mean_return;
    let _ = std::fs::remove_dir_all(&dir);
    (first, last)
}

#[test]
fn sac_and_td3_learn_to_fly_towards_the_hover_point() {
    for algo in ["sac", "td3"] {
        let (random, learned) = short_run(algo);
        // Random rotor commands tumble to the ground (a return of 25-50 over 150 steps); a
        // policy that climbs towards (0, 0, 1) m and stays up collects two to three times that.
        assert!(random < 80.0, "{algo}: random actions returned {random}");
        assert!(
            learned > 90.0 && learned > 2.0 * random,
            "{algo}: mean return {learned} after 80k steps (random: {random})"
        );
    }
}
