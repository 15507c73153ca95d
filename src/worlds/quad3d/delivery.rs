//! `delivery3d`: one episode is one delivery. Take off from the start pad at the origin, fly past
//! an obstacle layout drawn per episode ([`super::layout`]) to a destination pad 2–5 m away, and
//! land on it: touch down near its centre, slowly and upright, and stay there. The goal moves
//! from above the start pad to above the destination pad, then onto it; one goal-conditioned
//! policy flies the whole delivery with its range readings.

use super::{task_steps, Quad3d, Spawn, TaskSpec};
use crate::config::Config;
use crate::worlds::{TrajectoryPlot, WorldKind};
use rapier3d::prelude::Vector;

/// The task description of `delivery3d` under `config` (its `[delivery3d]` and `[quad3d]`). Its
/// goals and obstacles are placeholders: each episode draws its own.
pub fn delivery3d_task(config: &Config) -> TaskSpec {
    let d = &config.delivery3d;
    let reach = d.pad_distance[1] + d.bounds_margin;
    let up = Vector::new(0.0, 0.0, d.cruise_height);
    TaskSpec {
        name: "delivery3d",
        goals: vec![
            up,
            Vector::new(d.pad_distance[0], 0.0, 0.0) + up,
            Vector::ZERO,
        ],
        switch_radius: d.switch_radius,
        obstacles: Vec::new(),
        max_steps: (d.duration_s * config.quad3d.control_hz as f32).round() as u32,
        bounds_min: Vector::new(-reach, -reach, -0.5),
        bounds_max: Vector::new(reach, reach, super::layout::CEILING),
        rays: true,
        spawn: Spawn::Ground {
            half: 0.05,
            clear: 0.0,
            air_fraction: d.air_start_fraction,
        },
        tracking: None,
        delivery: Some(d.clone()),
    }
}

/// A `delivery3d` world.
pub fn delivery3d(config: &Config) -> Quad3d {
    Quad3d::new(config.quad3d.clone(), delivery3d_task(config))
}

/// The registry entry of `delivery3d`. Each world flies alone in its own rapier scene (every
/// episode rebuilds the scene with its layout), so there is no shared-scene group.
pub const KIND: WorldKind = WorldKind {
    make: |c| Box::new(Quad3d::from_config(c).expect("a quadrotor task")),
    group: None,
    footprint_kb: 60.0,
    episode_steps: |c| {
        (
            "delivery3d.duration_s",
            task_steps(c, c.delivery3d.duration_s),
        )
    },
    trajectories: Some(|c| TrajectoryPlot {
        label: c.env.name.as_str().to_string(),
        obstacles: Vec::new(),
        goal: None,
        moving_targets: false,
    }),
};
