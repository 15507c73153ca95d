//! The Crazyflie-class quadrotor (its layout, sign conventions and command map are described in
//! [`crate::worlds::quad3d`]): constants, rotor state and the forces it puts on a rapier body.
//! Owns no physics, so every 3D world can fly it.

use super::domain::AirframeScales;
use crate::config::{ActionMapKind, Quad3dConfig};
use rapier3d::prelude::*;

/// The vehicle: constants, the command-to-RPM map and the rotor state. Owns no physics; it acts
/// on a rapier body, so other worlds (waypoints, other airframes) can reuse it.
#[derive(Debug, Clone)]
pub struct Quadrotor {
    cfg: Quad3dConfig,
    /// How the true airframe differs from the nominal one of `cfg`.
    scales: AirframeScales,
    /// Current rotor speeds, RPM.
    pub rpm: [f32; 4],
}

impl Quadrotor {
    /// A vehicle with the constants of `cfg`, rotors at hover speed.
    pub fn new(cfg: Quad3dConfig) -> Quadrotor {
        Quadrotor::perturbed(cfg, AirframeScales::NOMINAL)
    }

    /// A vehicle whose command map has the nominal constants of `cfg` while its body, rotors and
    /// motors are those of `cfg` scaled by `scales`; rotors at the nominal hover speed.
    pub fn perturbed(cfg: Quad3dConfig, scales: AirframeScales) -> Quadrotor {
        let mut q = Quadrotor {
            cfg,
            scales,
            rpm: [0.0; 4],
        };
        q.rpm = [q.hover_rpm(); 4];
        q
    }

    /// How the true airframe differs from the nominal one.
    pub fn scales(&self) -> &AirframeScales {
        &self.scales
    }

    /// The true motors' top speed, RPM (the nominal one scaled by √ of the thrust-to-weight
    /// scale).
    pub fn true_max_rpm(&self) -> f32 {
        self.scales.top_speed(self.max_rpm())
    }

    /// The constants.
    pub fn config(&self) -> &Quad3dConfig {
        &self.cfg
    }

    /// RPM at which the four rotors together carry the weight.
    pub fn hover_rpm(&self) -> f32 {
        (self.cfg.mass * self.cfg.gravity / (4.0 * self.cfg.kf)).sqrt()
    }

    /// Highest RPM: total thrust = thrust-to-weight × weight.
    pub fn max_rpm(&self) -> f32 {
        self.hover_rpm() * self.cfg.thrust_to_weight.sqrt()
    }

    /// The RPM a command a ∈ [−1, 1] asks for through the configured action map (see the
    /// module docs), clamped to the true motors' top speed.
    pub fn command_to_rpm(&self, a: f32) -> f32 {
        let a = crate::worlds::clamp_action(Some(a));
        let top = self.true_max_rpm();
        match self.cfg.action_map {
            ActionMapKind::RpmAroundHover => {
                let curved = crate::config::expo_curve(a, self.cfg.motor_expo);
                (self.hover_rpm() * (1.0 + self.cfg.motor_range * curved)).clamp(0.0, top)
            }
            ActionMapKind::ThrustFraction => top * (0.5 * (a + 1.0)).max(0.0).sqrt(),
        }
    }

    /// The rotor commands the rotors can follow over the next control step: unchanged with
    /// `instant` rotors, each within `rotor_rate_limit` × hover RPM of its current speed with
    /// `rate_limited` ones.
    pub fn limit_commands(&self, rpm_cmd: [f32; 4]) -> [f32; 4] {
        let max_change = self.cfg.rotor_rate_limit * self.hover_rpm();
        let mut out = rpm_cmd;
        for (o, &w) in out.iter_mut().zip(&self.rpm) {
            *o = super::rotors::next_speed(self.cfg.rotor_response, w, *o, max_change);
        }
        out
    }

    /// Rotor positions in the body frame, in motor order.
    pub fn rotor_positions(&self) -> [Vector; 4] {
        let d = self.cfg.arm / std::f32::consts::SQRT_2;
        [
            Vector::new(d, d, 0.0),
            Vector::new(d, -d, 0.0),
            Vector::new(-d, -d, 0.0),
            Vector::new(-d, d, 0.0),
        ]
    }

    /// The command map as the checkpoint metadata `action_map` describes it: its `kind`
    /// (`rpm_around_hover` with its `range`, or `thrust_fraction`), the nominal hover and top
    /// speeds, the thrust and torque constants, and the rotors' order and spin.
    pub fn action_map_json(&self) -> serde_json::Value {
        let c = &self.cfg;
        let short = super::shortest_json;
        let mut map = serde_json::json!({
            "kind": c.action_map.as_str(),
            "hover_rpm": short(self.hover_rpm()),
            "max_rpm": short(self.max_rpm()),
            "kf": short(c.kf),
            "km": short(c.km),
            "rotor_order": ["front_left", "front_right", "back_right", "back_left"],
            "spin": ["cw", "ccw", "cw", "ccw"],
        });
        if c.action_map == crate::config::ActionMapKind::RpmAroundHover {
            map["range"] = short(c.motor_range);
            if c.motor_expo > 0.0 {
                map["expo"] = short(c.motor_expo);
            }
        }
        map
    }

    /// Sign of each rotor's yaw reaction torque about body +z.
    pub const YAW_SIGNS: [f32; 4] = [1.0, -1.0, 1.0, -1.0];

    /// A dynamic body at `position` with orientation `rotation`, at rest, and its collision box.
    pub fn build(&self, position: Vector, rotation: Rotation) -> (RigidBody, Collider) {
        let c = &self.cfg;
        let (m, j) = (self.scales.mass, self.scales.inertia);
        let inertia = c.inertia.map(|v| v * j);
        super::scene::vehicle_body(position, rotation, c.mass * m, inertia, c.body_half)
    }

    /// Moves the rotors towards the commanded RPM over one physics step of `dt` seconds (at once
    /// without motor lag), then writes thrust, yaw torque and drag onto `body`, replacing the
    /// forces of the previous step.
    pub fn apply(&mut self, body: &mut RigidBody, rpm_cmd: [f32; 4], dt: f32) {
        let tau = self.cfg.motor_tau * self.scales.motor_tau;
        let alpha = if tau > 0.0 {
            1.0 - (-dt / tau).exp()
        } else {
            1.0
        };
        for (w, cmd) in self.rpm.iter_mut().zip(rpm_cmd) {
            *w += alpha * (cmd - *w);
        }
        let rot = *body.rotation();
        let pos = body.translation();
        let up = rot * Vector::Z;
        body.reset_forces(false);
        body.reset_torques(false);
        let mut yaw = 0.0;
        let km = self.cfg.km * self.scales.torque;
        for (i, r) in self.rotor_positions().iter().enumerate() {
            let w2 = self.rpm[i] * self.rpm[i];
            let kf = self.cfg.kf * self.scales.thrust[i];
            body.add_force_at_point(up * (kf * w2), pos + rot * *r, false);
            yaw += Self::YAW_SIGNS[i] * km * w2;
        }
        body.add_torque(up * yaw, false);
        let d = self.cfg.drag;
        if d.iter().any(|&k| k > 0.0) {
            let v_body = rot.inverse() * body.linvel();
            let f_body = Vector::new(-d[0] * v_body.x, -d[1] * v_body.y, -d[2] * v_body.z);
            body.add_force(rot * f_body, false);
        }
    }
}

/// The drone's kinematic state, read from rapier.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadState {
    /// Centre, world frame, m.
    pub position: Vector,
    /// Orientation body → world.
    pub rotation: Rotation,
    /// Linear velocity, world frame, m/s.
    pub velocity: Vector,
    /// Angular velocity, world frame, rad/s.
    pub angvel_world: Vector,
}

impl QuadState {
    /// The state of `body`.
    pub fn of(body: &RigidBody) -> QuadState {
        QuadState {
            position: body.translation(),
            rotation: *body.rotation(),
            velocity: body.linvel(),
            angvel_world: body.angvel(),
        }
    }

    /// Angular velocity in the body frame, rad/s.
    pub fn angvel_body(&self) -> Vector {
        self.rotation.inverse() * self.angvel_world
    }

    /// Angle between the body's up axis and world up, rad.
    pub fn tilt(&self) -> f32 {
        (self.rotation * Vector::Z).z.clamp(-1.0, 1.0).acos()
    }

    /// (roll, pitch, yaw), ZYX Euler angles, rad.
    pub fn euler(&self) -> (f32, f32, f32) {
        let x = self.rotation * Vector::X;
        let y = self.rotation * Vector::Y;
        let z = self.rotation * Vector::Z;
        // R = [x y z] columns: R20 = x.z, R21 = y.z, R22 = z.z, R10 = x.y, R00 = x.x.
        let roll = y.z.atan2(z.z);
        let pitch = (-x.z).clamp(-1.0, 1.0).asin();
        let yaw = x.y.atan2(x.x);
        (roll, pitch, yaw)
    }
}
