//! Many vehicles in one rapier world: the ground, the static obstacles and one body per slot.
//!
//! Each rapier step has a fixed cost that a tiny world (one drone on a ground slab) pays almost
//! entirely; a fleet pays it once for all its vehicles. The vehicles never touch each other:
//! they are in the collision group [`VEHICLES`], which collides with [`SCENERY`] (the ground and
//! the obstacles) only. Bodies that never touch are in separate islands, which rapier solves
//! independently, so each vehicle flies bit for bit as it would alone in its own world
//! (`tests/world_fleet.rs` checks this for the 3D worlds, with neighbours resetting around it).
//!
//! A slot's vehicle is replaced (old body and contacts removed, a new body inserted) when its
//! episode restarts, and a vehicle alone in its world is a fleet of one: every 3D world steps
//! through this one code path, whether it trains in a batch or flies alone in an evaluation.

use crate::config::Obstacle;
use rapier3d::parry::query::ShapeCastOptions;
use rapier3d::prelude::*;

/// The collision group of the vehicles (they collide with [`SCENERY`] only).
pub const VEHICLES: Group = Group::GROUP_1;
/// The collision group of the ground and the obstacles (they collide with [`VEHICLES`] only).
pub const SCENERY: Group = Group::GROUP_2;

/// Interaction groups of a vehicle's collider.
fn vehicle_groups() -> InteractionGroups {
    InteractionGroups::new(VEHICLES, SCENERY, InteractionTestMode::And)
}

/// Interaction groups of the ground and obstacle colliders.
fn scenery_groups() -> InteractionGroups {
    InteractionGroups::new(SCENERY, VEHICLES, InteractionTestMode::And)
}

/// A collider for an obstacle description.
pub fn obstacle_collider(o: &Obstacle) -> Collider {
    let upright = Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0);
    let c = o.centre();
    let at = Vector::new(c[0], c[1], c[2]);
    match *o {
        Obstacle::Box {
            half_extents: h, ..
        } => ColliderBuilder::cuboid(h[0], h[1], h[2]),
        Obstacle::Sphere { radius, .. } => ColliderBuilder::ball(radius),
        Obstacle::Cylinder {
            radius,
            half_height,
            ..
        } => ColliderBuilder::cylinder(half_height, radius).rotation(upright),
        Obstacle::Capsule {
            radius,
            half_height,
            ..
        } => ColliderBuilder::capsule_z(half_height, radius),
    }
    .translation(at)
    .friction(0.5)
    .collision_groups(scenery_groups())
    .build()
}

/// One slot's vehicle: its body and its collider.
#[derive(Debug, Clone, Copy)]
struct Slot {
    body: RigidBodyHandle,
    collider: ColliderHandle,
}

impl Slot {
    /// Inserts `body` with `collider` into `physics` as a vehicle.
    fn insert(physics: &mut PhysicsWorld, body: RigidBody, mut collider: Collider) -> Slot {
        collider.set_collision_groups(vehicle_groups());
        let (body, collider) = physics.insert(body, collider);
        Slot { body, collider }
    }
}

/// A rapier world of `len` vehicles over one ground and one set of static obstacles.
pub struct Fleet {
    physics: PhysicsWorld,
    ground: ColliderHandle,
    obstacles: Vec<ColliderHandle>,
    slots: Vec<Slot>,
}

impl Fleet {
    /// A world with gravity `gravity` m/s² along −z stepping at `physics_hz`, holding the ground
    /// (a 100 × 100 m slab whose top is z = 0), `obstacles` and the vehicles `vehicles` (bodies
    /// with their colliders, one per slot, in slot order).
    pub fn new(
        gravity: f32,
        physics_hz: u32,
        obstacles: &[Obstacle],
        vehicles: Vec<(RigidBody, Collider)>,
    ) -> Fleet {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -gravity);
        physics.integration_parameters.dt = 1.0 / physics_hz as f32;
        // A fleet's tree holds a few dozen colliders, so rebalancing it each step (rapier's
        // default) costs a tenth of a flying drone's step and buys no faster queries. Without it
        // the tree is still refitted every step, and every trajectory stays bit for bit the same.
        physics.broad_phase =
            BroadPhaseBvh::with_optimization_strategy(BvhOptimizationStrategy::None);
        // The vehicles first: a replaced vehicle takes its predecessor's handles back, so a
        // vehicle's handles always come before the scenery's and every contact pair is
        // ordered (vehicle, scenery), as in a world holding a single vehicle.
        let slots = vehicles
            .into_iter()
            .map(|(body, collider)| Slot::insert(&mut physics, body, collider))
            .collect();
        let ground = physics.insert_collider(
            ColliderBuilder::cuboid(50.0, 50.0, 0.5)
                .translation(Vector::new(0.0, 0.0, -0.5))
                .friction(0.8)
                .collision_groups(scenery_groups())
                .build(),
            None,
        );
        let obstacles = obstacles
            .iter()
            .map(|o| physics.insert_collider(obstacle_collider(o), None))
            .collect();
        // One collision pass so the query pipeline knows the scenery before the first step
        // (rays are cast against it straight after a reset).
        physics.detect_collisions(&(), &());
        Fleet {
            physics,
            ground,
            obstacles,
            slots,
        }
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the fleet has no slots.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Replaces slot `i`'s vehicle by `body` with `collider` (its old body, collider and
    /// contacts are removed first, so nothing of the last episode carries over).
    pub fn replace(&mut self, i: usize, body: RigidBody, collider: Collider) {
        let old = self.slots[i].body;
        self.physics.remove_body(old);
        self.slots[i] = Slot::insert(&mut self.physics, body, collider);
    }

    /// Slot `i`'s body.
    pub fn body(&self, i: usize) -> &RigidBody {
        &self.physics.bodies[self.slots[i].body]
    }

    /// Slot `i`'s body, mutably (to write forces or, in tests, velocities).
    pub fn body_mut(&mut self, i: usize) -> &mut RigidBody {
        &mut self.physics.bodies[self.slots[i].body]
    }

    /// The physics time step, s.
    pub fn dt(&self) -> f32 {
        self.physics.integration_parameters.dt
    }

    /// Advances every vehicle one physics step.
    pub fn step(&mut self) {
        self.physics.step();
    }

    /// The rapier world (for tests and diagnostics).
    pub fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }

    /// The static obstacles, in config order.
    pub fn obstacles(&self) -> &[ColliderHandle] {
        &self.obstacles
    }

    /// Whether slot `i`'s vehicle has an active contact with the ground after the last step.
    pub fn touching_ground(&self, i: usize) -> bool {
        self.in_contact(self.slots[i].collider, self.ground)
    }

    /// Whether slot `i`'s vehicle has an active contact with any obstacle after the last step.
    pub fn touching_obstacle(&self, i: usize) -> bool {
        let c = self.slots[i].collider;
        !self.obstacles.is_empty()
            && self.physics.contact_pairs_with(c).any(|p| {
                let other = if p.collider1 == c {
                    p.collider2
                } else {
                    p.collider1
                };
                other != self.ground && p.has_any_active_contact()
            })
    }

    fn in_contact(&self, a: ColliderHandle, b: ColliderHandle) -> bool {
        self.physics
            .contact_pair(a, b)
            .is_some_and(|p| p.has_any_active_contact())
    }

    /// Distance from `origin` along unit `dir` to the ground or an obstacle, up to `max`
    /// (returns `max` when nothing is hit; vehicles are never hit).
    pub fn cast_ray(&self, origin: Vector, dir: Vector, max: f32) -> f32 {
        let filter = QueryFilter::default().groups(vehicle_groups());
        self.physics
            .cast_ray(&Ray::new(origin, dir), max, true, filter)
            .map_or(max, |(_, toi)| toi.min(max))
    }

    /// Distance a ball of `radius` travels from `origin` along unit `dir` before it touches an
    /// obstacle, up to `max` (0 when it touches one where it starts; `max` when nothing is in the
    /// way). The ground and the vehicles are never hit: a range finder with a beam `2·radius`
    /// wide, which no thin obstacle slips past.
    pub fn cast_ball(&self, origin: Vector, dir: Vector, max: f32, radius: f32) -> f32 {
        let filter = QueryFilter::default()
            .groups(vehicle_groups())
            .exclude_collider(self.ground);
        let options = ShapeCastOptions {
            max_time_of_impact: max,
            target_distance: 0.0,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: false,
        };
        self.physics
            .cast_shape(
                &Pose::from_translation(origin),
                dir,
                &Ball::new(radius),
                options,
                filter,
            )
            .map_or(max, |(_, hit)| hit.time_of_impact.min(max))
    }

    /// Distance from `point` to the nearest obstacle surface (0 inside one, +∞ without
    /// obstacles).
    pub fn distance_to_obstacles(&self, point: Vector) -> f32 {
        self.obstacles
            .iter()
            .map(|&h| {
                let c = &self.physics.colliders[h];
                c.shape().distance_to_point(c.position(), point, true)
            })
            .fold(f32::INFINITY, f32::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wide_beam_sees_a_thin_pillar_beside_the_ray_and_ignores_the_ground() {
        // A 0.1 m pillar 1 m ahead, its axis 0.15 m beside the line of sight.
        let pillar = Obstacle::Cylinder {
            centre: [1.0, 0.15, 1.0],
            radius: 0.1,
            half_height: 1.0,
        };
        let fleet = Fleet::new(9.81, 100, &[pillar], Vec::new());
        let (at, ahead) = (Vector::new(0.0, 0.0, 1.0), Vector::X);
        assert_eq!(fleet.cast_ray(at, ahead, 2.0), 2.0);
        let seen = fleet.cast_ball(at, ahead, 2.0, 0.1);
        // The ball touches the pillar where their centres are 0.2 m apart: x = 1 − √(0.2² − 0.15²).
        let expected = 1.0 - (0.2f32.powi(2) - 0.15f32.powi(2)).sqrt();
        assert!((seen - expected).abs() < 1e-3, "{seen} vs {expected}");
        // Just above the ground the ball ignores it, and it starts inside nothing.
        let low = Vector::new(0.0, -3.0, 0.05);
        assert_eq!(fleet.cast_ball(low, ahead, 2.0, 0.1), 2.0);
        // Inside the beam's reach of the pillar where it starts: 0.
        assert_eq!(
            fleet.cast_ball(Vector::new(1.0, 0.0, 1.0), ahead, 2.0, 0.1),
            0.0
        );
    }
}
