//! `navigate3d`: start hovering at (0, 0, 1) m (jittered), fly to (1, 1, 2) m past the static
//! obstacles of the config (a ball on the straight line, a pillar, a box, a capsule by default);
//! 15 s; observations carry range readings.

use super::{task_steps, Quad3d, Spawn, TaskSpec};
use crate::config::Quad3dConfig;
use crate::worlds::WorldKind;
use rapier3d::prelude::Vector;

/// The task description of `navigate3d` under `cfg`.
pub fn navigate3d_task(cfg: &Quad3dConfig) -> TaskSpec {
    let n = &cfg.navigate;
    TaskSpec {
        name: "navigate3d",
        goals: vec![Vector::from_array(n.target)],
        switch_radius: 0.0,
        obstacles: n.obstacles.clone(),
        max_steps: (n.duration_s * cfg.control_hz as f32).round() as u32,
        bounds_min: Vector::from_array(n.bounds_min),
        bounds_max: Vector::from_array(n.bounds_max),
        rays: true,
        spawn: Spawn::Air {
            at: Vector::from_array(n.start),
            jitter: n.start_jitter,
        },
        tracking: None,
        delivery: None,
    }
}

/// A `navigate3d` world.
pub fn navigate3d(cfg: &Quad3dConfig) -> Quad3d {
    Quad3d::new(cfg.clone(), navigate3d_task(cfg))
}

/// The registry entry of `navigate3d`.
pub const KIND: WorldKind = Quad3d::kind(38.0, |c| {
    (
        "quad3d.navigate.duration_s",
        task_steps(c, c.quad3d.navigate.duration_s),
    )
});
