//! `[waypoints3d]` and `[tailsitter]`: target-to-target flight (after Domitran and Bagić Babac, “The Use of Deep Reinforcement Learning for Flying a Drone”) and the
//! two-rotor tailsitter that can fly it. Defaults are named here and nowhere else.

use super::Checker;
use serde::{Deserialize, Serialize};

/// How a rotor's speed follows its command, for either vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotorResponse {
    /// The rotor reaches the commanded speed at once (the paper's first model).
    Instant,
    /// The rotor's speed changes by at most `rotor_rate_limit` × hover speed per control step
    /// (the paper's "delayed" model).
    RateLimited,
}

impl RotorResponse {
    /// The name used in configs and sweep cells.
    pub fn as_str(self) -> &'static str {
        match self {
            RotorResponse::Instant => "instant",
            RotorResponse::RateLimited => "rate_limited",
        }
    }
}

/// Which airframe flies `waypoints3d`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleName {
    /// The Crazyflie-class quadrotor of `[quad3d]`.
    Quadrotor,
    /// The two-rotor, two-elevon tailsitter of `[tailsitter]`.
    Tailsitter,
}

impl VehicleName {
    /// The name used in configs and checkpoints.
    pub fn as_str(self) -> &'static str {
        match self {
            VehicleName::Quadrotor => "quadrotor",
            VehicleName::Tailsitter => "tailsitter",
        }
    }
}

/// `[waypoints3d]`: the arena, the target sphere and the episode. The vehicle starts at rest in
/// the air at `start` (each coordinate jittered by ±`start_jitter`); a target is drawn uniformly
/// in the box `target_min`..`target_max`, at least `min_target_distance` from the vehicle; when
/// the vehicle's centre comes within `target_radius` of it, that is a pickup and the next target
/// is drawn. Touching the ground or leaving `bounds_min`..`bounds_max` ends the episode; the time
/// limit `duration_s` truncates it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Waypoints3dConfig {
    /// The airframe.
    pub vehicle: VehicleName,
    /// Episode length, s (30 s in the measure of targets per episode).
    pub duration_s: f32,
    /// Nominal start, m.
    pub start: [f32; 3],
    /// Start jitter per coordinate, m.
    pub start_jitter: f32,
    /// Lower corner of the box targets are drawn in, m.
    pub target_min: [f32; 3],
    /// Upper corner of the box targets are drawn in, m.
    pub target_max: [f32; 3],
    /// Radius of the target sphere: a pickup when the vehicle's centre is inside it, m.
    pub target_radius: f32,
    /// A new target is drawn at least this far from the vehicle, m.
    pub min_target_distance: f32,
    /// Lower corner of the bounds, m.
    pub bounds_min: [f32; 3],
    /// Upper corner of the bounds, m.
    pub bounds_max: [f32; 3],
    /// An episode counts as a success when it picks up at least this many targets.
    pub success_targets: u32,
    /// Past actions in the observation, newest first (1 = the previous action only).
    pub action_history: usize,
    /// Reward constants.
    pub reward: Waypoints3dReward,
}

impl Default for Waypoints3dConfig {
    fn default() -> Self {
        Waypoints3dConfig {
            vehicle: VehicleName::Quadrotor,
            duration_s: 30.0,
            start: [0.0, 0.0, 1.5],
            start_jitter: 0.2,
            target_min: [-1.5, -1.5, 0.5],
            target_max: [1.5, 1.5, 2.5],
            target_radius: 0.2,
            min_target_distance: 1.0,
            bounds_min: [-3.0, -3.0, -0.5],
            bounds_max: [3.0, 3.0, 4.0],
            success_targets: 5,
            action_history: 1,
            reward: Waypoints3dReward::default(),
        }
    }
}

/// `[waypoints3d.reward]`: the paper's reward (its equations 7 and 8). Per step
/// `distance` = k_d·(e^(−a_d·d²) − c_d) with d the distance to the target, m, and
/// `spin` = k_w·(e^(−a_w·|ω|) − c_w) with |ω| the angular speed, rad/s; `pickup` pays
/// `pickup` on the step of each pickup; `crash` pays (−c/maxStep)·(maxStep − steps flown) once,
/// on touching the ground or leaving the bounds.
///
/// With c_d = c_w = 1 the shaping is never positive, so lingering next to a target earns nothing
/// and only pickups pay; `crash` ≥ maxStep·(k_d·c_d + k_w·c_w) makes crashing early never cheaper
/// than flying on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Waypoints3dReward {
    /// k_d: scale of the distance term.
    pub distance_k: f32,
    /// a_d: steepness of the distance term, 1/m².
    pub distance_a: f32,
    /// c_d: offset of the distance term.
    pub distance_c: f32,
    /// k_w: scale of the angular-speed term.
    pub spin_k: f32,
    /// a_w: steepness of the angular-speed term, s/rad.
    pub spin_a: f32,
    /// c_w: offset of the angular-speed term.
    pub spin_c: f32,
    /// Reward of one pickup.
    pub pickup: f32,
    /// c of the crash penalty (paid in full for a crash on the first step).
    pub crash: f32,
}

impl Default for Waypoints3dReward {
    fn default() -> Self {
        Waypoints3dReward {
            distance_k: 0.1,
            distance_a: 0.5,
            distance_c: 1.0,
            spin_k: 0.05,
            spin_a: 0.5,
            spin_c: 1.0,
            pickup: 10.0,
            crash: 150.0,
        }
    }
}

/// `[tailsitter]`: a flat wing standing on its tail, two rotors pulling along the nose and two
/// elevons in their wash. Body frame: z along the nose (thrust), y along the left wing, x out of
/// the belly (x = y × z); standing on its tail the nose points up, so a level hover is the
/// identity orientation. Units: kg, m, s, N, RPM. The model and what each constant does are
/// documented in `src/worlds/vehicles/tailsitter.rs`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TailsitterConfig {
    /// Mass, kg.
    pub mass: f32,
    /// Principal moments of inertia (x belly, y span, z nose), kg·m².
    pub inertia: [f32; 3],
    /// Gravity, m/s².
    pub gravity: f32,
    /// Physics steps per second.
    pub physics_hz: u32,
    /// Control steps per second (must divide `physics_hz`).
    pub control_hz: u32,
    /// Rotor thrust coefficient kf: thrust = kf·ω², N/RPM².
    pub kf: f32,
    /// Rotor drag-torque coefficient km: torque about the nose = km·ω², N·m/RPM².
    pub km: f32,
    /// Maximum total thrust over weight (sets max_rpm = hover_rpm·√ratio).
    pub thrust_to_weight: f32,
    /// Half-width of the command-to-RPM map around hover (fraction of hover RPM).
    pub motor_range: f32,
    /// How the rotors follow their commands.
    pub rotor_response: RotorResponse,
    /// With `rate_limited`: largest change of rotor speed per control step, fraction of hover RPM.
    pub rotor_rate_limit: f32,
    /// Distance of each rotor from the centre line, along the span, m.
    pub rotor_offset: f32,
    /// Elevon side force per newton of the rotor thrust in front of it, per unit deflection.
    pub elevon_gain: f32,
    /// Distance of the elevons behind the centre of mass (towards the tail), m.
    pub elevon_arm: f32,
    /// Distance of each elevon from the centre line, along the span, m.
    pub elevon_offset: f32,
    /// Wing area, m².
    pub wing_area: f32,
    /// Air density, kg/m³.
    pub air_density: f32,
    /// Normal-force coefficient of the flat-plate wing: C_N = normal_coefficient·sin α.
    pub normal_coefficient: f32,
    /// Drag coefficient of air along the wing's plane (chord and span): skin friction.
    pub axial_coefficient: f32,
    /// Distance of the wing's aerodynamic centre behind the centre of mass, m (> 0 is stable).
    pub aero_centre_arm: f32,
    /// Aerodynamic damping torque per body axis, N·m per rad/s.
    pub angular_damping: [f32; 3],
    /// Half extents of the collision box (x thickness, y half span, z half length), m.
    pub body_half: [f32; 3],
}

impl Default for TailsitterConfig {
    fn default() -> Self {
        TailsitterConfig {
            mass: 0.4,
            inertia: [0.010, 0.002, 0.009],
            gravity: 9.8,
            physics_hz: 240,
            control_hz: 30,
            kf: 1.96e-8,
            km: 2.5e-10,
            thrust_to_weight: 2.0,
            motor_range: 0.2,
            rotor_response: RotorResponse::Instant,
            rotor_rate_limit: 0.02,
            rotor_offset: 0.12,
            elevon_gain: 0.15,
            elevon_arm: 0.1,
            elevon_offset: 0.12,
            wing_area: 0.075,
            air_density: 1.225,
            normal_coefficient: 2.0,
            axial_coefficient: 0.05,
            aero_centre_arm: 0.02,
            angular_damping: [0.002, 0.002, 0.002],
            body_half: [0.02, 0.25, 0.1],
        }
    }
}

impl Waypoints3dConfig {
    /// Checks the `[waypoints3d]` ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.positive("waypoints3d.duration_s", self.duration_s as f64);
        let max = super::MAX_ACTION_HISTORY;
        c.check(
            (1..=max).contains(&self.action_history),
            "waypoints3d.action_history",
            || {
                format!(
                    "expected an integer in [1, {max}], got {}",
                    self.action_history
                )
            },
        );
        c.non_negative("waypoints3d.start_jitter", self.start_jitter as f64);
        c.positive("waypoints3d.target_radius", self.target_radius as f64);
        c.non_negative(
            "waypoints3d.min_target_distance",
            self.min_target_distance as f64,
        );
        let boxes = [
            (
                "waypoints3d.target_max",
                "target_min <= target_max",
                self.target_min,
                self.target_max,
            ),
            (
                "waypoints3d.bounds_max",
                "bounds_min < bounds_max",
                self.bounds_min,
                self.bounds_max,
            ),
        ];
        for (key, rule, lo, hi) in boxes {
            c.check(lo.iter().zip(&hi).all(|(a, b)| a <= b), key, || {
                format!("expected {rule} on every axis, got {lo:?} and {hi:?}")
            });
        }
        let inside = |p: [f32; 3]| {
            p.iter()
                .enumerate()
                .all(|(i, &v)| v > self.bounds_min[i] && v < self.bounds_max[i])
        };
        c.check(
            inside(self.target_min) && inside(self.target_max),
            "waypoints3d.target_min",
            || "expected the target box inside bounds_min..bounds_max".into(),
        );
        c.check(inside(self.start), "waypoints3d.start", || {
            format!("expected a start inside the bounds, got {:?}", self.start)
        });
        let span: f32 = self
            .target_min
            .iter()
            .zip(&self.target_max)
            .map(|(a, b)| (b - a) * (b - a))
            .sum::<f32>()
            .sqrt();
        c.check(
            self.min_target_distance < 0.5 * span || self.min_target_distance == 0.0,
            "waypoints3d.min_target_distance",
            || {
                format!(
                    "expected less than half the target box's diagonal ({:.2} m), got {}",
                    0.5 * span,
                    self.min_target_distance
                )
            },
        );
        let r = &self.reward;
        for (k, v) in [
            ("distance_k", r.distance_k),
            ("distance_a", r.distance_a),
            ("spin_k", r.spin_k),
            ("spin_a", r.spin_a),
            ("pickup", r.pickup),
            ("crash", r.crash),
        ] {
            c.non_negative(&format!("waypoints3d.reward.{k}"), v as f64);
        }
        for (k, v) in [("distance_c", r.distance_c), ("spin_c", r.spin_c)] {
            c.check(v.is_finite(), &format!("waypoints3d.reward.{k}"), || {
                format!("expected a finite number, got {v}")
            });
        }
    }
}

impl TailsitterConfig {
    /// Checks the `[tailsitter]` ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.positive("tailsitter.mass", self.mass as f64);
        for (i, v) in self.inertia.iter().enumerate() {
            c.check(*v > 0.0, "tailsitter.inertia", || {
                format!("expected moments > 0, got {v} at position {i}")
            });
        }
        c.non_negative("tailsitter.gravity", self.gravity as f64);
        c.at_least("tailsitter.control_hz", self.control_hz as usize, 1);
        c.check(
            self.control_hz > 0 && self.physics_hz.is_multiple_of(self.control_hz),
            "tailsitter.physics_hz",
            || {
                format!(
                    "expected a multiple of control_hz ({}), got {}",
                    self.control_hz, self.physics_hz
                )
            },
        );
        c.positive("tailsitter.kf", self.kf as f64);
        c.non_negative("tailsitter.km", self.km as f64);
        c.check(
            self.thrust_to_weight > 1.0,
            "tailsitter.thrust_to_weight",
            || format!("expected a number > 1, got {}", self.thrust_to_weight),
        );
        c.check(
            self.motor_range > 0.0 && self.motor_range <= 1.0,
            "tailsitter.motor_range",
            || format!("expected a number in (0, 1], got {}", self.motor_range),
        );
        c.positive("tailsitter.rotor_rate_limit", self.rotor_rate_limit as f64);
        for (k, v) in [
            ("rotor_offset", self.rotor_offset),
            ("elevon_gain", self.elevon_gain),
            ("elevon_arm", self.elevon_arm),
            ("elevon_offset", self.elevon_offset),
            ("wing_area", self.wing_area),
            ("air_density", self.air_density),
            ("normal_coefficient", self.normal_coefficient),
            ("axial_coefficient", self.axial_coefficient),
        ] {
            c.non_negative(&format!("tailsitter.{k}"), v as f64);
        }
        c.check(
            self.aero_centre_arm.is_finite(),
            "tailsitter.aero_centre_arm",
            || format!("expected a finite number, got {}", self.aero_centre_arm),
        );
        for v in self.angular_damping {
            c.non_negative("tailsitter.angular_damping", v as f64);
        }
        for v in self.body_half {
            c.positive("tailsitter.body_half", v as f64);
        }
    }
}
