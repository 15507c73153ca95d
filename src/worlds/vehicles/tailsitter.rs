//! The tailsitter (after Domitran and Bagić Babac, “The Use of Deep Reinforcement Learning for Flying a Drone”): a flat wing standing on its tail, two rotors pulling along the
//! nose, two elevons in the rotors' wash, and a flat-plate wing that lets it tip over into
//! forward flight. Constants live in [`TailsitterConfig`] (`[tailsitter]`).
//!
//! ## Frame and layout
//! Body frame: z along the nose (the thrust axis), y along the left wing, x out of the belly
//! (x = y × z). Standing on its tail the nose points up, so hovering is the identity orientation;
//! in forward flight the nose points along the flight path and the belly faces the ground.
//!
//! | part | position (body) | acts |
//! | --- | --- | --- |
//! | left rotor  | (0, +`rotor_offset`, 0) | thrust kf·ω² along +z; drag torque +km·ω² about z |
//! | right rotor | (0, −`rotor_offset`, 0) | thrust kf·ω² along +z; drag torque −km·ω² about z |
//! | left elevon  | (0, +`elevon_offset`, −`elevon_arm`) | force −`elevon_gain`·δ_L·T_L along x |
//! | right elevon | (0, −`elevon_offset`, −`elevon_arm`) | force −`elevon_gain`·δ_R·T_R along x |
//! | wing | aerodynamic centre (0, 0, −`aero_centre_arm`) | flat-plate normal and axial force |
//!
//! ## Controls and what they do
//! The action is four numbers in [−1, 1]: left rotor, right rotor, left elevon, right elevon.
//! Rotor commands map to speed as for the quadrotor, `rpm = hover_rpm·(1 + motor_range·a)`
//! clamped to [0, max_rpm] (hover_rpm = √(m·g / 2kf) = 10,000 RPM by default; max_rpm =
//! hover_rpm·√thrust_to_weight), followed at once or, with `rotor_response = "rate_limited"`, by at
//! most `rotor_rate_limit`·hover_rpm per control step. Elevon deflections δ are the commands.
//! - Equal thrust on both rotors pulls along the nose: above the weight it climbs straight.
//! - More thrust on the left rotor than on the right gives a moment
//!   `rotor_offset`·(T_L − T_R) about +x: the left wing rises and the nose turns towards the
//!   right wing.
//! - The elevons sit in the wash of the rotor in front of them, so their force scales with that
//!   rotor's thrust: a positive deflection (trailing edge towards the belly, like a down
//!   elevator) pushes the tail towards the back (−x). Both positive: a moment
//!   `elevon_arm`·gain·(δ_L·T_L + δ_R·T_R) about +y, which **tips the nose towards the belly
//!   (+x)** — "nose down" in forward flight. Opposite deflections (δ_L > δ_R): a moment
//!   `elevon_offset`·gain·(δ_L·T_L − δ_R·T_R) about +z, turning the body about its nose axis.
//!
//! ## Wing
//! The wing is a flat plate of area S in the body's y–z plane. With v the air-relative velocity
//! of the aerodynamic centre in the body frame (no wind: the body's own velocity there) and
//! q = ½·ρ·S, the plate feels a normal force −q·C_n·|v|·v_x along x, which is
//! q·|v|²·C_n·sin α for an angle of attack α (sin α = v_x/|v|), and an axial (skin-friction)
//! force −q·C_a·|v|·(0, v_y, v_z) in its plane. Resolved against the flow this gives lift
//! q·|v|²·C_n·sin α·cos α and drag q·|v|²·(C_n·sin²α + C_a·cos α) — the textbook flat plate at
//! high angle of attack, which is where a tailsitter spends its transitions. With the aerodynamic
//! centre `aero_centre_arm` behind the centre of mass the normal force weathercocks the nose into
//! the flow. Angular damping −`angular_damping`⊙ω stands in for the wing's rotational damping.
//! Everything is evaluated every physics step.
//!
//! Defaults: a 0.4 kg foam wing, 0.5 m span × 0.15 m chord (S = 0.075 m²), rotors 0.12 m
//! out, thrust-to-weight 2, commands spanning 0.64–1.44 × hover thrust. At the default plate
//! coefficient level flight needs about 13 m/s at α = 15°, far more than a 3 m arena needs: the
//! trained policies hover nearly upright (median tilt 1.3°, at most 13°) at about 0.5 m/s, turn
//! about the nose to face the target with the belly and slide towards it on the elevons' side
//! force in the wash (up to 0.3 × weight with both fully deflected). The model still lets it tip
//! over into wing-borne flight; a larger arena or a speed target would exercise that.

use super::domain::AirframeScales;
use super::rotors::next_speed;
use crate::config::TailsitterConfig;
use rapier3d::prelude::*;

/// Force and torque on the body, both in the body frame, torque about the centre of mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// Force, N, body frame.
    pub force: Vector,
    /// Torque about the centre of mass, N·m, body frame.
    pub torque: Vector,
}

/// The tailsitter: constants, the command map and the state of its rotors and elevons. Owns no
/// physics; it acts on a rapier body.
#[derive(Debug, Clone)]
pub struct Tailsitter {
    cfg: TailsitterConfig,
    /// Rotor speeds (left, right), RPM.
    pub rpm: [f32; 2],
    /// Elevon deflections (left, right), in [−1, 1].
    pub elevons: [f32; 2],
    /// How the true airframe differs from the nominal one of `cfg` (the motor-lag scale does not
    /// apply: the tailsitter's rotors have none).
    scales: AirframeScales,
}

/// Sign of each rotor's drag torque about the nose axis (left, right): counter-rotating props.
pub const ROTOR_TORQUE_SIGNS: [f32; 2] = [1.0, -1.0];

impl Tailsitter {
    /// A tailsitter with the constants of `cfg`, rotors at hover speed, elevons neutral.
    pub fn new(cfg: TailsitterConfig) -> Tailsitter {
        let mut t = Tailsitter {
            cfg,
            rpm: [0.0; 2],
            elevons: [0.0; 2],
            scales: AirframeScales::NOMINAL,
        };
        t.reset();
        t
    }

    /// The constants.
    pub fn config(&self) -> &TailsitterConfig {
        &self.cfg
    }

    /// Flies the true airframe `scales` (body and rotors) while the command map keeps the
    /// nominal constants.
    pub fn perturb(&mut self, scales: AirframeScales) {
        self.scales = scales;
    }

    /// Rotors back to hover speed, elevons neutral.
    pub fn reset(&mut self) {
        self.rpm = [self.hover_rpm(); 2];
        self.elevons = [0.0; 2];
    }

    /// RPM at which the two rotors together carry the weight.
    pub fn hover_rpm(&self) -> f32 {
        (self.cfg.mass * self.cfg.gravity / (2.0 * self.cfg.kf)).sqrt()
    }

    /// Highest RPM: total thrust = thrust-to-weight × weight.
    pub fn max_rpm(&self) -> f32 {
        self.hover_rpm() * self.cfg.thrust_to_weight.sqrt()
    }

    /// The RPM a rotor command a ∈ [−1, 1] asks for.
    pub fn command_to_rpm(&self, a: f32) -> f32 {
        let top = self.scales.top_speed(self.max_rpm());
        (self.hover_rpm() * (1.0 + self.cfg.motor_range * a)).clamp(0.0, top)
    }

    /// Thrust of each rotor (left, right) at its current speed, N.
    pub fn thrusts(&self) -> [f32; 2] {
        let s = self.scales.thrust;
        [
            self.cfg.kf * s[0] * self.rpm[0] * self.rpm[0],
            self.cfg.kf * s[1] * self.rpm[1] * self.rpm[1],
        ]
    }

    /// Sets the rotors and elevons for the next control step from `action` (left rotor, right
    /// rotor, left elevon, right elevon; each clamped to [−1, 1], non-finite read as 0), with
    /// the rotor response applied.
    pub fn command(&mut self, action: &[f32]) {
        let a = |i: usize| crate::worlds::clamp_action(action.get(i).copied());
        let max_change = self.cfg.rotor_rate_limit * self.hover_rpm();
        for i in 0..2 {
            let target = self.command_to_rpm(a(i));
            self.rpm[i] = next_speed(self.cfg.rotor_response, self.rpm[i], target, max_change);
            self.elevons[i] = a(2 + i);
        }
    }

    /// The rapier body at `position` with orientation `rotation`, at rest, and its collider.
    pub fn build(&self, position: Vector, rotation: Rotation) -> (RigidBody, Collider) {
        let c = &self.cfg;
        let (m, j) = (self.scales.mass, self.scales.inertia);
        let inertia = c.inertia.map(|v| v * j);
        super::scene::vehicle_body(position, rotation, c.mass * m, inertia, c.body_half)
    }

    /// Force and torque of rotors, elevons, wing and damping, for body-frame velocity `v` (m/s)
    /// and angular velocity `w` (rad/s). Gravity is rapier's.
    pub fn wrench(&self, v: Vector, w: Vector) -> Wrench {
        let c = &self.cfg;
        let [tl, tr] = self.thrusts();
        let mut force = Vector::new(0.0, 0.0, tl + tr);
        let mut torque = Vector::new(
            c.rotor_offset * (tl - tr),
            0.0,
            c.km * self.scales.torque
                * (ROTOR_TORQUE_SIGNS[0] * self.rpm[0] * self.rpm[0]
                    + ROTOR_TORQUE_SIGNS[1] * self.rpm[1] * self.rpm[1]),
        );
        for (i, (t, side)) in [(tl, 1.0f32), (tr, -1.0)].into_iter().enumerate() {
            let f = Vector::new(-c.elevon_gain * self.elevons[i] * t, 0.0, 0.0);
            let at = Vector::new(0.0, side * c.elevon_offset, -c.elevon_arm);
            force += f;
            torque += at.cross(f);
        }
        let ac = Vector::new(0.0, 0.0, -c.aero_centre_arm);
        let va = v + w.cross(ac);
        let speed = va.length();
        if speed > 0.0 {
            let q = 0.5 * c.air_density * c.wing_area * speed;
            let f = Vector::new(
                -q * c.normal_coefficient * va.x,
                -q * c.axial_coefficient * va.y,
                -q * c.axial_coefficient * va.z,
            );
            force += f;
            torque += ac.cross(f);
        }
        let d = c.angular_damping;
        torque -= Vector::new(d[0] * w.x, d[1] * w.y, d[2] * w.z);
        Wrench { force, torque }
    }

    /// Writes this physics step's forces onto `body`, replacing those of the previous step.
    pub fn apply(&self, body: &mut RigidBody) {
        let rot = *body.rotation();
        let inv = rot.inverse();
        let wrench = self.wrench(inv * body.linvel(), inv * body.angvel());
        body.reset_forces(false);
        body.reset_torques(false);
        body.add_force(rot * wrench.force, false);
        body.add_torque(rot * wrench.torque, false);
    }
}
