//! The 3D vehicles and what they are built from: the rapier body ([`scene`]) and the shared
//! scene they fly in ([`fleet`]), the
//! [`quadrotor`] and the [`tailsitter`], the [`airframe`] trait `waypoints3d` flies either
//! through, and the rotor-response model ([`rotors`]). Below the 3D worlds; imports none of them.

pub mod airframe;
pub mod domain;
pub mod fleet;
pub mod quadrotor;
pub mod rotors;
pub mod scene;
pub mod tailsitter;

/// `x` as a JSON number written with the fewest digits that read back as the same `f32`
/// (3.16e-10, not 3.1600000394149674e-10).
pub fn shortest_json(x: f32) -> serde_json::Value {
    x.to_string()
        .parse::<f64>()
        .map(serde_json::Value::from)
        .unwrap_or(serde_json::Value::Null)
}
