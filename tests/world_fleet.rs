//! The 3D worlds' shared rapier scenes: a drone flying beside others in one world (a fleet)
//! flies bit for bit as it does alone, with its neighbours crashing and resetting around it;
//! the grouping follows the lanes without changing a run; and a group's episodes in progress
//! are rebuilt exactly from their seeds and actions (how a run resumes).

use flightschool::config::Config;
use flightschool::eval::random_actor;
use flightschool::parallel::Lanes;
use flightschool::snapshot::Snapshot;
use flightschool::worlds::{make_world, VecEnv};
use std::sync::Arc;

/// Every 3D world, and the randomised hover (wind, latency, noise, lag).
fn configs() -> Vec<(&'static str, Config)> {
    let of = |text: &str| Config::from_toml_str(text, "fleet.toml", &[]).unwrap();
    vec![
        ("hover3d", of("[env]\nname = \"hover3d\"\n")),
        ("navigate3d", of("[env]\nname = \"navigate3d\"\n")),
        ("mission3d", of("[env]\nname = \"mission3d\"\n")),
        ("waypoints3d", of("[env]\nname = \"waypoints3d\"\n")),
        (
            "waypoints3d tailsitter",
            of("[env]\nname = \"waypoints3d\"\n[waypoints3d]\nvehicle = \"tailsitter\"\n"),
        ),
        (
            "hover3d randomised",
            of(
                "[env]\nname = \"hover3d\"\n[randomize]\nmass = [0.8, 1.2]\n\
                latency_steps = [0, 2]\nmotor_tau = [0.0, 2.0]\nwind = [0.0, 0.05]\n\
                gust = [0.0, 0.02]\nposition_noise = [0.0, 0.005]\n",
            ),
        ),
    ]
}

/// What `steps` random steps of `env` produce, bit for bit: every observation, reward and end.
fn fly(env: &mut VecEnv, steps: usize, seed: u64) -> Vec<u32> {
    let mut act = random_actor(env.action_space().clone(), env.obs_dim(), seed);
    let mut actions = Vec::new();
    let mut trace: Vec<u32> = env.obs.iter().map(|v| v.to_bits()).collect();
    for _ in 0..steps {
        act(&env.obs, &mut actions).unwrap();
        env.step(&actions);
        trace.extend(env.obs.iter().map(|v| v.to_bits()));
        for s in &env.steps {
            trace.extend([s.reward.to_bits(), s.terminated as u32, s.truncated as u32]);
        }
    }
    trace
}

#[test]
fn a_drone_in_a_fleet_flies_as_it_does_alone() {
    for (name, config) in configs() {
        let n = 6;
        let alone: Vec<_> = (0..n).map(|_| make_world(&config)).collect();
        let mut separate = VecEnv::new(alone, 7);
        let mut shared = VecEnv::from_config(&config, n, 7, None);
        assert_eq!(shared.num_groups(), 1, "{name}: one shared scene");
        assert_eq!(separate.num_groups(), n, "{name}");
        let (a, b) = (fly(&mut separate, 400, 3), fly(&mut shared, 400, 3));
        let episodes = separate.take_finished().len();
        assert!(
            episodes >= n,
            "{name}: episodes ended and reset ({episodes})"
        );
        assert!(
            a == b,
            "{name}: a fleet's drones fly differently from lone ones"
        );
    }
}

#[test]
fn the_grouping_follows_the_lanes_without_changing_the_run() {
    let lanes = Arc::new(Lanes::new(2).unwrap());
    for (name, config) in configs() {
        let mut one = VecEnv::from_config(&config, 7, 11, None);
        let mut two = VecEnv::from_config(&config, 7, 11, Some(lanes.clone()));
        assert_eq!(two.num_groups(), 2, "{name}: one group per lane");
        assert!(fly(&mut one, 300, 5) == fly(&mut two, 300, 5), "{name}");
    }
}

#[test]
fn a_fleet_resumes_its_episodes_exactly() {
    for (name, config) in configs() {
        let mut env = VecEnv::from_config(&config, 5, 13, None);
        fly(&mut env, 157, 1);
        let mut snap = Snapshot::new();
        env.save_state(&mut snap, "env.");
        let mut resumed = VecEnv::from_config(&config, 5, 99, None);
        assert!(
            resumed.restore_state(&snap, "env.").unwrap(),
            "{name}: the replayed observations equal the saved ones"
        );
        assert!(fly(&mut env, 200, 2) == fly(&mut resumed, 200, 2), "{name}");
    }
}

/// Where a body at `speed` m/s along +x ends after 0.1 s in a fleet at `hz` with a wall of half
/// thickness `half` at x = 0.5 (it starts at x = 0, in the air), and whether the fleet sweeps.
fn shoot_at_wall(half: f32, speed: f32, hz: u32) -> (f32, bool) {
    use flightschool::config::Obstacle;
    use flightschool::worlds::vehicles::{fleet::Fleet, scene::vehicle_body};
    use rapier3d::prelude::{Rotation, Vector};
    let wall = Obstacle::Box {
        centre: [0.5, 0.0, 1.0],
        half_extents: [half, 1.0, 1.0],
    };
    let drone = vehicle_body(
        Vector::new(0.0, 0.0, 1.0),
        Rotation::IDENTITY,
        0.027,
        [1.4e-5, 1.4e-5, 2.2e-5],
        [0.045, 0.045, 0.015],
    );
    let mut fleet = Fleet::new(0.0, hz, &[wall], vec![drone]);
    fleet
        .body_mut(0)
        .set_linvel(Vector::new(speed, 0.0, 0.0), true);
    for _ in 0..(hz / 10) {
        fleet.step();
    }
    let sweeps = fleet.physics().integration_parameters.max_ccd_substeps > 0;
    (fleet.body(0).translation().x, sweeps)
}

#[test]
fn a_fleet_sweeps_fast_bodies_only_where_a_wall_is_thin_enough_to_cross_in_a_step() {
    // Thick walls: no sweep, and a fast drone still stops at the wall.
    let (x, sweeps) = shoot_at_wall(0.1, 20.0, 240);
    assert!(!sweeps && x < 0.5, "x = {x}, sweeps = {sweeps}");
    // A 1 cm wall at 240 Hz could be crossed in one step at 24 m/s: the fleet sweeps, and the
    // drone does not pass through it at 80 m/s (33 cm a step; without the sweep it does).
    let (x, sweeps) = shoot_at_wall(0.005, 80.0, 240);
    assert!(sweeps && x < 0.5, "x = {x}, sweeps = {sweeps}");
    // A slower physics rate needs thicker walls to go without: 5 cm at 60 Hz.
    assert!(shoot_at_wall(0.05, 1.0, 60).1);
    assert!(!shoot_at_wall(0.25, 1.0, 60).1);
}
