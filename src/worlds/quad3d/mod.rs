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
//! (default range 0.1: thrust 0.81–1.21 × weight; with `motor_expo` e > 0, a is first curved to
//! (1 − e)·a + e·a³); hover_rpm = √(m·g / 4kf) ≈ 14,468 RPM and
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

pub mod delivery;
pub mod hover;
pub mod layout;
pub mod mission;
pub mod navigate;
pub mod reference;
pub mod track;

pub use delivery::{delivery3d, delivery3d_task};
pub use hover::{hover3d, hover3d_task};
pub use mission::{mission3d, mission3d_task};
pub use navigate::{navigate3d, navigate3d_task};
pub use reference::Reference;
pub use track::{track3d, track3d_task};

use super::group::{replay_in_lock_step, Laps, StepTimes, WorldGroup};
use super::registry::steps_of;
use super::vehicles::domain::{Disturbance, EpisodeDomain, Perturbation, SensorNoise};
pub use super::vehicles::fleet::obstacle_collider;
use super::vehicles::fleet::Fleet;
use super::vehicles::quadrotor::{QuadState, Quadrotor};
use super::view::numbered;
use super::{
    ActionSpace, Outcome, ReplayView, Step, StepEnd, TouchdownStats, TrackingStats, TrajectoryPlot,
    ViewSample, World, WorldKind,
};
use crate::config::{
    Config, Delivery3dConfig, EnvName, Obstacle, Quad3dConfig, RandomizeConfig, Track3dConfig,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use serde_json::{json, Value};

/// Values per observation without range readings, with the default history of one action.
pub const BASE_OBS_DIM: usize = 22;
/// Values of the goal-relative head before the action history: goal error (3), rotation
/// matrix (9), velocity (3), body angular velocity (3).
pub const HEAD_DIM: usize = 18;
/// A delivered drone has left the pad once it is this far above resting on it, m.
pub const PAD_HOP: f32 = 0.02;
/// Range-finder rays of obstacle tasks with the default `quad3d.horizontal_rays` (8, plus up
/// and down).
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
    "action_rate",
    "angular_velocity",
    "landing",
    "progress",
    "overspeed",
];

/// Unit directions of the range-finder rays, world frame: `horizontal` rays evenly spread
/// starting at +x (the default 8: every 45°), then for each elevation of `tilted_deg`
/// `tilted_azimuths` rays tilted by it (degrees, up positive), evenly spread starting at +x (4:
/// towards +x, +y, −x and −y), then straight up and straight down.
pub fn ray_directions(
    horizontal: usize,
    tilted_deg: &[f32],
    tilted_azimuths: usize,
) -> Vec<Vector> {
    // `n` rays evenly spread from +x, at elevation (sin, cos).
    let ring = |n: usize, (sin_e, cos_e): (f32, f32)| {
        let step = std::f32::consts::TAU / n as f32;
        (0..n).map(move |k| {
            let a = k as f32 * step;
            Vector::new(cos_e * a.cos(), cos_e * a.sin(), sin_e)
        })
    };
    let tilted = tilted_deg
        .iter()
        .flat_map(|e| ring(tilted_azimuths, e.to_radians().sin_cos()));
    ring(horizontal, (0.0, 1.0))
        .chain(tilted)
        .chain([Vector::Z, -Vector::Z])
        .collect()
}

/// The azimuth offsets, as (cos, sin), of the `per_reading` rays that make up each of
/// `horizontal` readings: spread evenly across the reading's sector of 360°/`horizontal`,
/// centred on its direction (3 of the default 8 readings: −15°, 0° and +15°).
pub fn fan_offsets(horizontal: usize, per_reading: usize) -> Vec<(f32, f32)> {
    let sector = std::f32::consts::TAU / horizontal as f32;
    let step = sector / per_reading as f32;
    (0..per_reading)
        .map(|k| {
            let (sin, cos) = ((k as f32 - (per_reading - 1) as f32 / 2.0) * step).sin_cos();
            (cos, sin)
        })
        .collect()
}

/// One drone of a [`QuadSim`]: its vehicle model, its wind, and its state at the physics step
/// of an obstacle contact (the control step stops there for it).
struct Drone {
    vehicle: Quadrotor,
    disturbance: Option<Disturbance>,
    at_contact: Option<QuadState>,
    /// The rotor commands held over the current control step (after the rotors' limits).
    held: [f32; 4],
    /// While [`QuadSim::watch_ground`] is on: the state just before the physics step of the
    /// current control step in which a new ground contact began.
    before_ground: Option<QuadState>,
    /// While watching the ground: the state before the physics step being flown, when the drone
    /// was off the ground then.
    before_step: Option<QuadState>,
}

impl Drone {
    /// The drone of `cfg` flying the airframe and wind of `perturbation` (drawn for the episode
    /// from `seed`, which also seeds the gusts), and its body at rest at `position`, oriented
    /// `rotation`.
    fn new(
        cfg: &Quad3dConfig,
        position: Vector,
        rotation: Rotation,
        perturbation: &Perturbation,
        seed: u64,
    ) -> (Drone, (RigidBody, Collider)) {
        let vehicle = Quadrotor::perturbed(cfg.clone(), perturbation.airframe);
        let disturbance = Disturbance::new(perturbation, cfg.mass * cfg.gravity, seed);
        let body = vehicle.build(position, rotation);
        let drone = Drone {
            held: vehicle.rpm,
            vehicle,
            disturbance,
            at_contact: None,
            before_ground: None,
            before_step: None,
        };
        (drone, body)
    }
}

/// Quadrotors in one rapier scene (a [`Fleet`]): the ground, the static obstacles and one body
/// per drone. Each drone flies exactly as it would alone; a drone's episode restarts with a
/// fresh body ([`QuadSim::restart`]), so the same seed gives the same trajectory bit for bit.
/// The methods without an index act on drone 0 (the only one of a world flown alone).
pub struct QuadSim {
    fleet: Fleet,
    drones: Vec<Drone>,
    /// Whether each physics step records the state before a new ground contact (landings).
    watch_ground: bool,
}

impl QuadSim {
    /// A fresh scene with one drone at rest at `position`, orientation `rotation`.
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
        let (drone, body) = Drone::new(cfg, position, rotation, perturbation, seed);
        QuadSim {
            fleet: Fleet::new(cfg.gravity, cfg.physics_hz, obstacles, vec![body]),
            drones: vec![drone],
            watch_ground: false,
        }
    }

    /// A scene of `n` nominal drones at rest at `position`, level.
    pub fn with_drones(
        cfg: &Quad3dConfig,
        obstacles: &[Obstacle],
        n: usize,
        position: Vector,
    ) -> QuadSim {
        let (drones, bodies) = (0..n)
            .map(|_| Drone::new(cfg, position, Rotation::IDENTITY, &Perturbation::NOMINAL, 0))
            .unzip();
        QuadSim {
            fleet: Fleet::new(cfg.gravity, cfg.physics_hz, obstacles, bodies),
            drones,
            watch_ground: false,
        }
    }

    /// Restarts drone `i` with a fresh body at rest at `position`, orientation `rotation`,
    /// flying the airframe and wind of `perturbation` (gusts seeded by `seed`).
    pub fn restart(
        &mut self,
        i: usize,
        position: Vector,
        rotation: Rotation,
        perturbation: &Perturbation,
        seed: u64,
    ) {
        let cfg = self.drones[i].vehicle.config().clone();
        let (drone, (body, collider)) = Drone::new(&cfg, position, rotation, perturbation, seed);
        self.drones[i] = drone;
        self.fleet.replace(i, body, collider);
    }

    /// Number of drones.
    pub fn len(&self) -> usize {
        self.drones.len()
    }

    /// Whether the scene has no drones.
    pub fn is_empty(&self) -> bool {
        self.drones.is_empty()
    }

    /// Drone 0's vehicle model.
    pub fn vehicle(&self) -> &Quadrotor {
        &self.drones[0].vehicle
    }

    /// Drone `i`'s vehicle model.
    pub fn vehicle_of(&self, i: usize) -> &Quadrotor {
        &self.drones[i].vehicle
    }

    /// The shared rapier scene.
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// Physics steps per control step.
    pub fn substeps(&self) -> u32 {
        let c = self.vehicle().config();
        c.physics_hz / c.control_hz
    }

    /// Drone 0's state.
    pub fn state(&self) -> QuadState {
        self.state_of(0)
    }

    /// Drone `i`'s state (at its obstacle contact, when its last control step stopped there).
    pub fn state_of(&self, i: usize) -> QuadState {
        self.drones[i]
            .at_contact
            .unwrap_or_else(|| QuadState::of(self.fleet.body(i)))
    }

    /// Sets drone 0's velocities (for tests).
    pub fn set_velocity(&mut self, linvel: Vector, angvel_world: Vector) {
        self.set_velocity_of(0, linvel, angvel_world);
    }

    /// Sets drone `i`'s velocities (a flying start).
    pub fn set_velocity_of(&mut self, i: usize, linvel: Vector, angvel_world: Vector) {
        let b = self.fleet.body_mut(i);
        b.set_linvel(linvel, true);
        b.set_angvel(angvel_world, true);
    }

    /// Advances drone 0 (the only drone) one control step holding the rotor commands `rpm_cmd`;
    /// stops early (returning true) at the first physics step that leaves it touching an
    /// obstacle.
    pub fn step_rpm(&mut self, rpm_cmd: [f32; 4]) -> bool {
        assert_eq!(self.len(), 1, "step_rpm flies a scene of one drone");
        self.step_all(&[rpm_cmd]);
        self.collided(0)
    }

    /// Advances drone 0 (the only drone) one control step with motor commands in [−1, 1];
    /// true on an obstacle contact.
    pub fn step_commands(&mut self, action: &[f32]) -> bool {
        let mut cmd = [0.0; 4];
        for (c, &a) in cmd.iter_mut().zip(action) {
            *c = self.vehicle().command_to_rpm(a);
        }
        self.step_rpm(cmd)
    }

    /// Advances every drone one control step, drone `i` holding the rotor commands
    /// `rpm_cmds[i]`. A drone that touches an obstacle stops its control step at that physics
    /// step ([`QuadSim::collided`]; its state is the one there, its body, left to rapier, is
    /// replaced at its next restart).
    pub fn step_all(&mut self, rpm_cmds: &[[f32; 4]]) {
        self.step_all_timed(rpm_cmds, None);
    }

    /// Whether drone `i` touched an obstacle in the control step just flown.
    pub fn collided(&self, i: usize) -> bool {
        self.drones[i].at_contact.is_some()
    }

    /// Records, from now on, each drone's state just before a new ground contact
    /// ([`QuadSim::ground_contact`]): what a landing is judged on. Costs two contact look-ups
    /// per drone and physics step.
    pub fn watch_ground(&mut self) {
        self.watch_ground = true;
    }

    /// With [`QuadSim::watch_ground`]: drone `i`'s state just before the physics step in which
    /// it began touching the ground, when that happened in the control step just flown.
    pub fn ground_contact(&self, i: usize) -> Option<QuadState> {
        self.drones[i].before_ground
    }

    /// [`QuadSim::step_all`], charging its forces, physics and contact look-ups to `times`.
    pub fn step_all_timed(&mut self, rpm_cmds: &[[f32; 4]], mut times: Option<&mut StepTimes>) {
        let mut laps = Laps::start(times.is_some());
        let mut t = StepTimes::default();
        let dt = self.fleet.dt();
        for (d, &cmd) in self.drones.iter_mut().zip(rpm_cmds) {
            d.at_contact = None;
            d.before_ground = None;
            d.held = d.vehicle.limit_commands(cmd);
        }
        let mut flying = self.drones.len();
        for _ in 0..self.substeps() {
            if self.watch_ground {
                for (i, d) in self.drones.iter_mut().enumerate() {
                    d.before_step =
                        (!self.fleet.touching_ground(i)).then(|| QuadState::of(self.fleet.body(i)));
                }
            }
            for (i, d) in self.drones.iter_mut().enumerate() {
                if d.at_contact.is_some() {
                    continue;
                }
                let body = self.fleet.body_mut(i);
                d.vehicle.apply(body, d.held, dt);
                if let Some(w) = d.disturbance.as_mut() {
                    body.add_force(w.force(dt), false);
                }
            }
            laps.lap(&mut t.forces);
            self.fleet.step();
            laps.lap(&mut t.physics);
            if self.watch_ground {
                for (i, d) in self.drones.iter_mut().enumerate() {
                    if d.before_ground.is_none() && self.fleet.touching_ground(i) {
                        d.before_ground = d.before_step;
                    }
                }
            }
            for (i, d) in self.drones.iter_mut().enumerate() {
                if d.at_contact.is_none() && self.fleet.touching_obstacle(i) {
                    d.at_contact = Some(QuadState::of(self.fleet.body(i)));
                    flying -= 1;
                }
            }
            laps.lap(&mut t.contacts);
            if flying == 0 {
                break;
            }
        }
        if let Some(times) = times.as_mut() {
            times.add(&t);
        }
    }

    /// Whether drone 0's collider has an active contact with any obstacle.
    pub fn touching_obstacle(&self) -> bool {
        self.fleet.touching_obstacle(0)
    }

    /// Whether drone 0 touches the ground.
    pub fn touching_ground(&self) -> bool {
        self.fleet.touching_ground(0)
    }

    /// Distance from `origin` along unit `dir` to the first obstacle or the ground, up to
    /// `max` (returns `max` when nothing is hit; drones are never hit).
    pub fn cast_ray(&self, origin: Vector, dir: Vector, max: f32) -> f32 {
        self.fleet.cast_ray(origin, dir, max)
    }

    /// Distance a ball of `radius` travels from `origin` along unit `dir` before it touches an
    /// obstacle (the ground is ignored), up to `max`.
    pub fn cast_ball(&self, origin: Vector, dir: Vector, max: f32, radius: f32) -> f32 {
        self.fleet.cast_ball(origin, dir, max, radius)
    }

    /// Distance from drone 0's centre to the nearest obstacle surface (0 inside one, +∞ when
    /// there are none).
    pub fn nearest_obstacle(&self) -> f32 {
        self.distance_to_obstacles(self.state().position)
    }

    /// Distance from `point` to the nearest obstacle surface (+∞ without obstacles).
    pub fn distance_to_obstacles(&self, point: Vector) -> f32 {
        self.fleet.distance_to_obstacles(point)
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
    /// Where episodes start (for a tracking task, relative to the reference's first point).
    pub spawn: Spawn,
    /// A tracking task's reference trajectories: the goal is then r(t), drawn per episode, and
    /// the observation also carries the reference's velocity and points ahead.
    pub tracking: Option<Track3dConfig>,
    /// A delivery task's layouts and landing rule: each episode draws its pad and obstacles
    /// (rebuilding the scene; such a world flies one drone) and ends on the pad.
    pub delivery: Option<Delivery3dConfig>,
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

/// What one drone's episode keeps beside its physics.
struct Episode {
    domain: EpisodeDomain,
    goal_index: usize,
    /// The last `action_history` actions, newest first, flattened.
    history: Vec<f32>,
    /// ‖a_t − a_{t−1}‖² of the last control step (the action-rate term's input).
    action_change: f32,
    /// The observed goal error's leaky integral (`quad3d.error_integral_s`), m·s.
    error_integral: Vector,
    steps: u32,
    within: u32,
    /// A tracking task's reference for this episode.
    reference: Option<Reference>,
    /// A tracking task's error sums after the settling time.
    tracked: TrackingSums,
    /// A delivery's layout, and its goals (above the start pad, above the destination pad, on
    /// it); empty for other tasks, which fly the task's goals.
    layout: Option<layout::Layout>,
    goals: Vec<Vector>,
    /// The goal an episode starts with (a delivery's air starts begin on the way).
    first_goal: usize,
    /// A delivery's progress: whether the drone has left the ground, its touchdown, and the
    /// control steps it has stayed on the pad since.
    airborne: bool,
    touchdown: Option<TouchdownStats>,
    on_pad: u32,
    /// Where the drone was before this control step (the progress term's previous distance):
    /// its start, then each step's end position.
    previous_position: Vector,
    /// World → observation frame: the route's for a delivery with `delivery3d.route_frame`
    /// (a turn about z by minus the episode's bearing); `None`: the world's.
    frame: Option<Rotation>,
}

/// Running sums of a tracking episode's error and speed.
#[derive(Debug, Clone, Copy, Default)]
struct TrackingSums {
    squared_error: f64,
    max_error: f32,
    speed: f64,
    samples: u32,
}

impl TrackingSums {
    fn add(&mut self, error: f32, speed: f32) {
        self.squared_error += (error as f64) * (error as f64);
        self.max_error = self.max_error.max(error);
        self.speed += speed as f64;
        self.samples += 1;
    }

    fn stats(&self) -> TrackingStats {
        let n = self.samples.max(1) as f64;
        TrackingStats {
            rmse: (self.squared_error / n).sqrt() as f32,
            max_error: self.max_error,
            mean_speed: (self.speed / n) as f32,
        }
    }
}

/// A quadrotor world: the vehicle in a [`QuadSim`], driven by a [`TaskSpec`]. One world flies
/// one drone ([`Quad3d::new`], a [`World`]); a fleet ([`Quad3d::fleet`], a [`WorldGroup`]) flies
/// several in one shared scene, each its own episode, as they would fly alone.
pub struct Quad3d {
    cfg: Quad3dConfig,
    task: TaskSpec,
    sim: QuadSim,
    episodes: Vec<Episode>,
    hold_steps: u32,
    /// Where the steps went, while timing ([`WorldGroup::set_timing`]).
    times: Option<StepTimes>,
    /// Each drone's rotor commands for the control step being flown.
    rpm_cmds: Vec<[f32; 4]>,
    /// Each range-finder reading's ray directions (none without obstacles): a horizontal
    /// reading's fan (`quad3d.ray_fan`; one ray by default), one ray for the others.
    rays: Vec<Vec<Vector>>,
}

impl Quad3d {
    /// A world for `task`, reset from seed 0.
    pub fn new(cfg: Quad3dConfig, task: TaskSpec) -> Quad3d {
        Quad3d::fleet(cfg, task, 1)
    }

    /// `n` drones flying `task` in one scene, each reset from seed 0.
    pub fn fleet(cfg: Quad3dConfig, task: TaskSpec, n: usize) -> Quad3d {
        let sim = QuadSim::with_drones(&cfg, &task.obstacles, n, Vector::new(0.0, 0.0, 1.0));
        let hold_steps = (cfg.success_hold_s * cfg.control_hz as f32).round() as u32;
        let episodes = (0..n)
            .map(|_| Episode {
                domain: EpisodeDomain::new(RandomizeConfig::default()),
                goal_index: 0,
                history: vec![0.0; 4 * cfg.action_history],
                action_change: 0.0,
                error_integral: Vector::ZERO,
                steps: 0,
                within: 0,
                reference: None,
                tracked: TrackingSums::default(),
                layout: None,
                goals: Vec::new(),
                first_goal: 0,
                airborne: false,
                touchdown: None,
                on_pad: 0,
                previous_position: Vector::ZERO,
                frame: None,
            })
            .collect();
        let fan = fan_offsets(cfg.horizontal_rays, cfg.ray_fan);
        let rays = if task.rays {
            ray_directions(
                cfg.horizontal_rays,
                &cfg.tilted_rays_deg,
                cfg.tilted_ray_azimuths,
            )
            .into_iter()
            .map(|d| {
                if d.z == 0.0 {
                    fan.iter()
                        .map(|&(cos, sin)| {
                            Vector::new(d.x * cos - d.y * sin, d.x * sin + d.y * cos, 0.0)
                        })
                        .collect()
                } else {
                    vec![d]
                }
            })
            .collect()
        } else {
            Vec::new()
        };
        let mut w = Quad3d {
            rays,
            cfg,
            task,
            sim,
            episodes,
            hold_steps,
            times: None,
            rpm_cmds: vec![[0.0; 4]; n],
        };
        w.reset_all();
        w
    }

    fn reset_all(&mut self) {
        let mut obs = vec![0.0; World::obs_dim(self)];
        for i in 0..self.episodes.len() {
            self.reset_drone(i, 0, &mut obs);
        }
    }

    /// The world with episodes drawn under `randomize` (the `[randomize]` section), reset
    /// from seed 0.
    pub fn randomized(mut self, randomize: RandomizeConfig) -> Quad3d {
        for e in &mut self.episodes {
            e.domain = EpisodeDomain::new(randomize.clone());
        }
        self.reset_all();
        self
    }

    /// What the current episode perturbs (drone 0's).
    pub fn perturbation(&self) -> &Perturbation {
        self.episodes[0].domain.perturbation()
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

    /// The current goal (drone 0's).
    pub fn goal(&self) -> Vector {
        self.goal_of(0)
    }

    /// Drone `i`'s current goal: its waypoint, or for a tracking task the reference now.
    pub fn goal_of(&self, i: usize) -> Vector {
        let e = &self.episodes[i];
        match &e.reference {
            Some(r) => r.position(self.time_of(e)),
            None => self.goals_of(i)[e.goal_index],
        }
    }

    /// Drone `i`'s goals in order: its episode's (a delivery) or the task's.
    fn goals_of(&self, i: usize) -> &[Vector] {
        let e = &self.episodes[i];
        if e.goals.is_empty() {
            &self.task.goals
        } else {
            &e.goals
        }
    }

    /// Drone 0's goals in this episode, in order (a delivery draws its own; other tasks fly the
    /// task's).
    pub fn episode_goals(&self) -> &[Vector] {
        self.goals_of(0)
    }

    /// Drone 0's delivery layout, for a delivery task.
    pub fn layout(&self) -> Option<&layout::Layout> {
        self.episodes[0].layout.as_ref()
    }

    /// The velocity of drone `i`'s goal (zero unless it tracks a reference), m/s.
    pub fn goal_velocity_of(&self, i: usize) -> Vector {
        let e = &self.episodes[i];
        match &e.reference {
            Some(r) => r.velocity(self.time_of(e)),
            None => Vector::ZERO,
        }
    }

    /// Drone 0's reference trajectory, for a tracking task.
    pub fn reference(&self) -> Option<&Reference> {
        self.episodes[0].reference.as_ref()
    }

    /// Episode time of `e`, s.
    fn time_of(&self, e: &Episode) -> f32 {
        e.steps as f32 / self.cfg.control_hz as f32
    }

    /// Height of the drone's centre when it rests on the ground.
    pub fn rest_height(&self) -> f32 {
        self.cfg.body_half[2] + 1e-3
    }

    /// Starts drone 0's episode at rest at `position`, level (for tests and demos). The episode
    /// flies the current perturbation (nominal unless [`World::reset`] drew one).
    pub fn reset_to(&mut self, position: Vector, obs: &mut [f32]) {
        self.restart(0, position, Rotation::IDENTITY, Vector::ZERO, obs);
    }

    /// Starts drone `i`'s episode at `position`, oriented `rotation`, moving at `velocity`
    /// (zero: at rest), flying its current perturbation, and writes its first observation into
    /// `obs`.
    fn restart(
        &mut self,
        i: usize,
        position: Vector,
        rotation: Rotation,
        velocity: Vector,
        obs: &mut [f32],
    ) {
        let e = &mut self.episodes[i];
        let (perturbation, seed) = (e.domain.perturbation(), e.domain.seed());
        self.sim.restart(i, position, rotation, perturbation, seed);
        if velocity != Vector::ZERO {
            self.sim.set_velocity_of(i, velocity, Vector::ZERO);
        }
        e.domain.restart();
        e.goal_index = e.first_goal;
        e.history.fill(0.0);
        e.action_change = 0.0;
        e.error_integral = Vector::ZERO;
        e.steps = 0;
        e.within = 0;
        e.tracked = TrackingSums::default();
        e.airborne = false;
        e.touchdown = None;
        e.on_pad = 0;
        e.previous_position = position;
        self.advance_goal(i);
        self.write_obs(i, obs);
    }

    /// Starts drone `i`'s next episode from `seed`: its start, its perturbation.
    fn reset_drone(&mut self, i: usize, seed: u64, obs: &mut [f32]) {
        let mut laps = Laps::start(self.times.is_some());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let reference = self
            .task
            .tracking
            .as_ref()
            .map(|t| Reference::draw(t, &mut rng));
        let mut p = self.draw_spawn(&mut rng);
        let (mut q, mut v) = (Rotation::IDENTITY, Vector::ZERO);
        if let (Some(r), Some(spec)) = (&reference, &self.task.tracking) {
            p += r.position(0.0);
            if spec.flying_start {
                // On the curve as if already following it: its velocity, and the thrust axis
                // along the acceleration it asks for (r̈ + g·ẑ).
                v = r.velocity(0.0);
                let thrust = r.acceleration(0.0) + Vector::new(0.0, 0.0, self.cfg.gravity);
                q = Rotation::from_rotation_arc(Vector::Z, thrust.normalize());
            }
        }
        self.episodes[i].reference = reference;
        self.episodes[i].first_goal = 0;
        if let Some(spec) = self.task.delivery.clone() {
            self.draw_layout(i, &spec, &mut rng);
            if p.z > self.rest_height() + 0.05 {
                // An air start (training's curriculum): a phase of the delivery, drawn with
                // its weights.
                let (start, goal) = self.draw_phase_start(i, p, &spec, &mut rng);
                p = start;
                self.episodes[i].first_goal = goal;
            }
        }
        self.episodes[i].domain.draw(seed);
        self.restart(i, p, q, v, obs);
        if let Some(t) = self.times.as_mut() {
            laps.lap(&mut t.resets);
        }
    }

    /// Draws drone `i`'s delivery layout from `rng` and rebuilds its scene with it (a delivery
    /// world flies one drone). Should no draw leave a clear path (the config's check draws with
    /// seed 0, other seeds may differ), the episode flies the fixed obstacles alone.
    fn draw_layout(&mut self, i: usize, spec: &Delivery3dConfig, rng: &mut ChaCha8Rng) {
        assert_eq!(self.episodes.len(), 1, "a delivery world flies one drone");
        let l = layout::draw(spec, rng).unwrap_or_else(|_| layout::Layout {
            start: Vector::ZERO,
            pad: Vector::new(spec.pad_distance[0], 0.0, 0.0),
            obstacles: spec.obstacles.clone(),
        });
        let rest = Vector::new(0.0, 0.0, self.rest_height());
        self.sim = QuadSim::new(&self.cfg, &l.obstacles, rest, Rotation::IDENTITY);
        self.sim.watch_ground();
        let up = Vector::new(0.0, 0.0, spec.cruise_height);
        let e = &mut self.episodes[i];
        let landing = Vector::new(0.0, 0.0, -spec.landing_depth);
        e.goals = vec![l.start + up, l.pad + up, l.pad + landing];
        e.frame = spec
            .route_frame
            .then(|| Rotation::from_rotation_z(-l.pad.y.atan2(l.pad.x)));
        e.layout = Some(l);
    }

    /// An air start of drone `i`'s delivery drawn from `rng`, and the goal it starts with: one
    /// of its three phases, drawn with `air_start_weights` — the take-off (`above_start`, the
    /// spawn's air point above the start pad; goal 0), the way (within 0.3 m of the cruise line,
    /// at least 0.3 m from every obstacle; goal 1), the landing (`landing_start_height` above
    /// resting on the destination pad, within 0.2 m of its centre; goal 2).
    fn draw_phase_start(
        &self,
        i: usize,
        above_start: Vector,
        spec: &Delivery3dConfig,
        rng: &mut ChaCha8Rng,
    ) -> (Vector, usize) {
        use rand::Rng;
        let goals = self.goals_of(i);
        let (a, b, pad) = (goals[0], goals[1], goals[2]);
        fn jitter(rng: &mut ChaCha8Rng, h: f32, v: f32) -> Vector {
            Vector::new(
                rng.random_range(-h..=h),
                rng.random_range(-h..=h),
                rng.random_range(-v..=v),
            )
        }
        let w = spec.air_start_weights;
        let u = rng.random::<f32>() * w.iter().sum::<f32>();
        let phase = if u < w[0] {
            0
        } else if u < w[0] + w[1] {
            1
        } else {
            2
        };
        match phase {
            0 => (above_start, 0),
            1 => {
                for _ in 0..100 {
                    let u: f32 = rng.random();
                    let p = a.lerp(b, u) + jitter(rng, 0.3, 0.3);
                    if self.sim.distance_to_obstacles(p) >= 0.3 {
                        return (p, 1);
                    }
                }
                (above_start, 0)
            }
            _ => {
                let [h0, h1] = spec.landing_start_height;
                let h = if h1 > h0 {
                    rng.random_range(h0..=h1)
                } else {
                    h0
                };
                let reach = if h > 0.05 {
                    0.2
                } else {
                    0.35 * spec.touchdown_radius
                };
                let side = jitter(rng, reach, 0.0);
                let p = Vector::new(pad.x + side.x, pad.y + side.y, self.rest_height() + h);
                (p, 2)
            }
        }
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

    /// Whether a drone at `p` has reached goal `k` of `goals` and moves on. A mission's
    /// waypoint is reached within `switch_radius`. A delivery's take-off waypoint is reached
    /// within `takeoff_radius`; its cruise point above the destination pad within
    /// `switch_radius` of the pad's vertical axis, at `switch_floor` or more above the pad.
    fn reached(&self, goals: &[Vector], k: usize, p: Vector) -> bool {
        let e = goals[k] - p;
        match (&self.task.delivery, k) {
            (Some(d), 0) => e.length() <= d.takeoff_radius,
            (Some(d), 1) => {
                let height_above_pad = d.cruise_height - e.z;
                e.x.hypot(e.y) <= d.switch_radius && height_above_pad >= d.switch_floor
            }
            _ => e.length() <= self.task.switch_radius,
        }
    }

    fn advance_goal(&mut self, i: usize) {
        let p = self.sim.state_of(i).position;
        let mut k = self.episodes[i].goal_index;
        let goals = self.goals_of(i);
        while k + 1 < goals.len() && self.reached(goals, k, p) {
            k += 1;
        }
        self.episodes[i].goal_index = k;
    }

    fn write_obs(&mut self, i: usize, obs: &mut [f32]) {
        let s = self.sim.state_of(i);
        let err = self.goal_of(i) - s.position;
        let t = self.time_of(&self.episodes[i]);
        let e = &mut self.episodes[i];
        let frame = e.frame;
        let (err, velocity, rotation) = match frame {
            Some(f) => (f * err, f * s.velocity, f * s.rotation),
            None => (err, s.velocity, s.rotation),
        };
        let err = match self.task.delivery.as_ref().map(|d| d.goal_lookahead) {
            Some(look) if look > 0.0 => err.clamp_length_max(look),
            _ => err,
        };
        let head = [err, velocity, s.angvel_body()];
        let mut rays_at = write_goal_relative(obs, head, rotation, &e.history, &mut e.domain.noise);
        let tau = self.cfg.error_integral_s;
        if tau > 0.0 {
            let dt = 1.0 / self.cfg.control_hz as f32;
            let read = Vector::new(obs[0], obs[1], obs[2]);
            e.error_integral = e.error_integral * (-dt / tau).exp() + read * dt;
            obs[rays_at..rays_at + 3].copy_from_slice(&e.error_integral.to_array());
            rays_at += 3;
        }
        if let (Some(r), Some(spec)) = (&e.reference, &self.task.tracking) {
            obs[rays_at..rays_at + 3].copy_from_slice(&r.velocity(t).to_array());
            rays_at += 3;
            for k in 1..=spec.future_points {
                let ahead = r.position(t + k as f32 * spec.future_step_s) - s.position;
                obs[rays_at..rays_at + 3].copy_from_slice(&ahead.to_array());
                rays_at += 3;
            }
        }
        if self.task.rays {
            let range = self.cfg.ray_range;
            let n = self.rays.len();
            let to_world = frame.map(|f| f.inverse());
            let beam = self.cfg.ray_radius;
            let cast = |d: Vector| {
                let dir = to_world.map_or(d, |f| f * d);
                if beam > 0.0 && d.z == 0.0 {
                    self.sim.cast_ball(s.position, dir, range, beam)
                } else {
                    self.sim.cast_ray(s.position, dir, range)
                }
            };
            // Each reading is the nearest hit of its rays.
            for (o, dirs) in obs[rays_at..rays_at + n].iter_mut().zip(&self.rays) {
                *o = dirs.iter().map(|&d| cast(d)).fold(range, f32::min) / range;
            }
        }
        if self.task.goals.len() > 1 {
            let left = self.goals_of(i).len() - 1 - self.episodes[i].goal_index;
            obs[obs.len() - 1] = left as f32;
        }
    }

    /// Whether a drone at `p` is within a delivery's `train_margin` of an obstacle (never when
    /// the margin is 0, as in every evaluation).
    fn within_train_margin(&self, p: Vector) -> bool {
        let margin = self.task.delivery.as_ref().map_or(0.0, |d| d.train_margin);
        let reach = Vector::from_array(self.cfg.body_half).length() + margin;
        margin > 0.0 && self.sim.distance_to_obstacles(p) < reach
    }

    /// A delivery's landing rule for drone `i` in state `s` after its control step (once the
    /// take-off has reached its waypoint or half the cruise height; before, `Timeout` once
    /// `takeoff_within_s` has passed): `Delivered`
    /// once it has stayed on the pad for `hold_s` after a gentle touchdown near its centre,
    /// `Crashed` for a touchdown too fast or too tilted, `LandedOffPad` for a gentle one away
    /// from the pad (or sliding off it); `None` meanwhile and for other tasks. A touchdown's
    /// speed and tilt are the drone's just before the physics step of the contact, its distance
    /// from the pad's centre the one at the end of the control step.
    fn judge_landing(&mut self, i: usize, s: QuadState) -> Option<Outcome> {
        let spec = self.task.delivery.as_ref()?;
        let touching = self.sim.fleet().touching_ground(i);
        let contact = self.sim.ground_contact(i);
        let rest = self.rest_height();
        let pad = self.pad_of(i);
        let e = &mut self.episodes[i];
        // The delivery is under way once the take-off has reached its waypoint or half its
        // height; until then the ground is where it starts, not a touchdown.
        if e.goal_index >= 1 || s.position.z > 0.5 * spec.cruise_height {
            e.airborne = true;
        }
        if !e.airborne {
            let limit = spec.takeoff_within_s * self.cfg.control_hz as f32;
            let late = spec.takeoff_within_s > 0.0 && e.steps as f32 >= limit;
            return late.then_some(Outcome::Timeout);
        }
        let off = (s.position.x - pad.x).hypot(s.position.y - pad.y);
        if contact.is_some() || (touching && e.touchdown.is_none()) {
            // A new touchdown: judged on the state just before the contact.
            let c = contact.unwrap_or(s);
            let (v, tilt) = (c.velocity, c.tilt());
            e.touchdown = Some(TouchdownStats {
                speed: v.length(),
                vertical_speed: -v.z,
                horizontal_speed: v.x.hypot(v.y),
                tilt_deg: tilt.to_degrees(),
                distance: off,
            });
            e.on_pad = 0;
            let gentle = -v.z <= spec.max_vertical_speed
                && v.x.hypot(v.y) <= spec.max_horizontal_speed
                && tilt <= spec.max_tilt_deg.to_radians();
            if !gentle {
                return Some(Outcome::Crashed);
            }
        }
        // Resting on its legs with thrust near its weight, a drone's contact comes and goes
        // from one physics step to the next: it has left the pad once it is `PAD_HOP` above
        // resting on it.
        let settled = touching || (e.touchdown.is_some() && s.position.z <= rest + PAD_HOP);
        if !settled {
            // Off the ground (again): the next contact is judged afresh.
            e.on_pad = 0;
            return None;
        }
        if off > spec.touchdown_radius {
            return Some(Outcome::LandedOffPad);
        }
        e.on_pad += 1;
        let hold = (spec.hold_s * self.cfg.control_hz as f32).round() as u32;
        (e.on_pad > hold).then_some(Outcome::Delivered)
    }

    /// The reward per control step of drone `i` sitting on its final goal, every term at its
    /// best: what a delivery pays for each step of the episode it no longer flies.
    fn full_rate(&self, i: usize) -> f32 {
        let r = &self.cfg.reward;
        r.position
            + r.altitude
            + r.smoothness
            + r.clearance
            + r.control
            + r.precision
            // Every goal passed, and for a delivery the stage of sitting on the pad.
            + r.stage * (self.goals_of(i).len() - 1 + self.task.delivery.is_some() as usize) as f32
            + self
                .task
                .delivery
                .as_ref()
                .map_or(0.0, |d| d.landing_reward)
    }

    /// Drone `i`'s progress through its goals, the stage term's count: the goals passed and,
    /// for a delivery, one more while it sits on the pad after a gentle touchdown, so that
    /// staying down pays at once.
    fn stages_of(&self, i: usize) -> usize {
        let e = &self.episodes[i];
        e.goal_index + (self.task.delivery.is_some() && e.on_pad > 0) as usize
    }

    /// Centre of drone `i`'s destination pad (a delivery's; the origin for other tasks).
    fn pad_of(&self, i: usize) -> Vector {
        self.episodes[i]
            .layout
            .as_ref()
            .map_or(Vector::ZERO, |l| l.pad)
    }

    /// Drone `i`'s reward terms of its current state, in [`REWARD_TERMS`] order, weighted.
    fn reward_terms_of(&self, i: usize, terms: &mut [f32]) {
        let r = &self.cfg.reward;
        let s = self.sim.state_of(i);
        let e = self.goal_of(i) - s.position;
        let v_err = s.velocity - self.goal_velocity_of(i);
        let e2 = e.length_squared();
        let (roll, pitch, _) = s.euler();
        let lim = r.control_tilt_deg.to_radians();
        let nearest = self.sim.distance_to_obstacles(s.position);
        terms[0] = r.position * (-e2).exp();
        let dz = e.z / r.altitude_scale;
        terms[1] = r.altitude * (-(dz * dz)).exp();
        terms[2] = r.smoothness * (-v_err.length_squared()).exp();
        terms[3] = r.clearance * (nearest >= r.clearance_distance) as u8 as f32;
        terms[4] = r.control * (roll.abs() <= lim && pitch.abs() <= lim) as u8 as f32;
        terms[5] = r.precision * (-e2 / (r.precision_scale * r.precision_scale)).exp();
        terms[6] = r.stage * self.stages_of(i) as f32;
        terms[7] = -r.action_rate * self.episodes[i].action_change;
        terms[8] = -r.angular_velocity * s.angvel_body().length_squared();
        terms[9] = self.landing_term(i, s);
        let before = (self.goal_of(i) - self.episodes[i].previous_position).length();
        let closing = (before - e2.sqrt()) * self.cfg.control_hz as f32;
        terms[10] = r.progress * closing.min(r.progress_speed);
        let excess = (s.velocity.length() - r.speed_limit).max(0.0);
        terms[11] = -r.overspeed * excess * excess;
    }

    /// A delivery's `landing` term for drone `i` in state `s`: once its goal is the touchdown,
    /// a slow descent centred on the pad — rising linearly with the descent speed up to
    /// `landing_speed`, falling off as a Gaussian beyond it (on the pad, the centring alone);
    /// 0 before, and for other tasks.
    fn landing_term(&self, i: usize, s: QuadState) -> f32 {
        let (Some(spec), e) = (&self.task.delivery, &self.episodes[i]) else {
            return 0.0;
        };
        if e.goal_index + 1 < self.goals_of(i).len() {
            return 0.0;
        }
        let pad = self.pad_of(i);
        let off = (s.position.x - pad.x).hypot(s.position.y - pad.y) / spec.touchdown_radius;
        let centred = (-off * off).exp();
        let down = -s.velocity.z / spec.landing_speed;
        let descent = if e.on_pad > 0 {
            1.0
        } else if down <= 1.0 {
            // Nothing for hovering (or climbing): it must not pay to wait above the pad.
            down.max(0.0)
        } else {
            (-(down - 1.0) * (down - 1.0)).exp()
        };
        spec.landing_reward * centred * descent
    }

    /// Advances every drone one control step with its action (4 values each, in drone order),
    /// writing each observation row into `obs` and each result into `steps`.
    fn step_drones(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]) {
        let n = self.episodes.len();
        let d = World::obs_dim(self);
        let mut laps = Laps::start(self.times.is_some());
        let mut t = StepTimes::default();
        for (i, (e, rpm)) in self.episodes.iter_mut().zip(&mut self.rpm_cmds).enumerate() {
            let action = &actions[i * 4..(i + 1) * 4];
            let a: [f32; 4] = std::array::from_fn(|k| super::clamp_action(Some(action[k])));
            let vehicle = self.sim.vehicle_of(i);
            *rpm = e.domain.delay.pass(a).map(|c| vehicle.command_to_rpm(c));
            e.action_change = a
                .iter()
                .zip(&e.history)
                .map(|(x, y)| (x - y) * (x - y))
                .sum();
            e.history.rotate_right(4);
            e.history[..4].copy_from_slice(&a);
        }
        laps.lap(&mut t.forces);
        let timed = self.times.is_some().then_some(&mut t);
        self.sim.step_all_timed(&self.rpm_cmds, timed);
        let mut laps = Laps::start(self.times.is_some());
        for i in 0..n {
            let row = &mut obs[i * d..(i + 1) * d];
            steps[i] = self.finish_step(i, row, &mut laps, &mut t);
        }
        if let Some(times) = self.times.as_mut() {
            times.add(&t);
        }
    }

    /// Drone `i`'s episode after its control step (its action is already in its history): its
    /// next observation into `obs`, and the step's result (its rules and its observation timed
    /// by `laps` into `t`).
    fn finish_step(
        &mut self,
        i: usize,
        obs: &mut [f32],
        laps: &mut Laps,
        t: &mut StepTimes,
    ) -> Step {
        self.episodes[i].steps += 1;
        let s = self.sim.state_of(i);
        let collided = self.sim.collided(i) || self.within_train_margin(s.position);
        self.advance_goal(i);
        let p = s.position;
        let out = p.cmplt(self.task.bounds_min).any() || p.cmpgt(self.task.bounds_max).any();
        let mut terminal = if collided {
            Some(Outcome::Collided)
        } else if out {
            Some(Outcome::OutOfBounds)
        } else if s.tilt() > self.cfg.max_tilt_deg.to_radians() {
            Some(Outcome::Crashed)
        } else {
            None
        };
        if terminal.is_none() {
            terminal = self.judge_landing(i, s);
        }
        let last = match self.task.tracking {
            Some(_) => self.goal_of(i),
            None => *self.goals_of(i).last().expect("a task has a goal"),
        };
        let now = self.time_of(&self.episodes[i]);
        let goals = self.goals_of(i).len();
        let e = &mut self.episodes[i];
        if e.goal_index + 1 == goals && (last - p).length() <= self.cfg.success_radius {
            e.within += 1;
        } else {
            e.within = 0;
        }
        let (held, tracking) = match &self.task.tracking {
            Some(spec) => {
                if now > spec.settle_s + 1e-4 {
                    e.tracked.add((last - p).length(), s.velocity.length());
                }
                let stats = (e.tracked.samples > 0).then(|| e.tracked.stats());
                (stats.is_some_and(|s| s.rmse <= spec.success_rmse), stats)
            }
            None if self.task.delivery.is_some() => (false, None),
            None => (e.within >= self.hold_steps, None),
        };
        let success_outcome = if tracking.is_some() {
            Outcome::Tracked
        } else {
            Outcome::Reached
        };
        let end = StepEnd::judge(terminal, e.steps, self.task.max_steps, || {
            if held {
                success_outcome
            } else {
                Outcome::Timeout
            }
        });
        let delivered = end.outcome == Some(Outcome::Delivered);
        let mut info = end.info((end.truncated && held) || delivered, 0);
        info.distance = Some((last - p).length());
        if end.ended() {
            info.tracking = tracking;
            info.touchdown = e.touchdown;
        }
        let remaining = self.task.max_steps.saturating_sub(e.steps);
        self.reward_terms_of(i, &mut info.terms);
        if collided {
            info.terms[3] -= self.cfg.reward.collision_penalty;
        }
        if delivered {
            let (bonus, discount) = self
                .task
                .delivery
                .as_ref()
                .map_or((0.0, 1.0), |d| (d.delivered_bonus, d.rest_discount));
            info.terms[6] += rest_of_episode(remaining, discount) * self.full_rate(i) + bonus;
        }
        self.episodes[i].previous_position = p;
        laps.lap(&mut t.rules);
        self.write_obs(i, obs);
        laps.lap(&mut t.observation);
        end.step(info)
    }
}

/// The weight of the `remaining` steps of an episode paid at once: Σ discount^k over them (the
/// step count itself at a discount of 1).
fn rest_of_episode(remaining: u32, discount: f32) -> f32 {
    if discount >= 1.0 {
        remaining as f32
    } else {
        let d = discount as f64;
        ((1.0 - d.powi(remaining as i32)) / (1.0 - d)) as f32
    }
}

impl World for Quad3d {
    fn position(&self) -> Option<[f32; 3]> {
        Some(self.sim.state().position.to_array())
    }

    fn obs_dim(&self) -> usize {
        HEAD_DIM
            + 4 * self.cfg.action_history
            + 3 * (self.cfg.error_integral_s > 0.0) as usize
            + self
                .task
                .tracking
                .as_ref()
                .map_or(0, |t| 3 + 3 * t.future_points)
            + self.rays.len()
            + (self.task.goals.len() > 1) as usize
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::unit_box(4)
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        REWARD_TERMS
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.reset_drone(0, seed, obs);
    }

    fn set_randomize_strength(&mut self, strength: f32) {
        for e in &mut self.episodes {
            e.domain.set_strength(strength);
        }
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        assert_eq!(self.episodes.len(), 1, "a fleet steps as a WorldGroup");
        let a: [f32; 4] = std::array::from_fn(|i| action.get(i).copied().unwrap_or(f32::NAN));
        let mut steps = [Step::default()];
        self.step_drones(&a, obs, &mut steps);
        steps[0]
    }
}

impl WorldGroup for Quad3d {
    fn len(&self) -> usize {
        self.episodes.len()
    }
    fn obs_dim(&self) -> usize {
        World::obs_dim(self)
    }
    fn action_space(&self) -> ActionSpace {
        World::action_space(self)
    }
    fn reward_terms(&self) -> &'static [&'static str] {
        REWARD_TERMS
    }
    fn reset(&mut self, i: usize, seed: u64, obs: &mut [f32]) {
        self.reset_drone(i, seed, obs);
    }
    fn step(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]) {
        self.step_drones(actions, obs, steps);
    }
    fn set_randomize_strength(&mut self, i: usize, strength: f32) {
        self.episodes[i].domain.set_strength(strength);
    }
    fn replay(&mut self, episodes: &[(u64, &[f32])], obs: &mut [f32], steps: &mut [Step]) {
        replay_in_lock_step(self, episodes, obs, steps);
    }
    fn set_timing(&mut self, on: bool) {
        self.times = on.then(StepTimes::default);
    }
    fn step_times(&self) -> Option<StepTimes> {
        self.times
    }
}

/// Builds one quadrotor task's description from the run's config.
type BuildTask = fn(&Config) -> TaskSpec;

/// The quadrotor tasks by world name: the worlds this module builds.
const TASKS: [(EnvName, BuildTask); 5] = [
    (EnvName::Hover3d, |c| hover3d_task(&c.quad3d)),
    (EnvName::Navigate3d, |c| navigate3d_task(&c.quad3d)),
    (EnvName::Mission3d, |c| mission3d_task(&c.quad3d)),
    (EnvName::Track3d, track3d_task),
    (EnvName::Delivery3d, delivery3d_task),
];

impl Quad3d {
    /// The quadrotor task `config` names, or `None` for other worlds.
    pub fn from_config(config: &Config) -> Option<Quad3d> {
        Quad3d::fleet_from_config(config, 1)
    }

    /// `n` drones of the quadrotor task `config` names in one scene, or `None` for other
    /// worlds.
    pub fn fleet_from_config(config: &Config, n: usize) -> Option<Quad3d> {
        TASKS
            .iter()
            .find(|(name, _)| *name == config.env.name)
            .map(|(_, task)| {
                Quad3d::fleet(config.quad3d.clone(), task(config), n)
                    .randomized(config.randomize.clone())
            })
    }

    /// The registry entry of a quadrotor task whose memory footprint is `footprint_kb` and
    /// whose episode length is what `episode_steps` gives (its key and its control steps).
    pub(crate) const fn kind(
        footprint_kb: f64,
        episode_steps: fn(&Config) -> (&'static str, u64),
    ) -> WorldKind {
        WorldKind {
            make: |c| Box::new(Quad3d::from_config(c).expect("a quadrotor task")),
            group: Some(|c, n| {
                Box::new(Quad3d::fleet_from_config(c, n).expect("a quadrotor task"))
            }),
            footprint_kb,
            episode_steps,
            trajectories: Some(|c| {
                let w = Quad3d::from_config(c).expect("a quadrotor task");
                TrajectoryPlot {
                    label: c.env.name.as_str().to_string(),
                    obstacles: w.task.obstacles.clone(),
                    goal: match w.task.tracking {
                        Some(_) => None,
                        None => Some(w.task.goals.last().expect("a task has a goal").to_array()),
                    },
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
        match self.reference() {
            Some(r) => {
                let dt = 1.0 / self.cfg.control_hz as f32;
                let points: Vec<[f32; 3]> = (0..=self.task.max_steps)
                    .map(|k| r.position(k as f32 * dt).to_array())
                    .collect();
                json!({ "reference": points, "shape": r.shape().as_str(), "period_s": r.period() })
            }
            None => match (self.layout(), &self.task.delivery) {
                (Some(l), Some(spec)) => json!({
                    "goals": self.goals_of(0).iter().map(|g| g.to_array()).collect::<Vec<_>>(),
                    "pads": [l.start.to_array(), l.pad.to_array()],
                    "pad_radius": spec.pad_radius,
                    "touchdown_radius": spec.touchdown_radius,
                    "obstacles": l.obstacles,
                }),
                _ => json!({
                    "goals": self.task.goals.iter().map(|g| g.to_array()).collect::<Vec<_>>()
                }),
            },
        }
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
        Some(self.sim.vehicle().action_map_json())
    }

    fn observation_frame(&self) -> String {
        let mut frame = String::from(match &self.task.delivery {
            Some(d) if d.route_frame => "route",
            _ => "world",
        });
        if let Some(d) = self
            .task
            .delivery
            .as_ref()
            .filter(|d| d.goal_lookahead > 0.0)
        {
            frame += &format!(", goal error capped at {} m", d.goal_lookahead);
        }
        if self.task.rays && self.cfg.ray_radius > 0.0 {
            frame += &format!(", range-finder beams of {} m", self.cfg.ray_radius);
        }
        if self.task.rays && self.cfg.ray_fan > 1 {
            frame += &format!(
                ", each horizontal range finder the nearest of {} rays across its sector",
                self.cfg.ray_fan
            );
        }
        if self.task.rays && !self.cfg.tilted_rays_deg.is_empty() {
            frame += &format!(
                ", range finders tilted {:?} degrees, {} each",
                self.cfg.tilted_rays_deg, self.cfg.tilted_ray_azimuths
            );
        }
        if self.cfg.error_integral_s > 0.0 {
            frame += &format!(
                ", goal error integrated over {} s",
                self.cfg.error_integral_s
            );
        }
        frame
    }

    fn observation_names(&self) -> Vec<String> {
        let mut names = base_observation_names(self.cfg.action_history);
        if self.cfg.error_integral_s > 0.0 {
            names.extend(["x", "y", "z"].map(|a| format!("goal_error_integral_{a}")));
        }
        if let Some(t) = &self.task.tracking {
            names.extend(["x", "y", "z"].map(|a| format!("reference_velocity_{a}")));
            for k in 1..=t.future_points {
                names.extend(["x", "y", "z"].map(|a| format!("reference_error_t+{k}_{a}")));
            }
        }
        if self.task.rays {
            names.extend(numbered("range", self.rays.len()));
        }
        if self.task.goals.len() > 1 {
            names.push("waypoints_left".to_string());
        }
        names
    }
}
