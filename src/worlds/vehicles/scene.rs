//! The rapier body every 3D vehicle is built from (the scene they fly in is a
//! [`Fleet`](super::fleet::Fleet)).

use rapier3d::prelude::*;

/// A dynamic rigid body at `position` with orientation `rotation`, at rest, of `mass` (kg) and
/// principal moments `inertia` (kg·m², body axes) about its centre, and its collision box of
/// `half_extents` (m; the collider itself is massless).
pub fn vehicle_body(
    position: Vector,
    rotation: Rotation,
    mass: f32,
    inertia: [f32; 3],
    half_extents: [f32; 3],
) -> (RigidBody, Collider) {
    let body = RigidBodyBuilder::dynamic()
        .pose(Pose::from_parts(position, rotation))
        .additional_mass_properties(MassProperties::new(
            Vector::ZERO,
            mass,
            Vector::from_array(inertia),
        ))
        .can_sleep(false)
        .build();
    let [hx, hy, hz] = half_extents;
    let collider = ColliderBuilder::cuboid(hx, hy, hz)
        .density(0.0)
        .friction(0.8)
        .restitution(0.0)
        .build();
    (body, collider)
}
