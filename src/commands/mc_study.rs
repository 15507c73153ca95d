//! `flightschool mc-study`: reproduces the Monte Carlo study on targets2d (figures and a summary).

use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `mc-study`.
#[derive(Debug, clap::Args)]
pub struct McStudyArgs {
    /// Output folder for fig1.svg, fig2.svg, fig1_curve.csv, summary.csv, summary.md (the
    /// committed study is in benches/results/mc-study; give that folder to refresh it).
    #[arg(long, default_value = "checkpoints/mc-study")]
    pub out: PathBuf,
    /// Base config (default: the embedded configs/targets2d-mc.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Runs of Figure 1 (seeds 1..=N).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// Runs per setting of Figure 2.
    #[arg(long, default_value_t = 10)]
    pub sweep_runs: usize,
    /// Episodes per run (shorthand for --set mc.episodes=...).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Held-out episodes of each run's greedy evaluation.
    #[arg(long, default_value_t = 200)]
    pub eval_episodes: usize,
    /// Runs trained in parallel.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Override a config value: section.key=value (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `mc-study` (prints Figure 1's summary line and the files it wrote).
pub fn run(args: McStudyArgs) -> Result<()> {
    let mut overrides = args.set.clone();
    if let Some(n) = args.episodes {
        overrides.push(format!("mc.episodes={n}"));
    }
    let base = crate::tabular::study_config(args.config.as_deref(), &overrides)?;
    let opts = crate::tabular::StudyOptions {
        out: args.out.clone(),
        runs: args.runs.max(1),
        sweep_runs: args.sweep_runs.max(1),
        eval_episodes: args.eval_episodes.max(1),
        threads: args.threads.max(1),
        progress: !args.quiet,
    };
    let rows = crate::tabular::mc_study(&base, &opts)?;
    let dir = args.out.display();
    if let Some(r) = rows.first() {
        println!(
            "Figure 1: final rolling mean {:.1} ± {:.1} over {} runs (95% of it from episode {}); \
             targets per training episode {:.2}, greedy {:.2} ({:.0}% reach ≥ 1, {:.0}% all)",
            r.final_mean,
            r.final_std,
            r.runs,
            r.converged_episode,
            r.train_targets,
            r.eval_targets,
            100.0 * r.eval_at_least_one,
            100.0 * r.eval_success
        );
    }
    println!("wrote {dir}/fig1.svg, {dir}/fig2.svg, {dir}/fig1_curve.csv, {dir}/summary.csv, {dir}/summary.md");
    Ok(())
}
