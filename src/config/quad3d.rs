//! `[quad3d]`: the quadrotor, its sensors, reward and tasks, and the obstacles of the course
//! (plain data: their rapier shapes are built in `worlds::quad3d`). Defaults are named here.

use super::{Checker, RotorResponse};
use serde::{Deserialize, Serialize};

/// `[quad3d]`: the Crazyflie-class quadrotor, its simulation, sensors, reward and
/// success rule, shared by `hover3d`, `navigate3d` and `mission3d`; each task has its own
/// sub-section. Units: kg, m, s, N, RPM, degrees where the name says so.
///
/// Motor commands a ∈ [−1, 1] map to RPM as `rpm = hover_rpm · (1 + motor_range · a)`, clamped to
/// [0, max_rpm], so a = 0 hovers and the policy's first guess (a ≈ 0) is already a hover.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quad3dConfig {
    /// Mass, kg.
    pub mass: f32,
    /// Distance from the centre to each rotor, m (X layout: rotors on the diagonals).
    pub arm: f32,
    /// Principal moments of inertia (x, y, z), kg·m².
    pub inertia: [f32; 3],
    /// Thrust coefficient kf: thrust = kf·ω², N/RPM².
    pub kf: f32,
    /// Yaw-torque coefficient km: torque = km·ω², N·m/RPM².
    pub km: f32,
    /// Maximum total thrust over weight (sets max_rpm = hover_rpm·√ratio).
    pub thrust_to_weight: f32,
    /// Gravity, m/s².
    pub gravity: f32,
    /// Physics steps per second.
    pub physics_hz: u32,
    /// Control steps per second (must divide `physics_hz`).
    pub control_hz: u32,
    /// How an action becomes rotor commands: `rpm_around_hover` (rpm = hover_rpm·(1 +
    /// motor_range·a), clamped to [0, max_rpm]) or `thrust_fraction` (a = −1…1 → each rotor's
    /// thrust 0…its maximum, rpm = max_rpm·√((a + 1)/2)).
    pub action_map: ActionMapKind,
    /// Half-width of the command-to-RPM map around hover (fraction of hover RPM), for
    /// `action_map = "rpm_around_hover"`.
    pub motor_range: f32,
    /// Expo of the `rpm_around_hover` map, as on a radio transmitter's sticks: the command a
    /// becomes (1 − e)·a + e·a³ before it is scaled by `motor_range`, so the map is finer near
    /// hover (its slope there (1 − e)·motor_range) and keeps its full range at a = ±1. 0 = linear.
    pub motor_expo: f32,
    /// Past actions in the observation: the last `action_history` actions, newest first
    /// (1 = the previous action only).
    pub action_history: usize,
    /// Adds the goal error's leaky integral to the observation (`goal_error_integral_x|y|z`,
    /// m·s, in the observation's frame, of the error as the sensors read it): ∫e dt forgetting
    /// with this time constant, s (0 = off). It is a PID's integral action: a steady offset — a
    /// heavier airframe, weaker rotors, a steady wind — builds it up, so a policy can learn to
    /// cancel what the present state alone does not tell apart.
    pub error_integral_s: f32,
    /// First-order motor time constant, s (0 = rotors reach the commanded RPM at once).
    pub motor_tau: f32,
    /// How the rotors follow their commands (`rate_limited` clamps each control step's command
    /// to within `rotor_rate_limit` × hover RPM of the current speed).
    pub rotor_response: RotorResponse,
    /// With `rate_limited`: largest change of rotor speed per control step, fraction of hover RPM.
    pub rotor_rate_limit: f32,
    /// Linear body drag per body axis (x, y, z), N·s/m (0 = no drag).
    pub drag: [f32; 3],
    /// Half extents of the body's collision box (x, y, z), m.
    pub body_half: [f32; 3],
    /// Length of the range-finder rays (obstacle tasks), m.
    pub ray_range: f32,
    /// Horizontal range-finder rays of obstacle tasks, evenly spread from +x (besides one up
    /// and one down). The default 8 leave 45° between rays, 0.8 m apart at 1 m: a 0.2 m pillar
    /// can hide between them until it is 0.25 m away.
    pub horizontal_rays: usize,
    /// Half-width of the horizontal range finders' beams, m: 0 casts thin rays; above 0 each
    /// horizontal reading is how far a ball of this radius travels before it touches an obstacle
    /// (the ground ignored), so no obstacle narrower than the gap between rays hides between
    /// them. The up and down rays stay thin.
    pub ray_radius: f32,
    /// Rays per horizontal range-finder reading, spread evenly across the reading's sector
    /// (360° / `horizontal_rays`, centred on its direction); the reading is the nearest hit
    /// among them. The default 1 casts one ray; 3 of the default 8 readings cast at −15°, 0°
    /// and +15° of each, so nothing wider than the gap between two rays of one sector hides
    /// between the readings, and the observation keeps its size.
    pub ray_fan: usize,
    /// Elevations of tilted range finders of obstacle tasks, degrees (up positive): each adds
    /// `tilted_ray_azimuths` rays tilted by it (by default four, towards +x, +y, −x and −y),
    /// which see the top of an obstacle ahead or what lies above or below the flight; none by
    /// default.
    pub tilted_rays_deg: Vec<f32>,
    /// Rays per tilted elevation, evenly spread from +x: the default 4 look towards +x, +y, −x
    /// and −y; 8 leave 45° between them, like the default horizontal rays.
    pub tilted_ray_azimuths: usize,
    /// Reward weights and shapes.
    pub reward: Quad3dReward,
    /// Radius around the final target that counts as there, m.
    pub success_radius: f32,
    /// The drone must stay within `success_radius` for this last part of the episode, s.
    pub success_hold_s: f32,
    /// Tilt (angle of the body's up axis from vertical) that ends the episode as lost, degrees.
    pub max_tilt_deg: f32,
    /// `hover3d`: takeoff and hold.
    pub hover: Hover3dConfig,
    /// `navigate3d`: past obstacles to a goal.
    pub navigate: Navigate3dConfig,
    /// `mission3d`: ground to the final goal through a waypoint.
    pub mission: Mission3dConfig,
}

impl Default for Quad3dConfig {
    fn default() -> Self {
        Quad3dConfig {
            mass: 0.027,
            arm: 0.0397,
            inertia: [1.4e-5, 1.4e-5, 2.17e-5],
            kf: 3.16e-10,
            km: 7.94e-12,
            thrust_to_weight: 2.25,
            gravity: 9.8,
            physics_hz: 240,
            control_hz: 30,
            action_map: ActionMapKind::RpmAroundHover,
            motor_range: 0.1,
            motor_expo: 0.0,
            action_history: 1,
            error_integral_s: 0.0,
            motor_tau: 0.0,
            rotor_response: RotorResponse::Instant,
            rotor_rate_limit: 0.02,
            drag: [0.0; 3],
            body_half: [0.045, 0.045, 0.015],
            ray_range: 2.0,
            horizontal_rays: 8,
            ray_radius: 0.0,
            ray_fan: 1,
            tilted_rays_deg: Vec::new(),
            tilted_ray_azimuths: 4,
            reward: Quad3dReward::default(),
            success_radius: 0.1,
            success_hold_s: 1.0,
            max_tilt_deg: 60.0,
            hover: Hover3dConfig::default(),
            navigate: Navigate3dConfig::default(),
            mission: Mission3dConfig::default(),
        }
    }
}

/// The expo curve of `quad3d.motor_expo`: (1 − e)·a + e·a³, odd and increasing for e < 1, equal
/// to a at a = 0 and ±1.
pub fn expo_curve(a: f32, expo: f32) -> f32 {
    (1.0 - expo) * a + expo * a * a * a
}

/// The inverse of [`expo_curve`] on [−1, 1]: the a whose curve is `y` (y clamped to [−1, 1]).
pub fn inverse_expo_curve(y: f32, expo: f32) -> f32 {
    let y = y.clamp(-1.0, 1.0);
    if expo <= 0.0 {
        return y;
    }
    // Newton from a = y: the curve is convex on one side of 0 and concave on the other, so the
    // iteration moves monotonically towards the root; a dozen steps reach f32 precision.
    let mut a = y;
    for _ in 0..12 {
        let slope = (1.0 - expo) + 3.0 * expo * a * a;
        let step = (expo_curve(a, expo) - y) / slope;
        a -= step;
        if step.abs() < 1e-7 {
            break;
        }
    }
    a.clamp(-1.0, 1.0)
}

/// The longest action history an observation may carry, in control steps.
pub const MAX_ACTION_HISTORY: usize = 64;

/// How a 3D vehicle's action a ∈ [−1, 1] becomes a rotor command (checkpoints record it as the
/// `action_map` metadata).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMapKind {
    /// rpm = hover_rpm·(1 + motor_range·a), clamped to [0, max_rpm]: a = 0 hovers.
    RpmAroundHover,
    /// Each rotor's thrust from 0 (a = −1) to its maximum (a = 1), linear in a:
    /// rpm = max_rpm·√((a + 1)/2).
    ThrustFraction,
}

impl ActionMapKind {
    /// The name configs and the `action_map` metadata use.
    pub fn as_str(self) -> &'static str {
        match self {
            ActionMapKind::RpmAroundHover => "rpm_around_hover",
            ActionMapKind::ThrustFraction => "thrust_fraction",
        }
    }
}

/// `[quad3d.reward]`: r = Σ weight·term over the paper's terms (“Autonomous Drone Takeoff and Navigation Using Reinforcement Learning”) plus an optional precision
/// term. With e the error to the current target, z* its height, v the velocity:
/// `position` = exp(−‖e‖²), `altitude` = exp(−(z* − z)²/altitude_scale²) (scale 1 m by default), `smoothness` = exp(−‖v‖²),
/// `clearance` = 1 when the nearest obstacle is ≥ `clearance_distance` away (1 without obstacles),
/// `control` = 1 when |roll| and |pitch| are both ≤ `control_tilt_deg`, and
/// `precision` = exp(−‖e‖²/precision_scale²) (not in the paper; weight 0 gives the paper's reward),
/// `stage` = the number of waypoints already passed (missions only; not in the paper), which
/// keeps the reward from dropping when the goal moves on (without it PPO learns to hover just
/// outside the first waypoint's switch radius), and two penalties that are not in the paper
/// and are off by default: `action_rate` = −‖a_t − a_{t−1}‖², the action-smoothness
/// regulariser of SimpleFlight ("What Matters in Learning a Zero-Shot Sim-to-Real RL Policy for
/// Quadrotor Control"), and `angular_velocity` = −‖ω‖² (body rates, rad/s), as in the reward of
/// "Learning to Fly in Seconds". `progress` (off by default) pays the closing speed towards the
/// current goal, (‖e_{t−1}‖ − ‖e_t‖)·control_hz in m/s up to `progress_speed`: potential-based
/// shaping with potential −‖e‖ (Ng, Harada and Russell, "Policy Invariance under Reward Transformations"), which
/// still pulls where exp(−‖e‖²) has gone flat, on legs of several metres. `overspeed` (off by
/// default) = −max(0, ‖v‖ − `speed_limit`)²: a delivery flown no faster than its range finders
/// can warn of an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quad3dReward {
    /// Weight of exp(−‖e‖²).
    pub position: f32,
    /// Weight of exp(−(z* − z)²/altitude_scale²).
    pub altitude: f32,
    /// Height scale of the altitude term, m (1 gives the paper's exp(−(z* − z)²); a smaller one
    /// holds the flight closer to the goal's height, the plane the horizontal range finders see).
    pub altitude_scale: f32,
    /// Weight of exp(−‖v‖²).
    pub smoothness: f32,
    /// Weight of the clearance indicator.
    pub clearance: f32,
    /// Weight of the attitude indicator.
    pub control: f32,
    /// Weight of exp(−‖e‖²/precision_scale²).
    pub precision: f32,
    /// Length scale of the precision term, m.
    pub precision_scale: f32,
    /// Weight of the stage term (per step, per waypoint passed).
    pub stage: f32,
    /// Weight of the action-rate penalty −‖a_t − a_{t−1}‖² (this and the previous control
    /// step's clamped actions; zero before the first).
    pub action_rate: f32,
    /// Weight of the body-rate penalty −‖ω‖², ω in rad/s.
    pub angular_velocity: f32,
    /// Weight of the progress term: the closing speed towards the current goal, m/s.
    pub progress: f32,
    /// The progress term pays closing speeds up to this one, m/s: faster flight earns nothing
    /// more (it tilts the airframe towards its limit).
    pub progress_speed: f32,
    /// Weight of the overspeed penalty −max(0, ‖v‖ − `speed_limit`)², v in m/s.
    pub overspeed: f32,
    /// The speed above which `overspeed` penalises, m/s.
    pub speed_limit: f32,
    /// Distance to the nearest obstacle below which `clearance` pays 0, m.
    pub clearance_distance: f32,
    /// Charged once, in the `clearance` term, on the step the drone hits an obstacle (0 = not
    /// at all: a collision then costs only the reward the episode would have gone on earning).
    pub collision_penalty: f32,
    /// Roll and pitch limit of the `control` term, degrees.
    pub control_tilt_deg: f32,
}

impl Default for Quad3dReward {
    fn default() -> Self {
        Quad3dReward {
            position: 1.0,
            altitude: 0.5,
            altitude_scale: 1.0,
            smoothness: 0.2,
            clearance: 0.2,
            control: 0.1,
            precision: 1.0,
            precision_scale: 0.1,
            stage: 3.0,
            action_rate: 0.0,
            angular_velocity: 0.0,
            progress: 0.0,
            progress_speed: 0.5,
            overspeed: 0.0,
            speed_limit: 1.0,
            clearance_distance: 0.2,
            collision_penalty: 0.0,
            control_tilt_deg: 30.0,
        }
    }
}

/// `[quad3d.hover]`: start at rest on the ground at x, y ∈ [−spawn_xy, spawn_xy], reach `target`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hover3dConfig {
    /// The target, m.
    pub target: [f32; 3],
    /// Half-width of the square of ground spawns, m.
    pub spawn_xy: f32,
    /// Training curriculum: this fraction of training episodes starts at rest in the air
    /// (x, y in the spawn square, z ∈ [0.25, 2] m) instead of on the ground. Evaluation
    /// ([`Config::for_evaluation`](super::Config::for_evaluation)) always starts on the ground.
    pub air_start_fraction: f32,
    /// Episode length, s (truncation).
    pub duration_s: f32,
    /// Lower corner of the bounds, m.
    pub bounds_min: [f32; 3],
    /// Upper corner of the bounds, m.
    pub bounds_max: [f32; 3],
}

impl Default for Hover3dConfig {
    fn default() -> Self {
        Hover3dConfig {
            target: [0.0, 0.0, 1.0],
            spawn_xy: 1.0,
            air_start_fraction: 0.0,
            duration_s: 5.0,
            bounds_min: [-2.5, -2.5, -0.5],
            bounds_max: [2.5, 2.5, 3.0],
        }
    }
}

/// A static obstacle of `navigate3d` / `mission3d`. Cylinders and capsules stand upright (axis z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum Obstacle {
    /// An axis-aligned box.
    Box {
        /// Centre, m.
        centre: [f32; 3],
        /// Half extents, m.
        half_extents: [f32; 3],
    },
    /// A ball.
    Sphere {
        /// Centre, m.
        centre: [f32; 3],
        /// Radius, m.
        radius: f32,
    },
    /// An upright cylinder.
    Cylinder {
        /// Centre, m.
        centre: [f32; 3],
        /// Radius, m.
        radius: f32,
        /// Half of the height, m.
        half_height: f32,
    },
    /// An upright capsule (half_height is that of its straight part).
    Capsule {
        /// Centre, m.
        centre: [f32; 3],
        /// Radius, m.
        radius: f32,
        /// Half of the straight part's height, m.
        half_height: f32,
    },
}

impl Obstacle {
    /// Centre of the obstacle, m.
    pub fn centre(&self) -> [f32; 3] {
        match self {
            Obstacle::Box { centre, .. }
            | Obstacle::Sphere { centre, .. }
            | Obstacle::Cylinder { centre, .. }
            | Obstacle::Capsule { centre, .. } => *centre,
        }
    }

    /// The obstacle's sizes (half extents, or radius and half height), m.
    pub(crate) fn sizes(&self) -> Vec<f32> {
        match self {
            Obstacle::Box { half_extents, .. } => half_extents.to_vec(),
            Obstacle::Sphere { radius, .. } => vec![*radius],
            Obstacle::Cylinder {
                radius,
                half_height,
                ..
            }
            | Obstacle::Capsule {
                radius,
                half_height,
                ..
            } => vec![*radius, *half_height],
        }
    }
}

/// The default obstacle course between (0, 0, 1) and (1, 1, 2): a ball on the straight line, a
/// pillar, a box and a capsule.
pub fn default_obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle::Sphere {
            centre: [0.5, 0.5, 1.5],
            radius: 0.2,
        },
        Obstacle::Cylinder {
            centre: [0.25, 0.95, 1.0],
            radius: 0.08,
            half_height: 1.0,
        },
        Obstacle::Box {
            centre: [1.0, 0.35, 1.5],
            half_extents: [0.1, 0.1, 0.4],
        },
        Obstacle::Capsule {
            centre: [0.8, -0.1, 0.8],
            radius: 0.07,
            half_height: 0.3,
        },
    ]
}

/// `[quad3d.navigate]`: start hovering near `start`, fly to `target` past `obstacles`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Navigate3dConfig {
    /// Start position, m.
    pub start: [f32; 3],
    /// Each start coordinate is jittered uniformly by ± this, m (0 = always the same start).
    pub start_jitter: f32,
    /// The goal, m.
    pub target: [f32; 3],
    /// Episode length, s (truncation).
    pub duration_s: f32,
    /// Lower corner of the bounds, m.
    pub bounds_min: [f32; 3],
    /// Upper corner of the bounds, m.
    pub bounds_max: [f32; 3],
    /// Static obstacles (`[[quad3d.navigate.obstacles]]`, `shape` = box | sphere | cylinder |
    /// capsule).
    pub obstacles: Vec<Obstacle>,
}

impl Default for Navigate3dConfig {
    fn default() -> Self {
        Navigate3dConfig {
            start: [0.0, 0.0, 1.0],
            start_jitter: 0.1,
            target: [1.0, 1.0, 2.0],
            duration_s: 15.0,
            bounds_min: [-1.5, -1.5, -0.5],
            bounds_max: [2.5, 2.5, 3.5],
            obstacles: default_obstacles(),
        }
    }
}

/// `[quad3d.mission]`: start on the ground, fly through `waypoints` (the goal switches when the
/// drone is within `switch_radius`) to the last one, past `obstacles`; one goal-conditioned policy.
/// The default is the paper's combined flight: from the origin (±0.1 m) up to (0, 0, 1) m, then
/// on to (1, 1, 2) m. (From spawns spread over x, y ∈ [−1, 1] m PPO was measured at 0% after
/// 3M steps, with or without the waypoint at (0, 0, 1).)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mission3dConfig {
    /// Half-width of the square of ground spawns around the origin, m.
    pub spawn_xy: f32,
    /// Training curriculum, as in `[quad3d.hover]`: the fraction of training episodes that
    /// start in the air; evaluation always starts on the ground.
    pub air_start_fraction: f32,
    /// Goals in order; success is judged on the last one.
    pub waypoints: Vec<[f32; 3]>,
    /// Distance at which the goal moves on to the next waypoint, m.
    pub switch_radius: f32,
    /// Episode length, s (truncation).
    pub duration_s: f32,
    /// Lower corner of the bounds, m.
    pub bounds_min: [f32; 3],
    /// Upper corner of the bounds, m.
    pub bounds_max: [f32; 3],
    /// Static obstacles, as in `[quad3d.navigate]`.
    pub obstacles: Vec<Obstacle>,
}

impl Default for Mission3dConfig {
    fn default() -> Self {
        Mission3dConfig {
            spawn_xy: 0.1,
            air_start_fraction: 0.0,
            waypoints: vec![[0.0, 0.0, 1.0], [1.0, 1.0, 2.0]],
            switch_radius: 0.2,
            duration_s: 20.0,
            bounds_min: [-1.5, -1.5, -0.5],
            bounds_max: [2.5, 2.5, 3.5],
            obstacles: default_obstacles(),
        }
    }
}

impl Quad3dConfig {
    /// Checks the `[quad3d]` ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.positive("quad3d.mass", self.mass as f64);
        c.positive("quad3d.arm", self.arm as f64);
        for (i, v) in self.inertia.iter().enumerate() {
            c.check(*v > 0.0, "quad3d.inertia", || {
                format!("expected moments > 0, got {v} at position {i}")
            });
        }
        c.positive("quad3d.kf", self.kf as f64);
        c.non_negative("quad3d.km", self.km as f64);
        c.check(
            self.thrust_to_weight > 1.0,
            "quad3d.thrust_to_weight",
            || format!("expected a number > 1, got {}", self.thrust_to_weight),
        );
        c.non_negative("quad3d.gravity", self.gravity as f64);
        c.at_least("quad3d.control_hz", self.control_hz as usize, 1);
        c.check(
            self.physics_hz >= self.control_hz
                && self.control_hz > 0
                && self.physics_hz.is_multiple_of(self.control_hz),
            "quad3d.physics_hz",
            || {
                format!(
                    "expected a multiple of control_hz ({}), got {}",
                    self.control_hz, self.physics_hz
                )
            },
        );
        c.check(
            self.motor_range > 0.0 && self.motor_range <= 1.0,
            "quad3d.motor_range",
            || format!("expected a number in (0, 1], got {}", self.motor_range),
        );
        c.check(
            (0.0..1.0).contains(&self.motor_expo),
            "quad3d.motor_expo",
            || format!("expected a number in [0, 1), got {}", self.motor_expo),
        );
        c.non_negative("quad3d.motor_tau", self.motor_tau as f64);
        c.check(
            (1..=MAX_ACTION_HISTORY).contains(&self.action_history),
            "quad3d.action_history",
            || {
                format!(
                    "expected an integer in [1, {MAX_ACTION_HISTORY}], got {}",
                    self.action_history
                )
            },
        );
        c.positive("quad3d.rotor_rate_limit", self.rotor_rate_limit as f64);
        c.non_negative("quad3d.error_integral_s", self.error_integral_s as f64);
        for v in self.drag {
            c.non_negative("quad3d.drag", v as f64);
        }
        for v in self.body_half {
            c.positive("quad3d.body_half", v as f64);
        }
        c.positive("quad3d.ray_range", self.ray_range as f64);
        c.check(
            (0.0..=0.5).contains(&self.ray_radius),
            "quad3d.ray_radius",
            || format!("expected 0 to 0.5 m, got {}", self.ray_radius),
        );
        c.check((1..=9).contains(&self.ray_fan), "quad3d.ray_fan", || {
            format!("expected 1 to 9 rays per reading, got {}", self.ray_fan)
        });
        c.check(
            (4..=64).contains(&self.horizontal_rays),
            "quad3d.horizontal_rays",
            || format!("expected 4 to 64 rays, got {}", self.horizontal_rays),
        );
        c.check(
            self.tilted_rays_deg.len() <= 4
                && self
                    .tilted_rays_deg
                    .iter()
                    .all(|e| e.abs() > 0.0 && e.abs() < 90.0),
            "quad3d.tilted_rays_deg",
            || {
                format!(
                    "expected at most 4 elevations, each between -90 and 90 degrees and not 0, \
                     got {:?}",
                    self.tilted_rays_deg
                )
            },
        );
        c.check(
            (1..=64).contains(&self.tilted_ray_azimuths),
            "quad3d.tilted_ray_azimuths",
            || format!("expected 1 to 64 rays, got {}", self.tilted_ray_azimuths),
        );
        let r = &self.reward;
        for (k, v) in [
            ("position", r.position),
            ("altitude", r.altitude),
            ("smoothness", r.smoothness),
            ("clearance", r.clearance),
            ("control", r.control),
            ("precision", r.precision),
            ("stage", r.stage),
            ("action_rate", r.action_rate),
            ("angular_velocity", r.angular_velocity),
            ("progress", r.progress),
            ("overspeed", r.overspeed),
        ] {
            c.non_negative(&format!("quad3d.reward.{k}"), v as f64);
        }
        c.positive("quad3d.reward.precision_scale", r.precision_scale as f64);
        c.positive("quad3d.reward.progress_speed", r.progress_speed as f64);
        c.positive("quad3d.reward.speed_limit", r.speed_limit as f64);
        c.positive("quad3d.reward.altitude_scale", r.altitude_scale as f64);
        c.non_negative(
            "quad3d.reward.clearance_distance",
            r.clearance_distance as f64,
        );
        c.non_negative(
            "quad3d.reward.collision_penalty",
            r.collision_penalty as f64,
        );
        c.positive("quad3d.reward.control_tilt_deg", r.control_tilt_deg as f64);
        c.positive("quad3d.success_radius", self.success_radius as f64);
        c.non_negative("quad3d.success_hold_s", self.success_hold_s as f64);
        c.positive("quad3d.max_tilt_deg", self.max_tilt_deg as f64);
        let bounds = |c: &mut Checker, key: &str, lo: [f32; 3], hi: [f32; 3]| {
            c.check(lo.iter().zip(&hi).all(|(a, b)| a < b), key, || {
                format!("expected bounds_min < bounds_max on every axis, got {lo:?} and {hi:?}")
            });
        };
        let h = &self.hover;
        c.non_negative("quad3d.hover.spawn_xy", h.spawn_xy as f64);
        c.unit(
            "quad3d.hover.air_start_fraction",
            h.air_start_fraction as f64,
        );
        c.positive("quad3d.hover.duration_s", h.duration_s as f64);
        bounds(c, "quad3d.hover.bounds_max", h.bounds_min, h.bounds_max);
        let n = &self.navigate;
        c.non_negative("quad3d.navigate.start_jitter", n.start_jitter as f64);
        c.positive("quad3d.navigate.duration_s", n.duration_s as f64);
        bounds(c, "quad3d.navigate.bounds_max", n.bounds_min, n.bounds_max);
        let m = &self.mission;
        c.non_negative("quad3d.mission.spawn_xy", m.spawn_xy as f64);
        c.unit(
            "quad3d.mission.air_start_fraction",
            m.air_start_fraction as f64,
        );
        c.check(!m.waypoints.is_empty(), "quad3d.mission.waypoints", || {
            "expected at least one waypoint".into()
        });
        c.positive("quad3d.mission.switch_radius", m.switch_radius as f64);
        c.positive("quad3d.mission.duration_s", m.duration_s as f64);
        bounds(c, "quad3d.mission.bounds_max", m.bounds_min, m.bounds_max);
        for (key, list) in [
            ("quad3d.navigate.obstacles", &n.obstacles),
            ("quad3d.mission.obstacles", &m.obstacles),
        ] {
            for (i, o) in list.iter().enumerate() {
                c.check(o.sizes().iter().all(|&s| s > 0.0), key, || {
                    format!("expected positive sizes, obstacle {i} has {:?}", o.sizes())
                });
            }
        }
    }
}
