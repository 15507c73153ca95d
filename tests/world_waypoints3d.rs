//! Physics of the tailsitter (climb, elevon and differential-thrust directions, the wing), rotor
//! rate limits for both vehicles, and the rules of `waypoints3d` (pickups, the crash penalty,
//! bounds, reward terms, determinism).

use flightschool::config::{
    Config, Quad3dConfig, RotorResponse, TailsitterConfig, VehicleName, Waypoints3dConfig,
};
use flightschool::worlds::quad3d::QuadSim;
use flightschool::worlds::vehicles::airframe::QuadAirframe;
use flightschool::worlds::vehicles::quadrotor::Quadrotor;
use flightschool::worlds::vehicles::tailsitter::Tailsitter;
use flightschool::worlds::waypoints3d::{Waypoints3d, BASE_OBS_DIM, REWARD_TERMS};
use flightschool::worlds::{Outcome, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::{Rotation, Vector};

const FAR_TARGET: Vector = Vector::new(2.5, 2.5, 3.5);

fn tailsitter_world(cfg: TailsitterConfig) -> Waypoints3d {
    Waypoints3d::with_airframe(Waypoints3dConfig::default(), Box::new(Tailsitter::new(cfg)))
}

fn quad_world(cfg: Quad3dConfig) -> Waypoints3d {
    Waypoints3d::with_airframe(
        Waypoints3dConfig::default(),
        Box::new(QuadAirframe::new(cfg)),
    )
}

/// Starts `w` at rest at `p`, its target far away.
fn start(w: &mut Waypoints3d, p: Vector) -> Vec<f32> {
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset_to(p, FAR_TARGET, 7, &mut obs);
    obs
}

fn tilt(r: Rotation) -> f32 {
    (r * Vector::Z).z.clamp(-1.0, 1.0).acos()
}

#[test]
fn tailsitter_constants_and_command_map() {
    let t = Tailsitter::new(TailsitterConfig::default());
    assert!((t.hover_rpm() - 10_000.0).abs() < 1.0, "{}", t.hover_rpm());
    assert!((t.max_rpm() - 14_142.1).abs() < 1.0, "{}", t.max_rpm());
    let w = t.config().mass * t.config().gravity;
    let total: f32 = t.thrusts().iter().sum();
    assert!(
        (total - w).abs() < 1e-4,
        "hover thrust {total} vs weight {w}"
    );
    assert!((t.command_to_rpm(1.0) - 1.2 * t.hover_rpm()).abs() < 0.5);
    assert!((t.command_to_rpm(-1.0) - 0.8 * t.hover_rpm()).abs() < 0.5);
}

#[test]
fn tailsitter_hover_command_holds_altitude() {
    let mut w = tailsitter_world(TailsitterConfig::default());
    let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.5));
    for _ in 0..60 {
        let s = w.step(&[0.0; 4], &mut obs);
        assert!(!s.terminated);
        let p = w.position();
        assert!((p.z - 1.5).abs() < 0.01, "z = {}", p.z);
        assert!(p.x.abs() < 1e-3 && p.y.abs() < 1e-3, "{p:?}");
        assert!(tilt(w.rotation()) < 1e-3);
    }
}

#[test]
fn equal_rotor_thrust_above_weight_climbs_straight() {
    let cfg = TailsitterConfig::default();
    let mut w = tailsitter_world(cfg.clone());
    let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.0));
    // a = 0.5 on both rotors: rpm = 1.1 × hover, thrust 1.21 × weight.
    let steps = 30; // 1 s
    for _ in 0..steps {
        let s = w.step(&[0.5, 0.5, 0.0, 0.0], &mut obs);
        assert!(!s.terminated);
    }
    let p = w.position();
    let t = steps as f32 / cfg.control_hz as f32;
    let expected = 0.5 * 0.21 * cfg.gravity * t * t;
    let climbed = p.z - 1.0;
    assert!(
        climbed > 0.9 * expected && climbed <= expected * 1.01,
        "climbed {climbed} m, thrust alone gives {expected} m"
    );
    assert!(p.x.abs() < 1e-4 && p.y.abs() < 1e-4, "drifted to {p:?}");
    assert!(tilt(w.rotation()) < 1e-4, "tilted {}", tilt(w.rotation()));
}

#[test]
fn positive_elevons_tip_the_nose_towards_the_belly() {
    for sign in [1.0f32, -1.0] {
        let mut w = tailsitter_world(TailsitterConfig::default());
        let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.5));
        for _ in 0..5 {
            w.step(&[0.0, 0.0, 0.5 * sign, 0.5 * sign], &mut obs);
        }
        let r = w.rotation();
        let nose = r * Vector::Z;
        let w_body = r.inverse() * w.body_mut().angvel();
        // Body x is world x at the start: the nose leans towards +x for positive deflection.
        assert!(sign * nose.x > 0.02, "sign {sign}: nose {nose:?}");
        assert!(sign * w_body.y > 0.1, "sign {sign}: body rate {w_body:?}");
        assert!(nose.y.abs() < 1e-4, "no sideways lean: {nose:?}");
    }
}

#[test]
fn opposite_elevons_turn_about_the_nose_and_differential_thrust_rolls() {
    let mut w = tailsitter_world(TailsitterConfig::default());
    let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.5));
    for _ in 0..3 {
        w.step(&[0.0, 0.0, 0.5, -0.5], &mut obs);
    }
    let r = w.rotation();
    let rate = r.inverse() * w.body_mut().angvel();
    assert!(rate.z > 0.1 && rate.x.abs() < 1e-3, "{rate:?}");

    let mut w = tailsitter_world(TailsitterConfig::default());
    let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.5));
    for _ in 0..3 {
        w.step(&[0.3, -0.3, 0.0, 0.0], &mut obs);
    }
    let r = w.rotation();
    let rate = r.inverse() * w.body_mut().angvel();
    // More thrust on the left: about +x, the left wing rises, the nose turns to the right.
    assert!(rate.x > 0.1, "{rate:?}");
    assert!((r * Vector::Y).z > 0.0 && (r * Vector::Z).y < 0.0);
}

#[test]
fn the_flat_plate_wing_lifts_in_forward_flight() {
    let cfg = TailsitterConfig::default();
    let mut t = Tailsitter::new(cfg.clone());
    t.rpm = [0.0; 2];
    // Nose forward along +X, belly down: body z = world X, body x = world −Z.
    let (speed, alpha) = (12.0f32, 15f32.to_radians());
    let v_body = Vector::new(speed * alpha.sin(), 0.0, speed * alpha.cos());
    let wrench = t.wrench(v_body, Vector::ZERO);
    let q = 0.5 * cfg.air_density * cfg.wing_area;
    let normal = q * speed * speed * cfg.normal_coefficient * alpha.sin();
    assert!(
        (wrench.force.x + normal).abs() < 1e-3 * normal,
        "{wrench:?}"
    );
    // World up is body −x: lift = normal·cos α minus the axial drag's share, close to the weight.
    let lift = -wrench.force.x * alpha.cos() + wrench.force.z * alpha.sin();
    let weight = cfg.mass * cfg.gravity;
    assert!(
        lift > 0.7 * weight && lift < 1.3 * weight,
        "lift {lift} N vs weight {weight} N"
    );
    // Aerodynamic centre behind the centre of mass: the normal force turns the nose into the
    // flow (a positive moment about y swings the nose towards +x, the side the air comes from,
    // reducing α).
    assert!(wrench.torque.y > 0.0, "{wrench:?}");
}

#[test]
fn rate_limited_rotors_never_change_more_than_the_limit() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Tailsitter.
    let cfg = TailsitterConfig {
        rotor_response: RotorResponse::RateLimited,
        ..TailsitterConfig::default()
    };
    let mut t = Tailsitter::new(cfg.clone());
    let limit = cfg.rotor_rate_limit * t.hover_rpm();
    let mut at_limit = 0;
    for _ in 0..500 {
        let before = t.rpm;
        let a: [f32; 4] = std::array::from_fn(|_| if rng.random() { 1.0 } else { -1.0 });
        t.command(&a);
        for (b, w) in before.iter().zip(t.rpm) {
            let d = (w - b).abs();
            assert!(d <= limit * (1.0 + 1e-5), "changed {d} > {limit}");
            at_limit += (d > 0.99 * limit) as u32;
        }
    }
    assert!(
        at_limit > 100,
        "the limit was hardly ever reached ({at_limit})"
    );
    // Instant rotors jump to the command in one step.
    let mut t = Tailsitter::new(TailsitterConfig::default());
    t.command(&[1.0, -1.0, 0.0, 0.0]);
    assert_eq!(t.rpm, [t.command_to_rpm(1.0), t.command_to_rpm(-1.0)]);

    // Quadrotor, through the simulation (speeds read after every control step).
    let qcfg = Quad3dConfig {
        rotor_response: RotorResponse::RateLimited,
        ..Quad3dConfig::default()
    };
    let mut sim = QuadSim::new(&qcfg, &[], Vector::new(0.0, 0.0, 1.0), Rotation::IDENTITY);
    let limit = qcfg.rotor_rate_limit * sim.vehicle().hover_rpm();
    let mut at_limit = 0;
    for _ in 0..60 {
        let before = sim.vehicle().rpm;
        let a: [f32; 4] = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
        sim.step_commands(&a);
        for (b, w) in before.iter().zip(sim.vehicle().rpm) {
            let d = (w - b).abs();
            assert!(d <= limit * (1.0 + 1e-5), "quad changed {d} > {limit}");
            at_limit += (d > 0.99 * limit) as u32;
        }
    }
    assert!(at_limit > 20, "quad limit hardly reached ({at_limit})");
    let q = Quadrotor::new(Quad3dConfig::default());
    let cmd = [q.max_rpm(), 0.0, q.hover_rpm(), 1.0];
    assert_eq!(
        q.limit_commands(cmd),
        cmd,
        "instant rotors pass commands through"
    );
}

#[test]
fn a_pickup_pays_the_constant_and_draws_a_far_target() {
    let cfg = Waypoints3dConfig::default();
    let mut w = quad_world(Quad3dConfig::default());
    let mut obs = vec![0.0; w.obs_dim()];
    let p = Vector::new(0.0, 0.0, 1.5);
    w.reset_to(p, p + Vector::new(0.05, 0.0, 0.0), 11, &mut obs);
    let s = w.step(&[0.0; 4], &mut obs);
    assert_eq!(s.info.terms[2], cfg.reward.pickup);
    assert_eq!(w.picked(), 1);
    assert_eq!(s.info.targets, 1);
    let t = w.target();
    assert!((t - w.position()).length() >= cfg.min_target_distance);
    let (lo, hi) = (
        Vector::from_array(cfg.target_min),
        Vector::from_array(cfg.target_max),
    );
    assert!(t.cmpge(lo).all() && t.cmple(hi).all(), "target {t:?}");
    // The observation leads with target − position.
    let e = t - w.position();
    assert!((obs[0] - e.x).abs() < 1e-6 && (obs[2] - e.z).abs() < 1e-6);
    // The shaping terms follow the formulas; the terms sum to the reward.
    let r = &cfg.reward;
    let d2 = e.length_squared();
    let expected = r.distance_k * ((-r.distance_a * d2).exp() - r.distance_c);
    assert!((s.info.terms[0] - expected).abs() < 1e-6);
    assert!(s.info.terms[1] <= 0.0 && s.info.terms[1] >= -r.spin_k * r.spin_c);
    assert!((s.reward - s.info.terms.iter().sum::<f32>()).abs() < 1e-6);
    assert_eq!(REWARD_TERMS, ["distance", "spin", "pickup", "crash"]);
}

#[test]
fn touching_the_ground_ends_the_episode_with_the_seed_penalty() {
    let cfg = Waypoints3dConfig::default();
    for mut w in [
        quad_world(Quad3dConfig::default()),
        tailsitter_world(TailsitterConfig::default()),
    ] {
        let mut obs = start(&mut w, Vector::new(0.0, 0.0, 0.6));
        let mut steps = 0;
        let last = loop {
            steps += 1;
            let s = w.step(&[-1.0, -1.0, -1.0, -1.0], &mut obs);
            if s.terminated || s.truncated {
                break s;
            }
        };
        assert!(last.terminated && !last.truncated);
        assert_eq!(last.info.outcome, Some(Outcome::Crashed));
        let max = w.max_steps() as f32;
        let expected = -cfg.reward.crash / max * (max - steps as f32);
        assert!(
            (last.info.terms[3] - expected).abs() < 1e-4,
            "{} vs {expected}",
            last.info.terms[3]
        );
        assert!(steps < 30, "fell 0.6 m in {steps} steps");
    }
}

#[test]
fn leaving_the_bounds_ends_the_episode_and_time_truncates() {
    let mut w = quad_world(Quad3dConfig::default());
    let mut obs = start(&mut w, Vector::new(2.9, 0.0, 1.5));
    w.body_mut().set_linvel(Vector::new(5.0, 0.0, 0.0), true);
    let s = w.step(&[0.0; 4], &mut obs);
    assert!(s.terminated);
    assert_eq!(s.info.outcome, Some(Outcome::OutOfBounds));
    assert!(s.info.terms[3] < 0.0);

    let cfg = Waypoints3dConfig {
        duration_s: 0.5,
        ..Waypoints3dConfig::default()
    };
    let mut w =
        Waypoints3d::with_airframe(cfg, Box::new(Tailsitter::new(TailsitterConfig::default())));
    let mut obs = start(&mut w, Vector::new(0.0, 0.0, 1.5));
    let mut n = 0;
    loop {
        n += 1;
        let s = w.step(&[0.0; 4], &mut obs);
        if s.terminated || s.truncated {
            assert!(s.truncated && !s.terminated);
            assert_eq!(s.info.outcome, Some(Outcome::Timeout));
            assert_eq!(s.info.terms[3], 0.0);
            break;
        }
    }
    assert_eq!(n, 15);
}

#[test]
fn same_seed_same_flight_and_observation_sizes() {
    let mut config = Config::default();
    config.env.name = flightschool::config::EnvName::Waypoints3d;
    for (vehicle, dim) in [
        (VehicleName::Quadrotor, BASE_OBS_DIM + 4),
        (VehicleName::Tailsitter, BASE_OBS_DIM + 2),
    ] {
        config.waypoints3d.vehicle = vehicle;
        let run = |seed: u64| {
            let mut w = flightschool::worlds::make_world(&config);
            assert_eq!(w.obs_dim(), dim);
            let mut obs = vec![0.0; w.obs_dim()];
            w.reset(seed, &mut obs);
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut trace = obs.clone();
            for _ in 0..40 {
                let a: [f32; 4] = std::array::from_fn(|_| rng.random_range(-0.3..=0.3));
                let s = w.step(&a, &mut obs);
                trace.extend_from_slice(&obs);
                trace.push(s.reward);
                if s.terminated || s.truncated {
                    break;
                }
            }
            trace
        };
        assert_eq!(run(42), run(42), "{vehicle:?}");
        assert_ne!(run(42)[..3], run(43)[..3], "{vehicle:?}: seeds differ");
    }
}

#[test]
fn every_episode_starts_with_a_target_far_enough_away() {
    let cfg = Waypoints3dConfig::default();
    let mut w = tailsitter_world(TailsitterConfig::default());
    let mut obs = vec![0.0; w.obs_dim()];
    for seed in 0..200 {
        w.reset(seed, &mut obs);
        let d = (w.target() - w.position()).length();
        assert!(
            d >= cfg.min_target_distance,
            "seed {seed}: target {d} m away"
        );
    }
}

#[test]
fn bad_waypoints_values_name_their_key() {
    let e =
        Config::from_toml_str("[waypoints3d]\nvehicle = \"blimp\"\n", "w.toml", &[]).unwrap_err();
    assert_eq!(e.key, "waypoints3d.vehicle", "{e}");
    let e = Config::from_toml_str("[tailsitter]\nrotor_response = \"slow\"\n", "w.toml", &[])
        .unwrap_err();
    assert_eq!(e.key, "tailsitter.rotor_response", "{e}");
    let e =
        Config::from_toml_str("[waypoints3d]\ntarget_radius = -1\n", "w.toml", &[]).unwrap_err();
    assert_eq!(e.key, "waypoints3d.target_radius", "{e}");
    let e = Config::from_toml_str("[waypoints3d]\nstart = [0, 0, 9]\n", "w.toml", &[]).unwrap_err();
    assert_eq!(e.key, "waypoints3d.start", "{e}");
    let e = Config::from_toml_str("[quad3d]\nrotor_rate_limit = 0\n", "w.toml", &[]).unwrap_err();
    assert_eq!(e.key, "quad3d.rotor_rate_limit", "{e}");
}
