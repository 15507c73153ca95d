//! `track3d`: follow a moving reference r(t) — a figure-eight at 1 m height by default (period
//! `track3d.period_s`), or a Lissajous curve or a random smooth curve drawn per episode — with
//! the `[quad3d]` airframe. The drone starts at rest on the reference's first point; the goal
//! error of the observation is r(t) − position, and the observation also carries ṙ(t) and
//! `track3d.future_points` points ahead. No obstacles, no range readings. Each episode reports
//! its position RMSE and largest error after `track3d.settle_s`, and its mean speed.

use super::{task_steps, Quad3d, Spawn, TaskSpec};
use crate::config::Config;
use crate::worlds::WorldKind;
use rapier3d::prelude::Vector;

/// The task description of `track3d` under `config` (its `[track3d]` and `[quad3d]`).
pub fn track3d_task(config: &Config) -> TaskSpec {
    let t = &config.track3d;
    let reach = std::f32::consts::SQRT_2 * t.amplitude + t.bounds_margin;
    let up = t.height + t.vertical_reach() + t.bounds_margin;
    TaskSpec {
        name: "track3d",
        goals: vec![Vector::new(0.0, 0.0, t.height)],
        switch_radius: 0.0,
        obstacles: Vec::new(),
        max_steps: (t.duration_s * config.quad3d.control_hz as f32).round() as u32,
        bounds_min: Vector::new(-reach, -reach, -0.5),
        bounds_max: Vector::new(reach, reach, up),
        rays: false,
        spawn: Spawn::Air {
            at: Vector::ZERO,
            jitter: t.start_jitter,
        },
        tracking: Some(t.clone()),
        delivery: None,
    }
}

/// A `track3d` world.
pub fn track3d(config: &Config) -> Quad3d {
    Quad3d::new(config.quad3d.clone(), track3d_task(config))
}

/// The registry entry of `track3d`.
pub const KIND: WorldKind = Quad3d::kind(40.0, |c| {
    ("track3d.duration_s", task_steps(c, c.track3d.duration_s))
});
