//! The [`Airframe`] trait that `waypoints3d` drives, and its quadrotor and tailsitter
//! implementations.

use super::domain::AirframeScales;
use super::quadrotor::Quadrotor;
use super::tailsitter::Tailsitter;
use crate::config::{Config, VehicleName};
use rapier3d::prelude::*;

/// Each rotor's speed `rpm` in command units, (rpm/hover − 1)/motor_range, written into `out`.
fn speeds_in_command_units(rpm: &[f32], hover_rpm: f32, motor_range: f32, out: &mut [f32]) {
    for (o, w) in out.iter_mut().zip(rpm) {
        *o = (w / hover_rpm - 1.0) / motor_range;
    }
}

/// What `waypoints3d` needs of a vehicle: a body, a command step and the forces of one physics
/// step. Actions are always four numbers in [−1, 1].
pub trait Airframe: Send {
    /// Number of rotors (their speeds end the observation).
    fn rotor_count(&self) -> usize;
    /// Physics steps per second.
    fn physics_hz(&self) -> u32;
    /// Control steps per second.
    fn control_hz(&self) -> u32;
    /// Gravity, m/s².
    fn gravity(&self) -> f32;
    /// Rotors back to hover speed (a new episode).
    fn reset(&mut self);
    /// The body at rest at `position`, in its hover attitude, and its collider.
    fn build(&self, position: Vector) -> (RigidBody, Collider);
    /// Takes the action for the next control step (rotor response applied here).
    fn command(&mut self, action: &[f32; 4]);
    /// Writes the forces of one physics step of `dt` seconds onto `body`.
    fn apply(&mut self, body: &mut RigidBody, dt: f32);
    /// Each rotor's speed in command units, (rpm/hover − 1)/motor_range.
    fn rotor_speeds(&self, out: &mut [f32]);
    /// How an action becomes actuator commands (the checkpoint metadata `action_map`).
    fn action_map(&self) -> serde_json::Value;
    /// Flies the true airframe `scales` from the next [`Airframe::build`] on (the command map
    /// keeps the nominal constants).
    fn perturb(&mut self, scales: AirframeScales);
    /// The nominal weight, N (what wind forces are a fraction of).
    fn nominal_weight(&self) -> f32;
}

/// The quadrotor as an [`Airframe`]: holds the rotor commands of the current control step.
pub struct QuadAirframe {
    quad: Quadrotor,
    rpm_cmd: [f32; 4],
}

impl QuadAirframe {
    /// The quadrotor of `cfg`.
    pub fn new(cfg: crate::config::Quad3dConfig) -> QuadAirframe {
        let quad = Quadrotor::new(cfg);
        let rpm_cmd = quad.rpm;
        QuadAirframe { quad, rpm_cmd }
    }

    /// The vehicle model.
    pub fn quad(&self) -> &Quadrotor {
        &self.quad
    }
}

impl Airframe for QuadAirframe {
    fn rotor_count(&self) -> usize {
        4
    }
    fn physics_hz(&self) -> u32 {
        self.quad.config().physics_hz
    }
    fn control_hz(&self) -> u32 {
        self.quad.config().control_hz
    }
    fn gravity(&self) -> f32 {
        self.quad.config().gravity
    }
    fn reset(&mut self) {
        self.quad.rpm = [self.quad.hover_rpm(); 4];
        self.rpm_cmd = self.quad.rpm;
    }
    fn build(&self, position: Vector) -> (RigidBody, Collider) {
        self.quad.build(position, Rotation::IDENTITY)
    }
    fn command(&mut self, action: &[f32; 4]) {
        let cmd = action.map(|a| self.quad.command_to_rpm(a));
        self.rpm_cmd = self.quad.limit_commands(cmd);
    }
    fn apply(&mut self, body: &mut RigidBody, dt: f32) {
        self.quad.apply(body, self.rpm_cmd, dt);
    }
    fn rotor_speeds(&self, out: &mut [f32]) {
        let q = &self.quad;
        speeds_in_command_units(&q.rpm, q.hover_rpm(), q.config().motor_range, out);
    }
    fn action_map(&self) -> serde_json::Value {
        self.quad.action_map_json()
    }
    fn perturb(&mut self, scales: AirframeScales) {
        if *self.quad.scales() != scales {
            self.quad = Quadrotor::perturbed(self.quad.config().clone(), scales);
        }
    }
    fn nominal_weight(&self) -> f32 {
        let c = self.quad.config();
        c.mass * c.gravity
    }
}

impl Airframe for Tailsitter {
    fn rotor_count(&self) -> usize {
        2
    }
    fn physics_hz(&self) -> u32 {
        self.config().physics_hz
    }
    fn control_hz(&self) -> u32 {
        self.config().control_hz
    }
    fn gravity(&self) -> f32 {
        self.config().gravity
    }
    fn reset(&mut self) {
        Tailsitter::reset(self);
    }
    fn build(&self, position: Vector) -> (RigidBody, Collider) {
        Tailsitter::build(self, position, Rotation::IDENTITY)
    }
    fn command(&mut self, action: &[f32; 4]) {
        Tailsitter::command(self, action);
    }
    fn apply(&mut self, body: &mut RigidBody, _dt: f32) {
        Tailsitter::apply(self, body);
    }
    fn rotor_speeds(&self, out: &mut [f32]) {
        speeds_in_command_units(&self.rpm, self.hover_rpm(), self.config().motor_range, out);
    }
    fn action_map(&self) -> serde_json::Value {
        let short = super::shortest_json;
        serde_json::json!({
            "kind": "rpm_around_hover",
            "range": short(self.config().motor_range),
            "hover_rpm": short(self.hover_rpm()),
            "max_rpm": short(self.max_rpm()),
            "kf": short(self.config().kf),
            "km": short(self.config().km),
            "actuators": ["left_rotor", "right_rotor", "left_elevon", "right_elevon"],
            "elevons": "deflection = a (actions 2 and 3, in [-1, 1])",
        })
    }
    fn perturb(&mut self, scales: AirframeScales) {
        Tailsitter::perturb(self, scales);
    }
    fn nominal_weight(&self) -> f32 {
        self.config().mass * self.config().gravity
    }
}

/// The airframe `config` names.
pub fn make_airframe(config: &Config) -> Box<dyn Airframe> {
    match config.waypoints3d.vehicle {
        VehicleName::Quadrotor => Box::new(QuadAirframe::new(config.quad3d.clone())),
        VehicleName::Tailsitter => Box::new(Tailsitter::new(config.tailsitter.clone())),
    }
}
