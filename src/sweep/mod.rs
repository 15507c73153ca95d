//! `sweep`: a grid of configs × settings × seeds, run in parallel, summarised per cell with
//! mean ± std and a 95% confidence interval, with learning-curve plots.
//!
//! A sweep file is TOML with one `[sweep]` table:
//!
//! ```toml
//! [sweep]
//! name = "landing2d"
//! configs = ["landing2d-reinforce.toml", "landing2d-ppo.toml"]  # relative to this file
//! seeds = [1, 2, 3]
//! jobs = 0                                  # parallel runs; 0 = one per core
//! [sweep.set]                               # applied to every run
//! "train.total_steps" = 1_000_000
//! [sweep.grid]                              # more axes: key → values
//! "ppo.ent_coef" = [0.0, 0.01]
//! ```
//!
//! Runs are expanded in a fixed order (configs, then grid axes in key order, then seeds), so
//! `--shard i/n` (runs whose index ≡ i mod n) is deterministic and every run is in exactly one
//! shard. Each run trains on one thread (`train.threads = 1`) unless the file sets it. Each
//! finished run writes `runs/<id>/result.json` atomically; `--resume` skips those and continues
//! the runs that were in flight from their saved training state, so a killed sweep loses at most
//! the steps since each run's latest state. `--summarise DIR...` merges shards. [`slurm`] maps a
//! Slurm job-array task to its shard and writes the sbatch script.
//!
//! The parts: `grid` reads the sweep file and expands its runs, `pool` runs them on worker
//! threads, [`stats`] has the statistics over seeds, `report` writes `results.csv` and
//! `summary.md`, `plots` the learning curves; this module runs one run and the whole sweep.

mod grid;
mod plots;
mod pool;
mod report;
pub mod slurm;
pub mod stats;

pub use grid::{load, parse_shard, shard, RunSpec, Sweep};
pub use report::{summarise, CellSummary, Summary};
pub use stats::{mean_std_ci, t_975};

use crate::train::{train, TrainOptions};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// What one finished run reports (`runs/<id>/result.json`, one CSV row).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    /// Position of the run in the expanded grid (orders the summary).
    #[serde(default)]
    pub index: usize,
    /// Run id.
    pub id: String,
    /// Grid cell.
    pub cell: String,
    /// The cell's value on each grid axis ([`RunSpec::grid`]); a merge of shards finds the
    /// grid's axes here. Empty in results written before it was recorded.
    #[serde(default)]
    pub grid: BTreeMap<String, String>,
    /// Seed.
    pub seed: u64,
    /// World.
    pub env: String,
    /// Algorithm.
    pub algo: String,
    /// Held-out success rate of the final policy.
    pub final_success_rate: f64,
    /// Best held-out success rate during the run.
    pub best_success_rate: f64,
    /// Mean held-out return of the final policy.
    pub final_return: f64,
    /// Mean targets per held-out episode of the final policy (0 in worlds without targets).
    #[serde(default)]
    pub final_targets: f64,
    /// Best rolling training return.
    pub best_train_return: f64,
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall-clock seconds.
    pub wall_s: f64,
}

fn result_path(out: &Path, id: &str) -> PathBuf {
    out.join("runs").join(id).join("result.json")
}

/// How to run a sweep.
#[derive(Debug, Clone, Default)]
pub struct SweepOptions {
    /// `(i, n)`: run only this shard.
    pub shard: Option<(usize, usize)>,
    /// Skip runs that already have a result.
    pub resume: bool,
    /// Show the progress bar.
    pub progress: bool,
    /// Override the output directory.
    pub out: Option<PathBuf>,
    /// Override the number of parallel runs.
    pub jobs: Option<usize>,
    /// Set to stop starting new runs (Ctrl-C); runs in flight save and finish.
    pub stop: Option<Arc<AtomicBool>>,
    /// Do not write the summary (an array task: the merge job writes it once, for all tasks).
    pub skip_summary: bool,
}

/// How a run that is about to train starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RunStart {
    /// From scratch, in an empty run directory.
    Fresh,
    /// From the training state a stopped run saved (killed, preempted, requeued, Ctrl-C):
    /// it continues exactly (see [`crate::train::state`]).
    Resume {
        /// Env steps the state had trained.
        env_steps: u64,
    },
}

/// Prepares the directory of a run that is about to train. With `resume`, a directory without
/// `result.json` belongs to a run that was stopped: with a training state it continues from
/// it; without one (killed before its first save) it is cleared and the run starts afresh with
/// the same seed, which is the same run. Without `resume` an existing directory is cleared.
fn prepare_start(dir: &Path, resume: bool) -> Result<RunStart> {
    if !dir.exists() {
        return Ok(RunStart::Fresh);
    }
    let state = dir.join(crate::train::state::STATE_FILE);
    if resume && state.exists() && !dir.join("result.json").exists() {
        let snap = crate::snapshot::Snapshot::read(&state)?;
        return Ok(RunStart::Resume {
            env_steps: snap
                .meta_parsed("env_steps")
                .with_context(|| state.display().to_string())?,
        });
    }
    std::fs::remove_dir_all(dir)
        .with_context(|| format!("{}: cannot clear an unfinished run", dir.display()))?;
    Ok(RunStart::Fresh)
}

/// Runs the sweep (or its shard), writing results, then summarises the output directory.
pub fn run(sweep: &Sweep, opts: &SweepOptions) -> Result<Summary> {
    let out = opts.out.clone().unwrap_or_else(|| sweep.out.clone());
    std::fs::create_dir_all(out.join("runs"))
        .with_context(|| format!("{}: cannot create sweep directory", out.display()))?;
    let todo = runs_to_do(sweep, opts, &out);
    let jobs = match opts.jobs.unwrap_or(sweep.jobs) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        j => j,
    }
    .min(todo.len().max(1));
    let total_steps: u64 = todo.iter().map(|r| r.config.train.total_steps).sum();
    let bar = crate::progress::Progress::detect(
        total_steps,
        "env steps",
        opts.progress,
        crate::progress::DEFAULT_EVERY_S,
    );
    let say = |line: String| bar.println(line);
    let counter = Arc::new(AtomicU64::new(0));
    let finished = Mutex::new(Vec::new());
    let errors = Mutex::new(Vec::new());
    let done = AtomicUsize::new(0);
    let n_todo = todo.len();
    bar.set_message(format!("0/{n_todo} runs"));
    pool::for_each(
        &todo,
        jobs,
        opts.stop.as_deref(),
        |spec| match run_one(
            spec,
            &out,
            counter.clone(),
            opts.stop.clone(),
            opts.resume,
            &say,
        ) {
            Ok(r) => {
                let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                say(finished_line(&r));
                finished.lock().expect("not poisoned").push(r);
                bar.set_message(format!("{d}/{n_todo} runs"));
            }
            Err(e) => errors
                .lock()
                .expect("not poisoned")
                .push(format!("{}: {e:#}", spec.id)),
        },
        || bar.set_position(counter.load(Ordering::Relaxed)),
    );
    bar.finish();
    if let Some(e) = errors.into_inner().expect("not poisoned").first() {
        anyhow::bail!("sweep run failed: {e}");
    }
    if opts.skip_summary {
        let mut results = finished.into_inner().expect("not poisoned");
        results.sort_by_key(|r| r.index);
        return Ok(Summary {
            results,
            cells: Vec::new(),
        });
    }
    summarise(std::slice::from_ref(&out), &out, &sweep.axes)
}

/// The runs this call trains: the shard's, less (with `resume`) those already finished.
fn runs_to_do(sweep: &Sweep, opts: &SweepOptions, out: &Path) -> Vec<RunSpec> {
    let mut todo = match opts.shard {
        Some((i, n)) => shard(&sweep.runs, i, n),
        None => sweep.runs.clone(),
    };
    if opts.resume {
        let before = todo.len();
        todo.retain(|r| !result_path(out, &r.id).exists());
        if todo.len() < before {
            println!(
                "resume: {} of {before} runs already finished, {} to run",
                before - todo.len(),
                todo.len()
            );
        }
    }
    todo
}

/// The line printed when a run finishes.
fn finished_line(r: &RunResult) -> String {
    format!(
        "finished {:<48} success {:5.1}% (best {:5.1}%)  return {:8.2}  {:6.1} s",
        r.id,
        100.0 * r.final_success_rate,
        100.0 * r.best_success_rate,
        r.final_return,
        r.wall_s
    )
}

/// Trains one run in `out/runs/<id>` (continuing a stopped one with `resume`) and writes its
/// `result.json` atomically.
fn run_one(
    spec: &RunSpec,
    out: &Path,
    counter: Arc<AtomicU64>,
    stop: Option<Arc<AtomicBool>>,
    resume: bool,
    say: &(dyn Fn(String) + Sync),
) -> Result<RunResult> {
    let dir = out.join("runs").join(&spec.id);
    let start = prepare_start(&dir, resume)?;
    if let RunStart::Resume { env_steps } = start {
        say(format!("resuming {} from env step {env_steps}", spec.id));
        counter.fetch_add(env_steps, Ordering::Relaxed);
    }
    let report = train(
        &spec.config,
        &TrainOptions {
            run_dir: Some(dir.clone()),
            init_from: None,
            resume: matches!(start, RunStart::Resume { .. }),
            force: false,
            progress: false,
            stop,
            step_counter: Some(counter),
            fault: None,
        },
    )?;
    if report.interrupted {
        anyhow::bail!("interrupted");
    }
    let result = RunResult {
        index: spec.index,
        id: spec.id.clone(),
        cell: spec.cell.clone(),
        grid: spec.grid.clone(),
        seed: spec.seed,
        env: spec.config.env.name.as_str().to_string(),
        algo: spec.config.train.algo.as_str().to_string(),
        final_success_rate: report.final_eval.success_rate,
        best_success_rate: report.best_success_rate,
        final_return: report.final_eval.mean_return,
        final_targets: report.final_eval.mean_targets,
        best_train_return: report
            .rows
            .iter()
            .map(|r| r.mean_return as f64)
            .fold(f64::NEG_INFINITY, f64::max),
        env_steps: report.env_steps,
        wall_s: report.wall_s,
    };
    crate::fsio::write_atomic(
        &result_path(out, &spec.id),
        serde_json::to_string_pretty(&result)?,
    )?;
    Ok(result)
}
