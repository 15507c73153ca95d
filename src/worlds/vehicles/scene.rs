//! The rapier pieces every 3D vehicle and world is built from: the vehicle's rigid body, the
//! ground scene and the contact check.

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

/// A rapier world with gravity `gravity` m/s² along −z stepping at `physics_hz`, holding `body`
/// with its `collider` and, inserted after them, the ground: a 100 × 100 m slab whose top is
/// z = 0. Returns the world and the handles of the body, its collider and the ground.
pub fn ground_scene(
    gravity: f32,
    physics_hz: u32,
    body: RigidBody,
    collider: Collider,
) -> (
    PhysicsWorld,
    RigidBodyHandle,
    ColliderHandle,
    ColliderHandle,
) {
    let mut physics = PhysicsWorld::new();
    physics.gravity = Vector::new(0.0, 0.0, -gravity);
    physics.integration_parameters.dt = 1.0 / physics_hz as f32;
    let (body, collider) = physics.insert(body, collider);
    let ground = physics.insert_collider(
        ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .translation(Vector::new(0.0, 0.0, -0.5))
            .friction(0.8)
            .build(),
        None,
    );
    (physics, body, collider, ground)
}

/// Whether colliders `a` and `b` have an active contact after the last step.
pub fn in_contact(physics: &PhysicsWorld, a: ColliderHandle, b: ColliderHandle) -> bool {
    physics
        .contact_pair(a, b)
        .is_some_and(|p| p.has_any_active_contact())
}
