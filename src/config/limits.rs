//! Resource limits: a config is refused before anything is allocated when it passes a sane
//! bound, or when its buffers would not fit in the machine's memory.
//!
//! **Bounds** (independent of the machine, so a typo such as `env.num_envs = 1000000000` is
//! refused everywhere):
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
//! **Memory**: [`estimate`] adds up the worlds (a measured footprint per world, see
//! [`world_bytes`]), the rollout buffers, the network with its gradients and optimiser moments,
//! and the Monte Carlo table, and compares the total with the memory available (`MemAvailable`
//! of `/proc/meminfo`, or the cgroup's `memory.max` less its `memory.current` when that is
//! smaller). Where neither can be read the memory check is skipped; the bounds still hold.

use super::{AlgoName, Checker, Config, ConfigError, EnvName, VehicleName};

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

/// Worlds that evaluation steps beside the training worlds (`EvalOptions::num_envs`).
const EVAL_WORLDS: usize = 16;

/// Memory one world holds once built, reset and stepped, bytes, by kind.
///
/// Measured with `tests/refusals.rs`' `measure_world_footprints` (ignored by default; run it with
/// `cargo test --release --test refusals -- --ignored --nocapture measure`): for each kind, 1000
/// worlds from the shipped config are built into a `VecEnv` (which resets them) and stepped 50
/// times with zero actions, keeping every earlier kind alive so freed memory is not reused; the
/// growth of the process's RSS (VmRSS) is divided by 1000. On the 2-core development machine
/// (glibc malloc, release build), in that order and then in reverse order, that gave landing2d
/// 33.0 / 29.7 KB, targets2d 29.2 / 30.4 KB, hover3d 39.7 / 39.2 KB, navigate3d 37.2 / 37.2 KB,
/// mission3d 40.9 / 41.2 KB, waypoints3d with the quadrotor 34.9 / 35.2 KB and with the
/// tailsitter 34.5 / 35.4 KB. The constants round the larger of each pair up to the next KB.
pub fn world_bytes(config: &Config) -> f64 {
    let kb = match config.env.name {
        EnvName::Landing2d => 34.0,
        EnvName::Targets2d => 31.0,
        EnvName::Hover3d => 40.0,
        EnvName::Navigate3d => 38.0,
        EnvName::Mission3d => 42.0,
        EnvName::Waypoints3d => 36.0,
    };
    kb * 1024.0
}

/// The key of the world's episode length, and that length in control steps.
fn episode_steps(config: &Config) -> (&'static str, u64) {
    let secs = |s: f32, hz: u32| (s as f64 * hz as f64).round().max(1.0) as u64;
    let q = &config.quad3d;
    match config.env.name {
        EnvName::Landing2d => ("landing2d.max_steps", config.landing2d.max_steps as u64),
        EnvName::Targets2d => ("targets2d.max_steps", config.targets2d.max_steps as u64),
        EnvName::Hover3d => (
            "quad3d.hover.duration_s",
            secs(q.hover.duration_s, q.control_hz),
        ),
        EnvName::Navigate3d => (
            "quad3d.navigate.duration_s",
            secs(q.navigate.duration_s, q.control_hz),
        ),
        EnvName::Mission3d => (
            "quad3d.mission.duration_s",
            secs(q.mission.duration_s, q.control_hz),
        ),
        EnvName::Waypoints3d => {
            let hz = match config.waypoints3d.vehicle {
                VehicleName::Quadrotor => q.control_hz,
                VehicleName::Tailsitter => config.tailsitter.control_hz,
            };
            (
                "waypoints3d.duration_s",
                secs(config.waypoints3d.duration_s, hz),
            )
        }
    }
}

/// Steps per world per update of the on-policy algorithms, with its key (`None` otherwise).
fn rollout_steps(config: &Config) -> Option<(&'static str, usize)> {
    match config.train.algo {
        AlgoName::Ppo => Some(("ppo.n_steps", config.ppo.n_steps)),
        AlgoName::A2c => Some(("a2c.n_steps", config.a2c.n_steps)),
        AlgoName::Reinforce | AlgoName::Mc => None,
    }
}

/// Checks the sane bounds (the table in the module's documentation) into `c`. Run by
/// [`Config::validate`] after every section's own checks.
pub(super) fn check_bounds(config: &Config, c: &mut Checker) {
    let at_most = |c: &mut Checker, key: &str, v: u64, max: u64, what: &str| {
        c.check(v <= max, key, || {
            format!(
                "{v} is over the limit of {max} {what} (a sane bound, see src/config/limits.rs)"
            )
        });
    };
    let n = config.env.num_envs;
    c.check(n <= MAX_NUM_ENVS, "env.num_envs", || {
        let e = estimate(config);
        let memory = match available_memory() {
            Some((avail, from)) if e.total() > avail => {
                format!(", more than the {} available ({from})", human_bytes(avail))
            }
            _ => String::new(),
        };
        format!(
            "{n} is over the limit of {MAX_NUM_ENVS} worlds (a sane bound, see \
             src/config/limits.rs); it would need {}{memory}",
            e.describe()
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
    let (key, steps) = episode_steps(config);
    c.check(steps <= MAX_EPISODE_STEPS, key, || {
        format!(
            "an episode of {steps} control steps is over the limit of {MAX_EPISODE_STEPS} \
             (a sane bound, see src/config/limits.rs)"
        )
    });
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
    let world = crate::worlds::make_world(config);
    let obs_dim = world.obs_dim() as f64;
    let width = world.action_space().width() as f64;
    let heads = match world.action_space() {
        crate::worlds::ActionSpace::Discrete(n) => n as f64,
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
    let rollout = match rollout_steps(config) {
        Some((_, steps)) => {
            let batch = n * steps as f64;
            let minibatch = match config.train.algo {
                AlgoName::Ppo => batch.min(config.ppo.minibatch_size as f64),
                _ => batch,
            };
            batch * per_sample + activations(minibatch) + activations(n)
        }
        None => {
            // REINFORCE keeps one whole episode per world, copies it into one batch and runs
            // the loss over all of it at once.
            let batch = n * episode_steps(config).1 as f64;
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

/// Memory available to this process, bytes, and where that figure came from: `MemAvailable` of
/// `/proc/meminfo`, or the cgroup (v2) limit less its usage when that is smaller. `None` when
/// neither can be read.
pub fn available_memory() -> Option<(f64, &'static str)> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some((kb * 1024.0, "MemAvailable"))
        });
    let read = |f: &str| -> Option<f64> {
        std::fs::read_to_string(format!("/sys/fs/cgroup/{f}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let cgroup = match (read("memory.max"), read("memory.current")) {
        (Some(max), Some(current)) => Some(((max - current).max(0.0), "the cgroup's memory.max")),
        _ => None,
    };
    match (meminfo, cgroup) {
        (Some(m), Some(c)) if c.0 < m.0 => Some(c),
        (Some(m), _) => Some(m),
        (None, c) => c,
    }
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
    } else if e.rollout > e.worlds {
        match rollout_steps(config) {
            Some((k, steps)) => (
                if steps > n { k } else { "env.num_envs" }.to_string(),
                format!("env.num_envs × {k} = {n} × {steps}"),
            ),
            None => {
                let steps = episode_steps(config).1;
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
        Config::load(Some(&path), &[]).unwrap()
    }

    #[test]
    fn shipped_configs_are_small() {
        for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/configs")).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            if name.starts_with("sweep") {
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
    fn bounds_are_refused() {
        for (set, key) in [
            ("env.num_envs=65537", "env.num_envs"),
            ("ppo.epochs=1001", "ppo.epochs"),
            ("policy.hidden=[64, 20000]", "policy.hidden"),
            ("train.eval_episodes=2000000", "train.eval_episodes"),
            ("landing2d.max_steps=2000000", "landing2d.max_steps"),
        ] {
            let e = Config::from_toml_str("", "x.toml", &[set.into()]).unwrap_err();
            assert_eq!(e.key, key, "{e}");
            assert!(e.expected.contains("over the limit"), "{e}");
        }
        let ok = ["env.num_envs=65536".into(), "ppo.n_steps=16".into()];
        Config::from_toml_str("", "x.toml", &ok).unwrap();
    }

    #[test]
    fn human_bytes_reads_well() {
        assert_eq!(human_bytes(512.0), "512.0 B");
        assert_eq!(human_bytes(1.5 * 1024.0 * 1024.0 * 1024.0), "1.5 GB");
    }
}
