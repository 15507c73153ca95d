//! The run directory both training paths write (the network loop in [`crate::train`] and the
//! tabular one in [`crate::tabular`]): how a run is asked for, where it goes, what it reports.

use crate::config::Config;
use crate::eval::EvalReport;
use crate::metrics::MetricsRow;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::Arc;

/// How to run `train` beyond what the config says.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Run directory; default `<train.run_root>/<env>-<algo>-s<seed>`.
    pub run_dir: Option<PathBuf>,
    /// Start from this policy file's weights, normaliser and step count (fine-tuning; the
    /// optimiser, worlds and generators start fresh).
    pub init_from: Option<PathBuf>,
    /// Continue the run in the run directory exactly from its saved training state
    /// (`state.safetensors`); a run directory without one starts from step 0.
    pub resume: bool,
    /// Overwrite a run directory that already holds a run (`--force`); without it an explicit
    /// `run_dir` holding one is refused and the default one moves on to the next free suffix.
    pub force: bool,
    /// Show progress (a bar on a terminal, plain lines otherwise).
    pub progress: bool,
    /// Set from outside (Ctrl-C) to stop after the current update; the run still saves.
    pub stop: Option<Arc<AtomicBool>>,
    /// Incremented by the env steps of each update (a sweep's overall progress bar).
    pub step_counter: Option<Arc<AtomicU64>>,
    /// Test-facing: a fault to inject, so that a test reaches the divergence guard after a
    /// saved state. The command line never sets it (always `None` in a real run).
    pub fault: Option<Fault>,
}

/// A fault a test injects into a network run ([`TrainOptions::fault`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// After update N (counted from 1 over the whole run) the policy's first parameter vector
    /// is filled with NaN, which the divergence guard then reports.
    NanAfterUpdate(u64),
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall-clock seconds of the training loop.
    pub wall_s: f64,
    /// Whether Ctrl-C stopped the run early.
    pub interrupted: bool,
    /// Held-out evaluation of the final policy.
    pub final_eval: EvalReport,
    /// Best held-out success rate seen (its policy is `best.safetensors`).
    pub best_success_rate: f64,
    /// The per-update metrics.
    pub rows: Vec<MetricsRow>,
}

/// Default run directory name: `<world label>-<algo>-s<seed>` under `train.run_root`.
pub fn default_run_dir(config: &Config) -> PathBuf {
    Path::new(&config.train.run_root).join(format!(
        "{}-{}-s{}",
        config.world_label(),
        config.train.algo.as_str(),
        config.train.seed
    ))
}

/// The files a run writes into its directory (besides TensorBoard's `events.out.tfevents.*`
/// and the atomic writes' `*.tmp.<pid>` temporaries): what `--force` removes before a new run.
pub const RUN_FILES: [&str; 7] = [
    "config.toml",
    "metrics.csv",
    "episodes.csv",
    "curves.svg",
    "final.safetensors",
    "best.safetensors",
    "state.safetensors",
];

/// Whether `dir` already holds a run: a resolved config, metrics or a policy file.
pub fn holds_run(dir: &Path) -> bool {
    [
        "config.toml",
        "metrics.csv",
        "episodes.csv",
        "final.safetensors",
    ]
    .iter()
    .any(|f| dir.join(f).exists())
}

/// `base` with rl-zoo's run suffix `_n` (`checkpoints/landing2d-ppo-s1_2`).
fn with_suffix(base: &Path, n: u32) -> PathBuf {
    let mut name = base.file_name().unwrap_or_default().to_os_string();
    name.push(format!("_{n}"));
    base.with_file_name(name)
}

/// Where a run goes, never over another run by accident:
/// - `--resume`: its own directory;
/// - an explicit `run_dir` that holds a run: refused, unless `force`;
/// - the default `<run_root>/<env>-<algo>-s<seed>`: taken when free (or with `force`),
///   otherwise the first free `_1`, `_2`, … beside it, as rl-zoo numbers its runs.
pub fn resolve_run_dir(config: &Config, opts: &TrainOptions) -> Result<PathBuf> {
    if opts.resume {
        return Ok(opts
            .run_dir
            .clone()
            .unwrap_or_else(|| default_run_dir(config)));
    }
    match &opts.run_dir {
        Some(dir) if holds_run(dir) && !opts.force => bail!(
            "{}: already holds a run; continue it with --resume {}, start another with a new \
             --run-dir, or overwrite it with --force",
            dir.display(),
            dir.display()
        ),
        Some(dir) => Ok(dir.clone()),
        None => {
            let base = default_run_dir(config);
            if opts.force || !holds_run(&base) {
                return Ok(base);
            }
            Ok((1..)
                .map(|n| with_suffix(&base, n))
                .find(|dir| !holds_run(dir))
                .expect("a free suffix"))
        }
    }
}

/// Removes the files of the run in `dir` (`--force`): [`RUN_FILES`], TensorBoard event files
/// and temporaries. Other files in the directory are left alone.
fn clear_run(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = RUN_FILES.contains(&name.as_str())
            || name.starts_with(crate::tensorboard::FILE_PREFIX)
            || name.contains(".tmp.");
        if ours && entry.path().is_file() {
            std::fs::remove_file(entry.path())
                .with_context(|| format!("{}: cannot remove", entry.path().display()))?;
        }
    }
    Ok(())
}

/// Creates the run directory ([`resolve_run_dir`]), clears an old run from it when `--force`
/// overwrites one, and writes the resolved config into it.
pub fn prepare_run_dir(config: &Config, opts: &TrainOptions) -> Result<PathBuf> {
    let run_dir = resolve_run_dir(config, opts)?;
    if opts.force && !opts.resume && holds_run(&run_dir) {
        clear_run(&run_dir)?;
    }
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("{}: cannot create run directory", run_dir.display()))?;
    crate::fsio::write_atomic(&run_dir.join("config.toml"), config.to_toml())?;
    Ok(run_dir)
}
