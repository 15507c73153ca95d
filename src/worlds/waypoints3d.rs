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

use super::group::{replay_in_lock_step, Laps, StepTimes, WorldGroup};
use super::quad3d::{base_observation_names, write_goal_relative, HEAD_DIM, ROTOR_NAMES};
use super::registry::steps_of;
use super::vehicles::airframe::{make_airframe, Airframe};
use super::vehicles::domain::{Disturbance, EpisodeDomain};
use super::vehicles::fleet::Fleet;
use super::vehicles::quadrotor::QuadState;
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

/// What one vehicle's episode keeps beside its body: its airframe (rotor state), its target
/// generator and its progress.
struct Flight {
    airframe: Box<dyn Airframe>,
    rng: ChaCha8Rng,
    target: Vector,
    picked: u32,
    steps: u32,
    /// The last `action_history` actions, newest first, flattened.
    history: Vec<f32>,
    domain: EpisodeDomain,
    disturbance: Option<Disturbance>,
    /// The body's state at the physics step it touched the ground (its control step stopped
    /// there).
    at_contact: Option<QuadState>,
}

/// The `waypoints3d` world: one vehicle ([`Waypoints3d::new`], a [`World`]) or several in one
/// rapier scene ([`Waypoints3d::fleet`], a [`WorldGroup`]), each flying its own episode as it
/// would alone. The methods without an index act on vehicle 0.
pub struct Waypoints3d {
    cfg: Waypoints3dConfig,
    fleet: Fleet,
    flights: Vec<Flight>,
    max_steps: u32,
    /// Where the steps went, while timing ([`WorldGroup::set_timing`]).
    times: Option<StepTimes>,
}

impl Waypoints3d {
    /// A world flown by the vehicle `config` names, reset from seed 0.
    pub fn new(config: &Config) -> Waypoints3d {
        Waypoints3d::fleet(config, 1)
    }

    /// `n` vehicles of the kind `config` names in one scene, each reset from seed 0.
    pub fn fleet(config: &Config, n: usize) -> Waypoints3d {
        let airframes = (0..n).map(|_| make_airframe(config)).collect();
        let mut w = Waypoints3d::with_airframes(config.waypoints3d.clone(), airframes);
        if config.randomize.enabled() {
            for f in &mut w.flights {
                f.domain = EpisodeDomain::new(config.randomize.clone());
            }
            w.reset_all();
        }
        w
    }

    /// A world flown by `airframe`, reset from seed 0.
    pub fn with_airframe(cfg: Waypoints3dConfig, airframe: Box<dyn Airframe>) -> Waypoints3d {
        Waypoints3d::with_airframes(cfg, vec![airframe])
    }

    /// A world of one vehicle per airframe of `airframes` (all of one kind), each reset from
    /// seed 0.
    fn with_airframes(cfg: Waypoints3dConfig, airframes: Vec<Box<dyn Airframe>>) -> Waypoints3d {
        let start = Vector::from_array(cfg.start);
        let first = airframes[0].as_ref();
        let bodies = airframes.iter().map(|a| a.build(start)).collect();
        let fleet = Fleet::new(first.gravity(), first.physics_hz(), &[], bodies);
        let max_steps = (cfg.duration_s * first.control_hz() as f32)
            .round()
            .max(1.0) as u32;
        let flights = airframes
            .into_iter()
            .map(|airframe| Flight {
                airframe,
                rng: ChaCha8Rng::seed_from_u64(0),
                target: Vector::ZERO,
                picked: 0,
                steps: 0,
                history: vec![0.0; 4 * cfg.action_history],
                domain: EpisodeDomain::new(RandomizeConfig::default()),
                disturbance: None,
                at_contact: None,
            })
            .collect();
        let mut w = Waypoints3d {
            cfg,
            fleet,
            flights,
            max_steps,
            times: None,
        };
        w.reset_all();
        w
    }

    fn reset_all(&mut self) {
        let mut obs = vec![0.0; World::obs_dim(self)];
        for i in 0..self.flights.len() {
            self.reset_flight(i, 0, &mut obs);
        }
    }

    /// The vehicle.
    pub fn airframe(&self) -> &dyn Airframe {
        self.flights[0].airframe.as_ref()
    }

    /// The current target, m.
    pub fn target(&self) -> Vector {
        self.flights[0].target
    }

    /// Targets picked up so far this episode.
    pub fn picked(&self) -> u32 {
        self.flights[0].picked
    }

    /// Episode length in control steps.
    pub fn max_steps(&self) -> u32 {
        self.max_steps
    }

    /// Vehicle `i`'s state (at its ground contact, when its last control step stopped there).
    fn state_of(&self, i: usize) -> QuadState {
        self.flights[i]
            .at_contact
            .unwrap_or_else(|| QuadState::of(self.fleet.body(i)))
    }

    /// The vehicle's position, m.
    pub fn position(&self) -> Vector {
        self.state_of(0).position
    }

    /// The vehicle's orientation, body → world.
    pub fn rotation(&self) -> Rotation {
        self.state_of(0).rotation
    }

    /// The vehicle's body (for tests: set velocities, read state).
    pub fn body_mut(&mut self) -> &mut RigidBody {
        self.fleet.body_mut(0)
    }

    /// Starts an episode at rest at `position` with target generator `seed`, and places the
    /// target at `target` (for tests and demos).
    /// The episode flies the current perturbation (nominal unless [`World::reset`] drew one).
    pub fn reset_to(&mut self, position: Vector, target: Vector, seed: u64, obs: &mut [f32]) {
        self.restart(0, position, target, seed, obs);
    }

    /// Starts vehicle `i`'s episode at rest at `position` with target generator `seed` and
    /// target `target`, writing its first observation into `obs`.
    fn restart(&mut self, i: usize, position: Vector, target: Vector, seed: u64, obs: &mut [f32]) {
        let f = &mut self.flights[i];
        f.airframe.perturb(f.domain.perturbation().airframe);
        f.airframe.reset();
        let (body, collider) = f.airframe.build(position);
        self.fleet.replace(i, body, collider);
        let weight = f.airframe.nominal_weight();
        f.disturbance = f.domain.disturbance(weight);
        f.domain.restart();
        f.rng = ChaCha8Rng::seed_from_u64(seed);
        f.picked = 0;
        f.steps = 0;
        f.history.fill(0.0);
        f.target = target;
        f.at_contact = None;
        self.write_obs(i, obs);
    }

    /// Starts vehicle `i`'s next episode from `seed`.
    fn reset_flight(&mut self, i: usize, seed: u64, obs: &mut [f32]) {
        let mut laps = Laps::start(self.times.is_some());
        self.flights[i].domain.draw(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let j = self.cfg.start_jitter;
        let mut start = self.cfg.start;
        if j > 0.0 {
            for s in start.iter_mut() {
                *s += rng.random_range(-j..=j);
            }
        }
        let start = Vector::from_array(start);
        self.restart(i, start, Vector::ZERO, rng.random(), obs);
        self.flights[i].target = self.draw_target(i, start);
        self.write_obs(i, obs);
        if let Some(t) = self.times.as_mut() {
            laps.lap(&mut t.resets);
        }
    }

    /// A target for vehicle `i` uniform in the target box, at least `min_target_distance` from
    /// `from` (the last of 100 draws when none is far enough).
    fn draw_target(&mut self, i: usize, from: Vector) -> Vector {
        let (lo, hi) = (self.cfg.target_min, self.cfg.target_max);
        let rng = &mut self.flights[i].rng;
        let mut p = Vector::ZERO;
        for _ in 0..100 {
            let mut c = [0.0f32; 3];
            for (k, ck) in c.iter_mut().enumerate() {
                *ck = if hi[k] > lo[k] {
                    rng.random_range(lo[k]..=hi[k])
                } else {
                    lo[k]
                };
            }
            p = Vector::from_array(c);
            if (p - from).length() >= self.cfg.min_target_distance {
                break;
            }
        }
        p
    }

    fn write_obs(&mut self, i: usize, obs: &mut [f32]) {
        let s = self.state_of(i);
        let f = &mut self.flights[i];
        let head = [f.target - s.position, s.velocity, s.angvel_body()];
        let speeds_at = write_goal_relative(obs, head, s.rotation, &f.history, &mut f.domain.noise);
        f.airframe.rotor_speeds(&mut obs[speeds_at..]);
    }

    /// Advances every vehicle one control step with its action (4 values each, in vehicle
    /// order), writing each observation row into `obs` and each result into `steps`.
    fn step_flights(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]) {
        let n = self.flights.len();
        let d = World::obs_dim(self);
        let mut laps = Laps::start(self.times.is_some());
        let mut t = StepTimes::default();
        for (i, f) in self.flights.iter_mut().enumerate() {
            let action = &actions[i * 4..(i + 1) * 4];
            let a: [f32; 4] = std::array::from_fn(|k| clamp_action(Some(action[k])));
            f.airframe.command(&f.domain.delay.pass(a));
            f.history.rotate_right(4);
            f.history[..4].copy_from_slice(&a);
            f.at_contact = None;
        }
        let dt = self.fleet.dt();
        let first = self.flights[0].airframe.as_ref();
        let substeps = (first.physics_hz() / first.control_hz()).max(1);
        let mut flying = n;
        for _ in 0..substeps {
            for (i, f) in self.flights.iter_mut().enumerate() {
                if f.at_contact.is_some() {
                    continue;
                }
                let body = self.fleet.body_mut(i);
                f.airframe.apply(body, dt);
                if let Some(w) = f.disturbance.as_mut() {
                    body.add_force(w.force(dt), false);
                }
            }
            laps.lap(&mut t.forces);
            self.fleet.step();
            laps.lap(&mut t.physics);
            for (i, f) in self.flights.iter_mut().enumerate() {
                if f.at_contact.is_none() && self.fleet.touching_ground(i) {
                    f.at_contact = Some(QuadState::of(self.fleet.body(i)));
                    flying -= 1;
                }
            }
            laps.lap(&mut t.contacts);
            if flying == 0 {
                break;
            }
        }
        for i in 0..n {
            let row = &mut obs[i * d..(i + 1) * d];
            steps[i] = self.finish_step(i, row, &mut laps, &mut t);
        }
        if let Some(times) = self.times.as_mut() {
            times.add(&t);
        }
    }

    /// Vehicle `i`'s episode after its control step (its action is already in its history; it
    /// touched the ground when it has a state at contact): its next observation into `obs`, and
    /// the step's result (its rules and its observation timed by `laps` into `t`).
    fn finish_step(
        &mut self,
        i: usize,
        obs: &mut [f32],
        laps: &mut Laps,
        t: &mut StepTimes,
    ) -> Step {
        self.flights[i].steps += 1;
        let grounded = self.flights[i].at_contact.is_some();

        let mut terms = [0.0f32; 4];
        let s = self.state_of(i);
        let p = s.position;
        if (self.flights[i].target - p).length() <= self.cfg.target_radius {
            self.flights[i].picked += 1;
            terms[2] = self.cfg.reward.pickup;
            self.flights[i].target = self.draw_target(i, p);
        }
        let f = &self.flights[i];
        let r = &self.cfg.reward;
        let d2 = (f.target - p).length_squared();
        terms[0] = r.distance_k * ((-r.distance_a * d2).exp() - r.distance_c);
        terms[1] = r.spin_k * ((-r.spin_a * s.angvel_world.length()).exp() - r.spin_c);
        let out = p.cmplt(Vector::from_array(self.cfg.bounds_min)).any()
            || p.cmpgt(Vector::from_array(self.cfg.bounds_max)).any();
        let terminal = if grounded {
            Some(Outcome::Crashed)
        } else if out {
            Some(Outcome::OutOfBounds)
        } else {
            None
        };
        let enough = f.picked >= self.cfg.success_targets;
        let end = StepEnd::judge(terminal, f.steps, self.max_steps, || {
            if enough {
                Outcome::Reached
            } else {
                Outcome::Timeout
            }
        });
        if end.terminated {
            let max = self.max_steps as f32;
            terms[3] = -r.crash / max * (max - f.steps.min(self.max_steps) as f32);
        }
        let mut info = end.info(end.ended() && enough, f.picked);
        info.distance = Some((f.target - p).length());
        info.terms[..4].copy_from_slice(&terms);
        laps.lap(&mut t.rules);
        self.write_obs(i, obs);
        laps.lap(&mut t.observation);
        end.step(info)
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
        for f in &mut self.flights {
            f.domain.set_strength(strength);
        }
    }

    fn obs_dim(&self) -> usize {
        HEAD_DIM + 4 * self.cfg.action_history + self.flights[0].airframe.rotor_count()
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::unit_box(4)
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        REWARD_TERMS
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.reset_flight(0, seed, obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        assert_eq!(self.flights.len(), 1, "a fleet steps as a WorldGroup");
        let a: [f32; 4] = std::array::from_fn(|i| action.get(i).copied().unwrap_or(f32::NAN));
        let mut steps = [Step::default()];
        self.step_flights(&a, obs, &mut steps);
        steps[0]
    }
}

impl WorldGroup for Waypoints3d {
    fn len(&self) -> usize {
        self.flights.len()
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
        self.reset_flight(i, seed, obs);
    }
    fn step(&mut self, actions: &[f32], obs: &mut [f32], steps: &mut [Step]) {
        self.step_flights(actions, obs, steps);
    }
    fn set_randomize_strength(&mut self, i: usize, strength: f32) {
        self.flights[i].domain.set_strength(strength);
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

/// The registry entry of `waypoints3d`.
pub const KIND: WorldKind = WorldKind {
    make: |c| Box::new(Waypoints3d::new(c)),
    group: Some(|c, n| Box::new(Waypoints3d::fleet(c, n))),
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
        1.0 / self.airframe().control_hz() as f32
    }

    fn sample(&self, action: &[f32]) -> ViewSample {
        let a = |i: usize| clamp_action(action.get(i).copied());
        let r = self.rotation();
        let up = (r * Vector::Z).z.clamp(-1.0, 1.0);
        let speed = self.state_of(0).velocity.length();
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
        Some(self.airframe().action_map())
    }

    fn observation_names(&self) -> Vec<String> {
        let mut names = base_observation_names(self.cfg.action_history);
        names.extend(numbered("rotor_speed", self.airframe().rotor_count()));
        names
    }
}
