//! flightschool: teach simulated drones to fly with reinforcement learning, fast, on a CPU.
//!
//! The data flows one way: a [`config::Config`] → [`worlds`] (rapier simulations behind one
//! Gymnasium-style interface, vectorised by [`worlds::VecEnv`]), [`policy`] (candle
//! actor-critics) and [`algos`] (REINFORCE, A2C, PPO) → the update loop in [`train`], which
//! logs [`metrics`], writes [`checkpoint`]s and learning curves. [`eval`] runs held-out
//! episodes; [`control`] holds the classical baseline (a cascaded PID) and [`robustness`] flies
//! a policy or it through a grid of perturbed airframes; [`export`] writes a policy as ONNX or C; [`sweep`] runs grids of runs with
//! statistics; [`memory`] refuses a config whose run would not fit before anything is built.
//!
//! A run from Rust:
//!
//! ```no_run
//! use flightschool::train::{train, TrainOptions};
//!
//! let config = flightschool::memory::load_config(None, &["train.total_steps=100000".into()])?;
//! let report = train(&config, &TrainOptions::default())?;
//! println!("held-out success {:.1}%", 100.0 * report.final_eval.success_rate);
//! # Ok::<(), anyhow::Error>(())
//! ```
//!
//! The command line ([`cli`]) is a thin layer over these modules; the layers and how to add a
//! world or an algorithm are in `docs/development.md`.
pub mod algos;
pub mod bench;
pub mod checkpoint;
pub mod cli;
pub(crate) mod commands;
pub mod config;
pub mod control;
pub mod eval;
pub mod export;
pub(crate) mod fsio;
pub mod memory;
pub mod metrics;
pub mod parallel;
pub mod policy;
pub mod progress;
pub mod robustness;
pub(crate) mod run_dir;
pub mod snapshot;
pub(crate) mod spaces;
pub mod sweep;
pub mod tabular;
pub mod tensorboard;
pub mod train;
pub(crate) mod viz;
pub mod worlds;
