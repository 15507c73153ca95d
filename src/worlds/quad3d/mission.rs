//! `mission3d`: start at rest on the ground (at the origin ±0.1 m by default), fly through the
//! waypoints ((0, 0, 1) then (1, 1, 2) m by default) past the obstacles, and hold the last one. The observation is relative to
//! the current waypoint, so one goal-conditioned policy flies the whole mission; the goal moves
//! on when the drone comes within `switch_radius` of it.

use super::{task_steps, Quad3d, Spawn, TaskSpec};
use crate::config::Quad3dConfig;
use crate::worlds::WorldKind;
use rapier3d::prelude::Vector;

/// Clearance from obstacles required of a ground spawn (and of the point 0.5 m above it), m.
pub const SPAWN_CLEARANCE: f32 = 0.3;

/// The task description of `mission3d` under `cfg`.
pub fn mission3d_task(cfg: &Quad3dConfig) -> TaskSpec {
    let m = &cfg.mission;
    TaskSpec {
        name: "mission3d",
        goals: m.waypoints.iter().map(|&w| Vector::from_array(w)).collect(),
        switch_radius: m.switch_radius,
        obstacles: m.obstacles.clone(),
        max_steps: (m.duration_s * cfg.control_hz as f32).round() as u32,
        bounds_min: Vector::from_array(m.bounds_min),
        bounds_max: Vector::from_array(m.bounds_max),
        rays: true,
        spawn: Spawn::Ground {
            half: m.spawn_xy,
            clear: SPAWN_CLEARANCE,
            air_fraction: m.air_start_fraction,
        },
        tracking: None,
        delivery: None,
    }
}

/// A `mission3d` world.
pub fn mission3d(cfg: &Quad3dConfig) -> Quad3d {
    Quad3d::new(cfg.clone(), mission3d_task(cfg))
}

/// The registry entry of `mission3d`.
pub const KIND: WorldKind = Quad3d::kind(42.0, |c| {
    (
        "quad3d.mission.duration_s",
        task_steps(c, c.quad3d.mission.duration_s),
    )
});
