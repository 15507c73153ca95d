//! The memory a config's run would hold: [`estimate`] adds up the worlds (a measured footprint
//! per world kind, see [`world_bytes`]), the rollout buffers, the network with its gradients and
//! optimiser moments, and the Monte Carlo table; [`check_memory`] compares the total with the
//! memory available ([`super::os`]). Where that cannot be read the memory check is skipped; the
//! bounds of `config::limits` still hold.

use crate::config::limits::rollout_steps;
use crate::config::{AlgoName, Config, ConfigError};
use crate::eval::EVAL_WORLDS;
use crate::worlds::{kind, make_world, ActionSpace};

/// Memory one world holds once built, reset and stepped, bytes: its kind's
/// [`footprint_kb`](crate::worlds::WorldKind::footprint_kb) (the registry entry next to each
/// world).
///
/// Measured with `tests/refusals.rs`' `measure_world_footprints` (ignored by default; run it with
/// `cargo test --release --test refusals -- --ignored --nocapture measure`): for each kind, 1000
/// worlds from the shipped config are built into a `VecEnv` (which resets them) and stepped 50
/// times with zero actions, keeping every earlier kind alive so freed memory is not reused; the
/// growth of the process's RSS (VmRSS) is divided by 1000. On the 2-core development machine
/// (glibc malloc, release build), in that order and then in reverse order, that gave landing2d
/// 33.0 / 29.7 KB, targets2d 29.2 / 30.4 KB, hover3d 39.7 / 39.2 KB, navigate3d 37.2 / 37.2 KB,
/// mission3d 40.9 / 41.2 KB, waypoints3d with the quadrotor 34.9 / 35.2 KB and with the
/// tailsitter 34.5 / 35.4 KB. The footprints round the larger of each pair up to the next KB.
pub fn world_bytes(config: &Config) -> f64 {
    kind(config.env.name).footprint_kb * 1024.0
}

/// The world's episode length in control steps.
fn episode_steps(config: &Config) -> u64 {
    (kind(config.env.name).episode_steps)(config).1
}

/// What a config's run would hold in memory, bytes, by part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// The training worlds and the evaluation worlds beside them.
    pub worlds: f64,
    /// Rollout buffers (PPO, A2C), or the whole episodes REINFORCE keeps, with the batch's
    /// activations.
    pub rollout: f64,
    /// Parameters, gradients, optimiser moments and a saved copy.
    pub network: f64,
    /// The Monte Carlo Q-table and its visit counts.
    pub table: f64,
}

impl Estimate {
    /// The sum of the parts.
    pub fn total(&self) -> f64 {
        self.worlds + self.rollout + self.network + self.table
    }

    /// `about 93.1 GB (worlds 1.2 GB, rollout 91.9 GB, network 67.3 KB)`.
    pub fn describe(&self) -> String {
        let h = human_bytes;
        let table = if self.table > 0.0 {
            format!(", table {}", h(self.table))
        } else {
            String::new()
        };
        format!(
            "about {} (worlds {}, rollout {}, network {}{table})",
            h(self.total()),
            h(self.worlds),
            h(self.rollout),
            h(self.network)
        )
    }
}

/// The memory a run of `config` would hold, by part: an estimate (within a factor of two or so),
/// not a measurement. Builds one world to learn the observation width and the action width.
pub fn estimate(config: &Config) -> Estimate {
    let world = make_world(config);
    let obs_dim = world.obs_dim() as f64;
    let width = world.action_space().width() as f64;
    let heads = match world.action_space() {
        ActionSpace::Discrete(n) => n as f64,
        _ => width,
    };
    drop(world);
    let n = config.env.num_envs as f64;
    let f32s = 4.0;
    let worlds = (n + EVAL_WORLDS as f64) * world_bytes(config);
    if config.train.algo.is_tabular() {
        let side = 2.0 * config.mc.state_clamp as f64 + 1.0;
        // Values and visit counts, 25 actions per cell.
        let table = side * side * 25.0 * 2.0 * f32s;
        return Estimate {
            worlds,
            table,
            ..Estimate::default()
        };
    }
    let pol = &config.policy;
    let critic_hidden = if pol.critic_hidden.is_empty() {
        &pol.hidden
    } else {
        &pol.critic_hidden
    };
    let chain = |hidden: &[usize], out: f64| -> f64 {
        let mut fan_in = obs_dim;
        let mut params = 0.0;
        for &h in hidden {
            params += (fan_in + 1.0) * h as f64 + if pol.layer_norm { 2.0 * h as f64 } else { 0.0 };
            fan_in = h as f64;
        }
        params + (fan_in + 1.0) * out
    };
    let params = chain(&pol.hidden, heads) + chain(critic_hidden, 1.0) + obs_dim * 3.0 + width;
    // Parameters, gradients, two Adam (or one RMSprop) moments, the fused path's copies and the
    // best-so-far checkpoint: six copies.
    let network = params * 6.0 * f32s;
    let units: f64 = pol
        .hidden
        .iter()
        .chain(critic_hidden)
        .map(|&h| h as f64)
        .sum();
    // Forward and backward activations of a batch of `rows`: about four floats per unit.
    let activations = |rows: f64| rows * (units + obs_dim + heads) * 4.0 * f32s;
    // Per sample: observation, action, log-prob, value, reward, done, advantage, return, the
    // GAE temporaries and PPO's shuffled index (8 bytes): obs_dim + width + 10 floats, twice over
    // for the headroom of vectors that grow by doubling.
    let per_sample = (obs_dim + width + 10.0) * f32s * 2.0;
    let rollout = match (replay_buffer(config), rollout_steps(config)) {
        (Some((_, capacity, batch)), _) => {
            // The buffer's transitions, a copy of them while a training state is written, and
            // a batch's activations for each of the five networks an update runs.
            capacity as f64 * transition_floats(obs_dim, width) * f32s * 2.0
                + activations(batch as f64) * 3.0
                + activations(n)
        }
        (None, Some((_, steps))) => {
            let batch = n * steps as f64;
            let minibatch = match config.train.algo {
                AlgoName::Ppo => batch.min(config.ppo.minibatch_size as f64),
                _ => batch,
            };
            batch * per_sample + activations(minibatch) + activations(n)
        }
        (None, None) => {
            // REINFORCE keeps one whole episode per world, copies it into one batch and runs
            // the loss over all of it at once.
            let batch = n * episode_steps(config) as f64;
            batch * per_sample * 2.0 + activations(batch)
        }
    };
    Estimate {
        worlds,
        rollout,
        network,
        table: 0.0,
    }
}

/// An off-policy run's replay buffer: its key, its capacity in transitions and the batch an
/// update draws (`None` for the other algorithms).
pub fn replay_buffer(config: &Config) -> Option<(&'static str, usize, usize)> {
    match config.train.algo {
        AlgoName::Td3 => Some((
            "td3.buffer_size",
            config.td3.buffer_size,
            config.td3.batch_size,
        )),
        AlgoName::Sac => Some((
            "sac.buffer_size",
            config.sac.buffer_size,
            config.sac.batch_size,
        )),
        _ => None,
    }
}

/// Floats one stored transition takes: the observation and the next one, the action, the
/// reward and whether the episode terminated.
pub fn transition_floats(obs_dim: f64, action_width: f64) -> f64 {
    2.0 * obs_dim + action_width + 2.0
}

/// `bytes` as `93.1 GB` (powers of 1024, one decimal).
pub fn human_bytes(bytes: f64) -> String {
    let units = ["B", "KB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut i = 0;
    while v >= 1024.0 && i + 1 < units.len() {
        v /= 1024.0;
        i += 1;
    }
    format!("{v:.1} {}", units[i])
}

/// Refuses `config` when its [`estimate`] exceeds `available` (bytes, and where that figure
/// came from). The error names the key that drives the largest part.
pub fn check_memory(
    config: &Config,
    source: &str,
    available: Option<(f64, &str)>,
) -> Result<(), ConfigError> {
    let Some((avail, from)) = available else {
        return Ok(());
    };
    let e = estimate(config);
    if e.total() <= avail {
        return Ok(());
    }
    let n = config.env.num_envs;
    let (key, setting) = if e.table >= e.worlds.max(e.rollout).max(e.network) {
        let c = config.mc.state_clamp;
        (
            "mc.state_clamp".to_string(),
            format!("mc.state_clamp = {c}"),
        )
    } else if e.network >= e.worlds.max(e.rollout) {
        let h = &config.policy.hidden;
        (
            "policy.hidden".to_string(),
            format!("policy.hidden = {h:?}"),
        )
    } else if let (true, Some((k, capacity, _))) = (e.rollout > e.worlds, replay_buffer(config)) {
        (k.to_string(), format!("{k} = {capacity} transitions"))
    } else if e.rollout > e.worlds {
        match rollout_steps(config) {
            Some((k, steps)) => (
                if steps > n { k } else { "env.num_envs" }.to_string(),
                format!("env.num_envs × {k} = {n} × {steps}"),
            ),
            None => {
                let steps = episode_steps(config);
                (
                    "env.num_envs".to_string(),
                    format!("env.num_envs = {n} whole episodes of up to {steps} steps"),
                )
            }
        }
    } else {
        ("env.num_envs".to_string(), format!("env.num_envs = {n}"))
    };
    Err(ConfigError {
        source: source.to_string(),
        key,
        expected: format!(
            "{setting} needs {}, more than the {} available ({from})",
            e.describe(),
            human_bytes(avail)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(file: &str) -> Config {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(file);
        super::super::load_config(Some(&path), &[]).unwrap()
    }

    #[test]
    fn shipped_configs_are_small() {
        for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/configs")).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            // Sweeps expand to configs checked elsewhere.
            if name.starts_with("sweep") || !name.ends_with(".toml") {
                continue;
            }
            let e = estimate(&shipped(&name)).total();
            assert!(e < 256.0 * 1024.0 * 1024.0, "{name}: {}", human_bytes(e));
        }
    }

    #[test]
    fn too_little_memory_is_refused_with_the_estimate() {
        let c = Config::default();
        let e = check_memory(&c, "x.toml", Some((1024.0 * 1024.0, "MemAvailable"))).unwrap_err();
        assert_eq!(e.key, "ppo.n_steps", "{e}");
        assert!(
            e.expected.contains("env.num_envs × ppo.n_steps = 8 × 256"),
            "{e}"
        );
        assert!(e.expected.contains("more than the 1.0 MB available"), "{e}");
        check_memory(&c, "x.toml", Some((1e12, "MemAvailable"))).unwrap();
        check_memory(&c, "x.toml", None).unwrap();
        let mut c = Config::default();
        c.env.num_envs = 60_000;
        c.ppo.n_steps = 16;
        let e = check_memory(&c, "x.toml", Some((64.0 * 1024.0 * 1024.0, "test"))).unwrap_err();
        assert_eq!(e.key, "env.num_envs", "{e}");
        c.train.algo = AlgoName::Reinforce;
        let e = check_memory(&c, "x.toml", Some((64.0 * 1024.0 * 1024.0, "test"))).unwrap_err();
        assert!(
            e.expected.contains("whole episodes of up to 500 steps"),
            "{e}"
        );
    }

    #[test]
    fn human_bytes_reads_well() {
        assert_eq!(human_bytes(512.0), "512.0 B");
        assert_eq!(human_bytes(1.5 * 1024.0 * 1024.0 * 1024.0), "1.5 GB");
    }
}
