//! The 3D quadrotor worlds: a Crazyflie-class vehicle in rapier3d, its sensors, the reward of
//! “Autonomous Drone Takeoff and Navigation Using Reinforcement Learning”, and the tasks `hover3d` ([`hover`]), `navigate3d` ([`navigate`]) and
//! `mission3d` ([`mission`]).
//!
//! ## Vehicle
//! Body frame x forward, y left, z up (FLU); world z up, gravity −z. X layout, rotors on the
//! diagonals at `arm` from the centre:
//!
//! | motor | position | spin (seen from above) | yaw reaction on the body |
//! | --- | --- | --- | --- |
//! | 0 | front-left  (+x, +y) | clockwise         | +z (counter-clockwise) |
//! | 1 | front-right (+x, −y) | counter-clockwise | −z |
//! | 2 | back-right  (−x, −y) | clockwise         | +z |
//! | 3 | back-left   (−x, +y) | counter-clockwise | −z |
//!
//! Each rotor pushes kf·ω² along the body's z axis at its position (so differential thrust rolls
//! and pitches the body through rapier), and twists the body by km·ω² about z as in the table.
//! Hence: more thrust on the left pair (0, 3) rolls positive about +x (left side up); more on the
//! back pair (2, 3) pitches positive about +y (nose down); more on the clockwise pair (0, 2) yaws
//! positive about +z (counter-clockwise seen from above).
//!
//! A command a ∈ [−1, 1] maps to `rpm = hover_rpm·(1 + motor_range·a)` clamped to [0, max_rpm]
//! (default range 0.1: thrust 0.81–1.21 × weight); hover_rpm = √(m·g / 4kf) ≈ 14,468 RPM and
//! max_rpm = hover_rpm·√(thrust-to-weight) ≈ 21,703 RPM. With `motor_tau` > 0 each rotor follows
//! its command with a first-order lag, updated every physics step; `drag` adds a linear body-frame
//! drag force. Physics runs at `physics_hz` with forces recomputed every physics step; the policy
//! acts at `control_hz`.
//!
//! ## Observation
//! Goal-relative, so one policy serves any target: target − position (3), the rotation matrix
//! body→world row by row (9), world linear velocity (3), body angular velocity (3), the previous
//! action (4), then for obstacle tasks [`NUM_RAYS`] range readings (distance / `ray_range`,
//! 1 = nothing within range) along fixed world directions ([`ray_directions`]) cast through
//! rapier's query pipeline against everything but the drone (obstacles and ground), then for
//! tasks with several waypoints the number of waypoints left after the current one.
//!
//! ## Episode
//! Touching an obstacle ends the episode as `collided`, leaving the bounds as `out_of_bounds`,
//! tilting beyond `max_tilt_deg` as `crashed`; the ground is a solid surface, not a failure. At
//! the time limit the episode is truncated: `reached` (a success) when the drone has been within
//! `success_radius` of the final target for the last `success_hold_s`, else `timeout`.

pub mod hover;
pub mod mission;
pub mod navigate;

pub use hover::hover3d;
pub use mission::mission3d;
pub use navigate::navigate3d;

use super::registry::steps_of;
use super::vehicles::domain::{Disturbance, EpisodeDomain, Perturbation, SensorNoise};
use super::vehicles::quadrotor::{QuadState, Quadrotor};
use super::vehicles::scene::{ground_scene, in_contact};
use super::view::numbered;
use super::{
    ActionSpace, Outcome, ReplayView, Step, StepEnd, TrajectoryPlot, ViewSample, World, WorldKind,
};
use crate::config::{Config, EnvName, Obstacle, Quad3dConfig, RandomizeConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde_json::{json, Value};

/// Values per observation without range readings, with the default history of one action.
pub const BASE_OBS_DIM: usize = 22;
/// Values of the goal-relative head before the action history: goal error (3), rotation
/// matrix (9), velocity (3), body angular velocity (3).
pub const HEAD_DIM: usize = 18;
/// Range-finder rays of obstacle tasks.
pub const NUM_RAYS: usize = 10;
/// Names of the reward terms, in [`Info::terms`](crate::worlds::Info::terms) order.
pub const REWARD_TERMS: &[&str] = &[
    "position",
    "altitude",
    "smoothness",
    "clearance",
    "control",
    "precision",
    "stage",
];

/// Unit directions of the range-finder rays, world frame: eight horizontal every 45° starting
/// at +x, then straight up and straight down.
pub fn ray_directions() -> [Vector; NUM_RAYS] {
    let mut d = [Vector::ZERO; NUM_RAYS];
    for (i, di) in d.iter_mut().take(8).enumerate() {
        let a = i as f32 * std::f32::consts::FRAC_PI_4;
        *di = Vector::new(a.cos(), a.sin(), 0.0);
    }
    d[8] = Vector::Z;
    d[9] = -Vector::Z;
    d
}

/// One rapier scene: ground, static obstacles and the quadrotor. Rebuilt on every reset so that
/// the same seed gives the same trajectory bit for bit.
pub struct QuadSim {
    /// The rapier world.
    pub physics: PhysicsWorld,
    /// The vehicle model.
    pub vehicle: Quadrotor,
    /// The drone's body.
    pub drone: RigidBodyHandle,
    /// The drone's collider.
    pub drone_collider: ColliderHandle,
    /// The ground (top surface at z = 0).
    pub ground: ColliderHandle,
    /// The static obstacles, in config order.
    pub obstacles: Vec<ColliderHandle>,
    /// The wind of the episode, if any.
    pub disturbance: Option<Disturbance>,
}

/// A collider for an obstacle description.
pub fn obstacle_collider(o: &Obstacle) -> Collider {
    let upright = Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0);
    let c = o.centre();
    let at = Vector::new(c[0], c[1], c[2]);
    match *o {
        Obstacle::Box {
            half_extents: h, ..
        } => ColliderBuilder::cuboid(h[0], h[1], h[2]),
        Obstacle::Sphere { radius, .. } => ColliderBuilder::ball(radius),
        Obstacle::Cylinder {
            radius,
            half_height,
            ..
        } => ColliderBuilder::cylinder(half_height, radius).rotation(upright),
        Obstacle::Capsule {
            radius,
            half_height,
            ..
        } => ColliderBuilder::capsule_z(half_height, radius),
    }
    .translation(at)
    .friction(0.5)
    .build()
}

impl QuadSim {
    /// A fresh scene with the drone at rest at `position`, orientation `rotation`.
    pub fn new(
        cfg: &Quad3dConfig,
        obstacles: &[Obstacle],
        position: Vector,
        rotation: Rotation,
    ) -> QuadSim {
        QuadSim::perturbed(
            cfg,
            obstacles,
            position,
            rotation,
            &Perturbation::NOMINAL,
            0,
        )
    }

    /// As [`QuadSim::new`], flying the airframe and wind of `perturbation` (drawn for the
    /// episode reset from `seed`, which also seeds the gusts).
    pub fn perturbed(
        cfg: &Quad3dConfig,
        obstacles: &[Obstacle],
        position: Vector,
        rotation: Rotation,
        perturbation: &Perturbation,
        seed: u64,
    ) -> QuadSim {
        let vehicle = Quadrotor::perturbed(cfg.clone(), perturbation.airframe);
        let disturbance = Disturbance::new(perturbation, cfg.mass * cfg.gravity, seed);
        let (body, collider) = vehicle.build(position, rotation);
        let (mut physics, drone, drone_collider, ground) =
            ground_scene(cfg.gravity, cfg.physics_hz, body, collider);
        let obstacles = obstacles
            .iter()
            .map(|o| physics.insert_collider(obstacle_collider(o), None))
            .collect();
        // One collision pass so the query pipeline knows the colliders before the first step.
        physics.detect_collisions(&(), &());
        QuadSim {
            physics,
            vehicle,
            drone,
            drone_collider,
            ground,
            obstacles,
            disturbance,
        }
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> u32 {
        let c = self.vehicle.config();
        c.physics_hz / c.control_hz
    }

    /// The drone's state.
    pub fn state(&self) -> QuadState {
        let b = &self.physics.bodies[self.drone];
        QuadState {
            position: b.translation(),
            rotation: *b.rotation(),
            velocity: b.linvel(),
            angvel_world: b.angvel(),
        }
    }

    /// Sets the drone's velocities (for tests).
    pub fn set_velocity(&mut self, linvel: Vector, angvel_world: Vector) {
        let b = &mut self.physics.bodies[self.drone];
        b.set_linvel(linvel, true);
        b.set_angvel(angvel_world, true);
    }

    /// Advances one control step holding the rotor commands `rpm_cmd`; stops early (returning
    /// true) at the first physics step that leaves the drone touching an obstacle.
    pub fn step_rpm(&mut self, rpm_cmd: [f32; 4]) -> bool {
        let dt = self.physics.integration_parameters.dt;
        let rpm_cmd = self.vehicle.limit_commands(rpm_cmd);
        for _ in 0..self.substeps() {
            let body = &mut self.physics.bodies[self.drone];
            self.vehicle.apply(body, rpm_cmd, dt);
            if let Some(d) = self.disturbance.as_mut() {
                body.add_force(d.force(dt), false);
            }
            self.physics.step();
            if self.touching_obstacle() {
                return true;
            }
        }
        false
    }

    /// Advances one control step with motor commands in [−1, 1]; true on an obstacle contact.
    pub fn step_commands(&mut self, action: &[f32]) -> bool {
        let mut cmd = [0.0; 4];
        for (c, &a) in cmd.iter_mut().zip(action) {
            *c = self.vehicle.command_to_rpm(a);
        }
        self.step_rpm(cmd)
    }

    /// Whether the drone's collider has an active contact with any obstacle.
    pub fn touching_obstacle(&self) -> bool {
        self.obstacles
            .iter()
            .any(|&o| in_contact(&self.physics, self.drone_collider, o))
    }

    /// Whether the drone touches the ground.
    pub fn touching_ground(&self) -> bool {
        in_contact(&self.physics, self.drone_collider, self.ground)
    }

    /// Distance from `origin` along unit `dir` to the first collider other than the drone, up to
    /// `max` (returns `max` when nothing is hit).
    pub fn cast_ray(&self, origin: Vector, dir: Vector, max: f32) -> f32 {
        let filter = QueryFilter::default().exclude_rigid_body(self.drone);
        self.physics
            .cast_ray(&Ray::new(origin, dir), max, true, filter)
            .map_or(max, |(_, toi)| toi.min(max))
    }

    /// Distance from the drone's centre to the nearest obstacle surface (0 inside one, +∞ when
    /// there are none).
    pub fn nearest_obstacle(&self) -> f32 {
        self.distance_to_obstacles(self.state().position)
    }

    /// Distance from `point` to the nearest obstacle surface (+∞ without obstacles).
    pub fn distance_to_obstacles(&self, point: Vector) -> f32 {
        self.obstacles
            .iter()
            .map(|&h| {
                let c = &self.physics.colliders[h];
                c.shape().distance_to_point(c.position(), point, true)
            })
            .fold(f32::INFINITY, f32::min)
    }
}

/// How a task draws its start and its goals.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    /// The world's name.
    pub name: &'static str,
    /// Goals in order; the episode is judged on the last.
    pub goals: Vec<Vector>,
    /// Distance at which the goal moves on to the next one, m.
    pub switch_radius: f32,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Episode length in control steps.
    pub max_steps: u32,
    /// Lower corner of the bounds.
    pub bounds_min: Vector,
    /// Upper corner of the bounds.
    pub bounds_max: Vector,
    /// Whether observations carry range readings.
    pub rays: bool,
    /// Where episodes start.
    pub spawn: Spawn,
}

/// Start distributions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Spawn {
    /// At rest on the ground, x and y uniform in ±`half` m; redrawn while an obstacle is within
    /// `clear` m of the spawn or of the point 0.5 m above it. With probability `air_fraction`
    /// (a training curriculum) the start is instead in the air at rest, z ∈ [0.25, 2] m.
    Ground {
        /// Half-width of the square, m.
        half: f32,
        /// Required clearance, m.
        clear: f32,
        /// Probability of an air start.
        air_fraction: f32,
    },
    /// In the air at rest at `at`, each coordinate jittered uniformly by ±`jitter` m.
    Air {
        /// Nominal start.
        at: Vector,
        /// Jitter, m.
        jitter: f32,
    },
}

/// A quadrotor world: the vehicle in a [`QuadSim`], driven by a [`TaskSpec`].
pub struct Quad3d {
    cfg: Quad3dConfig,
    domain: EpisodeDomain,
    task: TaskSpec,
    sim: QuadSim,
    goal_index: usize,
    /// The last `action_history` actions, newest first, flattened.
    history: Vec<f32>,
    steps: u32,
    within: u32,
    hold_steps: u32,
}

impl Quad3d {
    /// A world for `task`, reset from seed 0.
    pub fn new(cfg: Quad3dConfig, task: TaskSpec) -> Quad3d {
        let sim = QuadSim::new(
            &cfg,
            &task.obstacles,
            Vector::new(0.0, 0.0, 1.0),
            Rotation::IDENTITY,
        );
        let hold_steps = (cfg.success_hold_s * cfg.control_hz as f32).round() as u32;
        let history = vec![0.0; 4 * cfg.action_history];
        let mut w = Quad3d {
            cfg,
            domain: EpisodeDomain::new(RandomizeConfig::default()),
            task,
            sim,
            goal_index: 0,
            history,
            steps: 0,
            within: 0,
            hold_steps,
        };
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset(0, &mut obs);
        w
    }

    /// The world with episodes drawn under `randomize` (the `[randomize]` section), reset
    /// from seed 0.
    pub fn randomized(mut self, randomize: RandomizeConfig) -> Quad3d {
        self.domain = EpisodeDomain::new(randomize);
        let mut obs = vec![0.0; self.obs_dim()];
        self.reset(0, &mut obs);
        self
    }

    /// What the current episode perturbs.
    pub fn perturbation(&self) -> &Perturbation {
        self.domain.perturbation()
    }

    /// The task.
    pub fn task(&self) -> &TaskSpec {
        &self.task
    }

    /// The simulation (for tests and plots).
    pub fn sim(&self) -> &QuadSim {
        &self.sim
    }

    /// The simulation, mutably (for tests).
    pub fn sim_mut(&mut self) -> &mut QuadSim {
        &mut self.sim
    }

    /// The current goal.
    pub fn goal(&self) -> Vector {
        self.task.goals[self.goal_index]
    }

    /// Height of the drone's centre when it rests on the ground.
    pub fn rest_height(&self) -> f32 {
        self.cfg.body_half[2] + 1e-3
    }

    /// Starts an episode with the drone at rest at `position`, level (for tests and demos).
    /// The episode flies the current perturbation (nominal unless [`World::reset`] drew one).
    pub fn reset_to(&mut self, position: Vector, obs: &mut [f32]) {
        self.sim = QuadSim::perturbed(
            &self.cfg,
            &self.task.obstacles,
            position,
            Rotation::IDENTITY,
            self.domain.perturbation(),
            self.domain.seed(),
        );
        self.domain.restart();
        self.goal_index = 0;
        self.history.fill(0.0);
        self.steps = 0;
        self.within = 0;
        self.advance_goal();
        self.write_obs(obs);
    }

    /// Draws a start from the task's spawn distribution.
    pub fn draw_spawn(&self, rng: &mut ChaCha8Rng) -> Vector {
        use rand::Rng;
        match self.task.spawn {
            Spawn::Air { at, jitter } => {
                let mut j = || {
                    if jitter > 0.0 {
                        rng.random_range(-jitter..=jitter)
                    } else {
                        0.0
                    }
                };
                at + Vector::new(j(), j(), j())
            }
            Spawn::Ground {
                half,
                clear,
                air_fraction,
            } => {
                let air = air_fraction > 0.0 && rng.random::<f32>() < air_fraction;
                for _ in 0..1000 {
                    let x = if half > 0.0 {
                        rng.random_range(-half..=half)
                    } else {
                        0.0
                    };
                    let y = if half > 0.0 {
                        rng.random_range(-half..=half)
                    } else {
                        0.0
                    };
                    let z = if air {
                        rng.random_range(0.25..=2.0)
                    } else {
                        self.rest_height()
                    };
                    let p = Vector::new(x, y, z);
                    let ok = self.sim.distance_to_obstacles(p) >= clear
                        && self
                            .sim
                            .distance_to_obstacles(p + Vector::new(0.0, 0.0, 0.5))
                            >= clear;
                    if ok {
                        return p;
                    }
                }
                Vector::new(0.0, 0.0, self.rest_height())
            }
        }
    }

    fn advance_goal(&mut self) {
        let p = self.sim.state().position;
        while self.goal_index + 1 < self.task.goals.len()
            && (self.goal() - p).length() <= self.task.switch_radius
        {
            self.goal_index += 1;
        }
    }

    fn write_obs(&mut self, obs: &mut [f32]) {
        let s = self.sim.state();
        let e = self.goal() - s.position;
        let head = [e, s.velocity, s.angvel_body()];
        let rays_at =
            write_goal_relative(obs, head, s.rotation, &self.history, &mut self.domain.noise);
        if self.task.rays {
            let range = self.cfg.ray_range;
            for (o, d) in obs[rays_at..rays_at + NUM_RAYS]
                .iter_mut()
                .zip(ray_directions())
            {
                *o = self.sim.cast_ray(s.position, d, range) / range;
            }
        }
        if self.task.goals.len() > 1 {
            obs[obs.len() - 1] = (self.task.goals.len() - 1 - self.goal_index) as f32;
        }
    }

    /// The reward terms of the current state, in [`REWARD_TERMS`] order, weighted.
    fn reward_terms(&self, terms: &mut [f32]) {
        let r = &self.cfg.reward;
        let s = self.sim.state();
        let e = self.goal() - s.position;
        let e2 = e.length_squared();
        let (roll, pitch, _) = s.euler();
        let lim = r.control_tilt_deg.to_radians();
        terms[0] = r.position * (-e2).exp();
        terms[1] = r.altitude * (-(e.z * e.z)).exp();
        terms[2] = r.smoothness * (-s.velocity.length_squared()).exp();
        terms[3] = r.clearance * (self.sim.nearest_obstacle() >= r.clearance_distance) as u8 as f32;
        terms[4] = r.control * (roll.abs() <= lim && pitch.abs() <= lim) as u8 as f32;
        terms[5] = r.precision * (-e2 / (r.precision_scale * r.precision_scale)).exp();
        terms[6] = r.stage * self.goal_index as f32;
    }
}

impl World for Quad3d {
    fn position(&self) -> Option<[f32; 3]> {
        Some(self.sim.state().position.to_array())
    }

    fn obs_dim(&self) -> usize {
        HEAD_DIM
            + self.history.len()
            + if self.task.rays { NUM_RAYS } else { 0 }
            + (self.task.goals.len() > 1) as usize
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::unit_box(4)
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        REWARD_TERMS
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = self.draw_spawn(&mut rng);
        self.domain.draw(seed);
        self.reset_to(p, obs);
    }

    fn set_randomize_strength(&mut self, strength: f32) {
        self.domain.set_strength(strength);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let a: [f32; 4] = std::array::from_fn(|i| super::clamp_action(action.get(i).copied()));
        let collided = self.sim.step_commands(&self.domain.delay.pass(a));
        self.history.rotate_right(4);
        self.history[..4].copy_from_slice(&a);
        self.steps += 1;
        self.advance_goal();
        let s = self.sim.state();
        let p = s.position;
        let out = p.cmplt(self.task.bounds_min).any() || p.cmpgt(self.task.bounds_max).any();
        let terminal = if collided {
            Some(Outcome::Collided)
        } else if out {
            Some(Outcome::OutOfBounds)
        } else if s.tilt() > self.cfg.max_tilt_deg.to_radians() {
            Some(Outcome::Crashed)
        } else {
            None
        };
        let last = *self.task.goals.last().expect("a task has a goal");
        if self.goal_index + 1 == self.task.goals.len()
            && (last - p).length() <= self.cfg.success_radius
        {
            self.within += 1;
        } else {
            self.within = 0;
        }
        let held = self.within >= self.hold_steps;
        let end = StepEnd::judge(terminal, self.steps, self.task.max_steps, || {
            if held {
                Outcome::Reached
            } else {
                Outcome::Timeout
            }
        });
        let mut info = end.info(end.truncated && held, 0);
        info.distance = Some((last - p).length());
        self.reward_terms(&mut info.terms);
        self.write_obs(obs);
        end.step(info)
    }
}

/// Builds one quadrotor task's world.
type BuildTask = fn(&Quad3dConfig) -> Quad3d;

/// The quadrotor tasks by world name: the worlds this module builds.
const TASKS: [(EnvName, BuildTask); 3] = [
    (EnvName::Hover3d, hover3d),
    (EnvName::Navigate3d, navigate3d),
    (EnvName::Mission3d, mission3d),
];

impl Quad3d {
    /// The quadrotor task `config` names, or `None` for other worlds.
    pub fn from_config(config: &Config) -> Option<Quad3d> {
        TASKS
            .iter()
            .find(|(name, _)| *name == config.env.name)
            .map(|(_, build)| build(&config.quad3d).randomized(config.randomize.clone()))
    }

    /// The registry entry of the task `build` makes, whose episode length is `duration_s` of
    /// `quad3d.<key>` (`key` the task's section) and whose memory footprint is `footprint_kb`.
    pub(crate) const fn kind(
        make: fn(&Config) -> Box<dyn ReplayView>,
        footprint_kb: f64,
        episode_steps: fn(&Config) -> (&'static str, u64),
    ) -> WorldKind {
        WorldKind {
            make,
            footprint_kb,
            episode_steps,
            trajectories: Some(|c| {
                let w = Quad3d::from_config(c).expect("a quadrotor task");
                TrajectoryPlot {
                    label: c.env.name.as_str().to_string(),
                    obstacles: w.task.obstacles.clone(),
                    goal: Some(w.task.goals.last().expect("a task has a goal").to_array()),
                    moving_targets: false,
                }
            }),
        }
    }
}

/// Episode length of a quadrotor task lasting `duration_s` under `config`, in control steps.
pub(crate) fn task_steps(config: &Config, duration_s: f32) -> u64 {
    steps_of(duration_s, config.quad3d.control_hz)
}

/// Names of the four rotor commands, as replays label them.
pub const ROTOR_NAMES: [&str; 4] = [
    "rotor 0 (front left)",
    "rotor 1 (front right)",
    "rotor 2 (back right)",
    "rotor 3 (back left)",
];

/// Writes the goal-relative start of a 3D world's observation into `obs` (the fields
/// [`base_observation_names`] names): the goal error, the rotation matrix of `rotation` row by
/// row, the velocity and the body angular velocity (`[error, velocity, angvel_body]`), each read
/// through `noise`, then the action `history`. Returns where the world's own fields begin.
pub(crate) fn write_goal_relative(
    obs: &mut [f32],
    [e, v, w]: [Vector; 3],
    rotation: Rotation,
    history: &[f32],
    noise: &mut SensorNoise,
) -> usize {
    let (x, y, z) = (
        rotation * Vector::X,
        rotation * Vector::Y,
        rotation * Vector::Z,
    );
    let mut head = [
        e.x, e.y, e.z, x.x, y.x, z.x, x.y, y.y, z.y, x.z, y.z, z.z, v.x, v.y, v.z, w.x, w.y, w.z,
    ];
    noise.apply(&mut head);
    obs[..HEAD_DIM].copy_from_slice(&head);
    let end = HEAD_DIM + history.len();
    obs[HEAD_DIM..end].copy_from_slice(history);
    end
}

/// Names of the goal-relative head of a 3D world's observation (quadrotor tasks and
/// `waypoints3d`), followed by an action history of `history` actions of 4 values, newest first:
/// `goal_error_x|y|z` (target − position, world frame, m), `rotation_0` … `rotation_8` (the
/// body→world rotation matrix row by row), `velocity_x|y|z` (world frame, m/s),
/// `angular_velocity_body_x|y|z` (body frame, rad/s) and `action_t-K_I` (the action K control
/// steps ago, actuator I; K = 1 is the previous action).
pub(crate) fn base_observation_names(history: usize) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    names.extend(["x", "y", "z"].map(|a| format!("goal_error_{a}")));
    names.extend((0..9).map(|i| format!("rotation_{i}")));
    names.extend(["x", "y", "z"].map(|a| format!("velocity_{a}")));
    names.extend(["x", "y", "z"].map(|a| format!("angular_velocity_body_{a}")));
    for k in 1..=history {
        names.extend((0..4).map(|i| format!("action_t-{k}_{i}")));
    }
    names
}

impl ReplayView for Quad3d {
    fn control_dt(&self) -> f32 {
        1.0 / self.cfg.control_hz as f32
    }

    fn sample(&self, action: &[f32]) -> ViewSample {
        let a = |i: usize| super::clamp_action(action.get(i).copied());
        let s = self.sim.state();
        ViewSample {
            pos: s.position.to_array(),
            quat: s.rotation.to_array(),
            speed: s.velocity.length(),
            tilt_deg: s.tilt().to_degrees(),
            act: [a(0), a(1), a(2), a(3)],
            target: Some(self.goal().to_array()),
            ..ViewSample::default()
        }
    }

    fn episode_geometry(&self) -> Value {
        json!({
            "goals": self.task.goals.iter().map(|g| g.to_array()).collect::<Vec<_>>()
        })
    }

    fn scene(&self, config: &Config) -> Value {
        let t = &self.task;
        json!({
            "dim": 3, "vehicle": "quadrotor",
            "arm": config.quad3d.arm, "draw_scale": 5.0,
            "bounds_min": t.bounds_min.to_array(), "bounds_max": t.bounds_max.to_array(),
            "obstacles": t.obstacles,
            "goal_radius": config.quad3d.success_radius,
            "actuators": ROTOR_NAMES,
            "range": [-1.0, 1.0],
        })
    }

    fn action_map(&self) -> Option<Value> {
        Some(self.sim.vehicle.action_map_json())
    }

    fn observation_names(&self) -> Vec<String> {
        let mut names = base_observation_names(self.cfg.action_history);
        if self.task.rays {
            names.extend(numbered("range", NUM_RAYS));
        }
        if self.task.goals.len() > 1 {
            names.push("waypoints_left".to_string());
        }
        names
    }
}
