//! The command line: the subcommands' arguments, parsed by clap, and their dispatch to
//! `commands`, where each command's body lives next to its arguments.

use crate::commands;
use anyhow::Result;
use clap::{Parser, Subcommand};

pub use crate::commands::act::ActArgs;
pub use crate::commands::bench::BenchArgs;
pub use crate::commands::config_show::ConfigArgs;
pub use crate::commands::eval::EvalArgs;
pub use crate::commands::export::ExportArgs;
pub use crate::commands::inspect::InspectArgs;
pub use crate::commands::mc_study::McStudyArgs;
pub use crate::commands::probe::ProbeArgs;
/// The header line of the CSV that `probe` writes.
pub use crate::commands::probe::HEADER as PROBE_HEADER;
pub use crate::commands::robustness::RobustnessArgs;
pub use crate::commands::rollout::RolloutArgs;
pub use crate::commands::sweep::SweepArgs;
pub use crate::commands::train::TrainArgs;

/// Examples under the top-level `--help`.
const EXAMPLES: &str = "\
Examples:
  flightschool train                                   PPO lands the 2D drone (the default)
  flightschool train --config configs/hover3d-ppo.toml --seed 3
  flightschool eval zoo/hover3d-ppo.safetensors --replay hover.html
  flightschool sweep configs/sweep-landing2d.toml      3 algorithms x 5 seeds
  flightschool config --show --env hover3d             every key of a config, resolved
  flightschool completions bash > ~/.local/share/bash-completion/completions/flightschool

The manual is docs/README.md; `flightschool COMMAND --help` lists a command's flags.";

/// Teach simulated drones to fly with reinforcement learning.
#[derive(Debug, Parser)]
#[command(name = "flightschool", version = env!("FLIGHTSCHOOL_VERSION"), about, after_help = EXAMPLES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train a policy (with no flags: PPO on landing2d, the embedded default config).
    #[command(after_help = "\
Examples:
  flightschool train                                        the default: PPO on landing2d
  flightschool train --config configs/hover3d-sac.toml      a shipped config
  flightschool train --env hover3d --algo ppo --seed 2 --total-steps 500000
  flightschool train --set ppo.ent_coef=0.0 --run-dir checkpoints/no-entropy
  flightschool train --resume checkpoints/landing2d-ppo-s1  continue a stopped run

A run goes to checkpoints/<env>-<algo>-s<seed>; when that holds a run already, to the next
free checkpoints/<env>-<algo>-s<seed>_1, _2, ... A --run-dir that holds a run is refused;
--force overwrites it.")]
    Train(TrainArgs),
    /// Evaluate a checkpoint on held-out episodes.
    #[command(after_help = "\
Examples:
  flightschool eval zoo/landing2d-ppo.safetensors --episodes 500
  flightschool eval zoo/hover3d-ppo.safetensors --replay hover.html --episodes 5
  flightschool eval checkpoints/landing2d-ppo-s1/final.safetensors --json
  flightschool eval zoo/hover3d-robust.safetensors --set 'randomize.mass=[1.2, 1.2]'
  flightschool eval --random --config configs/hover3d-ppo.toml      the random baseline
  flightschool eval --controller pid --config configs/hover3d-ppo.toml")]
    Eval(EvalArgs),
    /// Show a checkpoint's metadata and tensor shapes; exits 1 after them with one line on
    /// stderr if `eval` would refuse the file (non-finite tensors, metadata that disagrees with
    /// its tensors or config).
    Inspect(InspectArgs),
    /// Print a policy's action distribution and value for observations read from a JSON file.
    Act(ActArgs),
    /// Step worlds with actions read from a JSON file and print every step as JSON (a reference
    /// trajectory, e.g. for checking the Python package against the Rust worlds).
    Rollout(RolloutArgs),
    /// Export a policy to run without flightschool: ONNX, and/or C99 with no dependencies.
    Export(ExportArgs),
    /// Measure throughput: the world alone, the policy forward, the update, training end to end.
    Bench(BenchArgs),
    /// Run a grid of configs × settings × seeds in parallel and summarise it.
    #[command(after_help = "\
Examples:
  flightschool sweep configs/sweep-landing2d.toml           writes checkpoints/sweep-landing2d/
  flightschool sweep configs/sweep-hover3d.toml --jobs 1
  flightschool sweep configs/sweep-landing2d.toml --sbatch  a Slurm job array
  tensorboard --logdir checkpoints/sweep-landing2d/runs     compare every run live")]
    Sweep(SweepArgs),
    /// Diagnose a quadrotor policy's flights: one CSV row per held-out episode (outcome, when
    /// it reached the last leg, distances to the last waypoint, closest obstacle approach,
    /// final speed and position).
    Probe(ProbeArgs),
    /// Fly a checkpoint and/or the PID controller through a grid of perturbed airframes (mass,
    /// thrust, latency, motor lag, sensor noise, wind, combined) on held-out episodes; print the
    /// table and write CSV, JSON and an SVG chart.
    Robustness(RobustnessArgs),
    /// Reproduce the Monte Carlo study of "Using Monte-Carlo Reinforcement Learning to Train a Drone
    /// Simulation within a 2D PyGame Environment" on targets2d (Figures 1 and 2, with a summary).
    McStudy(McStudyArgs),
    /// Print the full resolved config (every key, defaults filled in) as TOML.
    #[command(after_help = "\
Examples:
  flightschool config --show                                the default config
  flightschool config --show --config configs/hover3d-ppo.toml --set train.seed=3")]
    Config(ConfigArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to stdout.
    #[command(after_help = "\
Examples:
  flightschool completions bash > ~/.local/share/bash-completion/completions/flightschool
  flightschool completions zsh > ~/.zfunc/_flightschool
  flightschool completions fish > ~/.config/fish/completions/flightschool.fish")]
    Completions(CompletionsArgs),
}

/// Arguments of `completions`.
#[derive(Debug, clap::Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Writes the completion script of `shell` for the whole command line to stdout.
fn completions(args: CompletionsArgs) -> Result<()> {
    let mut command = <Cli as clap::CommandFactory>::command();
    clap_complete::generate(
        args.shell,
        &mut command,
        "flightschool",
        &mut std::io::stdout(),
    );
    Ok(())
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train(args) => commands::train::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Inspect(args) => commands::inspect::run(args),
        Command::Act(args) => commands::act::run(args),
        Command::Rollout(args) => commands::rollout::run(args),
        Command::Export(args) => commands::export::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Sweep(args) => commands::sweep::run(args),
        Command::McStudy(args) => commands::mc_study::run(args),
        Command::Probe(args) => commands::probe::run(args),
        Command::Robustness(args) => commands::robustness::run(args),
        Command::Config(args) => commands::config_show::run(args),
        Command::Completions(args) => completions(args),
    }
}
