//! The run's training state, `state.safetensors`: everything `train --resume RUN_DIR` needs to
//! continue a run exactly as if it had never stopped.
//!
//! **The contract.** The state is saved at update boundaries (every `train.checkpoint_every`
//! env steps, on Ctrl-C or SIGTERM, and at the end). It holds the policy's variables and the
//! observation normaliser's f64 statistics, the optimiser's moments and step count, the reward
//! normaliser, the training generator (actions, shuffles, episode spawns in REINFORCE), the
//! worlds' episode-seed generator, each world's episode in progress (its reset seed and the
//! actions taken since: the worlds are deterministic, so replaying them rebuilds it), the
//! episode window behind the logged means, and the loop's counters: env steps, update index,
//! best held-out success so far, the next evaluation and state save, the bytes of
//! `metrics.csv` written and the wall time so far. The learning-rate schedule is a function of
//! the env steps. A run resumed from any of its states, on the same build and machine type,
//! ends with the same final weights, bit for bit, as the run that never stopped; its
//! `metrics.csv` is the same apart from the two timing columns. (The fused path only: the plain
//! reference path's optimiser keeps its moments private.)
//!
//! The file is written to a temporary file, fsynced and renamed, so the previous state stays
//! whole until the new one is complete. It records the run's config and the build's version;
//! a state from another run or version is refused.

use crate::algos::Algorithm;
use crate::config::Config;
use crate::metrics::EpisodeWindow;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use anyhow::{bail, Context, Result};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

/// The state file's name inside a run directory.
pub const STATE_FILE: &str = "state.safetensors";
/// The `format` metadata value of a state file.
pub const STATE_FORMAT: &str = "flightschool-state/1";

/// What the training loop carries between updates besides the learners' own state.
#[derive(Debug, Clone, Default)]
pub struct LoopState {
    /// Env steps trained.
    pub env_steps: u64,
    /// Updates done.
    pub updates: u64,
    /// Best held-out success so far (−1 before the first evaluation).
    pub best: f64,
    /// Env step count at which the next periodic evaluation runs.
    pub next_eval: u64,
    /// Env step count at which the next periodic state save happens.
    pub next_checkpoint: u64,
    /// Bytes of `metrics.csv` (header and rows) written up to this state.
    pub metrics_bytes: u64,
    /// Wall-clock seconds of training before this process (earlier sessions of the run).
    pub wall_s: f64,
    /// The recent episodes behind the logged means.
    pub window: EpisodeWindow,
}

impl LoopState {
    /// The counters of a run starting at `env_steps`.
    pub fn fresh(config: &Config, env_steps: u64) -> LoopState {
        let after = |every: u64| {
            if every > 0 {
                env_steps + every
            } else {
                u64::MAX
            }
        };
        LoopState {
            env_steps,
            best: -1.0,
            next_eval: after(config.train.eval_every),
            next_checkpoint: after(config.train.checkpoint_every),
            ..LoopState::default()
        }
    }
}

/// The parts of a run a state saves and restores.
pub struct RunParts<'a> {
    /// The policy being trained.
    pub policy: &'a mut ActorCritic,
    /// The learner (optimiser, reward normaliser).
    pub algo: &'a mut dyn Algorithm,
    /// The worlds.
    pub env: &'a mut VecEnv,
    /// The training generator.
    pub rng: &'a mut ChaCha8Rng,
}

/// Writes the run's state to `dir/state.safetensors` (atomically, see the module docs).
pub fn save(dir: &Path, config: &Config, parts: &RunParts<'_>, lp: &LoopState) -> Result<PathBuf> {
    let mut s = Snapshot::new();
    s.set_meta("format", STATE_FORMAT);
    s.set_meta("version", env!("CARGO_PKG_VERSION"));
    s.set_meta("config", config.to_toml());
    s.set_meta("env", config.env.name.as_str());
    s.set_meta("algo", config.train.algo.as_str());
    s.set_meta("env_steps", lp.env_steps);
    s.set_meta("updates", lp.updates);
    s.set_meta("next_eval", lp.next_eval);
    s.set_meta("next_checkpoint", lp.next_checkpoint);
    s.set_meta("metrics_bytes", lp.metrics_bytes);
    s.put_scalar("loop.best", lp.best);
    s.put_scalar("loop.wall_s", lp.wall_s);
    lp.window.save_state(&mut s, "window.");
    parts.policy.save_state(&mut s, "policy.")?;
    parts.algo.save_state(&mut s)?;
    parts.env.save_state(&mut s, "env.");
    s.put_rng("train.rng", parts.rng);
    let path = dir.join(STATE_FILE);
    s.write_atomic(&path)?;
    Ok(path)
}

/// Reads `path` as a state of the run `config` describes: ours, this version, this run's
/// config. Errors are one line naming the file.
pub fn read(path: &Path, config: &Config) -> Result<Snapshot> {
    let s = Snapshot::read(path)?;
    let here = |what: String| anyhow::anyhow!("{}: {what}", path.display());
    match s.meta.get("format").map(String::as_str) {
        Some(STATE_FORMAT) => {}
        Some(f) => return Err(here(format!("format is `{f}`, expected `{STATE_FORMAT}`"))),
        None => {
            return Err(here(
                "not a flightschool training state (no `format`)".into(),
            ))
        }
    }
    let version = s.meta("version").map_err(|e| here(e.to_string()))?;
    if version != env!("CARGO_PKG_VERSION") {
        bail!(
            "{}: saved by flightschool {version}, this is {}; a state only resumes on the \
             version that wrote it",
            path.display(),
            env!("CARGO_PKG_VERSION")
        );
    }
    let saved = s.meta("config").map_err(|e| here(e.to_string()))?;
    let ours = config.to_toml();
    if saved != ours {
        bail!(
            "{}: belongs to another run (its config differs from this run's config.toml{})",
            path.display(),
            first_difference(saved, &ours)
                .map(|(key, a, b)| format!(": {key} is {a} there, {b} here"))
                .unwrap_or_default()
        );
    }
    Ok(s)
}

/// The first dotted key whose value differs between two TOML documents, with both values
/// (`None` where they agree or do not parse).
fn first_difference(a: &str, b: &str) -> Option<(String, String, String)> {
    fn walk(prefix: &str, a: &toml::Value, b: &toml::Value) -> Option<(String, String, String)> {
        match (a, b) {
            (toml::Value::Table(ta), toml::Value::Table(tb)) => {
                let keys: std::collections::BTreeSet<&String> =
                    ta.keys().chain(tb.keys()).collect();
                keys.into_iter().find_map(|k| {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    match (ta.get(k), tb.get(k)) {
                        (Some(x), Some(y)) => walk(&key, x, y),
                        (x, y) => Some((key, show(x), show(y))),
                    }
                })
            }
            _ if a != b => Some((prefix.to_string(), a.to_string(), b.to_string())),
            _ => None,
        }
    }
    fn show(v: Option<&toml::Value>) -> String {
        v.map_or("absent".to_string(), |v| v.to_string())
    }
    let (a, b) = (
        a.parse::<toml::Table>().ok()?,
        b.parse::<toml::Table>().ok()?,
    );
    walk("", &toml::Value::Table(a), &toml::Value::Table(b))
}

/// Restores a state read by [`read`] into freshly built parts; returns the loop's counters
/// and whether the worlds' episodes in progress replayed exactly.
pub fn restore(path: &Path, s: &Snapshot, parts: RunParts<'_>) -> Result<(LoopState, bool)> {
    let at = || path.display().to_string();
    let lp = LoopState {
        env_steps: s.meta_parsed("env_steps").with_context(at)?,
        updates: s.meta_parsed("updates").with_context(at)?,
        next_eval: s.meta_parsed("next_eval").with_context(at)?,
        next_checkpoint: s.meta_parsed("next_checkpoint").with_context(at)?,
        metrics_bytes: s.meta_parsed("metrics_bytes").with_context(at)?,
        best: s.get_scalar("loop.best").with_context(at)?,
        wall_s: s.get_scalar("loop.wall_s").with_context(at)?,
        window: EpisodeWindow::load_state(s, "window.").with_context(at)?,
    };
    parts.policy.load_state(s, "policy.").with_context(at)?;
    parts.algo.load_state(s).with_context(at)?;
    *parts.rng = s.get_rng("train.rng").with_context(at)?;
    let exact = parts.env.restore_state(s, "env.").with_context(at)?;
    Ok((lp, exact))
}

/// Removes temporary files a killed process left in `dir` (`*.tmp.<pid>`).
pub fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name.contains(".tmp.") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}
