//! A short, bounded learning check (release build: about half a minute on one core): PPO on
//! `hover3d` with the shipped config, cut to 200k env steps, must clearly beat both a uniformly
//! random policy and the untrained policy on held-out ground starts.

use flightschool::config::Config;
use flightschool::eval::{eval_episode_seed, evaluate, EvalOptions};
use flightschool::train::{build, train, TrainOptions};
use flightschool::worlds::{make_world, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn random_policy_return(config: &Config, episodes: u64, seed: u64) -> f64 {
    let config = config.for_evaluation();
    let mut world = make_world(&config);
    let mut obs = vec![0.0; world.obs_dim()];
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut total = 0.0;
    for k in 0..episodes {
        world.reset(eval_episode_seed(seed, k), &mut obs);
        loop {
            let a: Vec<f32> = (0..4).map(|_| rng.random_range(-1.0..=1.0)).collect();
            let s = world.step(&a, &mut obs);
            total += s.reward as f64;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    total / episodes as f64
}

#[test]
fn ppo_learns_to_take_off_in_hover3d() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hover3d-ppo.toml");
    let config = Config::load(
        Some(&path),
        &[
            "train.total_steps=200000".into(),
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
    let random = random_policy_return(&config, 32, opts.seed);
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
        after > before.mean_return + 30.0,
        "trained {after} vs untrained {}",
        before.mean_return
    );
}
