//! Physics and rules of the quadrotor worlds: hover calibration, free fall, the
//! documented roll / pitch / yaw directions, motor lag, obstacle collisions, range readings,
//! reward bookkeeping, success and determinism.

use flightschool::config::{Obstacle, Quad3dConfig};
use flightschool::worlds::quad3d::{
    fan_offsets, hover::hover3d_task, hover3d, mission3d, navigate3d, ray_directions, Quad3d,
    QuadSim, BASE_OBS_DIM, NUM_RAYS, REWARD_TERMS,
};
use flightschool::worlds::vehicles::fleet::Fleet;
use flightschool::worlds::vehicles::quadrotor::{QuadState, Quadrotor};
use flightschool::worlds::{Outcome, ReplayView, World};
use rapier3d::prelude::{Rotation, Vector};

const HOVER: [f32; 4] = [0.0; 4];

fn sim_at(cfg: &Quad3dConfig, obstacles: &[Obstacle], p: Vector) -> QuadSim {
    QuadSim::new(cfg, obstacles, p, Rotation::IDENTITY)
}

#[test]
fn constants_match_the_crazyflie_table() {
    let q = Quadrotor::new(Quad3dConfig::default());
    assert!(
        (q.hover_rpm() - 14_468.0).abs() < 5.0,
        "hover {}",
        q.hover_rpm()
    );
    assert!((q.max_rpm() - 21_703.0).abs() < 10.0, "max {}", q.max_rpm());
    assert_eq!(q.command_to_rpm(0.0), q.hover_rpm());
    assert!((q.command_to_rpm(1.0) - 1.1 * q.hover_rpm()).abs() < 1e-2);
    assert!((q.command_to_rpm(-1.0) - 0.9 * q.hover_rpm()).abs() < 1e-2);
}

#[test]
fn the_expo_is_finer_near_hover_and_keeps_the_ends() {
    let q = Quadrotor::new(Quad3dConfig {
        motor_range: 0.3,
        motor_expo: 2.0 / 3.0,
        ..Quad3dConfig::default()
    });
    let h = q.hover_rpm();
    assert_eq!(q.command_to_rpm(0.0), h);
    assert!((q.command_to_rpm(1.0) - 1.3 * h).abs() < 1e-1);
    assert!((q.command_to_rpm(-1.0) - 0.7 * h).abs() < 1e-1);
    // Near hover the slope is (1 − e)·range = 0.1 of hover per unit of command.
    let slope = (q.command_to_rpm(0.01) - q.command_to_rpm(-0.01)) / 0.02 / h;
    assert!((slope - 0.1).abs() < 1e-3, "slope {slope}");
    assert_eq!(q.action_map_json()["expo"], serde_json::json!(0.6666667));
    let linear = Quadrotor::new(Quad3dConfig::default());
    assert!(linear.action_map_json().get("expo").is_none());
    for y in [-1.0f32, -0.7, -0.05, 0.0, 0.3, 0.99] {
        let a = flightschool::config::inverse_expo_curve(y, 0.9);
        assert!(
            (flightschool::config::expo_curve(a, 0.9) - y).abs() < 1e-5,
            "{y} -> {a}"
        );
    }
}

#[test]
fn hover_command_holds_altitude_within_a_centimetre_for_two_seconds() {
    let cfg = Quad3dConfig::default();
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 1.0));
    for _ in 0..(2 * cfg.control_hz) {
        sim.step_commands(&HOVER);
        let s = sim.state();
        assert!((s.position.z - 1.0).abs() < 0.01, "z = {}", s.position.z);
        assert!(s.position.x.abs() < 1e-3 && s.position.y.abs() < 1e-3);
        assert!(s.tilt() < 1e-3);
    }
}

#[test]
fn motors_off_falls_at_g() {
    let cfg = Quad3dConfig::default();
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 3.0));
    let steps = 15; // 0.5 s
    for _ in 0..steps {
        sim.step_rpm([0.0; 4]);
    }
    let t = steps as f32 / cfg.control_hz as f32;
    let a = -sim.state().velocity.z / t;
    assert!(
        (a - cfg.gravity).abs() / cfg.gravity < 0.01,
        "fell at {a} m/s²"
    );
    // The same through the command map when its range reaches zero RPM.
    let cfg = Quad3dConfig {
        motor_range: 1.0,
        ..Quad3dConfig::default()
    };
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 3.0));
    for _ in 0..steps {
        sim.step_commands(&[-1.0; 4]);
    }
    let a = -sim.state().velocity.z / t;
    assert!(
        (a - cfg.gravity).abs() / cfg.gravity < 0.01,
        "fell at {a} m/s²"
    );
}

/// Applies `action` for one control step from hover at (0, 0, 1) and returns (roll, pitch, yaw)
/// and the body angular velocity.
fn turn(action: [f32; 4]) -> ((f32, f32, f32), Vector) {
    let cfg = Quad3dConfig::default();
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 1.0));
    sim.step_commands(&action);
    let s = sim.state();
    (s.euler(), s.angvel_body())
}

#[test]
fn left_pair_rolls_positive_back_pair_pitches_positive_clockwise_pair_yaws_positive() {
    let d = 0.2;
    // Motors: 0 front-left, 1 front-right, 2 back-right, 3 back-left.
    let ((roll, pitch, yaw), w) = turn([d, -d, -d, d]);
    assert!(roll > 1e-3 && w.x > 0.0, "roll {roll}");
    assert!(
        pitch.abs() < 1e-4 && yaw.abs() < 1e-4,
        "pitch {pitch} yaw {yaw}"
    );
    let ((roll, pitch, yaw), w) = turn([-d, -d, d, d]);
    assert!(pitch > 1e-3 && w.y > 0.0, "pitch {pitch}");
    assert!(
        roll.abs() < 1e-4 && yaw.abs() < 1e-4,
        "roll {roll} yaw {yaw}"
    );
    let ((roll, pitch, yaw), w) = turn([d, -d, d, -d]);
    assert!(yaw > 1e-4 && w.z > 0.0, "yaw {yaw}");
    assert!(
        roll.abs() < 1e-4 && pitch.abs() < 1e-4,
        "roll {roll} pitch {pitch}"
    );
    // Positive pitch tips the nose down: the drone then accelerates forward (+x).
    let cfg = Quad3dConfig::default();
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 1.0));
    sim.step_commands(&[-d, -d, d, d]);
    for _ in 0..5 {
        sim.step_commands(&HOVER);
    }
    assert!(sim.state().velocity.x > 0.0);
}

#[test]
fn roll_acceleration_matches_the_torque_over_inertia() {
    let cfg = Quad3dConfig::default();
    let q = Quadrotor::new(cfg.clone());
    let (hi, lo) = (q.command_to_rpm(0.1), q.command_to_rpm(-0.1));
    let lever = cfg.arm / std::f32::consts::SQRT_2;
    let torque = 2.0 * cfg.kf * (hi * hi - lo * lo) * lever;
    let mut q = q;
    let body = q.build(Vector::new(0.0, 0.0, 1.0), Rotation::IDENTITY);
    let mut fleet = Fleet::new(cfg.gravity, cfg.physics_hz, &[], vec![body]);
    // One physics step only: 1/240 s.
    let dt = 1.0 / cfg.physics_hz as f32;
    q.apply(fleet.body_mut(0), [hi, lo, lo, hi], dt);
    fleet.step();
    let alpha = QuadState::of(fleet.body(0)).angvel_body().x / dt;
    let want = torque / cfg.inertia[0];
    assert!(
        (alpha - want).abs() / want < 0.02,
        "α = {alpha}, expected {want}"
    );
}

#[test]
fn motor_lag_follows_a_first_order_response() {
    let cfg = Quad3dConfig {
        motor_tau: 0.05,
        ..Quad3dConfig::default()
    };
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 2.0));
    let start = sim.vehicle().rpm[0];
    let target = sim.vehicle().command_to_rpm(1.0);
    sim.step_commands(&[1.0; 4]); // 1/30 s
    let frac = (sim.vehicle().rpm[0] - start) / (target - start);
    let want = 1.0 - (-1.0f32 / 30.0 / 0.05).exp();
    assert!((frac - want).abs() < 1e-3, "{frac} vs {want}");
}

#[test]
fn drag_slows_a_coasting_drone() {
    let cfg = Quad3dConfig {
        drag: [0.01, 0.01, 0.01],
        ..Quad3dConfig::default()
    };
    let mut sim = sim_at(&cfg, &[], Vector::new(0.0, 0.0, 1.0));
    sim.set_velocity(Vector::new(1.0, 0.0, 0.0), Vector::ZERO);
    sim.step_commands(&HOVER);
    let v = sim.state().velocity.x;
    // dv/dt = −(c/m)·v: after 1/30 s, v ≈ exp(−0.01/0.027/30) ≈ 0.988.
    assert!(
        (v - (-0.01f32 / 0.027 / 30.0).exp()).abs() < 2e-3,
        "v = {v}"
    );
}

#[test]
fn a_drone_at_rest_on_the_ground_stays_there_and_is_not_a_failure() {
    let mut w = hover3d(&Quad3dConfig::default());
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(7, &mut obs);
    let z0 = w.sim().state().position.z;
    for _ in 0..30 {
        let s = w.step(&[-1.0; 4], &mut obs);
        assert!(!s.terminated);
    }
    assert!((w.sim().state().position.z - z0).abs() < 0.005);
    assert!(w.sim().touching_ground());
}

#[test]
fn the_error_integral_sums_the_goal_error_and_forgets_it_with_its_time_constant() {
    let tau = 0.5;
    let cfg = Quad3dConfig {
        error_integral_s: tau,
        ..Quad3dConfig::default()
    };
    let mut w = hover3d(&cfg);
    let names = w.observation_names();
    assert_eq!(names.len(), w.obs_dim());
    assert_eq!(w.obs_dim(), hover3d(&Quad3dConfig::default()).obs_dim() + 3);
    let at = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (ez, iz) = (at("goal_error_z"), at("goal_error_integral_z"));
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(7, &mut obs);
    // Each reading adds e·dt to what is left of the last, q = exp(−dt/τ) of it; resting on the
    // ground the error stays about the same, so the integral approaches e·τ.
    let dt = 1.0 / cfg.control_hz as f32;
    let q = (-dt / tau).exp();
    assert!(obs[ez] > 0.5, "{}", obs[ez]);
    assert!((obs[iz] - obs[ez] * dt).abs() < 1e-6);
    for k in 2..=60 {
        let before = obs[iz];
        w.step(&[-1.0; 4], &mut obs);
        let expected = before * q + obs[ez] * dt;
        assert!((obs[iz] - expected).abs() < 1e-6, "{k}: {}", obs[iz]);
    }
    assert!((obs[iz] - obs[ez] * tau).abs() < 0.05 * obs[ez] * tau);
    // A new episode starts from nothing.
    w.reset(8, &mut obs);
    assert!((obs[iz] - obs[ez] * dt).abs() < 1e-6);
    assert!(w.observation_frame().contains("integrated"));
}

fn obstacle_world(obstacles: Vec<Obstacle>) -> Quad3d {
    obstacle_world_with(Quad3dConfig::default(), obstacles)
}

/// The hover task flown by `cfg` among `obstacles`, with its range readings.
fn obstacle_world_with(cfg: Quad3dConfig, obstacles: Vec<Obstacle>) -> Quad3d {
    let mut task = hover3d_task(&cfg);
    task.obstacles = obstacles;
    task.rays = true;
    Quad3d::new(cfg, task)
}

#[test]
fn flying_into_an_obstacle_ends_as_collided() {
    let cube = Obstacle::Box {
        centre: [0.4, 0.0, 1.0],
        half_extents: [0.1, 0.2, 0.2],
    };
    for obstacle in [
        cube,
        Obstacle::Sphere {
            centre: [0.4, 0.0, 1.0],
            radius: 0.15,
        },
        Obstacle::Cylinder {
            centre: [0.4, 0.0, 1.0],
            radius: 0.1,
            half_height: 0.5,
        },
        Obstacle::Capsule {
            centre: [0.4, 0.0, 1.0],
            radius: 0.1,
            half_height: 0.2,
        },
    ] {
        let mut w = obstacle_world(vec![obstacle.clone()]);
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
        w.sim_mut()
            .set_velocity(Vector::new(1.5, 0.0, 0.0), Vector::ZERO);
        let mut end = None;
        for _ in 0..30 {
            let s = w.step(&HOVER, &mut obs);
            if s.terminated {
                end = s.info.outcome;
                assert!(!s.info.success);
                break;
            }
        }
        assert_eq!(end, Some(Outcome::Collided), "{obstacle:?}");
    }
}

#[test]
fn the_collision_penalty_is_charged_once_in_the_clearance_term() {
    let clearance = REWARD_TERMS.iter().position(|t| *t == "clearance").unwrap();
    let mut cfg = Quad3dConfig::default();
    cfg.reward.collision_penalty = 50.0;
    let sphere = Obstacle::Sphere {
        centre: [0.4, 0.0, 1.0],
        radius: 0.15,
    };
    let mut w = obstacle_world_with(cfg, vec![sphere]);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    w.sim_mut()
        .set_velocity(Vector::new(1.5, 0.0, 0.0), Vector::ZERO);
    let mut before = Vec::new();
    let end = loop {
        let s = w.step(&HOVER, &mut obs);
        if s.terminated {
            break s;
        }
        assert!(before.len() < 30, "no collision");
        before.push(s.info.terms[clearance]);
    };
    assert_eq!(end.info.outcome, Some(Outcome::Collided));
    // Before the contact the term is its usual 0 or its weight; the contact step charges it.
    assert!(before.iter().all(|&t| t >= 0.0), "{before:?}");
    assert_eq!(end.info.terms[clearance], -50.0);
    assert!((end.info.terms.iter().sum::<f32>() - end.reward).abs() < 1e-3);
}

#[test]
fn range_readings_match_the_distance_to_a_known_box() {
    let mut w = obstacle_world(vec![Obstacle::Box {
        centre: [1.0, 0.0, 1.0],
        half_extents: [0.1, 0.3, 0.3],
    }]);
    assert_eq!(w.obs_dim(), BASE_OBS_DIM + NUM_RAYS);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let range = w.sim().vehicle().config().ray_range;
    let rays = &obs[BASE_OBS_DIM..];
    let dirs = ray_directions(8, &[], 4);
    assert_eq!(dirs[0], Vector::X);
    assert!(
        (rays[0] * range - 0.9).abs() < 1e-4,
        "+x reads {}",
        rays[0] * range
    );
    // 45° towards +y: hits the box's face x = 0.9 at y = 0.9 (inside its ±0.3? no: misses).
    assert_eq!(rays[1], 1.0);
    assert_eq!(rays[4], 1.0, "−x sees nothing");
    assert_eq!(rays[8], 1.0, "up sees nothing");
    assert!(
        (rays[9] * range - 1.0).abs() < 1e-3,
        "down reads the ground"
    );
    // Moved towards the box, the reading shrinks by the same amount.
    w.reset_to(Vector::new(0.5, 0.1, 1.1), &mut obs);
    assert!((obs[BASE_OBS_DIM] * range - 0.4).abs() < 1e-4);
    assert!((w.sim().nearest_obstacle() - 0.4).abs() < 1e-4);
}

#[test]
fn tilted_rays_see_the_top_of_a_low_box_and_beams_and_fans_see_a_pillar_beside_the_line() {
    // A box whose top is 0.2 m below the drone, from 0.1 m ahead: the horizontal ray towards +x
    // passes over it; the ray tilted 45° down towards +x meets its top 0.2 m ahead.
    let low_box = Obstacle::Box {
        centre: [1.1, 0.0, 0.4],
        half_extents: [1.0, 0.5, 0.4],
    };
    let cfg = Quad3dConfig {
        tilted_rays_deg: vec![-45.0],
        ..Default::default()
    };
    let mut w = obstacle_world_with(cfg, vec![low_box]);
    assert_eq!(w.obs_dim(), BASE_OBS_DIM + NUM_RAYS + 4);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let range = w.sim().vehicle().config().ray_range;
    let rays = &obs[BASE_OBS_DIM..];
    let dirs = ray_directions(8, &[-45.0], 4);
    assert_eq!(dirs.len(), 14);
    assert!((dirs[8] - Vector::new(0.5f32.sqrt(), 0.0, -(0.5f32.sqrt()))).length() < 1e-6);
    assert_eq!((dirs[12], dirs[13]), (Vector::Z, -Vector::Z));
    assert_eq!(rays[0], 1.0, "the horizontal ray passes over the box");
    let down_ahead = rays[8] * range;
    assert!(
        (down_ahead - 0.2 * 2f32.sqrt()).abs() < 1e-3,
        "{down_ahead}"
    );
    // Eight azimuths per elevation: the second tilted ray looks down between +x and +y.
    let dirs = ray_directions(8, &[-45.0], 8);
    assert_eq!(dirs.len(), 18);
    assert!((dirs[9] - Vector::new(0.5, 0.5, -(0.5f32.sqrt()))).length() < 1e-6);
    let cfg = Quad3dConfig {
        tilted_rays_deg: vec![-45.0],
        tilted_ray_azimuths: 8,
        ..Default::default()
    };
    let w = obstacle_world_with(cfg, vec![]);
    assert_eq!(w.obs_dim(), BASE_OBS_DIM + NUM_RAYS + 8);
    // What the tilted readings measure is part of the observation's description, so a network
    // trained on one elevation is not flown with another of the same size.
    let frame = |deg: f32| {
        let cfg = Quad3dConfig {
            tilted_rays_deg: vec![deg],
            ..Default::default()
        };
        obstacle_world_with(cfg, vec![]).observation_frame()
    };
    assert!(
        frame(-30.0).contains("tilted [-30.0] degrees, 4 each"),
        "{}",
        frame(-30.0)
    );
    assert_ne!(frame(-30.0), frame(-40.0));
    // The beam: a 0.1 m pillar 0.15 m beside the line towards +x, 1 m ahead, hides from a thin
    // ray and not from a 0.1 m beam.
    let pillar = Obstacle::Cylinder {
        centre: [1.0, 0.15, 1.0],
        radius: 0.1,
        half_height: 1.0,
    };
    for (beam, sees) in [(0.0, false), (0.1, true)] {
        let cfg = Quad3dConfig {
            ray_radius: beam,
            ..Default::default()
        };
        let mut w = obstacle_world_with(cfg, vec![pillar.clone()]);
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
        assert_eq!(obs[BASE_OBS_DIM] < 1.0, sees, "beam {beam}");
        // The down ray stays thin and reads the ground 1 m below.
        assert!((obs[BASE_OBS_DIM + 9] * 2.0 - 1.0).abs() < 1e-3);
    }
    // The fan: a 0.1 m pillar 0.25 m beside the line towards +x, 1 m ahead (14° off it),
    // hides from the single ray towards +x and not from a fan of three (at -15°, 0° and +15°),
    // whose reading is the nearest hit; the observation keeps its size.
    let pillar = Obstacle::Cylinder {
        centre: [1.0, 0.25, 1.0],
        radius: 0.1,
        half_height: 1.0,
    };
    let fan = fan_offsets(8, 3);
    assert!((fan[0].1.atan2(fan[0].0).to_degrees() + 15.0).abs() < 1e-4);
    assert_eq!(fan[1], (1.0, 0.0));
    for (rays, sees) in [(1, false), (3, true)] {
        let cfg = Quad3dConfig {
            ray_fan: rays,
            ..Default::default()
        };
        let mut w = obstacle_world_with(cfg, vec![pillar.clone()]);
        assert_eq!(w.obs_dim(), BASE_OBS_DIM + NUM_RAYS);
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
        let ahead = obs[BASE_OBS_DIM] * 2.0;
        assert_eq!(ahead < 1.0, sees, "fan of {rays}: {ahead} m");
        if sees {
            assert!((0.85..0.95).contains(&ahead), "{ahead} m");
            assert!(w.observation_frame().contains("nearest of 3 rays"));
        }
    }
}

#[test]
fn reward_terms_are_named_and_sum_to_the_reward() {
    let mut w = navigate3d(&Quad3dConfig::default());
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(3, &mut obs);
    assert_eq!(w.reward_terms(), REWARD_TERMS);
    let s = w.step(&[0.1, -0.2, 0.3, 0.0], &mut obs);
    let sum: f32 = s.info.terms.iter().sum();
    assert!((sum - s.reward).abs() < 1e-6);
    assert!(s.info.terms[..REWARD_TERMS.len()].iter().all(|t| *t >= 0.0));
    // The previous action is observed.
    assert_eq!(&obs[18..22], &[0.1, -0.2, 0.3, 0.0]);
}

#[test]
fn holding_the_target_to_the_end_is_a_success_and_leaving_the_bounds_is_not() {
    let cfg = Quad3dConfig::default();
    let mut w = hover3d(&cfg);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let mut last = None;
    for i in 1..=1000 {
        let s = w.step(&HOVER, &mut obs);
        assert!(!s.terminated);
        if s.truncated {
            assert_eq!(i, 150);
            last = Some(s);
            break;
        }
    }
    let s = last.unwrap();
    assert_eq!(s.info.outcome, Some(Outcome::Reached));
    assert!(s.info.success);
    // Full thrust: climbs out of the top of the bounds.
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let end = (0..150)
        .map(|_| w.step(&[1.0; 4], &mut obs))
        .find(|s| s.terminated || s.truncated)
        .unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::OutOfBounds));
    assert!(end.terminated && !end.info.success);
}

#[test]
fn tilting_past_the_limit_ends_the_episode() {
    let mut w = hover3d(&Quad3dConfig::default());
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let end = (0..150)
        .map(|_| w.step(&[1.0, -1.0, -1.0, 1.0], &mut obs))
        .find(|s| s.terminated || s.truncated)
        .unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::Crashed));
}

#[test]
fn the_mission_switches_goal_at_the_waypoint() {
    let mut cfg = Quad3dConfig::default();
    cfg.mission.waypoints = vec![[0.0, 0.0, 1.0], [1.0, 1.0, 2.0]];
    let mut w = mission3d(&cfg);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(11, &mut obs);
    assert!(w.sim().state().position.z < 0.05, "starts on the ground");
    assert_eq!(w.goal(), Vector::new(0.0, 0.0, 1.0));
    w.reset_to(Vector::new(0.05, 0.0, 1.0), &mut obs);
    assert_eq!(w.goal(), Vector::new(1.0, 1.0, 2.0));
    assert!((obs[0] - 0.95).abs() < 1e-5 && (obs[2] - 1.0).abs() < 1e-5);
    // The last value counts the waypoints left; the stage term pays for the one passed.
    assert_eq!(w.obs_dim(), BASE_OBS_DIM + NUM_RAYS + 1);
    assert_eq!(obs[w.obs_dim() - 1], 0.0);
    let s = w.step(&HOVER, &mut obs);
    let stage = REWARD_TERMS.iter().position(|t| *t == "stage").unwrap();
    assert_eq!(s.info.terms[stage], cfg.reward.stage);
    w.reset(11, &mut obs);
    assert_eq!(obs[w.obs_dim() - 1], 1.0);
}

#[test]
fn spawns_follow_the_task() {
    let cfg = Quad3dConfig::default();
    let mut obs = vec![0.0; 64];
    let mut h = hover3d(&cfg);
    let mut n = navigate3d(&cfg);
    for seed in 0..50 {
        h.reset(seed, &mut obs[..h.obs_dim()]);
        let p = h.sim().state().position;
        assert!(p.x.abs() <= 1.0 && p.y.abs() <= 1.0 && p.z < 0.05);
        n.reset(seed, &mut obs[..n.obs_dim()]);
        let p = n.sim().state().position;
        assert!((p - Vector::new(0.0, 0.0, 1.0)).abs().max_element() <= 0.1 + 1e-6);
    }
}

#[test]
fn same_seed_same_trajectory() {
    let cfg = Quad3dConfig::default();
    let run = |seed: u64| {
        let mut w = navigate3d(&cfg);
        let mut obs = vec![0.0; w.obs_dim()];
        w.reset(seed, &mut obs);
        let mut trace = obs.clone();
        for i in 0..40 {
            let a = [(i as f32 * 0.1).sin() * 0.3, 0.1, -0.05, 0.02];
            let s = w.step(&a, &mut obs);
            trace.extend_from_slice(&obs);
            trace.push(s.reward);
        }
        trace
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn the_smoothness_penalties_charge_the_change_of_action_and_the_body_rates() {
    let mut cfg = Quad3dConfig::default();
    cfg.reward.action_rate = 0.5;
    cfg.reward.angular_velocity = 0.25;
    let mut w = hover3d(&cfg);
    let term = |name: &str| REWARD_TERMS.iter().position(|t| *t == name).unwrap();
    let (rate, spin) = (term("action_rate"), term("angular_velocity"));
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    // The first action is charged against zero, the next against the first.
    let s = w.step(&[0.2, 0.0, 0.0, 0.0], &mut obs);
    assert!((s.info.terms[rate] + 0.5 * 0.04).abs() < 1e-6);
    let s = w.step(&[0.2, 0.1, 0.0, -0.1], &mut obs);
    assert!((s.info.terms[rate] + 0.5 * 0.02).abs() < 1e-6);
    // The body rates of the observation (after the step) are what the penalty charges.
    let omega = Vector::new(obs[15], obs[16], obs[17]);
    assert!(omega.length() > 1e-3, "the uneven thrust turned the body");
    assert!((s.info.terms[spin] + 0.25 * omega.length_squared()).abs() < 1e-6);
    // Off by default: the paper's reward.
    let mut w = hover3d(&Quad3dConfig::default());
    w.reset_to(Vector::new(0.0, 0.0, 1.0), &mut obs);
    let s = w.step(&[0.2, 0.1, 0.0, -0.1], &mut obs);
    assert_eq!((s.info.terms[rate], s.info.terms[spin]), (0.0, 0.0));
}
