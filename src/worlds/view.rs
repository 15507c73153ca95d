//! What the drawing layer reads of a world, as plain data: the replay's view of each control
//! step ([`ReplayView`], [`ViewSample`]) and the facts of a trajectory plot ([`TrajectoryPlot`]).
//! Each world implements [`ReplayView`] next to its own code; `viz` consumes these types, and
//! worlds import nothing of `viz`.

use super::World;
use crate::config::{Config, Obstacle};
use serde_json::Value;

/// What a replay viewer draws of one control step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ViewSample {
    /// Vehicle position, m (z = 0 in the planar worlds).
    pub pos: [f32; 3],
    /// Planar tilt, rad (2D worlds).
    pub angle: f32,
    /// Orientation quaternion (x, y, z, w), body → world (3D worlds).
    pub quat: [f32; 4],
    /// Speed, m/s.
    pub speed: f32,
    /// Tilt from upright, degrees.
    pub tilt_deg: f32,
    /// Actuator commands, in the scene's `range`; unused ones 0.
    pub act: [f32; 4],
    /// Fuel left, for worlds with a tank.
    pub fuel: Option<f32>,
    /// The target flown to now, for worlds with targets.
    pub target: Option<[f32; 3]>,
}

/// A world as a replay sees it: the [`World`] plus what the viewer draws that the `World`
/// trait does not expose (tilt, fuel, platform, rotor layout).
pub trait ReplayView: World {
    /// Seconds per control step.
    fn control_dt(&self) -> f32;
    /// The state after the latest reset or step, which was taken with `action` (empty at a
    /// reset).
    fn sample(&self, action: &[f32]) -> ViewSample;
    /// The episode's fixed geometry (platform, targets, goals), read right after its reset.
    fn episode_geometry(&self) -> Value;
    /// What every episode shares: `dim` (2 or 3), the world's extent, obstacles, vehicle and
    /// `actuators` with their `range`.
    fn scene(&self, config: &Config) -> Value;
    /// The name of each observation value, in order ([`World::obs_dim`] of them).
    fn observation_names(&self) -> Vec<String>;
    /// How the observation's values are measured, beyond their names: the frame its vectors
    /// are expressed in (`world`, or `route` for a delivery observed along its route,
    /// `delivery3d.route_frame`), then anything else that changes what a value means (a goal
    /// error capped at `delivery3d.goal_lookahead`, range finders with beams of
    /// `quad3d.ray_radius` or tilted by `quad3d.tilted_rays_deg`). The names stay the same
    /// either way, so a network is bound to this as to its names.
    fn observation_frame(&self) -> String {
        "world".into()
    }
    /// How an action becomes actuator commands, as the checkpoint metadata `action_map`
    /// records it (`kind` plus the constants another simulator needs), for worlds that
    /// describe it.
    fn action_map(&self) -> Option<Value> {
        None
    }
}

/// What a trajectory plot of a world's evaluation flights draws besides the flights.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPlot {
    /// The world as the title names it (`hover3d`, `waypoints3d (tailsitter)`).
    pub label: String,
    /// Static obstacles, outlined in grey.
    pub obstacles: Vec<Obstacle>,
    /// The fixed final goal, drawn as a cross (`None` for worlds whose targets move on).
    pub goal: Option<[f32; 3]>,
    /// Whether each flight flies to targets drawn per episode: they are drawn as rings and the
    /// legend counts the targets reached.
    pub moving_targets: bool,
}

/// `base_0`, `base_1`, ... (`count` names).
pub(crate) fn numbered(base: &str, count: usize) -> impl Iterator<Item = String> + '_ {
    (0..count).map(move |i| format!("{base}_{i}"))
}
