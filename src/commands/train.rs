//! `flightschool train`: trains a run (or resumes one) and prints where it went.

use crate::commands::config_show::ConfigFlags;
use crate::run_dir::{default_run_dir, resolve_run_dir};
use crate::train::state::STATE_FILE;
use crate::train::{train, TrainOptions};
use anyhow::Result;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Arguments of `train`.
// The doc comments are the `--help` text, which writes placeholders such as `<name>` bare.
#[allow(rustdoc::invalid_html_tags)]
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Which config (`--config`, `--env`, `--algo`, `--set`).
    #[command(flatten)]
    pub flags: ConfigFlags,
    /// Seed (shorthand for --set train.seed=...).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Env steps to train (shorthand for --set train.total_steps=...).
    #[arg(long)]
    pub total_steps: Option<u64>,
    /// Run directory (default checkpoints/<env>-<algo>-s<seed>).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in RUN_DIR exactly where its saved training state (state.safetensors)
    /// left it, with the run's own config.toml; a run killed before its first state starts
    /// again from step 0. Takes no other config flags.
    #[arg(long, value_name = "RUN_DIR",
          conflicts_with_all = ["config", "env", "algo", "seed", "total_steps", "run_dir", "set", "init_from"])]
    pub resume: Option<PathBuf>,
    /// Start a new run from a policy file's weights and observation normaliser (fine-tuning);
    /// the optimiser, worlds and generators start fresh. The env-step count goes on from the
    /// file's, so `--total-steps` (and the schedules and `randomize` ramp) count from it.
    #[arg(long, value_name = "FILE")]
    pub init_from: Option<PathBuf>,
    /// Overwrite the run directory if it already holds a run. Without it, a --run-dir that
    /// holds a run is refused, and the default directory moves on to the next free `_1`, `_2`.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// No progress output.
    #[arg(long)]
    pub quiet: bool,
}

impl TrainArgs {
    /// The `--set` list with the shorthand flags folded in (shorthands win).
    pub fn overrides(&self) -> Vec<String> {
        let mut out = self.flags.overrides();
        if let Some(v) = self.seed {
            out.push(format!("train.seed={v}"));
        }
        if let Some(v) = self.total_steps {
            out.push(format!("train.total_steps={v}"));
        }
        out
    }
}

/// A flag that the first Ctrl-C sets (printing `what` happens now); a second Ctrl-C, while
/// saving, exits at once.
pub(crate) fn stop_on_ctrl_c(what: &'static str) -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: {what}");
    });
    stop
}

/// Runs `train` (prints the run's start, its end and the files it wrote).
pub fn run(args: TrainArgs) -> Result<()> {
    let (config, run_dir) = match &args.resume {
        Some(dir) => {
            if dir.is_file() {
                anyhow::bail!(
                    "{}: --resume takes a run directory; to start a new run from a policy \
                     file, use --init-from FILE",
                    dir.display()
                );
            }
            let file = dir.join("config.toml");
            if !file.is_file() {
                anyhow::bail!(
                    "{}: not a run directory (no config.toml in it)",
                    dir.display()
                );
            }
            (
                crate::memory::load_config(Some(&file), &[])?,
                Some(dir.clone()),
            )
        }
        None => (
            crate::memory::load_config(args.flags.config.as_deref(), &args.overrides())?,
            args.run_dir.clone(),
        ),
    };
    let mut opts = TrainOptions {
        run_dir,
        init_from: args.init_from.clone(),
        resume: args.resume.is_some(),
        force: args.force,
        progress: !args.quiet,
        stop: None,
        step_counter: None,
        fault: None,
    };
    let run_dir = resolve_run_dir(&config, &opts)?;
    if opts.run_dir.is_none() && run_dir != default_run_dir(&config) {
        eprintln!(
            "note: {} already holds a run, so this one goes to {} (--force overwrites the first)",
            default_run_dir(&config).display(),
            run_dir.display()
        );
    }
    opts.run_dir = Some(run_dir.clone());
    opts.stop = Some(stop_on_ctrl_c("finishing the current update and saving…"));
    match args.resume.as_ref().map(|d| d.join(STATE_FILE)) {
        Some(state) if state.exists() => println!(
            "resuming {} with {} (seed {}) from {}",
            config.env.name.as_str(),
            config.train.algo.as_str(),
            config.train.seed,
            state.display()
        ),
        Some(_) => println!(
            "no saved state yet: training {} with {} (seed {}) from step 0",
            config.env.name.as_str(),
            config.train.algo.as_str(),
            config.train.seed
        ),
        None => println!(
            "training {} with {} (seed {}) for {} env steps into {}",
            config.env.name.as_str(),
            config.train.algo.as_str(),
            config.train.seed,
            config.train.total_steps,
            run_dir.display()
        ),
    }
    let report = train(&config, &opts)?;
    let dir = report.run_dir.display();
    println!(
        "{} after {} env steps in {:.1} s ({:.0} steps/s)",
        if report.interrupted {
            "stopped"
        } else {
            "done"
        },
        report.env_steps,
        report.wall_s,
        report.env_steps as f64 / report.wall_s.max(1e-9)
    );
    println!(
        "held-out success {:.1}% over {} episodes (best {:.1}%), mean return {:.2}",
        100.0 * report.final_eval.success_rate,
        report.final_eval.episodes,
        100.0 * report.best_success_rate,
        report.final_eval.mean_return
    );
    println!("wrote {dir}/final.safetensors, {dir}/best.safetensors, {dir}/metrics.csv, {dir}/curves.svg");
    Ok(())
}
