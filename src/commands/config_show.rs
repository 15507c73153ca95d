//! `flightschool config --show`: the full resolved config (every key, defaults filled in) as
//! TOML, after `--config` and `--set` — what `train` would run with the same flags — and the
//! config-picking flags `config` and `train` share.

use crate::config::{AlgoName, EnvName};
use anyhow::Result;
use std::path::PathBuf;

/// The flags that pick a config: a file, the world and algorithm shorthands, overrides.
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigFlags {
    /// Config file (TOML); default: the embedded landing2d PPO config.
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

impl ConfigFlags {
    /// The `--set` list with `--env` and `--algo` folded in (the shorthands win).
    pub fn overrides(&self) -> Vec<String> {
        let mut out = self.set.clone();
        if let Some(v) = self.env {
            out.push(format!("env.name=\"{}\"", v.as_str()));
        }
        if let Some(v) = self.algo {
            out.push(format!("train.algo=\"{}\"", v.as_str()));
        }
        out
    }
}

/// Arguments of `config`.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// Print the full resolved config as TOML (every key, with its default where the file does
    /// not set it).
    #[arg(long, required = true)]
    pub show: bool,
    /// Which config.
    #[command(flatten)]
    pub flags: ConfigFlags,
}

/// Runs `config --show` (prints the TOML to stdout).
pub fn run(args: ConfigArgs) -> Result<()> {
    let config = crate::memory::load_config(args.flags.config.as_deref(), &args.flags.overrides())?;
    print!("{}", config.to_toml());
    Ok(())
}
