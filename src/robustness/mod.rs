//! Robustness: fly a policy (a checkpoint) or a classical controller through a grid of perturbed
//! airframes ([`grid::CONDITIONS`]: mass and thrust errors, latency, motor lag, sensor noise,
//! wind, and combinations) over the same held-out episodes, and report how each condition's
//! episodes ended ([`report`]) as a table, CSV, JSON and a bar chart ([`chart`]).
//!
//! Each condition is an absolute test world: the source's config with `[randomize]` reset to
//! off and `quad3d.motor_tau = 0`, then the condition's overrides, applied and checked exactly
//! as `--set` is.

pub mod chart;
pub mod grid;
pub mod report;

pub use grid::{condition_config, select, Condition, CONDITIONS};
pub use report::Row;

use crate::config::Config;
use crate::control::{Pid, PidGains};
use crate::eval::{ActFn, EvalOptions};
use crate::policy::ActorCritic;
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What flies the grid.
pub enum Source {
    /// A trained policy, flown deterministically, in the world of its embedded config.
    Checkpoint {
        /// The label rows carry (the path as given).
        label: String,
        /// The checkpoint file.
        path: PathBuf,
        /// The loaded policy.
        policy: Box<ActorCritic>,
        /// Its embedded config.
        config: Config,
    },
    /// The cascaded PID of [`crate::control::pid`], in the world of `config`.
    Pid {
        /// Where the config came from (a file, or the embedded default, with any `--set`).
        config_source: String,
        /// The config whose world (and nominal airframe) it flies.
        config: Config,
    },
}

/// One line refusing a world the grid cannot perturb, or `Ok`.
fn check_world(who: &str, config: &Config) -> Result<()> {
    if !grid::perturbs(config.env.name) {
        bail!(
            "{who}: robustness perturbs the airframe of a 3D world (hover3d, navigate3d, mission3d, waypoints3d), and {} is a 2D world",
            config.world_label()
        );
    }
    Ok(())
}

impl Source {
    /// The policy of the checkpoint at `path`; refuses a 2D world in one line.
    pub fn checkpoint(path: &Path) -> Result<Source> {
        let (policy, config, _) = crate::checkpoint::load_policy(path)?;
        check_world(&path.display().to_string(), &config)?;
        Ok(Source::Checkpoint {
            label: path.display().to_string(),
            path: path.to_path_buf(),
            policy: Box::new(policy),
            config,
        })
    }

    /// The PID controller in the world of `config` (read from `config_source`); refuses, in one
    /// line, a 2D world or one the PID does not fly.
    pub fn pid(config: Config, config_source: &str) -> Result<Source> {
        check_world("--controller pid", &config)?;
        Pid::new(&config, PidGains::default())?;
        Ok(Source::Pid {
            config_source: config_source.to_string(),
            config,
        })
    }

    /// The label of this source's rows.
    pub fn label(&self) -> &str {
        match self {
            Source::Checkpoint { label, .. } => label,
            Source::Pid { .. } => "pid",
        }
    }

    /// The config the conditions are applied on top of.
    pub fn config(&self) -> &Config {
        match self {
            Source::Checkpoint { config, .. } | Source::Pid { config, .. } => config,
        }
    }

    /// Runs `f` with this source's action chooser for the world of `config` (a condition's).
    pub fn with_actor<R>(
        &mut self,
        config: &Config,
        opts: &EvalOptions,
        f: impl FnOnce(&mut ActFn<'_>) -> Result<R>,
    ) -> Result<R> {
        match self {
            Source::Checkpoint { policy, .. } => {
                let mut act = crate::eval::policy_actor(policy, opts);
                f(&mut act)
            }
            Source::Pid { .. } => {
                let mut act = Pid::new(config, PidGains::default())?.into_actor();
                f(&mut act)
            }
        }
    }

    fn describe(&self) -> SourceInfo {
        match self {
            Source::Checkpoint {
                label,
                path,
                config,
                ..
            } => SourceInfo {
                label: label.clone(),
                kind: "checkpoint",
                checkpoint: Some(path.display().to_string()),
                controller: None,
                config: None,
                world: config.world_label(),
            },
            Source::Pid {
                config_source,
                config,
            } => SourceInfo {
                label: "pid".into(),
                kind: "controller",
                checkpoint: None,
                controller: Some("pid"),
                config: Some(config_source.clone()),
                world: config.world_label(),
            },
        }
    }
}

/// A source as `robustness.json` records it.
#[derive(Debug, Serialize)]
struct SourceInfo {
    label: String,
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    checkpoint: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    controller: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    config: Option<String>,
    world: String,
}

/// A condition as `robustness.json` records it.
#[derive(Debug, Serialize)]
struct ConditionInfo {
    name: &'static str,
    overrides: &'static [&'static str],
}

/// The whole of `robustness.json`.
#[derive(Debug, Serialize)]
struct Document<'a> {
    sources: Vec<SourceInfo>,
    episodes: usize,
    seed: u64,
    conditions: Vec<ConditionInfo>,
    results: &'a [Row],
}

/// Flies every source through every condition over `opts.episodes` held-out episodes (the same
/// episode seeds in every cell, deterministic actions), source by source; every condition's
/// config is built and checked before the first episode. A bar counts the cells when `progress`.
pub fn run(
    sources: &mut [Source],
    conditions: &[Condition],
    opts: &EvalOptions,
    progress: bool,
) -> Result<Vec<Row>> {
    let mut configs = Vec::with_capacity(sources.len());
    for s in sources.iter() {
        let cs = conditions
            .iter()
            .map(|c| condition_config(s.config(), c))
            .collect::<Result<Vec<_>>>()?;
        configs.push(cs);
    }
    let bar = crate::progress::Progress::detect(
        (sources.len() * conditions.len() * opts.episodes) as u64,
        "episodes",
        progress,
        crate::progress::DEFAULT_EVERY_S,
    );
    let counted = EvalOptions {
        progress: Some(bar.clone()),
        ..opts.clone()
    };
    let mut rows = Vec::new();
    for (source, cs) in sources.iter_mut().zip(&configs) {
        for (condition, config) in conditions.iter().zip(cs) {
            bar.set_message(format!("{}: {}", source.label(), condition.name));
            let results = source
                .with_actor(config, opts, |act| {
                    Ok(crate::eval::run_episodes_with(config, &counted, act)?)
                })
                .with_context(|| format!("{}: condition \"{}\"", source.label(), condition.name))?;
            rows.push(Row::of(source.label(), condition, &results));
        }
    }
    bar.finish();
    Ok(rows)
}

/// Writes `robustness.csv`, `robustness.json` and `robustness.svg` into `out` (created if need
/// be), each atomically; returns their paths.
pub fn write(
    out: &Path,
    sources: &[Source],
    conditions: &[Condition],
    opts: &EvalOptions,
    rows: &[Row],
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    let csv = out.join("robustness.csv");
    crate::fsio::write_atomic(&csv, report::csv(rows)?)?;
    let doc = Document {
        sources: sources.iter().map(Source::describe).collect(),
        episodes: opts.episodes,
        seed: opts.seed,
        conditions: conditions
            .iter()
            .map(|c| ConditionInfo {
                name: c.name,
                overrides: c.overrides,
            })
            .collect(),
        results: rows,
    };
    let json = out.join("robustness.json");
    crate::fsio::write_atomic(&json, serde_json::to_string_pretty(&doc)? + "\n")?;
    let svg = out.join("robustness.svg");
    let worlds: Vec<String> = {
        let mut w: Vec<String> = sources.iter().map(|s| s.config().world_label()).collect();
        w.dedup();
        w
    };
    let title = format!(
        "{}: success under perturbed airframes ({} held-out episodes each, seed {})",
        worlds.join(", "),
        opts.episodes,
        opts.seed
    );
    chart::draw(&svg, &title, rows)?;
    Ok(vec![csv, json, svg])
}

/// Records `episodes` held-out episodes of `source` under `condition` (seed `seed`) as one HTML
/// replay at `path`, the condition named in the player's title; returns the episodes recorded
/// and the page's size in bytes.
pub fn write_replay(
    path: &Path,
    source: &mut Source,
    condition: &Condition,
    episodes: usize,
    seed: u64,
) -> Result<(usize, u64)> {
    let config = condition_config(source.config(), condition)?;
    let opts = EvalOptions {
        episodes,
        seed,
        ..EvalOptions::default()
    };
    let who = match source {
        Source::Checkpoint { path, .. } => path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        Source::Pid { .. } => "PID controller".to_string(),
    };
    let overrides = if condition.overrides.is_empty() {
        "no perturbation".to_string()
    } else {
        condition.overrides.join(", ")
    };
    let title = format!(
        "{}: {who}, condition \"{}\" ({overrides}), {episodes} evaluation episodes (seed {seed})",
        config.world_label(),
        condition.name,
    );
    let replay = source.with_actor(&config, &opts, |act| {
        crate::viz::replay::record_replay(&config, act, episodes, seed, &title)
    })?;
    let bytes = replay.write_html(path)?;
    Ok((replay.episodes.len(), bytes as u64))
}
