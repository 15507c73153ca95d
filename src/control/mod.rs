//! Classical controllers that fly the worlds through the same interface as a policy: an action
//! chooser over raw observations (the shape of `eval::ActFn`), so every evaluation, replay and
//! robustness table can put a hand-tuned baseline beside a learned one.
//!
//! [`pid`]: a cascaded PID for the 3D quadrotor tasks (`hover3d`, `navigate3d`, `mission3d`).

pub mod pid;

pub use pid::{Pid, PidGains};

/// The controllers by the name `--controller` takes.
pub const CONTROLLERS: &[&str] = &["pid"];
