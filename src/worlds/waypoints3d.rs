//! `waypoints3d` (after Domitran and Bagić Babac, “The Use of Deep Reinforcement Learning for Flying a Drone”): fly from target to target. A target sphere is drawn at
//! random in the arena; flying into it is a pickup, which pays a constant and draws the next
//! target. The vehicle — the quadrotor of [`super::quad3d`] or the [`Tailsitter`](super::vehicles::tailsitter::Tailsitter) — is chosen by
//! `waypoints3d.vehicle`; both share this world, its reward and its observation.
//!
//! ## Episode
//! Start at rest in the air, level (the tailsitter nose up), at `start` ± `start_jitter`.
//! Touching the ground ends the episode as `crashed`, leaving the bounds as `out_of_bounds`; both
//! pay the paper's one-off penalty. At `duration_s` the episode is truncated: `reached` when it
//! picked up at least `success_targets` targets (that is also its success flag), else `timeout`.
//! Each episode's targets come from its own generator seeded by the reset seed, so the same seed
//! gives the same flight.
//!
//! ## Observation (22 + rotors values)
//! target − position (3), rotation matrix body→world row by row (9), world velocity (3), body
//! angular velocity (3), the previous action (4), then each rotor's speed in command units,
//! (rpm/hover_rpm − 1)/motor_range — with rate-limited rotors the speed lags the command, so the
//! policy needs to see it.
//!
//! ## Reward (terms `distance`, `spin`, `pickup`, `crash`; see [`Waypoints3dReward`])
//! k_d·(e^(−a_d·d²) − c_d) + k_w·(e^(−a_w·|ω|) − c_w) per step, `pickup` per target,
//! (−c/maxStep)·(maxStep − steps flown) once on a crash.
//!
//! [`Waypoints3dReward`]: crate::config::Waypoints3dReward

use super::quad3d::{base_observation_names, write_goal_relative, HEAD_DIM, ROTOR_NAMES};
use super::registry::steps_of;
use super::vehicles::airframe::{make_airframe, Airframe};
use super::vehicles::domain::{Disturbance, EpisodeDomain};
use super::vehicles::scene::{ground_scene, in_contact};
use super::view::numbered;
use super::{
    clamp_action, ActionSpace, Outcome, ReplayView, Step, StepEnd, TrajectoryPlot, ViewSample,
    World, WorldKind,
};
use crate::config::{Config, RandomizeConfig, VehicleName, Waypoints3dConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde_json::{json, Value};

/// Names of the reward terms, in [`Info::terms`](crate::worlds::Info::terms) order.
pub const REWARD_TERMS: &[&str] = &["distance", "spin", "pickup", "crash"];

/// Observation values before the rotor speeds, with the default history of one action.
pub const BASE_OBS_DIM: usize = 22;

/// The rapier scene of one episode: the ground (top at z = 0) and the vehicle.
struct Scene {
    physics: PhysicsWorld,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    ground: ColliderHandle,
}

impl Scene {
    fn new(airframe: &dyn Airframe, position: Vector) -> Scene {
        let (body, collider) = airframe.build(position);
        let (physics, body, collider, ground) =
            ground_scene(airframe.gravity(), airframe.physics_hz(), body, collider);
        Scene {
            physics,
            body,
            collider,
            ground,
        }
    }

    fn touching_ground(&self) -> bool {
        in_contact(&self.physics, self.collider, self.ground)
    }
}

/// The `waypoints3d` world.
pub struct Waypoints3d {
    cfg: Waypoints3dConfig,
    airframe: Box<dyn Airframe>,
    scene: Scene,
    rng: ChaCha8Rng,
    target: Vector,
    picked: u32,
    steps: u32,
    max_steps: u32,
    /// The last `action_history` actions, newest first, flattened.
    history: Vec<f32>,
    domain: EpisodeDomain,
    disturbance: Option<Disturbance>,
}

impl Waypoints3d {
    /// A world flown by the vehicle `config` names, reset from seed 0.
    pub fn new(config: &Config) -> Waypoints3d {
        let mut w = Waypoints3d::with_airframe(config.waypoints3d.clone(), make_airframe(config));
        if config.randomize.enabled() {
            w.domain = EpisodeDomain::new(config.randomize.clone());
            let mut obs = vec![0.0; w.obs_dim()];
            w.reset(0, &mut obs);
        }
        w
    }

    /// A world flown by `airframe`, reset from seed 0.
    pub fn with_airframe(cfg: Waypoints3dConfig, airframe: Box<dyn Airframe>) -> Waypoints3d {
        let start = Vector::from_array(cfg.start);
        let cfg_history = cfg.action_history;
        let scene = Scene::new(airframe.as_ref(), start);
        let max_steps = (cfg.duration_s * airframe.control_hz() as f32)
            .round()
            .max(1.0) as u32;
        let mut w = Waypoints3d {
            cfg,
            airframe,
            scene,
            rng: ChaCha8Rng::seed_from_u64(0),
            target: Vector::ZERO,
            picked: 0,
            steps: 0,
            max_steps,
            history: vec![0.0; 4 * cfg_history],
            domain: EpisodeDomain::new(RandomizeConfig::default()),
            disturbance: None,
        };
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset(0, &mut obs);
        w
    }

    /// The vehicle.
    pub fn airframe(&self) -> &dyn Airframe {
        self.airframe.as_ref()
    }

    /// The current target, m.
    pub fn target(&self) -> Vector {
        self.target
    }

    /// Targets picked up so far this episode.
    pub fn picked(&self) -> u32 {
        self.picked
    }

    /// Episode length in control steps.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// The vehicle's position, m.
    pub fn position(&self) -> Vector {
        self.scene.physics.bodies[self.scene.body].translation()
    }

    /// The vehicle's orientation, body → world.
    pub fn rotation(&self) -> Rotation {
        *self.scene.physics.bodies[self.scene.body].rotation()
    }

    /// The vehicle's body (for tests: set velocities, read state).
    pub fn body_mut(&mut self) -> &mut RigidBody {
        &mut self.scene.physics.bodies[self.scene.body]
    }

    /// Starts an episode at rest at `position` with target generator `seed`, and places the
    /// target at `target` (for tests and demos).
    /// The episode flies the current perturbation (nominal unless [`World::reset`] drew one).
    pub fn reset_to(&mut self, position: Vector, target: Vector, seed: u64, obs: &mut [f32]) {
        self.airframe.perturb(self.domain.perturbation().airframe);
        self.airframe.reset();
        self.scene = Scene::new(self.airframe.as_ref(), position);
        let weight = self.airframe.nominal_weight();
        self.disturbance = self.domain.disturbance(weight);
        self.domain.restart();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.picked = 0;
        self.steps = 0;
        self.history.fill(0.0);
        self.target = target;
        self.write_obs(obs);
    }

    /// A target uniform in the target box, at least `min_target_distance` from `from` (the
    /// last of 100 draws when none is far enough).
    fn draw_target(&mut self, from: Vector) -> Vector {
        let (lo, hi) = (self.cfg.target_min, self.cfg.target_max);
        let mut p = Vector::ZERO;
        for _ in 0..100 {
            let mut c = [0.0f32; 3];
            for (i, ci) in c.iter_mut().enumerate() {
                *ci = if hi[i] > lo[i] {
                    self.rng.random_range(lo[i]..=hi[i])
                } else {
                    lo[i]
                };
            }
            p = Vector::from_array(c);
            if (p - from).length() >= self.cfg.min_target_distance {
                break;
            }
        }
        p
    }

    fn write_obs(&mut self, obs: &mut [f32]) {
        let b = &self.scene.physics.bodies[self.scene.body];
        let r = *b.rotation();
        let head = [
            self.target - b.translation(),
            b.linvel(),
            r.inverse() * b.angvel(),
        ];
        let speeds_at = write_goal_relative(obs, head, r, &self.history, &mut self.domain.noise);
        self.airframe.rotor_speeds(&mut obs[speeds_at..]);
    }
}

impl World for Waypoints3d {
    fn position(&self) -> Option<[f32; 3]> {
        Some(Waypoints3d::position(self).to_array())
    }

    fn target(&self) -> Option<[f32; 3]> {
        Some(Waypoints3d::target(self).to_array())
    }

    fn set_randomize_strength(&mut self, strength: f32) {
        self.domain.set_strength(strength);
    }

    fn obs_dim(&self) -> usize {
        HEAD_DIM + self.history.len() + self.airframe.rotor_count()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::unit_box(4)
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        REWARD_TERMS
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.domain.draw(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let j = self.cfg.start_jitter;
        let mut start = self.cfg.start;
        if j > 0.0 {
            for s in start.iter_mut() {
                *s += rng.random_range(-j..=j);
            }
        }
        let start = Vector::from_array(start);
        self.reset_to(start, Vector::ZERO, rng.random(), obs);
        self.target = self.draw_target(start);
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let a: [f32; 4] = std::array::from_fn(|i| clamp_action(action.get(i).copied()));
        self.airframe.command(&self.domain.delay.pass(a));
        let dt = self.scene.physics.integration_parameters.dt;
        let substeps = (self.airframe.physics_hz() / self.airframe.control_hz()).max(1);
        let mut grounded = false;
        for _ in 0..substeps {
            let body = &mut self.scene.physics.bodies[self.scene.body];
            self.airframe.apply(body, dt);
            if let Some(d) = self.disturbance.as_mut() {
                body.add_force(d.force(dt), false);
            }
            self.scene.physics.step();
            if self.scene.touching_ground() {
                grounded = true;
                break;
            }
        }
        self.history.rotate_right(4);
        self.history[..4].copy_from_slice(&a);
        self.steps += 1;

        let mut terms = [0.0f32; 4];
        let p = self.position();
        if (self.target - p).length() <= self.cfg.target_radius {
            self.picked += 1;
            terms[2] = self.cfg.reward.pickup;
            self.target = self.draw_target(p);
        }
        let r = &self.cfg.reward;
        let b = &self.scene.physics.bodies[self.scene.body];
        let d2 = (self.target - p).length_squared();
        terms[0] = r.distance_k * ((-r.distance_a * d2).exp() - r.distance_c);
        terms[1] = r.spin_k * ((-r.spin_a * b.angvel().length()).exp() - r.spin_c);
        let out = p.cmplt(Vector::from_array(self.cfg.bounds_min)).any()
            || p.cmpgt(Vector::from_array(self.cfg.bounds_max)).any();
        let terminal = if grounded {
            Some(Outcome::Crashed)
        } else if out {
            Some(Outcome::OutOfBounds)
        } else {
            None
        };
        let enough = self.picked >= self.cfg.success_targets;
        let end = StepEnd::judge(terminal, self.steps, self.max_steps, || {
            if enough {
                Outcome::Reached
            } else {
                Outcome::Timeout
            }
        });
        if end.terminated {
            let max = self.max_steps as f32;
            terms[3] = -r.crash / max * (max - self.steps.min(self.max_steps) as f32);
        }
        let mut info = end.info(end.ended() && enough, self.picked);
        info.distance = Some((self.target - p).length());
        info.terms[..4].copy_from_slice(&terms);
        self.write_obs(obs);
        end.step(info)
    }
}

/// The registry entry of `waypoints3d`.
pub const KIND: WorldKind = WorldKind {
    make: |c| Box::new(Waypoints3d::new(c)),
    group: None,
    footprint_kb: 36.0,
    episode_steps: |c| {
        let hz = match c.waypoints3d.vehicle {
            VehicleName::Quadrotor => c.quad3d.control_hz,
            VehicleName::Tailsitter => c.tailsitter.control_hz,
        };
        (
            "waypoints3d.duration_s",
            steps_of(c.waypoints3d.duration_s, hz),
        )
    },
    trajectories: Some(|c| TrajectoryPlot {
        label: format!("waypoints3d ({})", c.waypoints3d.vehicle.as_str()),
        obstacles: Vec::new(),
        goal: None,
        moving_targets: true,
    }),
};

impl ReplayView for Waypoints3d {
    fn control_dt(&self) -> f32 {
        1.0 / self.airframe.control_hz() as f32
    }

    fn sample(&self, action: &[f32]) -> ViewSample {
        let a = |i: usize| clamp_action(action.get(i).copied());
        let r = self.rotation();
        let up = (r * Vector::Z).z.clamp(-1.0, 1.0);
        let speed = self.scene.physics.bodies[self.scene.body].linvel().length();
        ViewSample {
            pos: Waypoints3d::position(self).to_array(),
            quat: r.to_array(),
            speed,
            tilt_deg: up.acos().to_degrees(),
            act: [a(0), a(1), a(2), a(3)],
            target: Some(Waypoints3d::target(self).to_array()),
            ..ViewSample::default()
        }
    }

    fn episode_geometry(&self) -> Value {
        json!({})
    }

    fn scene(&self, config: &Config) -> Value {
        let c = &config.waypoints3d;
        let mut scene = json!({
            "dim": 3,
            "bounds_min": c.bounds_min, "bounds_max": c.bounds_max,
            "target_min": c.target_min, "target_max": c.target_max,
            "target_radius": c.target_radius,
            "obstacles": [],
            "range": [-1.0, 1.0],
        });
        let extra = match config.waypoints3d.vehicle {
            VehicleName::Quadrotor => json!({
                "vehicle": "quadrotor", "arm": config.quad3d.arm, "draw_scale": 5.0,
                "actuators": ROTOR_NAMES,
            }),
            VehicleName::Tailsitter => {
                let t = &config.tailsitter;
                json!({
                    "vehicle": "tailsitter", "draw_scale": 2.0,
                    "body_half": t.body_half, "rotor_offset": t.rotor_offset,
                    "elevon_offset": t.elevon_offset, "elevon_arm": t.elevon_arm,
                    "actuators": ["left rotor", "right rotor", "left elevon",
                                  "right elevon"],
                })
            }
        };
        if let (Value::Object(s), Value::Object(e)) = (&mut scene, extra) {
            s.extend(e);
        }
        scene
    }

    fn action_map(&self) -> Option<Value> {
        Some(self.airframe.action_map())
    }

    fn observation_names(&self) -> Vec<String> {
        let mut names = base_observation_names(self.cfg.action_history);
        names.extend(numbered("rotor_speed", self.airframe.rotor_count()));
        names
    }
}
