//! Worlds: one small Gymnasium-style interface, the vectorised runner, one module per world.

pub mod planar;
pub mod quad3d;
mod vec_env;
pub mod vehicles;
pub mod waypoints3d;

pub use crate::spaces::ActionSpace;
pub use vec_env::{EpisodeRecord, VecEnv};

use crate::config::{Config, EnvName};

/// The most named reward terms any world reports.
pub const MAX_REWARD_TERMS: usize = 8;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// Touched down gently and upright on the platform.
    Landed,
    /// Touched the ground or the platform in any other way.
    Crashed,
    /// Left the world's bounds.
    OutOfBounds,
    /// The tank ran dry.
    OutOfFuel,
    /// Hit an obstacle.
    Collided,
    /// Reached the goal (target sequence, waypoint).
    Reached,
    /// Hit the time limit.
    Timeout,
}

impl Outcome {
    /// Every outcome, in the order reports list them.
    pub const ALL: [Outcome; 7] = [
        Outcome::Landed,
        Outcome::Crashed,
        Outcome::OutOfBounds,
        Outcome::OutOfFuel,
        Outcome::Collided,
        Outcome::Reached,
        Outcome::Timeout,
    ];

    /// Snake-case name used in reports and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Landed => "landed",
            Outcome::Crashed => "crashed",
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::OutOfFuel => "out_of_fuel",
            Outcome::Collided => "collided",
            Outcome::Reached => "reached",
            Outcome::Timeout => "timeout",
        }
    }
}

/// Side information of one step: the reward broken into named terms, and how the episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Info {
    /// Value of each term named by [`World::reward_terms`], in that order; they sum to the reward.
    pub terms: [f32; MAX_REWARD_TERMS],
    /// Set on the last step of an episode.
    pub outcome: Option<Outcome>,
    /// Whether the episode (when it ended on this step) counts as a success.
    pub success: bool,
    /// Targets (goals, waypoints) reached so far in the episode, for worlds that have them.
    pub targets: u32,
}

impl Info {
    /// How the episode ended, read on its last step: the world's outcome, or `Timeout` when it
    /// set none.
    pub fn end_outcome(&self) -> Outcome {
        self.outcome.unwrap_or(Outcome::Timeout)
    }
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Reward of the transition.
    pub reward: f32,
    /// A real end (landing, crash): do not bootstrap.
    pub terminated: bool,
    /// The time limit: bootstrap from the final observation.
    pub truncated: bool,
    /// Reward terms and outcome.
    pub info: Info,
}

/// A simulated world in the Gymnasium style. Same seed, same trajectory.
pub trait World: Send {
    /// Values per observation.
    fn obs_dim(&self) -> usize;
    /// The action space.
    fn action_space(&self) -> ActionSpace;
    /// Names of the reward terms reported in [`Info::terms`].
    fn reward_terms(&self) -> &'static [&'static str];
    /// Starts a new episode drawn from `seed`, writing the first observation into `obs`.
    fn reset(&mut self, seed: u64, obs: &mut [f32]);
    /// Advances one control step with `action`, writing the next observation into `obs`.
    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step;
    /// The vehicle's position in metres, for worlds that report one (drawing flights).
    fn position(&self) -> Option<[f32; 3]> {
        None
    }
    /// The target the vehicle is flying to now, for worlds whose targets move on.
    fn target(&self) -> Option<[f32; 3]> {
        None
    }
}

/// One action component as the worlds read it: clamped to [−1, 1]; missing or non-finite
/// values (a diverged policy) count as 0.
pub fn clamp_action(x: Option<f32>) -> f32 {
    match x {
        Some(v) if v.is_finite() => v.clamp(-1.0, 1.0),
        _ => 0.0,
    }
}

/// Builds one world of the kind the config names.
pub fn make_world(config: &Config) -> Box<dyn World> {
    match config.env.name {
        EnvName::Landing2d => Box::new(planar::landing2d::Landing2d::new(config.landing2d.clone())),
        EnvName::Targets2d => Box::new(planar::targets2d::Targets2d::new(config.targets2d.clone())),
        EnvName::Hover3d => Box::new(quad3d::hover3d(&config.quad3d)),
        EnvName::Navigate3d => Box::new(quad3d::navigate3d(&config.quad3d)),
        EnvName::Mission3d => Box::new(quad3d::mission3d(&config.quad3d)),
        EnvName::Waypoints3d => Box::new(waypoints3d::Waypoints3d::new(config)),
    }
}
