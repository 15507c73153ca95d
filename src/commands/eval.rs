//! `flightschool eval`: held-out episodes of a checkpoint (or of a random policy), with
//! optional trajectory plots and an HTML replay.

use crate::checkpoint::{load_policy, peek_format, TABLE_FORMAT};
use crate::config::{Config, ConfigError};
use crate::eval::{evaluate, EvalOptions};
use crate::progress::Progress;
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `eval`.
#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("baseline").args(["random", "controller"]).multiple(false))]
pub struct EvalArgs {
    /// Threads the evaluation worlds step on (at most the machine's cores); the episodes are
    /// the same on any number.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// The checkpoint (omit with --random or --controller).
    #[arg(required_unless_present_any = ["random", "controller"])]
    pub checkpoint: Option<PathBuf>,
    /// Evaluate a uniformly random policy instead (the baseline), in the world of --config.
    #[arg(long, conflicts_with = "checkpoint")]
    pub random: bool,
    /// Fly a classical controller instead, in the world of --config: `pid` (a cascaded PID for
    /// hover3d, navigate3d and mission3d, tuned for the nominal airframe; it ignores obstacles).
    #[arg(long, value_name = "NAME", value_parser = clap::builder::PossibleValuesParser::new(crate::control::CONTROLLERS), conflicts_with_all = ["checkpoint", "random"])]
    pub controller: Option<String>,
    /// With --random or --controller: the config whose world to use (default: the embedded
    /// default).
    #[arg(long, requires = "baseline")]
    pub config: Option<PathBuf>,
    /// Override a config value (repeatable). With a checkpoint: a key of the world's sections
    /// (landing2d, targets2d, quad3d, waypoints3d, tailsitter, randomize) that keeps the
    /// observation, the actions and their rotor mapping the network was trained with, e.g.
    /// another task, obstacle, reward or `randomize` range; with --random or --controller: any
    /// key.
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// Episodes to run.
    #[arg(long, default_value_t = 200)]
    pub episodes: usize,
    /// Seed of the evaluation episodes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Sample actions instead of the deterministic ones.
    #[arg(long)]
    pub stochastic: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// 3D worlds: draw the first few evaluation episodes (x–y and x–z views, obstacles shown)
    /// to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    pub trajectories: Option<PathBuf>,
    /// How many episodes `--trajectories` draws.
    #[arg(long, default_value_t = 5)]
    pub trajectory_episodes: usize,
    /// Write the evaluation episodes as one self-contained HTML replay (2D or 3D view, works
    /// offline) to this file.
    #[arg(long, value_name = "FILE.html")]
    pub replay: Option<PathBuf>,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `eval` (prints the report, as text or JSON, and any files it wrote).
pub fn run(args: EvalArgs) -> Result<()> {
    let opts = EvalOptions {
        episodes: args.episodes.max(1),
        seed: args.seed,
        stochastic: args.stochastic || args.random,
        num_envs: crate::eval::EVAL_WORLDS,
        lanes: None,
        progress: None,
    }
    .on_threads(args.threads)?;
    // The report's episodes count into the progress display; a replay's or plot's do not.
    let progress = Progress::detect(
        opts.episodes as u64,
        "episodes",
        !args.quiet,
        crate::progress::DEFAULT_EVERY_S,
    );
    let counted = EvalOptions {
        progress: Some(progress.clone()),
        ..opts.clone()
    };
    let (config, report) = match &args.checkpoint {
        Some(path) if peek_format(path)?.as_deref() == Some(TABLE_FORMAT) => {
            if args.replay.is_some() {
                anyhow::bail!(
                    "{}: --replay needs a network policy, not a Monte Carlo table",
                    path.display()
                );
            }
            let (table, config) = crate::tabular::mc::load_table(path)?;
            let config = with_world_overrides(&config, &args.set, path)?;
            let report = crate::tabular::mc::evaluate_table(&table, &config, &counted);
            (config, report)
        }
        Some(path) => {
            let (mut policy, config, _) = load_policy(path)?;
            let config = with_world_overrides(&config, &args.set, path)?;
            let report = evaluate(&mut policy, &config, &counted)?;
            if let Some(svg) = &args.trajectories {
                crate::viz::trajectories::draw_evaluation(
                    svg,
                    &mut policy,
                    &config,
                    opts.seed,
                    args.trajectory_episodes,
                )?;
                if !args.json {
                    println!("wrote {}", svg.display());
                }
            }
            if let Some(html) = &args.replay {
                let mut act = crate::eval::policy_actor(&mut policy, &opts);
                let name = path.file_name().unwrap_or_default().to_string_lossy();
                write_replay(html, &config, &mut act, &opts, &name, args.json)?;
            }
            (config, report)
        }
        None if args.controller.is_some() => {
            let config = crate::memory::load_config(args.config.as_deref(), &args.set)?;
            let pid = crate::control::Pid::new(&config, crate::control::PidGains::default())?;
            if let Some(html) = &args.replay {
                let mut act = pid.clone().into_actor();
                write_replay(html, &config, &mut act, &opts, "PID controller", args.json)?;
            }
            let results = crate::eval::run_episodes_with(&config, &counted, &mut pid.into_actor())?;
            (config, crate::eval::summarise(&results, &opts))
        }
        None => {
            let config = crate::memory::load_config(args.config.as_deref(), &args.set)?;
            if let Some(html) = &args.replay {
                let mut act = crate::eval::random_policy(&config, &opts);
                write_replay(html, &config, &mut act, &opts, "random policy", args.json)?;
            }
            let results = crate::eval::run_random_episodes(&config, &counted)?;
            (config, crate::eval::summarise(&results, &opts))
        }
    };
    progress.finish();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} episodes of {} ({}): success {:.1}%, return {:.2} ± {:.2}, length {:.1}, crash {:.1}%, timeout {:.1}%",
            report.episodes,
            config.env.name.as_str(),
            if args.random {
                "random policy"
            } else if args.controller.is_some() {
                "PID controller"
            } else if args.stochastic {
                "stochastic"
            } else {
                "deterministic"
            },
            100.0 * report.success_rate,
            report.mean_return,
            report.std_return,
            report.mean_length,
            100.0 * report.crash_rate,
            100.0 * report.timeout_rate
        );
        for (name, rate) in &report.outcomes {
            println!("  {name:<14} {:5.1}%", 100.0 * rate);
        }
        if !report.targets_reached.is_empty() {
            println!(
                "  targets reached per episode: mean {:.2}",
                report.mean_targets
            );
            for (k, rate) in &report.targets_reached {
                println!("    {k:>2} targets    {:5.1}%", 100.0 * rate);
            }
        }
        if let (Some(rmse), Some(median), Some(max), Some(worst), Some(speed)) = (
            report.position_rmse_m,
            report.median_position_rmse_m,
            report.max_error_m,
            report.worst_error_m,
            report.mean_speed_mps,
        ) {
            println!(
                "  tracking after {} s: position RMSE {:.1} cm (median {:.1} cm), largest error \
                 {:.1} cm (worst {:.1} cm), mean speed {:.2} m/s",
                config.track3d.settle_s,
                100.0 * rmse,
                100.0 * median,
                100.0 * max,
                100.0 * worst,
                speed
            );
        }
        if let (Some(speed), Some(distance)) = (
            report.median_touchdown_speed_mps,
            report.median_touchdown_distance_m,
        ) {
            println!(
                "  touchdowns: median speed {speed:.2} m/s, median distance from the pad's centre {:.1} cm",
                100.0 * distance
            );
        }
    }
    Ok(())
}

/// The config sections `eval CHECKPOINT --set` may change: the worlds' own (physics, airframe,
/// tasks, rewards, randomisation). The network, the algorithm and the run stay the checkpoint's.
pub const WORLD_SECTIONS: [&str; 8] = [
    "landing2d",
    "targets2d",
    "quad3d",
    "track3d",
    "delivery3d",
    "waypoints3d",
    "tailsitter",
    "randomize",
];

/// The config recorded in the checkpoint at `path`, with `overrides` applied to its world. Each
/// override must name a key of a [`WORLD_SECTIONS`] section, pass the config's own checks, and
/// keep the observation (its values, by name, and their frame), the action space and the action map (how an
/// action becomes rotor commands) the network was trained with; the first one that does not is
/// refused, by its key.
pub fn with_world_overrides(
    config: &Config,
    overrides: &[String],
    path: &std::path::Path,
) -> Result<Config, ConfigError> {
    if overrides.is_empty() {
        return Ok(config.clone());
    }
    let source = format!("{} (its recorded config)", path.display());
    let recorded = config.to_toml();
    let trained = NetworkContract::of(config);
    let mut current = config.clone();
    for (n, item) in overrides.iter().enumerate() {
        let key = item
            .split_once('=')
            .map_or(item.as_str(), |(k, _)| k)
            .trim();
        let refuse = |expected: String| ConfigError {
            source: "--set".into(),
            key: key.to_string(),
            expected,
        };
        let section = key.split('.').next().unwrap_or_default();
        if !WORLD_SECTIONS.contains(&section) {
            return Err(refuse(format!(
                "a key of the world's sections ({}); a checkpoint keeps its own network, \
                 algorithm and run settings",
                WORLD_SECTIONS.join(", ")
            )));
        }
        current = crate::memory::config_from_toml_str(&recorded, &source, &overrides[..=n])?;
        let changed = NetworkContract::of(&current);
        if changed.observation != trained.observation {
            return Err(refuse(format!(
                "a value that keeps the observation the network was trained on ({} values); \
                 this one makes it {} values{}",
                trained.observation.len(),
                changed.observation.len(),
                first_difference(&trained.observation, &changed.observation)
            )));
        }
        if changed.frame != trained.frame {
            return Err(refuse(format!(
                "a value that keeps the frame and sensors the network observes with ({}); this one makes them {}",
                trained.frame, changed.frame
            )));
        }
        if changed.actions != trained.actions {
            return Err(refuse(
                "a value that keeps the actions the network was trained on".into(),
            ));
        }
        if changed.action_map != trained.action_map {
            return Err(refuse(
                "a value that keeps how the network's actions become rotor commands (the \
                 checkpoint's `action_map`: hover RPM, range, expo, rotor constants); to fly another \
                 airframe under the same commands, set a `randomize` range instead, e.g. \
                 randomize.mass=[1.2,1.2]"
                    .into(),
            ));
        }
    }
    Ok(current)
}

/// What a network depends on in its world: the observation's values (by name) and their
/// frame, the action space and the action map (how an action becomes actuator commands).
struct NetworkContract {
    observation: Vec<String>,
    frame: String,
    actions: crate::spaces::ActionSpace,
    action_map: Option<serde_json::Value>,
}

impl NetworkContract {
    /// The contract of the world `config` builds (one world, made once).
    fn of(config: &Config) -> NetworkContract {
        let world = (crate::worlds::kind(config.env.name).make)(config);
        NetworkContract {
            observation: world.observation_names(),
            frame: world.observation_frame(),
            actions: world.action_space(),
            action_map: world.action_map(),
        }
    }
}

/// ", from `<name>` on" naming where two observation layouts first differ, or nothing.
fn first_difference(trained: &[String], changed: &[String]) -> String {
    trained
        .iter()
        .zip(changed)
        .position(|(a, b)| a != b)
        .or((trained.len() != changed.len()).then(|| trained.len().min(changed.len())))
        .and_then(|i| trained.get(i).or(changed.get(i)))
        .map(|name| format!(", from `{name}` on"))
        .unwrap_or_default()
}

/// Records `opts.episodes` evaluation episodes flown by `act` and writes them as a replay page.
fn write_replay(
    path: &std::path::Path,
    config: &Config,
    act: &mut crate::eval::ActFn<'_>,
    opts: &EvalOptions,
    who: &str,
    quiet: bool,
) -> Result<()> {
    let title = format!(
        "{}: {who}, {} evaluation episodes (seed {})",
        config.world_label(),
        opts.episodes,
        opts.seed
    );
    let replay = crate::viz::replay::record_replay(config, act, opts.episodes, opts.seed, &title)?;
    let bytes = replay.write_html(path)?;
    if !quiet {
        println!(
            "wrote {} ({} episodes, {:.0} KB)",
            path.display(),
            replay.episodes.len(),
            bytes as f64 / 1024.0
        );
    }
    Ok(())
}
