//! Whether a run fits: the memory estimate of a config ([`estimate()`]), the memory this process
//! may still use ([`os`]), and the config loader that runs refuse with (`load_config`): the
//! config's own checks plus those that need the worlds — the episode's length in control
//! steps, and whether the run's buffers fit in memory.
//!
//! This sits above [`crate::worlds`] and [`crate::policy`] (it asks the world registry for
//! footprints and episode lengths) and below the commands, so that `config` imports nothing
//! above it.

pub mod estimate;
pub mod os;

pub use estimate::{check_memory, estimate, human_bytes, world_bytes, Estimate};
pub use os::available_memory;

use crate::config::{Config, ConfigError, WorldChecks};
use std::path::Path;

/// The checks of a config that need the worlds, as [`Config::load_with`] runs them.
pub struct Fit;

impl WorldChecks for Fit {
    fn episode_steps(&self, config: &Config) -> (&'static str, u64) {
        (crate::worlds::kind(config.env.name).episode_steps)(config)
    }

    fn worlds_need(&self, config: &Config) -> String {
        let e = estimate(config);
        let memory = match available_memory() {
            Some((avail, from)) if e.total() > avail => {
                format!(", more than the {} available ({from})", human_bytes(avail))
            }
            _ => String::new(),
        };
        format!("; it would need {}{memory}", e.describe())
    }

    fn fits(&self, config: &Config, source: &str) -> Result<(), ConfigError> {
        check_off_policy_actions(config, source)?;
        check_delivery_layouts(config, source)?;
        check_memory(config, source, available_memory())
    }
}

/// Refuses a `delivery3d` config whose layouts cannot be drawn: a fixed obstacle on the start
/// pad (`delivery3d.obstacles`), or no layout with a clear path in 100 draws
/// (`delivery3d.obstacle_count`).
pub fn check_delivery_layouts(config: &Config, source: &str) -> Result<(), ConfigError> {
    if config.env.name != crate::config::EnvName::Delivery3d {
        return Ok(());
    }
    crate::worlds::quad3d::layout::check_config(&config.delivery3d).map_err(|(key, expected)| {
        ConfigError {
            source: source.to_string(),
            key: key.to_string(),
            expected,
        }
    })
}

/// Refuses SAC and TD3 on a world whose actions are not continuous in [−1, 1] (their actors end
/// in tanh): discrete choices, bits, or a box of other bounds.
pub fn check_off_policy_actions(config: &Config, source: &str) -> Result<(), ConfigError> {
    use crate::worlds::ActionSpace;
    let algo = config.train.algo;
    if !algo.is_off_policy() {
        return Ok(());
    }
    let space = crate::worlds::make_world(config).action_space();
    let found = match &space {
        ActionSpace::Box { low, high }
            if low.iter().all(|&l| l == -1.0) && high.iter().all(|&h| h == 1.0) =>
        {
            return Ok(())
        }
        ActionSpace::Box { low, high } => format!(
            "a box of bounds [{}, {}]",
            low.first().copied().unwrap_or(0.0),
            high.first().copied().unwrap_or(0.0)
        ),
        ActionSpace::Discrete(n) => format!("{n} discrete choices"),
        ActionSpace::MultiBinary(n) => format!("{n} on/off bits"),
    };
    Err(ConfigError {
        source: source.to_string(),
        key: "train.algo".to_string(),
        expected: format!(
            "`{}` learns continuous actions in [-1, 1], but {}'s actions are {found}; use \
             ppo, a2c or reinforce for this world{}",
            algo.as_str(),
            config.world_label(),
            match config.env.name {
                crate::config::EnvName::Targets2d => " (or targets2d.actions = \"continuous\")",
                _ => "",
            }
        ),
    })
}

/// Reads `path` (or the embedded default when `None`), applies `overrides` and checks the
/// result as a run needs it: [`Config::load`]'s checks, the episode's length, and whether the
/// run fits in the memory available. What `train`, `sweep`, `bench`, `eval --random` and the
/// Python `make()` load with.
pub fn load_config(path: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
    Config::load_with(path, overrides, Some(&Fit))
}

/// As [`load_config`], for a TOML document read from `source` (used in messages).
pub fn config_from_toml_str(
    text: &str,
    source: &str,
    overrides: &[String],
) -> Result<Config, ConfigError> {
    Config::from_toml_str_with(text, source, overrides, Some(&Fit))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_refused() {
        for (set, key) in [
            ("env.num_envs=65537", "env.num_envs"),
            ("ppo.epochs=1001", "ppo.epochs"),
            ("policy.hidden=[64, 20000]", "policy.hidden"),
            ("train.eval_episodes=2000000", "train.eval_episodes"),
            ("landing2d.max_steps=2000000", "landing2d.max_steps"),
        ] {
            let e = config_from_toml_str("", "x.toml", &[set.into()]).unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.expected.contains("over the limit"), "{e}");
        }
        let ok = ["env.num_envs=65536".into(), "ppo.n_steps=16".into()];
        config_from_toml_str("", "x.toml", &ok).unwrap();
    }

    #[test]
    fn too_many_worlds_are_refused_with_what_they_would_need() {
        let e =
            config_from_toml_str("", "x.toml", &["env.num_envs=1000000000".into()]).unwrap_err();
        assert_eq!(e.key, "env.num_envs", "{e}");
        assert!(e.expected.contains("; it would need about"), "{e}");
        let e =
            Config::from_toml_str("", "x.toml", &["env.num_envs=1000000000".into()]).unwrap_err();
        assert!(!e.expected.contains("would need"), "{e}");
    }
}
