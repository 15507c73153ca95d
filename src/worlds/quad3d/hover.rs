//! `hover3d` (takeoff): start at rest on the ground at x, y ∈ [−1, 1] m, reach and hold
//! (0, 0, 1) m; 5 s; no obstacles, no range readings.

use super::{task_steps, Quad3d, Spawn, TaskSpec};
use crate::config::Quad3dConfig;
use crate::worlds::WorldKind;
use rapier3d::prelude::Vector;

/// The task description of `hover3d` under `cfg`.
pub fn hover3d_task(cfg: &Quad3dConfig) -> TaskSpec {
    let h = &cfg.hover;
    TaskSpec {
        name: "hover3d",
        goals: vec![Vector::from_array(h.target)],
        switch_radius: 0.0,
        obstacles: Vec::new(),
        max_steps: (h.duration_s * cfg.control_hz as f32).round() as u32,
        bounds_min: Vector::from_array(h.bounds_min),
        bounds_max: Vector::from_array(h.bounds_max),
        rays: false,
        spawn: Spawn::Ground {
            half: h.spawn_xy,
            clear: 0.0,
            air_fraction: h.air_start_fraction,
        },
        tracking: None,
        delivery: None,
    }
}

/// A `hover3d` world.
pub fn hover3d(cfg: &Quad3dConfig) -> Quad3d {
    Quad3d::new(cfg.clone(), hover3d_task(cfg))
}

/// The registry entry of `hover3d`.
pub const KIND: WorldKind = Quad3d::kind(40.0, |c| {
    (
        "quad3d.hover.duration_s",
        task_steps(c, c.quad3d.hover.duration_s),
    )
});
