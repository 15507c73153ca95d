//! The Monte Carlo study (`mc-study`): after “Using Monte-Carlo Reinforcement Learning to Train a
//! Drone Simulation within a 2D PyGame Environment”, its Figure 1 (the base setting over many
//! seeds) and Figure 2 (γ, ε-decay and α varied one at a time), with a summary table.

use super::mc::{evaluate_table, McLearner};
use super::{check_world, mean_std, rolling_mean, ROLLING_WINDOW};
use crate::config::Config;
use crate::eval::{EvalOptions, EvalReport};
use crate::fsio::{self, Fixed, Shown};
use crate::viz::{draw_panels, Line, Panel};
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The base config of `mc-study` when it gets no `--config`: `configs/targets2d-mc.toml`.
pub const MC_DEFAULT: &str = include_str!("../../configs/targets2d-mc.toml");

/// What one Monte Carlo run of the study produced.
#[derive(Debug, Clone)]
pub struct StudyRun {
    /// Undiscounted return of every training episode.
    pub returns: Vec<f32>,
    /// Targets reached in every training episode.
    pub targets: Vec<u32>,
    /// Control steps over the run.
    pub env_steps: u64,
    /// The greedy table on held-out episodes.
    pub eval: EvalReport,
}

/// Trains one table under `config` with `seed` and evaluates it greedily on `eval_episodes`
/// held-out episodes.
pub fn study_run(config: &Config, seed: u64, eval_episodes: usize) -> StudyRun {
    let mut learner = McLearner::new(&config.targets2d, &config.mc, seed);
    let n = config.mc.episodes as usize;
    let (mut returns, mut targets) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let e = learner.run_episode();
        returns.push(e.ret);
        targets.push(e.targets);
    }
    let opts = EvalOptions {
        episodes: eval_episodes,
        seed: seed.wrapping_add(1),
        stochastic: false,
        num_envs: 1,
        lanes: None,
        progress: None,
    };
    StudyRun {
        returns,
        targets,
        env_steps: learner.env_steps,
        eval: evaluate_table(&learner.table, config, &opts),
    }
}

/// How to run `mc-study`.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Runs of Figure 1 (seeds 1..=runs).
    pub runs: usize,
    /// Runs per setting of Figure 2.
    pub sweep_runs: usize,
    /// Held-out episodes per greedy evaluation.
    pub eval_episodes: usize,
    /// Worker threads (runs in parallel).
    pub threads: usize,
    /// Show a progress bar.
    pub progress: bool,
}

/// One setting (γ, ε-decay, α) of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Setting {
    gamma: f32,
    decay: f32,
    alpha: f32,
}

/// A setting's identity: the bit patterns of (γ, ε-decay, α).
type SettingKey = (u32, u32, u32);

impl Setting {
    fn key(&self) -> SettingKey {
        (
            self.gamma.to_bits(),
            self.decay.to_bits(),
            self.alpha.to_bits(),
        )
    }
    fn apply(&self, base: &Config) -> Config {
        let mut c = base.clone();
        c.mc.gamma = self.gamma;
        c.mc.epsilon_decay = self.decay;
        c.mc.alpha = self.alpha;
        c
    }
}

/// A row of the study's summary table.
#[derive(Debug, Clone)]
pub struct SummaryRow {
    /// Which figure and panel.
    pub figure: String,
    /// γ.
    pub gamma: f32,
    /// ε-decay.
    pub epsilon_decay: f32,
    /// α.
    pub alpha: f32,
    /// Runs.
    pub runs: usize,
    /// Rolling mean return over the last 500 training episodes, mean across runs.
    pub final_mean: f64,
    /// Its standard deviation across runs.
    pub final_std: f64,
    /// First episode at which the across-run mean curve reaches 95% of its final value.
    pub converged_episode: usize,
    /// Targets reached per training episode over the last 500 episodes (mean across runs).
    pub train_targets: f64,
    /// Greedy policy on held-out episodes: targets reached per episode (mean across runs).
    pub eval_targets: f64,
    /// Greedy policy: fraction of held-out episodes reaching at least one target.
    pub eval_at_least_one: f64,
    /// Greedy policy: fraction reaching every target.
    pub eval_success: f64,
    /// Control steps per run (mean).
    pub env_steps: f64,
}

fn summarise_runs(figure: &str, s: Setting, runs: &[&StudyRun]) -> (SummaryRow, Line) {
    let curves: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| rolling_mean(&r.returns, ROLLING_WINDOW))
        .collect();
    let ms = mean_std(&curves);
    let n = runs.len().max(1) as f64;
    let (final_mean, final_std) = ms.last().copied().unwrap_or((0.0, 0.0));
    let converged = ms
        .iter()
        .position(|(m, _)| *m >= 0.95 * final_mean)
        .map(|i| i + ROLLING_WINDOW)
        .unwrap_or(0);
    let tail = |r: &StudyRun| {
        let t = &r.targets[r.targets.len().saturating_sub(ROLLING_WINDOW)..];
        t.iter().map(|&v| v as f64).sum::<f64>() / t.len().max(1) as f64
    };
    let at_least_one = |e: &EvalReport| {
        e.targets_reached
            .iter()
            .filter(|(k, _)| **k >= 1)
            .map(|(_, v)| v)
            .sum::<f64>()
    };
    let row = SummaryRow {
        figure: figure.to_string(),
        gamma: s.gamma,
        epsilon_decay: s.decay,
        alpha: s.alpha,
        runs: runs.len(),
        final_mean,
        final_std,
        converged_episode: converged,
        train_targets: runs.iter().map(|r| tail(r)).sum::<f64>() / n,
        eval_targets: runs.iter().map(|r| r.eval.mean_targets).sum::<f64>() / n,
        eval_at_least_one: runs.iter().map(|r| at_least_one(&r.eval)).sum::<f64>() / n,
        eval_success: runs.iter().map(|r| r.eval.success_rate).sum::<f64>() / n,
        env_steps: runs.iter().map(|r| r.env_steps as f64).sum::<f64>() / n,
    };
    // Every 10th episode keeps the SVG small; the CSV has every point.
    let step = 10;
    let pts = ms
        .iter()
        .enumerate()
        .filter(|(i, _)| i % step == 0 || *i + 1 == ms.len());
    let line = Line {
        label: String::new(),
        points: pts
            .clone()
            .map(|(i, (m, _))| ((i + ROLLING_WINDOW) as f64, *m))
            .collect(),
        band: pts
            .map(|(i, (m, sd))| ((i + ROLLING_WINDOW) as f64, m - sd, m + sd))
            .collect(),
    };
    (row, line)
}

/// Runs the study: Figure 1 (`base` × `opts.runs` seeds) and Figure 2 (γ ∈ {0.1, 0.5, 0.9},
/// ε-decay ∈ {0.0001, 0.001, 0.01}, α ∈ {0.01, 0.05, 0.1}, one at a time around `base`, each
/// × `opts.sweep_runs` seeds), writing `fig1.svg`, `fig2.svg`, `fig1_curve.csv`, `summary.csv`
/// and `summary.md` to `opts.out`. Returns the summary rows.
pub fn mc_study(base: &Config, opts: &StudyOptions) -> Result<Vec<SummaryRow>> {
    check_world(base)?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("{}: cannot create folder", opts.out.display()))?;
    let b = Setting {
        gamma: base.mc.gamma,
        decay: base.mc.epsilon_decay,
        alpha: base.mc.alpha,
    };
    let panels = figure2_panels(b);
    let jobs = study_jobs(b, &panels, opts);
    let start = Instant::now();
    let results = run_jobs(base, &jobs, opts)?;
    let wall = start.elapsed().as_secs_f64();
    let runs = RunsBySetting::new(&jobs, &results);
    let mut rows = vec![figure1(base, b, &runs.of(&b, opts.runs), opts)?];
    rows.extend(figure2(&panels, &runs, opts)?);
    write_summary(&rows, base, wall, opts)?;
    Ok(rows)
}

/// One panel of Figure 2: the varied parameter's name and the settings it takes.
type Figure2Panel = (&'static str, Vec<Setting>);

/// Figure 2's panels around the base setting `b`: γ, ε-decay and α, one at a time.
fn figure2_panels(b: Setting) -> [Figure2Panel; 3] {
    [
        (
            "γ",
            [0.1, 0.5, 0.9]
                .iter()
                .map(|&gamma| Setting { gamma, ..b })
                .collect(),
        ),
        (
            "ε-decay",
            [0.0001, 0.001, 0.01]
                .iter()
                .map(|&decay| Setting { decay, ..b })
                .collect(),
        ),
        (
            "α",
            [0.01, 0.05, 0.1]
                .iter()
                .map(|&alpha| Setting { alpha, ..b })
                .collect(),
        ),
    ]
}

/// Every distinct (setting, seed) job once, Figure 1's first: the baseline's runs are shared
/// with the panels of Figure 2 that contain the base setting.
fn study_jobs(b: Setting, panels: &[Figure2Panel], opts: &StudyOptions) -> Vec<(Setting, u64)> {
    let mut jobs: Vec<(Setting, u64)> = (1..=opts.runs as u64).map(|s| (b, s)).collect();
    for (_, settings) in panels {
        for s in settings {
            for seed in 1..=opts.sweep_runs as u64 {
                if !jobs.iter().any(|(j, js)| j.key() == s.key() && *js == seed) {
                    jobs.push((*s, seed));
                }
            }
        }
    }
    jobs
}

/// Runs every job on `opts.threads` worker threads; the results are in job order.
fn run_jobs(base: &Config, jobs: &[(Setting, u64)], opts: &StudyOptions) -> Result<Vec<StudyRun>> {
    let bar = crate::progress::Progress::detect(
        jobs.len() as u64,
        "runs",
        opts.progress,
        crate::progress::DEFAULT_EVERY_S,
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.max(1))
        .build()
        .context("cannot start the worker threads")?;
    let results: Vec<StudyRun> = pool.install(|| {
        jobs.par_iter()
            .map(|(s, seed)| {
                let r = study_run(&s.apply(base), *seed, opts.eval_episodes);
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish();
    Ok(results)
}

/// The study's runs by setting, each with its seed.
struct RunsBySetting<'a>(BTreeMap<SettingKey, Vec<(u64, &'a StudyRun)>>);

impl<'a> RunsBySetting<'a> {
    fn new(jobs: &[(Setting, u64)], results: &'a [StudyRun]) -> RunsBySetting<'a> {
        let mut by_key: BTreeMap<SettingKey, Vec<(u64, &StudyRun)>> = BTreeMap::new();
        for ((s, seed), r) in jobs.iter().zip(results) {
            by_key.entry(s.key()).or_default().push((*seed, r));
        }
        RunsBySetting(by_key)
    }

    /// The runs of setting `s` with seeds 1..=n.
    fn of(&self, s: &Setting, n: usize) -> Vec<&'a StudyRun> {
        self.0[&s.key()]
            .iter()
            .filter(|(seed, _)| *seed <= n as u64)
            .map(|(_, r)| *r)
            .collect()
    }
}

/// Figure 1 from the base setting `b`'s runs: draws `fig1.svg`, writes its curve (mean and std
/// across runs at every episode) to `fig1_curve.csv`, and returns its summary row.
fn figure1(
    base: &Config,
    b: Setting,
    runs: &[&StudyRun],
    opts: &StudyOptions,
) -> Result<SummaryRow> {
    let (row, mut line) = summarise_runs("fig1", b, runs);
    line.label = format!("mean of {} runs ± 1 std", opts.runs);
    let panel = Panel {
        title: format!(
            "cumulative reward per episode, rolling mean over {ROLLING_WINDOW}; α = {}, γ = {}, ε-decay = {}, ε_min = {}",
            b.alpha, b.gamma, b.decay, base.mc.epsilon_min
        ),
        x_label: "episode".to_string(),
        lines: vec![line],
    };
    crate::viz::draw_panels_sized(
        &opts.out.join("fig1.svg"),
        "targets2d: first-visit Monte Carlo control (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”, Figure 1)",
        &[panel],
        1,
        (900, 520),
    )?;
    let curves: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| rolling_mean(&r.returns, ROLLING_WINDOW))
        .collect();
    let rows = mean_std(&curves)
        .into_iter()
        .enumerate()
        .map(|(i, (m, s))| (i + ROLLING_WINDOW, Fixed(m, 3), Fixed(s, 3)));
    fsio::write_atomic(
        &opts.out.join("fig1_curve.csv"),
        fsio::csv_bytes(&["episode", "mean", "std"], rows)?,
    )?;
    Ok(row)
}

/// Figure 2: draws `fig2.svg` (one panel per varied parameter, one line per value) and returns
/// a summary row per setting, in panel order.
fn figure2(
    panels: &[Figure2Panel],
    runs: &RunsBySetting,
    opts: &StudyOptions,
) -> Result<Vec<SummaryRow>> {
    let mut rows = Vec::new();
    let mut drawn = Vec::new();
    for (name, settings) in panels {
        let mut lines = Vec::new();
        for s in settings {
            let value = match *name {
                "γ" => s.gamma,
                "ε-decay" => s.decay,
                _ => s.alpha,
            };
            let (row, mut line) =
                summarise_runs(&format!("fig2 {name}"), *s, &runs.of(s, opts.sweep_runs));
            line.label = format!("{name} = {value}");
            rows.push(row);
            lines.push(line);
        }
        drawn.push(Panel {
            title: format!("{name} ({} runs each, ± 1 std)", opts.sweep_runs),
            x_label: "episode".to_string(),
            lines,
        });
    }
    draw_panels(
        &opts.out.join("fig2.svg"),
        "targets2d: Monte Carlo sweeps, cumulative reward (rolling mean 500) (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”, Figure 2)",
        &drawn,
        3,
    )?;
    Ok(rows)
}

/// The columns of `summary.csv`, in order.
const SUMMARY_COLUMNS: [&str; 13] = [
    "figure",
    "gamma",
    "epsilon_decay",
    "alpha",
    "runs",
    "final_mean",
    "final_std",
    "converged_episode",
    "train_targets",
    "eval_targets",
    "eval_at_least_one",
    "eval_success",
    "env_steps",
];

/// One row of `summary.csv`: a [`SummaryRow`] at each column's precision.
#[derive(Serialize)]
struct SummaryCsvRow<'a> {
    figure: &'a str,
    gamma: Shown<f32>,
    epsilon_decay: Shown<f32>,
    alpha: Shown<f32>,
    runs: usize,
    final_mean: Fixed,
    final_std: Fixed,
    converged_episode: usize,
    train_targets: Fixed,
    eval_targets: Fixed,
    eval_at_least_one: Fixed,
    eval_success: Fixed,
    env_steps: Fixed,
}

impl<'a> SummaryCsvRow<'a> {
    fn new(r: &'a SummaryRow) -> SummaryCsvRow<'a> {
        SummaryCsvRow {
            figure: &r.figure,
            gamma: Shown(r.gamma),
            epsilon_decay: Shown(r.epsilon_decay),
            alpha: Shown(r.alpha),
            runs: r.runs,
            final_mean: Fixed(r.final_mean, 2),
            final_std: Fixed(r.final_std, 2),
            converged_episode: r.converged_episode,
            train_targets: Fixed(r.train_targets, 3),
            eval_targets: Fixed(r.eval_targets, 3),
            eval_at_least_one: Fixed(r.eval_at_least_one, 3),
            eval_success: Fixed(r.eval_success, 3),
            env_steps: Fixed(r.env_steps, 0),
        }
    }
}

/// Writes the summary of `rows` as `summary.csv` and `summary.md` (the latter with how long the
/// study took, `wall` seconds).
fn write_summary(rows: &[SummaryRow], base: &Config, wall: f64, opts: &StudyOptions) -> Result<()> {
    let csv = fsio::csv_bytes(&SUMMARY_COLUMNS, rows.iter().map(SummaryCsvRow::new))?;
    let mut md = format!(
        "# Monte Carlo study on targets2d ({} episodes per run, {:.0} s on {} thread(s))\n\n\
         final = rolling mean return over the last {ROLLING_WINDOW} training episodes (ε-greedy), \
         mean ± std across runs; converged = first episode where the mean curve reaches 95% of \
         its final value; targets = targets reached per episode (training: last {ROLLING_WINDOW} \
         episodes; greedy: {} held-out episodes per run).\n\n\
         | figure | γ | ε-decay | α | runs | final | converged | targets (training) | targets (greedy) | greedy ≥ 1 target | greedy all |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        base.mc.episodes,
        wall,
        opts.threads.max(1),
        opts.eval_episodes
    );
    for r in rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.1} ± {:.1} | {} | {:.2} | {:.2} | {:.0}% | {:.0}% |\n",
            r.figure,
            r.gamma,
            r.epsilon_decay,
            r.alpha,
            r.runs,
            r.final_mean,
            r.final_std,
            r.converged_episode,
            r.train_targets,
            r.eval_targets,
            100.0 * r.eval_at_least_one,
            100.0 * r.eval_success
        ));
    }
    fsio::write_atomic(&opts.out.join("summary.csv"), csv)?;
    fsio::write_atomic(&opts.out.join("summary.md"), md)
}

/// The study's base config: `path` (or the embedded `configs/targets2d-mc.toml`) with overrides.
pub fn study_config(path: Option<&Path>, overrides: &[String]) -> Result<Config> {
    Ok(match path {
        Some(p) => crate::memory::load_config(Some(p), overrides)?,
        None => {
            crate::memory::config_from_toml_str(MC_DEFAULT, "<embedded targets2d-mc>", overrides)?
        }
    })
}
