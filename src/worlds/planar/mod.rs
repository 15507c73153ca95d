//! The 2D worlds, [`landing2d`] and [`targets2d`], and what they share: the kinematic state of a
//! planar drone read from rapier2d and the way a spawn sets its motion.

pub mod landing2d;
pub mod targets2d;

use rapier2d::prelude::{RigidBody, Rot2, Vec2};

/// A planar drone's kinematic state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DroneState {
    /// Centre x, m.
    pub x: f32,
    /// Centre y, m.
    pub y: f32,
    /// Velocity x, m/s.
    pub vx: f32,
    /// Velocity y, m/s.
    pub vy: f32,
    /// Tilt, rad, counter-clockwise positive, in (−π, π].
    pub angle: f32,
    /// Angular velocity, rad/s, counter-clockwise positive.
    pub angvel: f32,
}

impl DroneState {
    /// Reads the state of `body`.
    pub fn of(body: &RigidBody) -> DroneState {
        let t = body.translation();
        let v = body.linvel();
        DroneState {
            x: t.x,
            y: t.y,
            vx: v.x,
            vy: v.y,
            angle: body.rotation().angle(),
            angvel: body.angvel(),
        }
    }

    /// Speed, m/s.
    pub fn speed(&self) -> f32 {
        (self.vx * self.vx + self.vy * self.vy).sqrt()
    }
}

/// Sets a planar body's velocity, tilt and angular velocity (test and demo set-ups).
pub fn set_motion(body: &mut RigidBody, vx: f32, vy: f32, angle: f32, angvel: f32) {
    body.set_linvel(Vec2::new(vx, vy), true);
    body.set_angvel(angvel, true);
    body.set_rotation(Rot2::from_angle(angle), true);
}
