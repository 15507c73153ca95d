//! Throughput of the 3D worlds alone: random actions (from a seeded generator) through a
//! [`VecEnv`], with autoreset, timing only the stepping.

use crate::config::Config;
use crate::worlds::{make_world, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BenchOptions {
    /// Worlds stepped side by side.
    pub num_envs: usize,
    /// Threads stepping them (1 = the calling thread).
    pub threads: usize,
    /// Env steps to time (summed over worlds).
    pub steps: usize,
    /// Seed of the spawns and the actions.
    pub seed: u64,
}

/// Env steps per second of the world `config` names, under `opts`.
pub fn steps_per_second(config: &Config, opts: &BenchOptions) -> f64 {
    let n = opts.num_envs.max(1);
    let worlds = (0..n).map(|_| make_world(config)).collect();
    let mut env = VecEnv::new(worlds, opts.seed);
    if opts.threads > 1 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads)
            .build()
            .expect("a rayon pool");
        env = env.with_pool(Arc::new(pool));
    }
    let width = env.action_space().width();
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    // Small random commands around hover, so episodes last rather than flip at once.
    let batches: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            (0..n * width)
                .map(|_| rng.random_range(-0.05..0.05))
                .collect()
        })
        .collect();
    let rounds = opts.steps.div_ceil(n).max(1);
    let start = Instant::now();
    for r in 0..rounds {
        env.step(&batches[r % batches.len()]);
    }
    (rounds * n) as f64 / start.elapsed().as_secs_f64().max(1e-9)
}
