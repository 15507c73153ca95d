//! `flightschool robustness`: fly checkpoints and/or the PID controller through the grid of
//! perturbed airframes, print the table and write CSV, JSON and an SVG chart.

use crate::eval::EvalOptions;
use crate::robustness::{self, Source};
use anyhow::{bail, Result};
use std::io::IsTerminal;
use std::path::PathBuf;

/// Arguments of `robustness`.
#[derive(Debug, clap::Args)]
pub struct RobustnessArgs {
    /// Threads the evaluation worlds step on (at most the machine's cores); the episodes are
    /// the same on any number.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Checkpoints to fly (several: one row group each, side by side in one table).
    #[arg(required_unless_present = "controller")]
    pub checkpoints: Vec<PathBuf>,
    /// Also (or instead) fly a classical controller: `pid` (the cascaded PID, in the world of
    /// --config, or of the first checkpoint without --config).
    #[arg(long, value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(crate::control::CONTROLLERS))]
    pub controller: Option<String>,
    /// With --controller: the config whose world it flies (default: the first checkpoint's,
    /// else the embedded default).
    #[arg(long, requires = "controller")]
    pub config: Option<PathBuf>,
    /// With --controller: override a value of its config (repeatable).
    #[arg(
        long = "set",
        value_name = "SECTION.KEY=VALUE",
        requires = "controller"
    )]
    pub set: Vec<String>,
    /// Held-out episodes per condition.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the evaluation episodes (the same episodes in every condition).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run only this condition (repeatable; default: the whole grid). Names: "nominal",
    /// "mass x0.8", "mass x1.2", "thrust x0.8", "thrust x1.2", "latency 1 step",
    /// "motor lag 0.05 s", "sensor noise", "wind 5%", "combined heavy", "combined light".
    #[arg(long = "condition", value_name = "NAME")]
    pub conditions: Vec<String>,
    /// Where to write robustness.csv, .json and .svg (default:
    /// `checkpoints/robustness/<folder>-<stem>/` for the first checkpoint, e.g.
    /// `checkpoints/robustness/zoo-hover3d-robust/`, or `checkpoints/robustness/pid/` for the
    /// controller alone).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write a few episodes of one condition (--replay-condition) as an HTML replay, the
    /// condition named in the player; flown by the first source.
    #[arg(long, value_name = "FILE.html")]
    pub replay: Option<PathBuf>,
    /// The condition --replay shows (default: the first one run).
    #[arg(long, value_name = "NAME", requires = "replay")]
    pub replay_condition: Option<String>,
    /// Episodes --replay records.
    #[arg(long, default_value_t = 3, requires = "replay")]
    pub replay_episodes: usize,
    /// No progress bar (it shows only when stderr is a terminal anyway).
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `robustness` (prints the table and the files it wrote).
pub fn run(args: RobustnessArgs) -> Result<()> {
    let conditions = robustness::select(&args.conditions)?;
    let replay_condition = match &args.replay_condition {
        Some(name) => Some(robustness::select(std::slice::from_ref(name))?[0]),
        None => conditions.first().copied(),
    };
    let mut sources = Vec::new();
    for (i, path) in args.checkpoints.iter().enumerate() {
        if args.checkpoints[..i].contains(path) {
            bail!("{}: the checkpoint is given twice", path.display());
        }
        sources.push(Source::checkpoint(path)?);
    }
    if args.controller.is_some() {
        let (config, from) = match (&args.config, sources.first()) {
            (Some(_), _) | (None, None) => {
                let config = crate::memory::load_config(args.config.as_deref(), &args.set)?;
                let from = args
                    .config
                    .as_ref()
                    .map_or("<embedded default>".to_string(), |p| {
                        p.display().to_string()
                    });
                (config, from)
            }
            (None, Some(first)) => {
                let text = first.config().to_toml();
                let from = format!("{}'s config", first.label());
                (
                    crate::memory::config_from_toml_str(&text, &from, &args.set)?,
                    from,
                )
            }
        };
        sources.push(Source::pid(config, &with_sets(&from, &args.set))?);
    }
    if sources.is_empty() {
        bail!("robustness: give a checkpoint or --controller pid");
    }
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => default_out(&args.checkpoints),
    };
    let opts = EvalOptions {
        episodes: args.episodes.max(1),
        seed: args.seed,
        stochastic: false,
        num_envs: crate::eval::EVAL_WORLDS,
        lanes: None,
        progress: None,
    }
    .on_threads(args.threads)?;
    let progress = !args.quiet && std::io::stderr().is_terminal();
    let rows = robustness::run(&mut sources, &conditions, &opts, progress)?;
    print!("{}", robustness::report::table(&rows));
    for path in robustness::write(&out, &sources, &conditions, &opts, &rows)? {
        println!("wrote {}", path.display());
    }
    if let (Some(html), Some(condition)) = (&args.replay, replay_condition) {
        let (n, bytes) = robustness::write_replay(
            html,
            &mut sources[0],
            &condition,
            args.replay_episodes.max(1),
            args.seed,
        )?;
        println!(
            "wrote {} ({n} episodes of \"{}\", {:.0} KB)",
            html.display(),
            condition.name,
            bytes as f64 / 1024.0
        );
    }
    Ok(())
}

/// `from`, with the `--set` overrides it was loaded with.
fn with_sets(from: &str, sets: &[String]) -> String {
    if sets.is_empty() {
        from.to_string()
    } else {
        format!("{from} with --set {}", sets.join(" --set "))
    }
}

/// The default output folder, under the run output folder `checkpoints/` so that it never
/// lands among committed files: `checkpoints/robustness/<folder>-<stem>/` for the first
/// checkpoint (its folder's name and its file's stem), else `checkpoints/robustness/pid/`.
fn default_out(checkpoints: &[PathBuf]) -> PathBuf {
    let root = PathBuf::from("checkpoints").join("robustness");
    match checkpoints.first() {
        Some(c) => {
            let stem = c.file_stem().unwrap_or_default().to_string_lossy();
            let folder = c
                .canonicalize()
                .ok()
                .and_then(|p| {
                    p.parent()?
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                })
                .unwrap_or_else(|| "here".to_string());
            root.join(format!("{folder}-{stem}"))
        }
        None => root.join("pid"),
    }
}
