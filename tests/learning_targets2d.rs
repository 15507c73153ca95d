//! Learning on `targets2d`, bounded and seeded: the Monte Carlo baseline and PPO both beat a
//! uniformly random policy; the first-visit update and the Q-table checkpoint by hand.

use flightschool::checkpoint::{peek_format, read, POLICY_FORMAT, TABLE_FORMAT};
use flightschool::config::{Config, McConfig, Targets2dConfig};
use flightschool::eval::{eval_episode_seed, EvalOptions};
use flightschool::tabular::mc::{load_table, run_table_episodes, save_table, McLearner, QTable};
use flightschool::train::{train, TrainOptions};
use flightschool::worlds::planar::targets2d::{Targets2d, NUM_ACTIONS, OBS_DIM};
use flightschool::worlds::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flightschool-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// (mean return, mean targets) of a uniformly random discrete policy on the held-out seeds.
fn random_policy(episodes: u64, seed: u64) -> (f64, f64) {
    let mut w = Targets2d::new(Targets2dConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(123);
    let mut obs = [0.0; OBS_DIM];
    let (mut ret, mut targets) = (0.0f64, 0.0f64);
    for k in 0..episodes {
        w.reset(eval_episode_seed(seed, k), &mut obs);
        loop {
            let a = rng.random_range(0..NUM_ACTIONS) as f32;
            let s = w.step(&[a], &mut obs);
            ret += s.reward as f64;
            if s.terminated || s.truncated {
                targets += s.info.targets as f64;
                break;
            }
        }
    }
    (ret / episodes as f64, targets / episodes as f64)
}

#[test]
fn first_visit_update_with_unit_step_stores_the_return_of_the_first_visit() {
    let cfg = McConfig {
        gamma: 1.0,
        alpha: 1.0,
        q_init: 0.1,
        ..McConfig::default()
    };
    let mut learner = McLearner::new(&Targets2dConfig::default(), &cfg, 3);
    let ep = learner.run_episode();
    // γ = 1, α = 1: the first state-action pair's value is the whole undiscounted return.
    assert!(
        learner.table.q.iter().any(|&q| (q - ep.ret).abs() < 1e-3),
        "no entry equals the return {}",
        ep.ret
    );
    let changed = learner.table.q.iter().filter(|&&q| q != 0.1).count();
    assert!(changed >= 1 && changed <= ep.length as usize);
    assert_eq!(ep.epsilon, 1.0);
    assert!((learner.epsilon - 0.999).abs() < 1e-6, "ε ← ε·(1 − 0.001)");
}

#[test]
fn epsilon_decays_to_its_floor() {
    let cfg = McConfig {
        epsilon_decay: 0.5,
        ..McConfig::default()
    };
    let mut learner = McLearner::new(&Targets2dConfig::default(), &cfg, 1);
    for _ in 0..10 {
        learner.run_episode();
    }
    assert_eq!(learner.epsilon, 0.1);
}

#[test]
fn greedy_breaks_ties_deterministically_and_training_ties_at_random() {
    let mut t = QTable::new(9, 0.1);
    assert_eq!(t.greedy(0), 0);
    t.q[5] = 1.0;
    assert_eq!(t.greedy(0), 5);
    let fresh = QTable::new(9, 0.1);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut seen = [false; NUM_ACTIONS];
    for _ in 0..1000 {
        seen[fresh.greedy_random_ties(0, &mut rng)] = true;
    }
    assert!(seen.iter().all(|&s| s), "every tied action gets picked");
}

#[test]
fn monte_carlo_beats_a_random_policy() {
    let cfg = McConfig::default();
    let world = Targets2dConfig::default();
    let mut learner = McLearner::new(&world, &cfg, 1);
    let eps: Vec<_> = (0..3000).map(|_| learner.run_episode()).collect();
    let mean = |s: &[flightschool::tabular::mc::McEpisode]| {
        s.iter().map(|e| e.ret as f64).sum::<f64>() / s.len() as f64
    };
    let (first, last) = (mean(&eps[..500]), mean(&eps[2500..]));
    assert!(
        last > first + 10.0,
        "training return {first:.1} → {last:.1}"
    );
    let opts = EvalOptions {
        episodes: 100,
        seed: 11,
        stochastic: false,
        num_envs: 1,
        lanes: None,
        progress: None,
    };
    let results = run_table_episodes(&learner.table, &world, 0.1, &opts);
    let greedy = results.iter().map(|r| r.ret as f64).sum::<f64>() / 100.0;
    let (random, _) = random_policy(100, 11);
    assert!(
        greedy > random + 50.0,
        "greedy MC return {greedy:.1} vs random {random:.1}"
    );
}

#[test]
fn q_table_checkpoint_round_trips_and_is_told_apart() {
    let dir = temp_dir("qtable");
    let path = dir.join("q.safetensors");
    let mut config = Config::from_toml_str(
        include_str!("../configs/targets2d-mc.toml"),
        "targets2d-mc.toml",
        &[],
    )
    .unwrap();
    config.mc.episodes = 50;
    let mut learner = McLearner::new(&config.targets2d, &config.mc, 1);
    for _ in 0..50 {
        learner.run_episode();
    }
    save_table(&path, &learner.table, &config, learner.env_steps, 50).unwrap();
    assert_eq!(peek_format(&path).unwrap().as_deref(), Some(TABLE_FORMAT));
    let (table, loaded) = load_table(&path).unwrap();
    assert_eq!(table, learner.table);
    assert_eq!(loaded, config);
    let ckpt = read(&path, TABLE_FORMAT).unwrap();
    assert_eq!(ckpt.tensors["q"].0, vec![19, 19, 25]);
    for key in [
        "env",
        "algo",
        "action",
        "architecture",
        "config",
        "env_steps",
        "seed",
        "version",
    ] {
        assert!(ckpt.metadata.contains_key(key), "metadata has no {key}");
    }
    let err = read(&path, POLICY_FORMAT).unwrap_err().to_string();
    assert!(err.contains("flightschool-table/1"), "{err}");
    // A truncated file is refused.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(load_table(&path)
        .unwrap_err()
        .to_string()
        .contains("truncated"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn ppo_reaches_targets_a_random_policy_does_not() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/targets2d-ppo.toml");
    let config = Config::load(
        Some(&root),
        &[
            "train.total_steps=100000".into(),
            "train.eval_every=0".into(),
            "train.eval_episodes=50".into(),
        ],
    )
    .unwrap();
    let dir = temp_dir("ppo-targets2d");
    let report = train(
        &config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let (_, random_targets) = random_policy(50, config.train.seed.wrapping_add(1));
    let ppo_targets = report.final_eval.mean_targets;
    assert!(
        ppo_targets >= 2.0 && ppo_targets > random_targets + 1.5,
        "PPO reached {ppo_targets:.2} targets per episode, random {random_targets:.2}"
    );
    std::fs::remove_dir_all(dir).ok();
}
