//! Typed run configuration: every hyperparameter and reward constant with its default, in one place.
//!
//! A config is a TOML file with one section per concern. Every key has a default (the `Default`
//! impls below are *the* place where defaults are named), unknown keys are rejected, and
//! [`Config::validate`] checks ranges. `--set section.key=value` overrides are applied to the TOML
//! table before it is typed, so they get the same checks and error messages as the file.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

mod waypoints3d;
pub use waypoints3d::{
    RotorResponse, TailsitterConfig, VehicleName, Waypoints3dConfig, Waypoints3dReward,
};

/// The configuration `train` uses when it gets no `--config`: PPO on `landing2d`.
pub const EMBEDDED_DEFAULT: &str = include_str!("../configs/landing2d-ppo.toml");

/// A bad config value: which file, which key, and what was expected. Displays as one line.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// The file (or `--set`, or `<embedded default>`) the value came from.
    pub source: String,
    /// Dotted key path, e.g. `ppo.learning_rate`.
    pub key: String,
    /// What was expected, and what was found.
    pub expected: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.source, self.expected)
        } else {
            write!(f, "{}: key `{}`: {}", self.source, self.key, self.expected)
        }
    }
}

impl std::error::Error for ConfigError {}

/// Which world to train in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvName {
    /// The 2D delivery drone landing on a platform (SPEC 2.1).
    Landing2d,
    /// The two-propeller drone flying a sequence of targets (SPEC 2.2).
    Targets2d,
    /// The quadrotor takes off from the ground and holds (0, 0, 1) m (SPEC 2.3).
    Hover3d,
    /// The quadrotor flies (0, 0, 1) → (1, 1, 2) m past static obstacles (SPEC 2.3).
    Navigate3d,
    /// The quadrotor flies ground → (0, 0, 1) → (1, 1, 2) m past obstacles with one
    /// goal-conditioned policy.
    Mission3d,
    /// Target-to-target flight with the quadrotor or the tailsitter (SPEC 2.4).
    Waypoints3d,
}

impl EnvName {
    /// The name used in configs, checkpoints and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            EnvName::Landing2d => "landing2d",
            EnvName::Targets2d => "targets2d",
            EnvName::Hover3d => "hover3d",
            EnvName::Navigate3d => "navigate3d",
            EnvName::Mission3d => "mission3d",
            EnvName::Waypoints3d => "waypoints3d",
        }
    }
}

/// Which learning algorithm to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlgoName {
    /// Monte Carlo policy gradient over complete episodes (SPEC 4, seed 000).
    Reinforce,
    /// Synchronous advantage actor-critic.
    A2c,
    /// Proximal policy optimisation with a clipped ratio.
    Ppo,
    /// Tabular first-visit Monte Carlo control with ε-greedy exploration (SPEC 4, seed 003).
    Mc,
}

impl AlgoName {
    /// The name used in configs, checkpoints and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            AlgoName::Reinforce => "reinforce",
            AlgoName::A2c => "a2c",
            AlgoName::Ppo => "ppo",
            AlgoName::Mc => "mc",
        }
    }
}

/// The whole resolved configuration of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// World selection and vectorisation.
    pub env: EnvSection,
    /// Algorithm selection, seed, length, evaluation and output.
    pub train: TrainSection,
    /// Network architecture and initialisation.
    pub policy: PolicySection,
    /// Physics and reward constants of `landing2d`.
    pub landing2d: Landing2dConfig,
    /// The quadrotor, its reward and the 3D tasks (`hover3d`, `navigate3d`, `mission3d`).
    pub quad3d: Quad3dConfig,
    /// REINFORCE hyperparameters.
    pub reinforce: ReinforceConfig,
    /// A2C hyperparameters.
    pub a2c: A2cConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Physics, targets and reward constants of `targets2d`.
    pub targets2d: Targets2dConfig,
    /// Tabular Monte Carlo control hyperparameters.
    pub mc: McConfig,
    /// Arena, targets and reward of `waypoints3d`.
    pub waypoints3d: Waypoints3dConfig,
    /// The tailsitter airframe (`waypoints3d.vehicle = "tailsitter"`).
    pub tailsitter: TailsitterConfig,
}

/// `[env]`: which world and how many copies step side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvSection {
    /// The world.
    pub name: EnvName,
    /// Number of worlds stepped side by side.
    pub num_envs: usize,
}

impl Default for EnvSection {
    fn default() -> Self {
        EnvSection {
            name: EnvName::Landing2d,
            num_envs: 8,
        }
    }
}

/// `[train]`: algorithm, seed, budget, evaluation and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSection {
    /// The learning algorithm.
    pub algo: AlgoName,
    /// Seed of every random draw in the run (weights, actions, shuffles, spawns).
    pub seed: u64,
    /// Stop after this many environment steps (summed over worlds).
    pub total_steps: u64,
    /// Evaluate the deterministic policy every this many env steps (0 = only at the end).
    pub eval_every: u64,
    /// Episodes per periodic evaluation (held-out seeds).
    pub eval_episodes: usize,
    /// Parent folder of run directories.
    pub run_root: String,
    /// Threads that compute each PPO minibatch's gradient data-parallel (sweeps run each run on
    /// one). Part of a run's identity: it changes the order of float sums.
    pub threads: usize,
}

impl Default for TrainSection {
    fn default() -> Self {
        TrainSection {
            algo: AlgoName::Ppo,
            seed: 1,
            total_steps: 1_000_000,
            eval_every: 250_000,
            eval_episodes: 100,
            run_root: "checkpoints".to_string(),
            threads: 2,
        }
    }
}

/// Hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, x)
    Relu,
    /// tanh(x), computed as 2·sigmoid(2x) − 1 (faster in candle's CPU backend).
    Tanh,
}

impl Activation {
    /// Name as written in configs and checkpoint metadata.
    pub fn as_str(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
        }
    }
}

/// Weight initialisation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// Orthogonal weights (gain √2 hidden, 0.01 policy head, 1 value head), zero biases.
    Orthogonal,
    /// PyTorch's `nn.Linear` default: uniform ±1/√fan_in for weights and biases.
    Torch,
}

/// `[policy]`: network shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicySection {
    /// Hidden layer sizes of the actor (and of the critic unless `critic_hidden` is set).
    pub hidden: Vec<usize>,
    /// Hidden layer sizes of the critic; empty = same as `hidden`.
    pub critic_hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// LayerNorm after each hidden linear layer (before the activation).
    pub layer_norm: bool,
    /// Actor and critic share the hidden trunk (separate critic by default).
    pub shared_trunk: bool,
    /// Initialisation scheme.
    pub init: Init,
    /// Initial log standard deviation of Gaussian policies.
    pub log_std_init: f32,
    /// Normalise observations with running mean and variance (clipped at ±10).
    pub obs_norm: bool,
}

impl Default for PolicySection {
    fn default() -> Self {
        PolicySection {
            hidden: vec![64, 64],
            critic_hidden: Vec::new(),
            activation: Activation::Tanh,
            layer_norm: false,
            shared_trunk: false,
            init: Init::Orthogonal,
            log_std_init: 0.0,
            obs_norm: true,
        }
    }
}

/// Which reward function `landing2d` pays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LandingReward {
    /// The reference notebook's shaped reward on s' (seed 000); invites hovering.
    Seed,
    /// Potential-based progress Φ(s') − Φ(s) plus terminal bonus/penalty (default).
    Progress,
}

/// How `landing2d` is actuated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LandingActions {
    /// Three on/off thrusters (Bernoulli policy).
    Binary,
    /// Three throttles in [0, 1] (Gaussian policy).
    Continuous,
}

/// `[landing2d]`: the delivery-drone world (SPEC 2.1). Units: metres, seconds, radians.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Landing2dConfig {
    /// Reward function.
    pub reward: LandingReward,
    /// Action set.
    pub actions: LandingActions,
    /// Gravity, m/s².
    pub gravity: f32,
    /// Main thruster acceleration along the body's up axis, m/s².
    pub main_accel: f32,
    /// Angular acceleration of each side thruster, rad/s².
    pub side_angular_accel: f32,
    /// Linear velocity multiplier per 1/60 s frame (1 = no damping).
    pub linear_damping_per_frame: f32,
    /// Angular velocity multiplier per frame.
    pub angular_damping_per_frame: f32,
    /// Fuel in a full tank.
    pub fuel: f32,
    /// Fuel the main thruster burns per frame at full throttle.
    pub main_burn: f32,
    /// Fuel each side thruster burns per frame at full throttle.
    pub side_burn: f32,
    /// Time limit in control steps (truncation).
    pub max_steps: u32,
    /// Physics substeps per 1/60 s control step.
    pub substeps: u32,
    /// Highest touchdown speed that counts as a landing, m/s.
    pub landing_max_speed: f32,
    /// Largest tilt that counts as a landing, degrees.
    pub landing_max_tilt_deg: f32,
    /// Constants of the `progress` reward.
    pub progress: ProgressReward,
    /// Constants of the `seed` reward.
    pub seed_reward: SeedReward,
}

impl Default for Landing2dConfig {
    fn default() -> Self {
        Landing2dConfig {
            reward: LandingReward::Progress,
            actions: LandingActions::Binary,
            gravity: 10.8,
            main_accel: 21.6,
            side_angular_accel: 18.85,
            linear_damping_per_frame: 0.99,
            angular_damping_per_frame: 0.95,
            fuel: 1000.0,
            main_burn: 2.0,
            side_burn: 1.0,
            max_steps: 500,
            substeps: 1,
            landing_max_speed: 1.8,
            landing_max_tilt_deg: 20.0,
            progress: ProgressReward::default(),
            seed_reward: SeedReward::default(),
        }
    }
}

/// `[landing2d.progress]`: r = γ_Φ·Φ(s') − Φ(s) + terminal, Φ = −(k_d·d + k_v·v + k_a·|θ|) with
/// d the distance (m) from the drone's centre to its resting point on the platform, v the speed
/// (m/s) and θ the tilt (rad). (On the observation's normalised units the shaping is 8× weaker
/// and PPO was measured to settle into hovering: 0% landed after 0.9M steps.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProgressReward {
    /// Weight of the normalised distance to the resting point.
    pub k_distance: f32,
    /// Weight of the normalised speed.
    pub k_speed: f32,
    /// Weight of the normalised tilt.
    pub k_tilt: f32,
    /// Discount on Φ(s'); 1 = plain difference (the default, measured to land), 0.99 = textbook.
    pub potential_gamma: f32,
    /// Paid once on landing.
    pub landed_bonus: f32,
    /// Subtracted once on any failure (crash, out of bounds, out of fuel).
    pub failure_penalty: f32,
}

impl Default for ProgressReward {
    fn default() -> Self {
        ProgressReward {
            k_distance: 10.0,
            k_speed: 2.0,
            k_tilt: 1.0,
            potential_gamma: 1.0,
            landed_bonus: 100.0,
            failure_penalty: 100.0,
        }
    }
}

/// `[landing2d.seed_reward]`: the terminal constants of the seed notebook's reward.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeedReward {
    /// Paid on landing, plus `fuel_bonus` × remaining fuel fraction.
    pub landed_bonus: f32,
    /// Paid per unit of remaining fuel fraction on landing.
    pub fuel_bonus: f32,
    /// Subtracted on a crash.
    pub crash_penalty: f32,
    /// Subtracted in addition when the crash is far (normalised distance > 0.3).
    pub far_crash_penalty: f32,
    /// Subtracted when the episode hits its time limit without landing.
    pub timeout_penalty: f32,
}

impl Default for SeedReward {
    fn default() -> Self {
        SeedReward {
            landed_bonus: 500.0,
            fuel_bonus: 100.0,
            crash_penalty: 200.0,
            far_crash_penalty: 100.0,
            timeout_penalty: 500.0,
        }
    }
}

/// `[quad3d]`: the Crazyflie-class quadrotor (SPEC 2.3), its simulation, sensors, reward and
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
    /// Half-width of the command-to-RPM map around hover (fraction of hover RPM).
    pub motor_range: f32,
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
            motor_range: 0.1,
            motor_tau: 0.0,
            rotor_response: RotorResponse::Instant,
            rotor_rate_limit: 0.02,
            drag: [0.0; 3],
            body_half: [0.045, 0.045, 0.015],
            ray_range: 2.0,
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

/// `[quad3d.reward]`: r = Σ weight·term over the seed's terms (004) plus an optional precision
/// term. With e the error to the current target, z* its height, v the velocity:
/// `position` = exp(−‖e‖²), `altitude` = exp(−(z* − z)²), `smoothness` = exp(−‖v‖²),
/// `clearance` = 1 when the nearest obstacle is ≥ `clearance_distance` away (1 without obstacles),
/// `control` = 1 when |roll| and |pitch| are both ≤ `control_tilt_deg`, and
/// `precision` = exp(−‖e‖²/precision_scale²) (not in the seed; weight 0 gives the seed's reward),
/// and `stage` = the number of waypoints already passed (missions only; not in the seed), which
/// keeps the reward from dropping when the goal moves on (without it PPO learns to hover just
/// outside the first waypoint's switch radius).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quad3dReward {
    /// Weight of exp(−‖e‖²).
    pub position: f32,
    /// Weight of exp(−(z* − z)²).
    pub altitude: f32,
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
    /// Distance to the nearest obstacle below which `clearance` pays 0, m.
    pub clearance_distance: f32,
    /// Roll and pitch limit of the `control` term, degrees.
    pub control_tilt_deg: f32,
}

impl Default for Quad3dReward {
    fn default() -> Self {
        Quad3dReward {
            position: 1.0,
            altitude: 0.5,
            smoothness: 0.2,
            clearance: 0.2,
            control: 0.1,
            precision: 1.0,
            precision_scale: 0.1,
            stage: 3.0,
            clearance_distance: 0.2,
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
    /// ([`Config::for_evaluation`]) always starts on the ground.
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

    fn sizes(&self) -> Vec<f32> {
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
/// The default is the seed's combined flight: from the origin (±0.1 m) up to (0, 0, 1) m, then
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
    fn validate(&self, c: &mut Checker) {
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
        c.non_negative("quad3d.motor_tau", self.motor_tau as f64);
        c.positive("quad3d.rotor_rate_limit", self.rotor_rate_limit as f64);
        for v in self.drag {
            c.non_negative("quad3d.drag", v as f64);
        }
        for v in self.body_half {
            c.positive("quad3d.body_half", v as f64);
        }
        c.positive("quad3d.ray_range", self.ray_range as f64);
        let r = &self.reward;
        for (k, v) in [
            ("position", r.position),
            ("altitude", r.altitude),
            ("smoothness", r.smoothness),
            ("clearance", r.clearance),
            ("control", r.control),
            ("precision", r.precision),
            ("stage", r.stage),
        ] {
            c.non_negative(&format!("quad3d.reward.{k}"), v as f64);
        }
        c.positive("quad3d.reward.precision_scale", r.precision_scale as f64);
        c.non_negative(
            "quad3d.reward.clearance_distance",
            r.clearance_distance as f64,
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

/// What REINFORCE subtracts from the return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Baseline {
    /// The mean return of the batch (the seed's choice).
    Mean,
    /// A learned value head V(s).
    Value,
}

/// `[reinforce]`: the seed's Monte Carlo policy gradient (SPEC 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReinforceConfig {
    /// Discount factor.
    pub gamma: f32,
    /// AdamW learning rate.
    pub learning_rate: f64,
    /// AdamW decoupled weight decay (PyTorch's default 0.01).
    pub weight_decay: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Baseline subtracted from returns.
    pub baseline: Baseline,
    /// Weight of the value loss when `baseline = "value"`.
    pub value_coef: f32,
    /// Normalise advantages to zero mean, unit std.
    pub normalize_advantages: bool,
}

impl Default for ReinforceConfig {
    fn default() -> Self {
        ReinforceConfig {
            gamma: 0.99,
            learning_rate: 1e-3,
            weight_decay: 0.01,
            max_grad_norm: 0.5,
            baseline: Baseline::Mean,
            value_coef: 0.5,
            normalize_advantages: true,
        }
    }
}

/// `[a2c]`: synchronous advantage actor-critic (Stable-Baselines3 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct A2cConfig {
    /// Steps per world per update.
    pub n_steps: usize,
    /// Discount factor.
    pub gamma: f32,
    /// GAE λ (1 = n-step returns).
    pub gae_lambda: f32,
    /// RMSprop learning rate.
    pub learning_rate: f64,
    /// RMSprop smoothing constant.
    pub rms_alpha: f64,
    /// RMSprop ε.
    pub rms_eps: f64,
    /// Linearly decay the learning rate to 0 over the run.
    pub lr_decay: bool,
    /// Value-loss weight.
    pub value_coef: f32,
    /// Entropy-bonus weight.
    pub ent_coef: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Normalise advantages per batch.
    pub normalize_advantages: bool,
    /// Scale rewards by the running std of the discounted return (clipped at ±10).
    pub normalize_rewards: bool,
}

impl Default for A2cConfig {
    fn default() -> Self {
        A2cConfig {
            n_steps: 5,
            gamma: 0.99,
            gae_lambda: 1.0,
            learning_rate: 7e-4,
            rms_alpha: 0.99,
            rms_eps: 1e-5,
            lr_decay: false,
            value_coef: 0.5,
            ent_coef: 0.0,
            max_grad_norm: 0.5,
            normalize_advantages: false,
            normalize_rewards: false,
        }
    }
}

/// `[ppo]`: clipped-ratio PPO (CleanRL / Stable-Baselines3 defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Steps per world per rollout.
    pub n_steps: usize,
    /// Discount factor.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// Adam learning rate (start value when decaying).
    pub learning_rate: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Linearly decay the learning rate to 0 over the run.
    pub lr_decay: bool,
    /// Passes over the rollout per update.
    pub epochs: usize,
    /// Samples per minibatch; minibatches cover the whole batch each epoch.
    pub minibatch_size: usize,
    /// Ratio clip ε.
    pub clip: f32,
    /// Clip the value change to ±this (0 = off).
    pub value_clip: f32,
    /// Stop the epochs early when the approximate KL exceeds this (0 = off).
    pub target_kl: f32,
    /// Value-loss weight.
    pub value_coef: f32,
    /// Entropy-bonus weight.
    pub ent_coef: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Normalise advantages per minibatch.
    pub normalize_advantages: bool,
    /// Scale rewards by the running std of the discounted return (clipped at ±10).
    pub normalize_rewards: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            n_steps: 256,
            gamma: 0.99,
            gae_lambda: 0.95,
            learning_rate: 3e-4,
            adam_eps: 1e-5,
            lr_decay: true,
            epochs: 10,
            minibatch_size: 512,
            clip: 0.2,
            value_clip: 0.0,
            target_kl: 0.0,
            value_coef: 0.5,
            ent_coef: 0.01,
            max_grad_norm: 0.5,
            normalize_advantages: true,
            normalize_rewards: false,
        }
    }
}

/// How `targets2d` is actuated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TargetsActions {
    /// Each propeller ∈ {0, 0.25, 0.5, 0.75, 1}: 25 joint actions (categorical policy, Q-table).
    Discrete,
    /// Two throttles (Gaussian policy); action a ∈ [−1, 1] means throttle (a + 1) / 2.
    Continuous,
}

/// `[targets2d]`: the two-propeller drone and its target sequence (SPEC 2.2, seed 003).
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

/// `[mc]`: tabular on-policy first-visit Monte Carlo control with ε-greedy exploration, with the
/// constants of seed 003: ε ← max(ε_min, ε·(1 − ε_decay)) after every episode, starting at 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct McConfig {
    /// Training episodes (`mc` ignores `train.total_steps`).
    pub episodes: u64,
    /// Discount factor γ of the returns.
    pub gamma: f32,
    /// Step size α of Q(s, a) ← Q(s, a) + α (G − Q(s, a)).
    pub alpha: f32,
    /// Exploration rate of the first episode.
    pub epsilon_start: f32,
    /// Exploration never falls below this.
    pub epsilon_min: f32,
    /// Relative decay of ε per episode.
    pub epsilon_decay: f32,
    /// Initial value of every Q(s, a).
    pub q_init: f32,
    /// The state (dx, dy) is truncated to whole metres and clamped to ± this.
    pub state_clamp: u32,
}

impl Default for McConfig {
    fn default() -> Self {
        McConfig {
            episodes: 10_000,
            gamma: 0.9,
            alpha: 0.05,
            epsilon_start: 1.0,
            epsilon_min: 0.1,
            epsilon_decay: 0.001,
            q_init: 0.1,
            state_clamp: 9,
        }
    }
}

/// Collects range violations while validating.
struct Checker<'a> {
    source: &'a str,
    first: Option<ConfigError>,
}

impl Checker<'_> {
    fn check(&mut self, ok: bool, key: &str, expected: impl FnOnce() -> String) {
        if !ok && self.first.is_none() {
            self.first = Some(ConfigError {
                source: self.source.to_string(),
                key: key.to_string(),
                expected: expected(),
            });
        }
    }
    fn positive(&mut self, key: &str, v: f64) {
        self.check(v > 0.0 && v.is_finite(), key, || {
            format!("expected a number > 0, got {v}")
        });
    }
    fn non_negative(&mut self, key: &str, v: f64) {
        self.check(v >= 0.0 && v.is_finite(), key, || {
            format!("expected a number >= 0, got {v}")
        });
    }
    fn unit(&mut self, key: &str, v: f64) {
        self.check((0.0..=1.0).contains(&v), key, || {
            format!("expected a number in [0, 1], got {v}")
        });
    }
    fn at_least(&mut self, key: &str, v: usize, min: usize) {
        self.check(v >= min, key, || {
            format!("expected an integer >= {min}, got {v}")
        });
    }
}

impl Config {
    /// Parses a TOML document (from `source`, used in messages), applies `overrides`
    /// (`section.key=value`), types and validates it.
    pub fn from_toml_str(
        text: &str,
        source: &str,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError {
            source: source.to_string(),
            key: String::new(),
            expected: format!("not valid TOML{}: {}", line_of(text, &e), e.message()),
        })?;
        for item in overrides {
            apply_override(&mut table, item)?;
        }
        let source_for = |path: &str| {
            if overrides
                .iter()
                .any(|o| o.starts_with(path) && !path.is_empty())
            {
                format!("{source} (with --set)")
            } else {
                source.to_string()
            }
        };
        let config: Config =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let path = e.path().to_string();
                let path = if path == "." { String::new() } else { path };
                ConfigError {
                    source: source_for(&path),
                    key: path,
                    expected: e.inner().message().to_string(),
                }
            })?;
        config.validate(source).map_err(|mut e| {
            e.source = source_for(&e.key);
            e
        })?;
        Ok(config)
    }

    /// Reads `path` (or the embedded default when `None`) and applies `overrides`.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Config, ConfigError> {
        match path {
            None => Config::from_toml_str(EMBEDDED_DEFAULT, "<embedded default>", overrides),
            Some(p) => {
                let name = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|e| ConfigError {
                    source: name.clone(),
                    key: String::new(),
                    expected: format!("cannot read config file: {e}"),
                })?;
                Config::from_toml_str(&text, &name, overrides)
            }
        }
    }

    /// The config that held-out evaluation runs: training-only curricula (air starts) off.
    pub fn for_evaluation(&self) -> Config {
        let mut c = self.clone();
        c.quad3d.hover.air_start_fraction = 0.0;
        c.quad3d.mission.air_start_fraction = 0.0;
        c
    }

    /// The world as runs are named after it: the world's name, and for `waypoints3d` its vehicle
    /// too (`waypoints3d-tailsitter`), so that runs of different vehicles never share a name.
    pub fn world_label(&self) -> String {
        match self.env.name {
            EnvName::Waypoints3d => format!(
                "{}-{}",
                self.env.name.as_str(),
                self.waypoints3d.vehicle.as_str()
            ),
            name => name.as_str().to_string(),
        }
    }

    /// The resolved config as TOML (what the run directory and checkpoints record).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a typed config always serialises")
    }

    /// Checks every value's range; the first violation is returned.
    pub fn validate(&self, source: &str) -> Result<(), ConfigError> {
        let mut c = Checker {
            source,
            first: None,
        };
        c.at_least("env.num_envs", self.env.num_envs, 1);
        c.at_least("train.total_steps", self.train.total_steps as usize, 1);
        c.at_least("train.eval_episodes", self.train.eval_episodes, 1);
        c.at_least("train.threads", self.train.threads, 1);
        c.check(!self.policy.hidden.is_empty(), "policy.hidden", || {
            "expected at least one hidden layer size".into()
        });
        for (i, &h) in self
            .policy
            .hidden
            .iter()
            .chain(&self.policy.critic_hidden)
            .enumerate()
        {
            c.check(h >= 1, "policy.hidden", || {
                format!("expected layer sizes >= 1, got {h} at position {i}")
            });
        }
        c.check(
            (-20.0..=2.0).contains(&self.policy.log_std_init),
            "policy.log_std_init",
            || {
                format!(
                    "expected a number in [-20, 2], got {}",
                    self.policy.log_std_init
                )
            },
        );

        let l = &self.landing2d;
        c.non_negative("landing2d.gravity", l.gravity as f64);
        c.non_negative("landing2d.main_accel", l.main_accel as f64);
        c.non_negative("landing2d.side_angular_accel", l.side_angular_accel as f64);
        c.check(
            l.linear_damping_per_frame > 0.0 && l.linear_damping_per_frame <= 1.0,
            "landing2d.linear_damping_per_frame",
            || {
                format!(
                    "expected a number in (0, 1], got {}",
                    l.linear_damping_per_frame
                )
            },
        );
        c.check(
            l.angular_damping_per_frame > 0.0 && l.angular_damping_per_frame <= 1.0,
            "landing2d.angular_damping_per_frame",
            || {
                format!(
                    "expected a number in (0, 1], got {}",
                    l.angular_damping_per_frame
                )
            },
        );
        c.positive("landing2d.fuel", l.fuel as f64);
        c.non_negative("landing2d.main_burn", l.main_burn as f64);
        c.non_negative("landing2d.side_burn", l.side_burn as f64);
        c.at_least("landing2d.max_steps", l.max_steps as usize, 1);
        c.at_least("landing2d.substeps", l.substeps as usize, 1);
        c.positive("landing2d.landing_max_speed", l.landing_max_speed as f64);
        c.positive(
            "landing2d.landing_max_tilt_deg",
            l.landing_max_tilt_deg as f64,
        );
        c.unit(
            "landing2d.progress.potential_gamma",
            l.progress.potential_gamma as f64,
        );

        self.quad3d.validate(&mut c);
        self.waypoints3d.validate(&mut c);
        self.tailsitter.validate(&mut c);

        let r = &self.reinforce;
        c.unit("reinforce.gamma", r.gamma as f64);
        c.positive("reinforce.learning_rate", r.learning_rate);
        c.non_negative("reinforce.weight_decay", r.weight_decay);
        c.positive("reinforce.max_grad_norm", r.max_grad_norm as f64);
        c.non_negative("reinforce.value_coef", r.value_coef as f64);

        let a = &self.a2c;
        c.at_least("a2c.n_steps", a.n_steps, 1);
        c.unit("a2c.gamma", a.gamma as f64);
        c.unit("a2c.gae_lambda", a.gae_lambda as f64);
        c.positive("a2c.learning_rate", a.learning_rate);
        c.unit("a2c.rms_alpha", a.rms_alpha);
        c.positive("a2c.rms_eps", a.rms_eps);
        c.non_negative("a2c.value_coef", a.value_coef as f64);
        c.non_negative("a2c.ent_coef", a.ent_coef as f64);
        c.positive("a2c.max_grad_norm", a.max_grad_norm as f64);

        let p = &self.ppo;
        c.at_least("ppo.n_steps", p.n_steps, 1);
        c.unit("ppo.gamma", p.gamma as f64);
        c.unit("ppo.gae_lambda", p.gae_lambda as f64);
        c.positive("ppo.learning_rate", p.learning_rate);
        c.positive("ppo.adam_eps", p.adam_eps);
        c.at_least("ppo.epochs", p.epochs, 1);
        c.at_least("ppo.minibatch_size", p.minibatch_size, 1);
        c.positive("ppo.clip", p.clip as f64);
        c.non_negative("ppo.value_clip", p.value_clip as f64);
        c.non_negative("ppo.target_kl", p.target_kl as f64);
        c.non_negative("ppo.value_coef", p.value_coef as f64);
        c.non_negative("ppo.ent_coef", p.ent_coef as f64);
        c.positive("ppo.max_grad_norm", p.max_grad_norm as f64);

        let t = &self.targets2d;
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

        let m = &self.mc;
        c.at_least("mc.episodes", m.episodes as usize, 1);
        c.unit("mc.gamma", m.gamma as f64);
        c.check(m.alpha > 0.0 && m.alpha <= 1.0, "mc.alpha", || {
            format!("expected a number in (0, 1], got {}", m.alpha)
        });
        c.unit("mc.epsilon_start", m.epsilon_start as f64);
        c.unit("mc.epsilon_min", m.epsilon_min as f64);
        c.unit("mc.epsilon_decay", m.epsilon_decay as f64);
        c.check(m.q_init.is_finite(), "mc.q_init", || {
            format!("expected a finite number, got {}", m.q_init)
        });
        c.at_least("mc.state_clamp", m.state_clamp as usize, 1);
        match c.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// " at line N" for a TOML parse error, when it has a position.
fn line_of(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!(" at line {line}")
        }
        None => String::new(),
    }
}

/// Applies one `section.key=value` override to the raw table. The value is read as a TOML
/// value (`3e-4`, `true`, `[64, 64]`, `"ppo"`); anything that does not parse is taken as a string.
pub fn apply_override(table: &mut toml::Table, item: &str) -> Result<(), ConfigError> {
    let err = |key: &str, expected: String| ConfigError {
        source: "--set".to_string(),
        key: key.to_string(),
        expected,
    };
    let (path, raw) = item
        .split_once('=')
        .ok_or_else(|| err(item, "expected section.key=value".into()))?;
    let path = path.trim();
    let raw = raw.trim();
    let value: toml::Value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = path.split('.').collect();
    if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(err(path, "expected section.key=value".into()));
    }
    let mut node = table;
    for part in &parts[..parts.len() - 1] {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| err(path, format!("`{part}` is a value, not a section")))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_is_valid() {
        let c = Config::load(None, &[]).unwrap();
        assert_eq!(c.train.algo, AlgoName::Ppo);
        assert_eq!(c.env.name, EnvName::Landing2d);
    }

    #[test]
    fn overrides_apply_and_are_checked() {
        let c = Config::from_toml_str("", "x.toml", &["ppo.learning_rate=1e-3".into()]).unwrap();
        assert_eq!(c.ppo.learning_rate, 1e-3);
        let e = Config::from_toml_str("", "x.toml", &["ppo.learning_rate=-1".into()]).unwrap_err();
        assert_eq!(e.key, "ppo.learning_rate");
        let e = Config::from_toml_str("", "x.toml", &["ppo.lr=1".into()]).unwrap_err();
        assert!(e.expected.contains("unknown field"), "{e}");
    }

    #[test]
    fn resolved_config_round_trips() {
        let c = Config::default();
        let back = Config::from_toml_str(&c.to_toml(), "resolved", &[]).unwrap();
        assert_eq!(c, back);
    }
}
