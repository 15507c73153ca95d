//! `[targets2d]`: the two-propeller drone and its target sequence. Defaults are named here.

use super::Checker;
use serde::{Deserialize, Serialize};

/// How `targets2d` is actuated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetsActions {
    /// Each propeller ∈ {0, 0.25, 0.5, 0.75, 1}: 25 joint actions (categorical policy, Q-table).
    Discrete,
    /// Two throttles (Gaussian policy); action a ∈ [−1, 1] means throttle (a + 1) / 2.
    Continuous,
}

/// `[targets2d]`: the two-propeller drone and its target sequence (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”).
/// Units: metres, seconds, radians, kilograms; y up, angles counter-clockwise positive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Targets2dConfig {
    /// Action set.
    pub actions: TargetsActions,
    /// Gravity, m/s².
    pub gravity: f32,
    /// Drone mass, kg (each propeller's thrust is throttle × mass × gravity).
    pub mass: f32,
    /// Moment of inertia about the drone's centre, kg·m².
    pub inertia: f32,
    /// Distance from the centre to each propeller, m (torque = (T_right − T_left) × arm).
    pub arm: f32,
    /// Linear air drag, 1/s (rapier linear damping).
    pub linear_damping: f32,
    /// Angular air drag, 1/s (rapier angular damping).
    pub angular_damping: f32,
    /// Control step, s.
    pub control_dt: f32,
    /// Physics substeps per control step (targets are checked after every substep).
    pub substeps: u32,
    /// Time limit in control steps (truncation).
    pub max_steps: u32,
    /// Drone start (centre), m.
    pub start: [f32; 2],
    /// The start is drawn uniformly within ± this of `start` in x and y, m.
    pub start_jitter: f32,
    /// The target sequence, in order, m.
    pub targets: Vec<[f32; 2]>,
    /// Each target is drawn uniformly within ± this of its listed position in x and y, m.
    pub target_jitter: f32,
    /// A target is reached when the drone's centre comes within this distance, m.
    pub reach_radius: f32,
    /// The episode fails when the distance to the current target exceeds this, m.
    pub fail_distance: f32,
    /// Reward for reaching a target.
    pub reach_bonus: f32,
    /// Penalty (subtracted) when the distance exceeds `fail_distance`.
    pub fail_penalty: f32,
    /// Per-step reward is `step_base − distance` otherwise.
    pub step_base: f32,
}

impl Default for Targets2dConfig {
    fn default() -> Self {
        Targets2dConfig {
            actions: TargetsActions::Discrete,
            gravity: 9.81,
            mass: 1.0,
            inertia: 0.05,
            arm: 0.25,
            linear_damping: 0.1,
            angular_damping: 1.0,
            control_dt: 0.1,
            substeps: 4,
            max_steps: 300,
            start: [5.0, 5.0],
            start_jitter: 0.5,
            targets: vec![[7.5, 6.5], [3.0, 8.0], [2.5, 3.0], [7.0, 2.5]],
            target_jitter: 0.5,
            reach_radius: 0.5,
            fail_distance: 9.0,
            reach_bonus: 100.0,
            fail_penalty: 50.0,
            step_base: 10.0,
        }
    }
}

impl Targets2dConfig {
    /// Checks `[targets2d]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        let t = self;
        c.non_negative("targets2d.gravity", t.gravity as f64);
        c.positive("targets2d.mass", t.mass as f64);
        c.positive("targets2d.inertia", t.inertia as f64);
        c.positive("targets2d.arm", t.arm as f64);
        c.non_negative("targets2d.linear_damping", t.linear_damping as f64);
        c.non_negative("targets2d.angular_damping", t.angular_damping as f64);
        c.positive("targets2d.control_dt", t.control_dt as f64);
        c.at_least("targets2d.substeps", t.substeps as usize, 1);
        c.at_least("targets2d.max_steps", t.max_steps as usize, 1);
        c.non_negative("targets2d.start_jitter", t.start_jitter as f64);
        c.non_negative("targets2d.target_jitter", t.target_jitter as f64);
        c.positive("targets2d.reach_radius", t.reach_radius as f64);
        c.positive("targets2d.fail_distance", t.fail_distance as f64);
        c.check(!t.targets.is_empty(), "targets2d.targets", || {
            "expected at least one target [x, y]".into()
        });
        for (i, p) in t
            .targets
            .iter()
            .chain(std::iter::once(&t.start))
            .enumerate()
        {
            let inside = p.iter().all(|v| (0.0..=10.0).contains(v));
            let key = if i == t.targets.len() {
                "targets2d.start"
            } else {
                "targets2d.targets"
            };
            c.check(inside, key, || {
                format!("expected positions inside the 10 m × 10 m world, got {p:?}")
            });
        }
    }
}
