//! Sane bounds: a config is refused before anything is allocated when it passes one. They are
//! independent of the machine, so a typo such as `env.num_envs = 1000000000` is refused
//! everywhere:
//!
//! | key | at most |
//! |---|---|
//! | `env.num_envs` | 65,536 worlds |
//! | `ppo.n_steps`, `a2c.n_steps` | 1,048,576 steps per world |
//! | worlds × steps per update (`env.num_envs` × `n_steps`) | 16,777,216 samples |
//! | `ppo.minibatch_size` | 16,777,216 samples |
//! | `ppo.epochs` | 1,000 |
//! | `policy.hidden`, `policy.critic_hidden` | 32 layers of at most 16,384 units |
//! | `train.eval_episodes` | 1,000,000 |
//! | `train.threads`, `ppo.gradient_shards` | 256 |
//! | `mc.state_clamp` | 1,000 (a 2001 × 2001 × 25 table) |
//! | the episode's length in control steps (REINFORCE buffers whole episodes) | 1,000,000 |
//!
//! The episode's length depends on the world, and the refusal of too many worlds says what they
//! would need in memory; both need the worlds, which sit above config, so they come in through
//! [`WorldChecks`] (supplied by `crate::memory`, which also checks that a run fits the machine's
//! memory). Without them the other bounds still hold.

use super::{AlgoName, Checker, Config, ConfigError};

/// Most worlds stepped side by side.
pub const MAX_NUM_ENVS: usize = 65_536;
/// Most steps per world in one rollout (`ppo.n_steps`, `a2c.n_steps`).
pub const MAX_N_STEPS: usize = 1 << 20;
/// Most samples in one update's batch (worlds × steps), and in one PPO minibatch.
pub const MAX_BATCH: usize = 1 << 24;
/// Most PPO epochs per update.
pub const MAX_EPOCHS: usize = 1_000;
/// Most hidden layers of either network.
pub const MAX_HIDDEN_LAYERS: usize = 32;
/// Widest hidden layer.
pub const MAX_HIDDEN_WIDTH: usize = 16_384;
/// Most held-out episodes per evaluation.
pub const MAX_EVAL_EPISODES: usize = 1_000_000;
/// Most threads (`train.threads`) and gradient slices (`ppo.gradient_shards`).
pub const MAX_THREADS: usize = 256;
/// Largest `mc.state_clamp`.
pub const MAX_STATE_CLAMP: u32 = 1_000;
/// Longest episode, in control steps.
pub const MAX_EPISODE_STEPS: u64 = 1_000_000;

/// Steps per world per update of the on-policy algorithms, with its key (`None` otherwise).
pub fn rollout_steps(config: &Config) -> Option<(&'static str, usize)> {
    match config.train.algo {
        AlgoName::Ppo => Some(("ppo.n_steps", config.ppo.n_steps)),
        AlgoName::A2c => Some(("a2c.n_steps", config.a2c.n_steps)),
        AlgoName::Reinforce | AlgoName::Mc | AlgoName::Sac | AlgoName::Td3 => None,
    }
}

/// The checks of a config that need to know the worlds, which sit above config: supplied by
/// `crate::memory` so that config imports nothing above it.
pub trait WorldChecks {
    /// The key of the episode length of `config`'s world, and that length in control steps.
    fn episode_steps(&self, config: &Config) -> (&'static str, u64);
    /// What the refusal of too many worlds adds after the bound: `; it would need about …`,
    /// with what is available when that is less.
    fn worlds_need(&self, config: &Config) -> String;
    /// Refuses a config that passes every bound but would not fit (the machine's memory).
    fn fits(&self, config: &Config, source: &str) -> Result<(), ConfigError>;
}

/// Checks the sane bounds (the table in the module's documentation) into `c`, the episode's
/// length only with `world`. Run by [`Config::validate`] after every section's own checks.
pub(super) fn check_bounds(config: &Config, c: &mut Checker, world: Option<&dyn WorldChecks>) {
    let at_most = |c: &mut Checker, key: &str, v: u64, max: u64, what: &str| {
        c.check(v <= max, key, || {
            format!(
                "{v} is over the limit of {max} {what} (a sane bound, see src/config/limits.rs)"
            )
        });
    };
    let n = config.env.num_envs;
    c.check(n <= MAX_NUM_ENVS, "env.num_envs", || {
        let need = world.map(|w| w.worlds_need(config)).unwrap_or_default();
        format!(
            "{n} is over the limit of {MAX_NUM_ENVS} worlds (a sane bound, see \
             src/config/limits.rs){need}"
        )
    });
    for (key, steps) in [
        ("ppo.n_steps", config.ppo.n_steps),
        ("a2c.n_steps", config.a2c.n_steps),
    ] {
        at_most(c, key, steps as u64, MAX_N_STEPS as u64, "steps per world");
    }
    if let Some((key, steps)) = rollout_steps(config) {
        let batch = n as u64 * steps as u64;
        c.check(batch <= MAX_BATCH as u64, key, || {
            format!(
                "env.num_envs × {key} = {n} × {steps} = {batch} samples per update is over the \
                 limit of {MAX_BATCH} (a sane bound, see src/config/limits.rs)"
            )
        });
    }
    let p = &config.ppo;
    at_most(
        c,
        "ppo.minibatch_size",
        p.minibatch_size as u64,
        MAX_BATCH as u64,
        "samples",
    );
    at_most(
        c,
        "ppo.gradient_shards",
        p.gradient_shards as u64,
        MAX_THREADS as u64,
        "slices",
    );
    at_most(
        c,
        "ppo.epochs",
        p.epochs as u64,
        MAX_EPOCHS as u64,
        "epochs",
    );
    for (key, layers) in [
        ("policy.hidden", &config.policy.hidden),
        ("policy.critic_hidden", &config.policy.critic_hidden),
    ] {
        at_most(
            c,
            key,
            layers.len() as u64,
            MAX_HIDDEN_LAYERS as u64,
            "hidden layers",
        );
        if let Some(&w) = layers.iter().max() {
            at_most(
                c,
                key,
                w as u64,
                MAX_HIDDEN_WIDTH as u64,
                "units in a layer",
            );
        }
    }
    let t = &config.train;
    at_most(
        c,
        "train.eval_episodes",
        t.eval_episodes as u64,
        MAX_EVAL_EPISODES as u64,
        "episodes",
    );
    at_most(
        c,
        "train.threads",
        t.threads as u64,
        MAX_THREADS as u64,
        "threads",
    );
    let clamp = config.mc.state_clamp as u64;
    at_most(
        c,
        "mc.state_clamp",
        clamp,
        MAX_STATE_CLAMP as u64,
        "(metres each way)",
    );
    if let Some(world) = world {
        let (key, steps) = world.episode_steps(config);
        c.check(steps <= MAX_EPISODE_STEPS, key, || {
            format!(
                "an episode of {steps} control steps is over the limit of {MAX_EPISODE_STEPS} \
                 (a sane bound, see src/config/limits.rs)"
            )
        });
        let latency = config.randomize.latency_steps[1] as u64;
        c.check(latency < steps, "randomize.latency_steps", || {
            format!(
                "a latency of {latency} control steps is not shorter than the episode \
                 ({steps} control steps, `{key}`)"
            )
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_refused_without_the_worlds() {
        for (set, key) in [
            ("env.num_envs=65537", "env.num_envs"),
            ("ppo.epochs=1001", "ppo.epochs"),
            ("policy.hidden=[64, 20000]", "policy.hidden"),
            ("train.eval_episodes=2000000", "train.eval_episodes"),
        ] {
            let e = Config::from_toml_str("", "x.toml", &[set.into()]).unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.expected.contains("over the limit"), "{e}");
        }
        let ok = ["env.num_envs=65536".into(), "ppo.n_steps=16".into()];
        Config::from_toml_str("", "x.toml", &ok).unwrap();
    }
}
