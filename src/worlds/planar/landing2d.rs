//! `landing2d`: the delivery drone that must land on a platform, in rapier2d.
//!
//! The reference game's pixels and frames read as centimetres and 1/60 s. The drone is a
//! 0.40 × 0.20 m box of unit mass and unit angular inertia, so thruster accelerations are applied
//! directly as forces and torques. The platform and the ground are solid fixed colliders; the
//! episode ends at the first contact with either, as a landing when the drone touches down on the
//! platform's top gently and upright, as a crash otherwise.

use crate::config::{Config, Landing2dConfig, LandingActions, LandingReward};
use crate::worlds::{
    ActionSpace, Outcome, ReplayView, Step, StepEnd, ViewSample, World, WorldKind,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::*;
use serde_json::{json, Value};
use std::f32::consts::PI;

/// World width, m.
pub const WIDTH: f32 = 8.0;
/// World height, m.
pub const HEIGHT: f32 = 6.0;
/// Height of the ground surface, m.
pub const GROUND_Y: f32 = 0.5;
/// How far beyond an edge the drone may go before it is out of bounds, m.
pub const BOUNDS_MARGIN: f32 = 0.5;
/// Drone half extents, m.
pub const DRONE_HALF: (f32, f32) = (0.20, 0.10);
/// Platform half extents, m.
pub const PLATFORM_HALF: (f32, f32) = (0.50, 0.10);
/// Control step, s.
pub const FRAME: f32 = 1.0 / 60.0;
/// Scale of angular velocity in the observation, rad/s.
pub const ANGVEL_SCALE: f32 = 10.47;
/// Values per observation.
pub const OBS_DIM: usize = 15;

const TERMS_PROGRESS: &[&str] = &["progress", "landed", "failure"];
const TERMS_NOTEBOOK: &[&str] = &[
    "time_penalty",
    "distance",
    "velocity_alignment",
    "angle",
    "speed",
    "vertical_position",
    "terminal",
    "timeout",
];

pub use super::DroneState;

/// One `landing2d` world.
pub struct Landing2d {
    cfg: Landing2dConfig,
    physics: PhysicsWorld,
    drone: RigidBodyHandle,
    drone_collider: ColliderHandle,
    platform_collider: ColliderHandle,
    ground_collider: ColliderHandle,
    platform: (f32, f32),
    fuel: f32,
    steps: u32,
    landed: bool,
    crashed: bool,
    potential: f32,
}

impl Landing2d {
    /// A world with the given constants, reset from seed 0.
    pub fn new(cfg: Landing2dConfig) -> Landing2d {
        let (physics, handles) = build_physics(&cfg, (1.0, 4.5), (4.0, 2.0));
        let mut w = Landing2d {
            cfg,
            physics,
            drone: handles.0,
            drone_collider: handles.1,
            platform_collider: handles.2,
            ground_collider: handles.3,
            platform: (4.0, 2.0),
            fuel: 0.0,
            steps: 0,
            landed: false,
            crashed: false,
            potential: 0.0,
        };
        let mut obs = [0.0; OBS_DIM];
        w.reset(0, &mut obs);
        w
    }

    /// Starts an episode from an exact drone position and platform centre (for tests and demos).
    pub fn reset_to(&mut self, drone: (f32, f32), platform: (f32, f32), obs: &mut [f32]) {
        let (physics, handles) = build_physics(&self.cfg, drone, platform);
        self.physics = physics;
        (
            self.drone,
            self.drone_collider,
            self.platform_collider,
            self.ground_collider,
        ) = handles;
        self.platform = platform;
        self.fuel = self.cfg.fuel;
        self.steps = 0;
        self.landed = false;
        self.crashed = false;
        self.potential = self.potential_of(&self.state());
        self.write_obs(obs);
    }

    /// Sets the drone's velocity and tilt (for tests).
    pub fn set_motion(&mut self, vx: f32, vy: f32, angle: f32, angvel: f32) {
        super::set_motion(&mut self.physics.bodies[self.drone], vx, vy, angle, angvel);
        self.potential = self.potential_of(&self.state());
    }

    /// The drone's current state.
    pub fn state(&self) -> DroneState {
        DroneState::of(&self.physics.bodies[self.drone])
    }

    /// Remaining fuel.
    pub fn fuel(&self) -> f32 {
        self.fuel
    }

    /// Platform centre, m.
    pub fn platform(&self) -> (f32, f32) {
        self.platform
    }

    fn platform_top(&self) -> f32 {
        self.platform.1 + PLATFORM_HALF.1
    }

    /// Φ(s) of the `progress` reward, on normalised distance to the resting point, speed, tilt.
    fn potential_of(&self, s: &DroneState) -> f32 {
        let p = &self.cfg.progress;
        let rest_y = self.platform_top() + DRONE_HALF.1;
        let d = ((s.x - self.platform.0).powi(2) + (s.y - rest_y).powi(2)).sqrt();
        let speed = (s.vx * s.vx + s.vy * s.vy).sqrt();
        -(p.k_distance * d + p.k_speed * speed + p.k_tilt * s.angle.abs())
    }

    fn write_obs(&self, obs: &mut [f32]) {
        let s = self.state();
        let (px, py) = self.platform;
        let dx = px - s.x;
        let dy = s.y - py;
        let dist = (dx * dx + dy * dy).sqrt();
        let speed = (s.vx * s.vx + s.vy * s.vy).sqrt();
        let values = [
            s.x / WIDTH,
            s.y / HEIGHT,
            s.vx / 6.0,
            s.vy / 6.0,
            s.angle / PI,
            s.angvel / ANGVEL_SCALE,
            self.fuel / self.cfg.fuel,
            px / WIDTH,
            py / HEIGHT,
            dist / WIDTH,
            dx / WIDTH,
            dy / HEIGHT,
            speed / 6.0,
            self.landed as u8 as f32,
            self.crashed as u8 as f32,
        ];
        obs.copy_from_slice(&values);
    }

    fn throttles(&self, action: &[f32]) -> [f32; 3] {
        let mut t = [0.0; 3];
        for (ti, &a) in t.iter_mut().zip(action) {
            *ti = match self.cfg.actions {
                LandingActions::Binary => (a > 0.5) as u8 as f32,
                LandingActions::Continuous => a.clamp(0.0, 1.0),
            };
        }
        t
    }

    fn touching(&self, other: ColliderHandle) -> bool {
        self.physics
            .contact_pair(self.drone_collider, other)
            .is_some_and(|p| p.has_any_active_contact())
    }

    /// Whether a touchdown with state `s` (velocity from just before contact) is a landing.
    fn is_landing(&self, s: &DroneState, speed_before: f32) -> bool {
        let (sin, cos) = s.angle.sin_cos();
        let bottom_x = s.x + DRONE_HALF.1 * sin;
        let bottom_y = s.y - DRONE_HALF.1 * cos;
        let top = self.platform_top();
        (bottom_x - self.platform.0).abs() <= PLATFORM_HALF.0
            && bottom_y >= top - 0.05
            && bottom_y <= top + 0.10
            && speed_before <= self.cfg.landing_max_speed
            && s.angle.abs() <= self.cfg.landing_max_tilt_deg.to_radians()
    }

    /// The reference notebook's reward on s' (normalised units), terms in `TERMS_NOTEBOOK`
    /// order.
    fn notebook_reward(&self, outcome: Option<Outcome>, terms: &mut [f32]) {
        let r = &self.cfg.notebook_reward;
        let s = self.state();
        let (px, py) = self.platform;
        let to_x = (px - s.x) / WIDTH;
        let to_y = (py - s.y) / HEIGHT;
        let dy = -to_y;
        let dist = ((px - s.x).powi(2) + (s.y - py).powi(2)).sqrt() / WIDTH;
        let (vx, vy) = (s.vx / 6.0, s.vy / 6.0);
        let speed = (vx * vx + vy * vy).sqrt();
        let inverse_quadratic = |x: f32, decay: f32, scaler: f32| scaler / (1.0 + decay * x * x);
        let neg_sigmoid = |x: f32, scaler: f32| scaler / (1.0 + (10.0 * x).exp());
        let alignment = {
            let n = (to_x * to_x + to_y * to_y).sqrt();
            if n < 1e-6 {
                1.0
            } else if speed < 1e-6 {
                0.0
            } else {
                (vx * to_x + vy * to_y) / (n * speed)
            }
        };
        terms[0] = -inverse_quadratic(dist, 50.0, 0.7) - 0.3;
        if dist > 0.065 && dy > 0.0 && alignment > 0.0 {
            terms[1] = speed * neg_sigmoid(dist, 4.5);
            terms[2] = 0.5;
        }
        let max_permissible = (0.20 - 0.111) * dist + 0.111;
        terms[3] = -((s.angle / PI).abs() - max_permissible).max(0.0);
        terms[4] = if dist < 1.0 {
            -2.0 * (speed - 0.1).max(0.0)
        } else {
            -(speed - 0.4).max(0.0)
        };
        terms[5] = if dy > 0.0 { 0.0 } else { dy * 4.0 };
        terms[6] = match outcome {
            Some(Outcome::Landed) => r.landed_bonus + r.fuel_bonus * self.fuel / self.cfg.fuel,
            Some(Outcome::Crashed | Outcome::OutOfBounds | Outcome::OutOfFuel) => {
                -r.crash_penalty - if dist > 0.3 { r.far_crash_penalty } else { 0.0 }
            }
            _ => 0.0,
        };
        if outcome == Some(Outcome::Timeout) {
            terms[7] = -r.timeout_penalty;
        }
    }
}

type Handles = (
    RigidBodyHandle,
    ColliderHandle,
    ColliderHandle,
    ColliderHandle,
);

/// A fresh rapier world: ground, platform, and the drone at rest and upright at `drone`.
fn build_physics(
    cfg: &Landing2dConfig,
    drone: (f32, f32),
    platform: (f32, f32),
) -> (PhysicsWorld, Handles) {
    let mut physics = PhysicsWorld::new();
    physics.gravity = Vec2::new(0.0, -cfg.gravity);
    let dt = FRAME / cfg.substeps as f32;
    physics.integration_parameters.dt = dt;
    // Damping per frame f = 1 / (1 + dt·c) per substep, compounded over the substeps.
    let per_substep = |f: f32| f.powf(1.0 / cfg.substeps as f32);
    let damping = |f: f32| (1.0 / per_substep(f) - 1.0) / dt;
    let body = RigidBodyBuilder::dynamic()
        .translation(Vec2::new(drone.0, drone.1))
        .linear_damping(damping(cfg.linear_damping_per_frame))
        .angular_damping(damping(cfg.angular_damping_per_frame))
        .additional_mass_properties(MassProperties::new(Vec2::ZERO, 1.0, 1.0))
        .can_sleep(false)
        .ccd_enabled(true)
        .build();
    let collider = ColliderBuilder::cuboid(DRONE_HALF.0, DRONE_HALF.1)
        .density(0.0)
        .friction(0.8)
        .restitution(0.0)
        .build();
    let (drone_body, drone_collider) = physics.insert(body, collider);
    let platform_collider = physics.insert_collider(
        ColliderBuilder::cuboid(PLATFORM_HALF.0, PLATFORM_HALF.1)
            .translation(Vec2::new(platform.0, platform.1))
            .friction(0.8)
            .build(),
        None,
    );
    let ground_collider = physics.insert_collider(
        ColliderBuilder::cuboid(WIDTH, GROUND_Y / 2.0 + 0.5)
            .translation(Vec2::new(WIDTH / 2.0, GROUND_Y / 2.0 - 0.5))
            .build(),
        None,
    );
    (
        physics,
        (
            drone_body,
            drone_collider,
            platform_collider,
            ground_collider,
        ),
    )
}

/// Draws a platform centre and a drone spawn, redrawing while they are within 0.5 m.
pub fn draw_spawn(rng: &mut impl Rng) -> ((f32, f32), (f32, f32)) {
    loop {
        let platform: (f32, f32) = (
            rng.random_range(1.0..6.5),
            5.0 - rng.random_range(0.0..4.5f32),
        );
        let drone: (f32, f32) = (rng.random_range(1.0..=7.0), rng.random_range(3.5..=5.5));
        let gap_x = ((drone.0 - platform.0).abs() - DRONE_HALF.0 - PLATFORM_HALF.0).max(0.0);
        let gap_y = ((drone.1 - platform.1).abs() - DRONE_HALF.1 - PLATFORM_HALF.1).max(0.0);
        if (gap_x * gap_x + gap_y * gap_y).sqrt() >= 0.5 {
            return (drone, platform);
        }
    }
}

impl World for Landing2d {
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn action_space(&self) -> ActionSpace {
        match self.cfg.actions {
            LandingActions::Binary => ActionSpace::MultiBinary(3),
            LandingActions::Continuous => ActionSpace::Box {
                low: vec![0.0; 3],
                high: vec![1.0; 3],
            },
        }
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        match self.cfg.reward {
            LandingReward::Progress => TERMS_PROGRESS,
            LandingReward::Notebook => TERMS_NOTEBOOK,
        }
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (drone, platform) = draw_spawn(&mut rng);
        self.reset_to(drone, platform, obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let [main, left, right] = self.throttles(action);
        let burn = main * self.cfg.main_burn + (left + right) * self.cfg.side_burn;
        let thrust = main * self.cfg.main_accel;
        let torque = (right - left) * self.cfg.side_angular_accel;
        let mut outcome = None;
        for _ in 0..self.cfg.substeps {
            let body = &mut self.physics.bodies[self.drone];
            let angle = body.rotation().angle();
            let speed_before = body.linvel().length();
            body.reset_forces(false);
            body.reset_torques(false);
            body.add_force(Vec2::new(-angle.sin(), angle.cos()) * thrust, true);
            body.add_torque(torque, true);
            self.physics.step();
            let s = self.state();
            if self.touching(self.platform_collider) {
                outcome = Some(if self.is_landing(&s, speed_before) {
                    Outcome::Landed
                } else {
                    Outcome::Crashed
                });
            } else if self.touching(self.ground_collider) {
                outcome = Some(Outcome::Crashed);
            } else if s.x < -BOUNDS_MARGIN
                || s.x > WIDTH + BOUNDS_MARGIN
                || s.y < 0.0
                || s.y > HEIGHT + BOUNDS_MARGIN
            {
                outcome = Some(Outcome::OutOfBounds);
            }
            if outcome.is_some() {
                break;
            }
        }
        self.steps += 1;
        self.fuel = (self.fuel - burn).max(0.0);
        if outcome.is_none() && self.fuel <= 0.0 {
            outcome = Some(Outcome::OutOfFuel);
        }
        self.landed = outcome == Some(Outcome::Landed);
        self.crashed = outcome.is_some() && !self.landed;
        let end = StepEnd::judge(outcome, self.steps, self.cfg.max_steps, || Outcome::Timeout);
        let mut info = end.info(self.landed, 0);
        match self.cfg.reward {
            LandingReward::Progress => {
                let p = &self.cfg.progress;
                let next = self.potential_of(&self.state());
                info.terms[0] = p.potential_gamma * next - self.potential;
                self.potential = next;
                if self.landed {
                    info.terms[1] = p.landed_bonus;
                } else if end.terminated {
                    info.terms[2] = -p.failure_penalty;
                }
            }
            LandingReward::Notebook => self.notebook_reward(end.outcome, &mut info.terms),
        }
        self.write_obs(obs);
        end.step(info)
    }
}

/// The registry entry of `landing2d`.
pub const KIND: WorldKind = WorldKind {
    make: |c| Box::new(Landing2d::new(c.landing2d.clone())),
    group: None,
    footprint_kb: 34.0,
    episode_steps: |c| ("landing2d.max_steps", c.landing2d.max_steps as u64),
    trajectories: None,
};

impl ReplayView for Landing2d {
    fn control_dt(&self) -> f32 {
        FRAME
    }

    fn sample(&self, action: &[f32]) -> ViewSample {
        let s = self.state();
        let t = self.throttles(action);
        ViewSample {
            pos: [s.x, s.y, 0.0],
            angle: s.angle,
            speed: s.speed(),
            tilt_deg: s.angle.abs().to_degrees(),
            act: [t[0], t[1], t[2], 0.0],
            fuel: Some(self.fuel()),
            ..ViewSample::default()
        }
    }

    fn episode_geometry(&self) -> Value {
        json!({ "platform": [self.platform.0, self.platform.1] })
    }

    fn scene(&self, config: &Config) -> Value {
        json!({
            "dim": 2, "vehicle": "lander",
            "width": WIDTH, "height": HEIGHT,
            "ground": GROUND_Y, "margin": BOUNDS_MARGIN,
            "body_half": [DRONE_HALF.0, DRONE_HALF.1],
            "platform_half": [PLATFORM_HALF.0, PLATFORM_HALF.1],
            "fuel": config.landing2d.fuel,
            "actuators": ["main", "left", "right"], "range": [0.0, 1.0],
        })
    }

    fn observation_names(&self) -> Vec<String> {
        [
            "x",
            "y",
            "vx",
            "vy",
            "angle",
            "angvel",
            "fuel",
            "platform_x",
            "platform_y",
            "distance",
            "dx",
            "dy",
            "speed",
            "landed",
            "crashed",
        ]
        .map(String::from)
        .to_vec()
    }
}
