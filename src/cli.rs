//! The command line: the subcommands' arguments, parsed by clap, and their dispatch to
//! `commands`, where each command's body lives next to its arguments.

use crate::commands;
use anyhow::Result;
use clap::{Parser, Subcommand};

pub use crate::commands::act::ActArgs;
pub use crate::commands::bench::BenchArgs;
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

/// Teach simulated drones to fly with reinforcement learning.
#[derive(Debug, Parser)]
#[command(name = "flightschool", version = env!("FLIGHTSCHOOL_VERSION"), about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train a policy (with no flags: PPO on landing2d, the embedded default config).
    Train(TrainArgs),
    /// Evaluate a checkpoint on held-out episodes.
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
    }
}
