//! Worlds: one small Gymnasium-style interface, the vectorised runner, one module per world.
//!
//! Every world kind is declared once, in [`registry`]: one [`WorldKind`] entry (built next to
//! the world it describes) carries everything the rest of the program asks of a world — how to
//! build it, what a replay draws of it ([`ReplayView`]), its memory footprint, its episode
//! length, its trajectory plot and its observation's field names.

pub mod group;
pub mod planar;
pub mod quad3d;
pub mod registry;
mod vec_env;
pub mod vehicles;
pub mod view;
pub mod waypoints3d;

pub use crate::spaces::ActionSpace;
pub use group::WorldGroup;
pub use registry::{kind, WorldKind};
pub use vec_env::{EpisodeRecord, VecEnv};
pub use view::{ReplayView, TrajectoryPlot, ViewSample};

use crate::config::Config;

/// The most named reward terms any world reports.
pub const MAX_REWARD_TERMS: usize = 12;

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
    /// Followed a moving reference to the end of the episode, closely enough (`track3d`).
    Tracked,
    /// Touched down gently on the destination pad and stayed there (`delivery3d`).
    Delivered,
    /// Touched down gently, but away from the destination pad (`delivery3d`).
    LandedOffPad,
}

impl Outcome {
    /// Every outcome, in the order reports list them.
    pub const ALL: [Outcome; 10] = [
        Outcome::Landed,
        Outcome::Crashed,
        Outcome::OutOfBounds,
        Outcome::OutOfFuel,
        Outcome::Collided,
        Outcome::Reached,
        Outcome::Timeout,
        Outcome::Tracked,
        Outcome::Delivered,
        Outcome::LandedOffPad,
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
            Outcome::Tracked => "tracked",
            Outcome::Delivered => "delivered",
            Outcome::LandedOffPad => "landed_off_pad",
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
    /// Distance from the vehicle to the goal it is judged on, m, for worlds that have one (the
    /// 3D worlds; their robustness tables report it at the episode's end).
    pub distance: Option<f32>,
    /// How closely a moving reference was followed, on the last step of an episode of a world
    /// that has one (`track3d`).
    pub tracking: Option<TrackingStats>,
    /// The episode's last touchdown, on the last step of an episode of a world that lands
    /// (`delivery3d`).
    pub touchdown: Option<TouchdownStats>,
}

/// How a vehicle touched down: its speed and tilt at the contact and where.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TouchdownStats {
    /// Speed, m/s.
    pub speed: f32,
    /// Downward speed, m/s.
    pub vertical_speed: f32,
    /// Horizontal speed, m/s.
    pub horizontal_speed: f32,
    /// Tilt from upright, degrees.
    pub tilt_deg: f32,
    /// Horizontal distance from the pad's centre, m.
    pub distance: f32,
}

/// How closely one episode followed its reference, measured after its settling time.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TrackingStats {
    /// Root-mean-square position error, m.
    pub rmse: f32,
    /// Largest position error, m.
    pub max_error: f32,
    /// Mean speed of the vehicle, m/s.
    pub mean_speed: f32,
}

impl Info {
    /// How the episode ended, read on its last step: the world's outcome, or `Timeout` when it
    /// set none.
    pub fn end_outcome(&self) -> Outcome {
        self.outcome.unwrap_or(Outcome::Timeout)
    }
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
    /// How wide the `[randomize]` ranges are for the episodes reset from now on (0: nominal, 1:
    /// full, the default): training's curriculum. Worlds without randomisation ignore it.
    fn set_randomize_strength(&mut self, _strength: f32) {}
}

/// One action component as the worlds read it: clamped to [−1, 1]; missing or non-finite
/// values (a diverged policy) count as 0.
pub fn clamp_action(x: Option<f32>) -> f32 {
    match x {
        Some(v) if v.is_finite() => v.clamp(-1.0, 1.0),
        _ => 0.0,
    }
}

/// Builds one world of the kind the config names (through its [`registry`] entry).
pub fn make_world(config: &Config) -> Box<dyn World> {
    (kind(config.env.name).make)(config)
}

/// How one step ended, judged the same way by every world: a terminal outcome (landing, crash,
/// collision, ...) ends the episode (`terminated`, do not bootstrap); otherwise reaching the
/// time limit truncates it (`truncated`) with the outcome the world judges at the limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepEnd {
    /// The episode's outcome when it ended on this step.
    pub outcome: Option<Outcome>,
    /// A real end: do not bootstrap.
    pub terminated: bool,
    /// The time limit: bootstrap from the final observation.
    pub truncated: bool,
}

impl StepEnd {
    /// The end of a step after which `steps` control steps have been flown of at most
    /// `max_steps`: `terminal` when the world reports one, else at the limit the outcome
    /// `at_limit` gives (`Timeout`, or `Reached` for worlds that judge success at the limit).
    pub fn judge(
        terminal: Option<Outcome>,
        steps: u32,
        max_steps: u32,
        at_limit: impl FnOnce() -> Outcome,
    ) -> StepEnd {
        let terminated = terminal.is_some();
        let truncated = !terminated && steps >= max_steps;
        StepEnd {
            outcome: if truncated {
                Some(at_limit())
            } else {
                terminal
            },
            terminated,
            truncated,
        }
    }

    /// Whether the episode ended on this step.
    pub fn ended(&self) -> bool {
        self.terminated || self.truncated
    }

    /// The step's side information, reward terms still zero.
    pub fn info(&self, success: bool, targets: u32) -> Info {
        Info {
            outcome: self.outcome,
            success,
            targets,
            ..Info::default()
        }
    }

    /// The step, its reward the sum of `info`'s terms.
    pub fn step(&self, info: Info) -> Step {
        Step {
            reward: info.terms.iter().sum(),
            terminated: self.terminated,
            truncated: self.truncated,
            info,
        }
    }
}
