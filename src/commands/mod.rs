//! The bodies of the `flightschool` subcommands, one module each: its arguments (a
//! `clap::Args` struct) and `run`, which does the command and prints what it prints.
//! [`crate::cli`] parses the command line and hands the arguments to one of them.

pub mod act;
pub mod bench;
pub mod config_show;
pub mod eval;
pub mod export;
pub mod inspect;
pub mod mc_study;
pub mod probe;
pub mod robustness;
pub mod rollout;
pub mod sweep;
pub mod train;
pub mod values;
