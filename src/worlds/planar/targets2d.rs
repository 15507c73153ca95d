//! `targets2d`: the two-propeller drone that flies a sequence of targets (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”),
//! in rapier2d.
//!
//! The world is 10 m × 10 m (x right, y up, origin bottom left); there is no ground — an episode
//! only ends by reaching the last target, by straying more than `fail_distance` (9 m) from the
//! current target, or at the time limit. The drone is a rigid body of mass `mass` and moment of
//! inertia `inertia` with a propeller `arm` metres either side of its centre. Each propeller pushes
//! along the body's up axis with throttle × mass × gravity, so both at 0.5 hover; torque is
//! (T_right − T_left) × arm, so **a stronger right propeller turns the drone counter-clockwise**
//! (positive angle) and a stronger left one clockwise, as in the paper.
//!
//! Defaults (`[targets2d]` in `config.rs`): control step 0.1 s with 4 physics substeps, time limit
//! 300 steps (30 s — about three times what a good policy needs for the four default targets),
//! start (5, 5) ± 0.5 m, targets (7.5, 6.5), (3, 8), (2.5, 3), (7, 2.5), each ± 0.5 m per episode.
//! A target is reached when the drone's centre comes within 0.5 m of it at any physics substep
//! (at most one target per control step); the next target then becomes current.
//!
//! Reward (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”), with d the distance to the current target after the step: +100 on the step
//! a target is reached, −50 (and the end) when d > 9 m, otherwise 10 − d. Success
//! ([`Outcome::Reached`]) is reaching every target; [`Info::targets`](crate::worlds::Info::targets) counts targets reached.

use crate::config::{Config, Targets2dConfig, TargetsActions};
use crate::worlds::{
    ActionSpace, Outcome, ReplayView, Step, StepEnd, ViewSample, World, WorldKind,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::*;
use serde_json::{json, Value};
use std::f32::consts::PI;

/// World width and height, m.
pub const SIZE: f32 = 10.0;
/// Values per observation.
pub const OBS_DIM: usize = 7;
/// Throttle levels of each propeller in the discrete action set.
pub const LEVELS: [f32; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];
/// Number of discrete joint actions (left level × right level).
pub const NUM_ACTIONS: usize = LEVELS.len() * LEVELS.len();
/// The discrete action that hovers: both propellers at 0.5.
pub const HOVER_ACTION: usize = 2 * LEVELS.len() + 2;
/// Observation scale of positions and velocities (m, m/s).
pub const OBS_LINEAR_SCALE: f32 = 5.0;
/// Observation scale of angular velocity, rad/s.
pub const OBS_ANGVEL_SCALE: f32 = 10.0;

const TERMS: &[&str] = &["distance", "reached", "failure"];

pub use super::DroneState;

/// The (left, right) throttles of discrete action `index` (left = index / 5, right = index % 5).
pub fn discrete_throttles(index: usize) -> (f32, f32) {
    let i = index.min(NUM_ACTIONS - 1);
    (LEVELS[i / LEVELS.len()], LEVELS[i % LEVELS.len()])
}

/// The discrete action index of (left level, right level), each in 0..5.
pub fn discrete_index(left: usize, right: usize) -> usize {
    left * LEVELS.len() + right
}

/// The tabular state of the Monte Carlo baseline: (dx, dy) truncated toward zero to whole metres
/// and clamped to ±`clamp`, as a pair of integers.
pub fn table_state(dx: f32, dy: f32, clamp: u32) -> (i32, i32) {
    let c = clamp as f32;
    (
        dx.clamp(-c, c).trunc() as i32,
        dy.clamp(-c, c).trunc() as i32,
    )
}

/// One `targets2d` world.
pub struct Targets2d {
    cfg: Targets2dConfig,
    physics: PhysicsWorld,
    drone: RigidBodyHandle,
    targets: Vec<(f32, f32)>,
    current: usize,
    steps: u32,
}

impl Targets2d {
    /// A world with the given constants, reset from seed 0.
    pub fn new(cfg: Targets2dConfig) -> Targets2d {
        let (physics, drone) = build_physics(&cfg, (cfg.start[0], cfg.start[1]));
        let mut w = Targets2d {
            cfg,
            physics,
            drone,
            targets: Vec::new(),
            current: 0,
            steps: 0,
        };
        let mut obs = [0.0; OBS_DIM];
        w.reset(0, &mut obs);
        w
    }

    /// The constants this world runs with.
    pub fn config(&self) -> &Targets2dConfig {
        &self.cfg
    }

    /// Starts an episode at rest and upright at `start`, with exactly these targets (for tests
    /// and demos).
    pub fn reset_to(&mut self, start: (f32, f32), targets: Vec<(f32, f32)>, obs: &mut [f32]) {
        assert!(!targets.is_empty(), "targets2d needs at least one target");
        let (physics, drone) = build_physics(&self.cfg, start);
        self.physics = physics;
        self.drone = drone;
        self.targets = targets;
        self.current = 0;
        self.steps = 0;
        self.write_obs(obs);
    }

    /// Sets the drone's velocity and tilt (for tests).
    pub fn set_motion(&mut self, vx: f32, vy: f32, angle: f32, angvel: f32) {
        super::set_motion(&mut self.physics.bodies[self.drone], vx, vy, angle, angvel);
    }

    /// The drone's current state.
    pub fn state(&self) -> DroneState {
        DroneState::of(&self.physics.bodies[self.drone])
    }

    /// This episode's targets, in order.
    pub fn targets(&self) -> &[(f32, f32)] {
        &self.targets
    }

    /// Targets reached so far in this episode (also the index of the current target).
    pub fn targets_reached(&self) -> usize {
        self.current
    }

    /// The target the drone flies to now (the last one once all are reached).
    pub fn current_target(&self) -> (f32, f32) {
        self.targets[self.current.min(self.targets.len() - 1)]
    }

    /// (dx, dy) from the drone to the current target, m.
    pub fn relative_target(&self) -> (f32, f32) {
        let s = self.state();
        let (tx, ty) = self.current_target();
        (tx - s.x, ty - s.y)
    }

    /// The Monte Carlo baseline's state: [`table_state`] of [`Targets2d::relative_target`].
    pub fn table_state(&self, clamp: u32) -> (i32, i32) {
        let (dx, dy) = self.relative_target();
        table_state(dx, dy, clamp)
    }

    fn distance(&self) -> f32 {
        let (dx, dy) = self.relative_target();
        (dx * dx + dy * dy).sqrt()
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let s = self.state();
        let (dx, dy) = self.relative_target();
        let n = self.targets.len() as f32;
        let values = [
            dx / OBS_LINEAR_SCALE,
            dy / OBS_LINEAR_SCALE,
            s.vx / OBS_LINEAR_SCALE,
            s.vy / OBS_LINEAR_SCALE,
            s.angle / PI,
            s.angvel / OBS_ANGVEL_SCALE,
            (self.targets.len() - self.current) as f32 / n,
        ];
        obs.copy_from_slice(&values);
    }

    /// (left, right) throttles in [0, 1] of an action.
    pub fn throttles(&self, action: &[f32]) -> (f32, f32) {
        match self.cfg.actions {
            TargetsActions::Discrete => {
                let k = action[0].round().clamp(0.0, (NUM_ACTIONS - 1) as f32) as usize;
                discrete_throttles(k)
            }
            TargetsActions::Continuous => {
                let t = |a: f32| ((a + 1.0) / 2.0).clamp(0.0, 1.0);
                (t(action[0]), t(action[1]))
            }
        }
    }
}

/// A fresh rapier world holding only the drone, at rest and upright at `start`.
fn build_physics(cfg: &Targets2dConfig, start: (f32, f32)) -> (PhysicsWorld, RigidBodyHandle) {
    let mut physics = PhysicsWorld::new();
    physics.gravity = Vec2::new(0.0, -cfg.gravity);
    physics.integration_parameters.dt = cfg.control_dt / cfg.substeps as f32;
    let body = RigidBodyBuilder::dynamic()
        .translation(Vec2::new(start.0, start.1))
        .linear_damping(cfg.linear_damping)
        .angular_damping(cfg.angular_damping)
        .additional_mass_properties(MassProperties::new(Vec2::ZERO, cfg.mass, cfg.inertia))
        .can_sleep(false)
        .build();
    let drone = physics.insert_body(body);
    (physics, drone)
}

/// Draws an episode's start and targets: each listed position ± its jitter, uniformly.
pub fn draw_episode(cfg: &Targets2dConfig, rng: &mut impl Rng) -> ((f32, f32), Vec<(f32, f32)>) {
    let mut jitter = |v: f32, j: f32| v + rng.random_range(-j..=j);
    let start = (
        jitter(cfg.start[0], cfg.start_jitter),
        jitter(cfg.start[1], cfg.start_jitter),
    );
    let targets = cfg
        .targets
        .iter()
        .map(|t| {
            (
                jitter(t[0], cfg.target_jitter),
                jitter(t[1], cfg.target_jitter),
            )
        })
        .collect();
    (start, targets)
}

impl World for Targets2d {
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn action_space(&self) -> ActionSpace {
        match self.cfg.actions {
            TargetsActions::Discrete => ActionSpace::Discrete(NUM_ACTIONS),
            TargetsActions::Continuous => ActionSpace::unit_box(2),
        }
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        TERMS
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (start, targets) = draw_episode(&self.cfg, &mut rng);
        self.reset_to(start, targets, obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let (left, right) = self.throttles(action);
        let weight = self.cfg.mass * self.cfg.gravity;
        let thrust = (left + right) * weight;
        let torque = (right - left) * weight * self.cfg.arm;
        let n = self.targets.len();
        let mut reached = false;
        for _ in 0..self.cfg.substeps {
            let body = &mut self.physics.bodies[self.drone];
            let angle = body.rotation().angle();
            body.reset_forces(false);
            body.reset_torques(false);
            body.add_force(Vec2::new(-angle.sin(), angle.cos()) * thrust, true);
            body.add_torque(torque, true);
            self.physics.step();
            if !reached && self.current < n && self.distance() <= self.cfg.reach_radius {
                reached = true;
                self.current += 1;
            }
        }
        self.steps += 1;
        let all = self.current == n;
        let d = self.distance();
        let failed = !reached && d > self.cfg.fail_distance;
        let terminal = if all {
            Some(Outcome::Reached)
        } else if failed {
            Some(Outcome::OutOfBounds)
        } else {
            None
        };
        let end = StepEnd::judge(terminal, self.steps, self.cfg.max_steps, || {
            Outcome::Timeout
        });
        let mut info = end.info(all, self.current as u32);
        if reached {
            info.terms[1] = self.cfg.reach_bonus;
        } else if failed {
            info.terms[2] = -self.cfg.fail_penalty;
        } else {
            info.terms[0] = self.cfg.step_base - d;
        }
        self.write_obs(obs);
        end.step(info)
    }
}

/// The registry entry of `targets2d`.
pub const KIND: WorldKind = WorldKind {
    make: |c| Box::new(Targets2d::new(c.targets2d.clone())),
    group: None,
    footprint_kb: 31.0,
    episode_steps: |c| ("targets2d.max_steps", c.targets2d.max_steps as u64),
    trajectories: None,
};

impl ReplayView for Targets2d {
    fn control_dt(&self) -> f32 {
        self.cfg.control_dt
    }

    fn sample(&self, action: &[f32]) -> ViewSample {
        let s = self.state();
        let (l, r) = if action.is_empty() {
            (0.0, 0.0)
        } else {
            self.throttles(action)
        };
        let t = self.current_target();
        ViewSample {
            pos: [s.x, s.y, 0.0],
            angle: s.angle,
            speed: s.speed(),
            tilt_deg: s.angle.abs().to_degrees(),
            act: [l, r, 0.0, 0.0],
            target: Some([t.0, t.1, 0.0]),
            ..ViewSample::default()
        }
    }

    fn episode_geometry(&self) -> Value {
        json!({ "targets": self.targets.iter().map(|t| [t.0, t.1]).collect::<Vec<_>>() })
    }

    fn scene(&self, config: &Config) -> Value {
        let c = &config.targets2d;
        json!({
            "dim": 2, "vehicle": "twin",
            "width": SIZE,
            "height": SIZE,
            "arm": c.arm, "reach_radius": c.reach_radius,
            "fail_distance": c.fail_distance,
            "body_half": [c.arm, 0.06],
            "actuators": ["left", "right"], "range": [0.0, 1.0],
        })
    }

    fn observation_names(&self) -> Vec<String> {
        [
            "target_dx",
            "target_dy",
            "vx",
            "vy",
            "angle",
            "angvel",
            "targets_left",
        ]
        .map(String::from)
        .to_vec()
    }
}
