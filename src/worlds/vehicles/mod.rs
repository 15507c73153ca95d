//! The 3D vehicles and what they are built from: the rapier scene helpers ([`scene`]), the
//! [`quadrotor`] and the [`tailsitter`], the [`airframe`] trait `waypoints3d` flies either
//! through, and the rotor-response model ([`rotors`]). Below the 3D worlds; imports none of them.

pub mod airframe;
pub mod quadrotor;
pub mod rotors;
pub mod scene;
pub mod tailsitter;
