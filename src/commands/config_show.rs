//! `flightschool config --show`: the full resolved config (every key, defaults filled in) as
//! TOML, after `--config` and `--set` — what `train` would run with the same flags.

use crate::config::{AlgoName, EnvName};
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `config`.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// Print the full resolved config as TOML (every key, with its default where the file does
    /// not set it).
    #[arg(long, required = true)]
    pub show: bool,
    /// Config file (TOML); default: the embedded landing2d PPO config that `train` uses.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// World (shorthand for --set env.name=...).
    #[arg(long, value_enum)]
    pub env: Option<EnvName>,
    /// Algorithm (shorthand for --set train.algo=...).
    #[arg(long, value_enum)]
    pub algo: Option<AlgoName>,
    /// Override a config value: section.key=value (repeatable).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub set: Vec<String>,
}

/// Runs `config --show` (prints the TOML to stdout).
pub fn run(args: ConfigArgs) -> Result<()> {
    let mut overrides = args.set.clone();
    if let Some(v) = args.env {
        overrides.push(format!("env.name=\"{}\"", v.as_str()));
    }
    if let Some(v) = args.algo {
        overrides.push(format!("train.algo=\"{}\"", v.as_str()));
    }
    let config = crate::memory::load_config(args.config.as_deref(), &overrides)?;
    print!("{}", config.to_toml());
    Ok(())
}
