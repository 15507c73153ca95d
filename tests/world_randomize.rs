//! `[randomize]` in the 3D worlds: each perturbation does what it says (a heavier airframe sinks
//! under the nominal hover command, latency delays the action by whole control steps, wind
//! pushes, noise changes readings but not the flight), episodes replay from their seed, the
//! action history and the `thrust_fraction` map lay out as documented, and bad ranges are
//! refused with one line naming the key.

mod cli_support;
use cli_support::{assert_one_clear_line, bin};

use flightschool::config::{ActionMapKind, Config, RandomizeConfig};
use flightschool::worlds::vehicles::quadrotor::Quadrotor;
use flightschool::worlds::{kind, make_world};

/// A hover3d config with `randomize`, started in the air at (0, 0, 1) (no ground contact).
fn hover_config(randomize: RandomizeConfig) -> Config {
    let mut c = Config::default();
    c.env.name = flightschool::config::EnvName::Hover3d;
    c.quad3d.hover.spawn_xy = 0.0;
    c.quad3d.hover.air_start_fraction = 1.0;
    c.randomize = randomize;
    c
}

/// Flies `steps` control steps of `action` from the reset of `seed`; the observations.
fn fly(config: &Config, seed: u64, action: [f32; 4], steps: usize) -> Vec<Vec<f32>> {
    let mut w = make_world(config);
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(seed, &mut obs);
    let mut out = vec![obs.clone()];
    for _ in 0..steps {
        w.step(&action, &mut obs);
        out.push(obs.clone());
    }
    out
}

/// The world z velocity after a third of a second of the nominal hover command (air starts are
/// at least 0.25 m up, more than the drop).
fn climb_rate(randomize: RandomizeConfig) -> f32 {
    let obs = fly(&hover_config(randomize), 5, [0.0; 4], 10);
    obs.last().unwrap()[14]
}

#[test]
fn heavier_or_weaker_airframes_sink_under_the_nominal_hover_command() {
    let nominal = climb_rate(RandomizeConfig::default());
    assert!(nominal.abs() < 0.02, "nominal drifts at {nominal} m/s");
    let heavy = climb_rate(RandomizeConfig {
        mass: [1.2, 1.2],
        ..RandomizeConfig::default()
    });
    let weak = climb_rate(RandomizeConfig {
        thrust: [0.8, 0.8],
        ..RandomizeConfig::default()
    });
    let strong = climb_rate(RandomizeConfig {
        thrust: [1.2, 1.2],
        ..RandomizeConfig::default()
    });
    // Net accelerations of (1/1.2 − 1)·g ≈ −1.63 m/s² and ∓0.2·g = ∓1.96 m/s² for 1/3 s.
    assert!((heavy + 0.544).abs() < 0.03, "heavy {heavy}");
    assert!((weak + 0.653).abs() < 0.03, "weak {weak}");
    assert!((strong - 0.653).abs() < 0.03, "strong {strong}");
}

#[test]
fn latency_delays_the_action_by_whole_control_steps() {
    let late = hover_config(RandomizeConfig {
        latency_steps: [2, 2],
        ..RandomizeConfig::default()
    });
    let prompt = hover_config(RandomizeConfig::default());
    let full = [1.0; 4];
    let a = fly(&late, 1, full, 6);
    let b = fly(&prompt, 1, full, 4);
    // Two steps of the (hovering) zero action first, then the same climb, two steps later.
    assert!(a[2][14].abs() < 1e-4, "moved before the action arrived");
    for k in 0..=4 {
        assert!((a[k + 2][14] - b[k][14]).abs() < 1e-4, "step {k}");
    }
}

#[test]
fn a_steady_wind_pushes_sideways_at_its_fraction_of_the_weight() {
    let windy = hover_config(RandomizeConfig {
        wind: [0.1, 0.1],
        ..RandomizeConfig::default()
    });
    let obs = fly(&windy, 9, [0.0; 4], 15);
    let v = &obs.last().unwrap()[12..14];
    let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
    // 0.1 g sideways for 0.5 s ≈ 0.49 m/s (the tilt it causes is small).
    assert!((speed - 0.49).abs() < 0.05, "side speed {speed}");
}

#[test]
fn noise_changes_the_readings_and_not_the_flight() {
    let noisy = hover_config(RandomizeConfig {
        position_noise: [0.01, 0.01],
        velocity_noise: [0.02, 0.02],
        angular_velocity_noise: [0.1, 0.1],
        attitude_noise: [0.02, 0.02],
        ..RandomizeConfig::default()
    });
    let clean = hover_config(RandomizeConfig::default());
    let a = fly(&noisy, 3, [0.3, -0.2, 0.3, -0.2], 20);
    let b = fly(&clean, 3, [0.3, -0.2, 0.3, -0.2], 20);
    let spread = |i: usize| {
        let d: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x[i] - y[i]).collect();
        (d.iter().map(|v| v * v).sum::<f32>() / d.len() as f32).sqrt()
    };
    assert!((spread(0) - 0.01).abs() < 0.005, "position {}", spread(0));
    assert!((spread(12) - 0.02).abs() < 0.01, "velocity {}", spread(12));
    assert!((spread(15) - 0.1).abs() < 0.05, "rate {}", spread(15));
    // The actions (the history) are the same, so the physics was too.
    assert_eq!(a.last().unwrap()[18..22], b.last().unwrap()[18..22]);
}

#[test]
fn a_randomised_episode_replays_from_its_seed_and_episodes_differ() {
    let cfg = hover_config(RandomizeConfig {
        mass: [0.8, 1.2],
        thrust: [0.8, 1.2],
        latency_steps: [0, 2],
        position_noise: [0.0, 0.01],
        wind: [0.0, 0.1],
        gust: [0.0, 0.05],
        ..RandomizeConfig::default()
    });
    let a = fly(&cfg, 11, [0.1, 0.0, 0.1, 0.0], 40);
    let b = fly(&cfg, 11, [0.1, 0.0, 0.1, 0.0], 40);
    let c = fly(&cfg, 12, [0.1, 0.0, 0.1, 0.0], 40);
    let bits = |o: &Vec<Vec<f32>>| -> Vec<u32> { o.concat().iter().map(|v| v.to_bits()).collect() };
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
}

#[test]
fn the_action_history_holds_the_last_actions_newest_first() {
    let mut cfg = hover_config(RandomizeConfig::default());
    cfg.quad3d.action_history = 3;
    let names = kind(cfg.env.name).observation_names(&cfg);
    let mut w = make_world(&cfg);
    assert_eq!(w.obs_dim(), 18 + 12);
    assert_eq!(names.len(), w.obs_dim());
    assert_eq!(names[18], "action_t-1_0");
    assert_eq!(names[29], "action_t-3_3");
    let mut obs = vec![0.0; w.obs_dim()];
    w.reset(0, &mut obs);
    assert!(obs[18..].iter().all(|&v| v == 0.0));
    for k in 1..=3 {
        w.step(&[0.1 * k as f32, 0.0, 0.0, 0.0], &mut obs);
    }
    let firsts: Vec<f32> = (0..3).map(|k| obs[18 + 4 * k]).collect();
    assert_eq!(firsts, vec![0.3, 0.2, 0.1]);
}

#[test]
fn the_thrust_fraction_map_spans_zero_to_full_thrust() {
    let mut cfg = Config::default().quad3d;
    cfg.action_map = ActionMapKind::ThrustFraction;
    let q = Quadrotor::new(cfg.clone());
    assert_eq!(q.command_to_rpm(-1.0), 0.0);
    assert!((q.command_to_rpm(1.0) - q.max_rpm()).abs() < 1e-2);
    // Thrust is linear in the action: a = 2/ttw − 1 hovers.
    let hover_a = 2.0 / cfg.thrust_to_weight - 1.0;
    assert!((q.command_to_rpm(hover_a) - q.hover_rpm()).abs() < 1.0);
    let map = q.action_map_json();
    assert_eq!(map["kind"], "thrust_fraction");
}

#[test]
fn every_3d_world_accepts_the_section_and_2d_worlds_refuse_it() {
    for (world, extra) in [
        ("hover3d", ""),
        ("navigate3d", ""),
        ("mission3d", ""),
        ("waypoints3d", ""),
        ("waypoints3d", "tailsitter"),
    ] {
        let mut sets = vec![
            format!("env.name=\"{world}\""),
            "randomize.mass=[0.9, 1.1]".to_string(),
            "randomize.latency_steps=[0, 1]".to_string(),
            "randomize.wind=[0.0, 0.05]".to_string(),
            "randomize.position_noise=[0.0, 0.005]".to_string(),
        ];
        if !extra.is_empty() {
            sets.push(format!("waypoints3d.vehicle=\"{extra}\""));
        }
        let cfg = flightschool::memory::load_config(None, &sets).unwrap();
        let a = fly(&cfg, 4, [0.2, 0.1, -0.1, 0.0], 10);
        let b = fly(&cfg, 4, [0.2, 0.1, -0.1, 0.0], 10);
        assert_eq!(a, b, "{world} {extra}");
    }
    let out = bin()
        .args(["train", "--set", "randomize.mass=[0.9, 1.1]"])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["randomize", "3D worlds", "landing2d"]);
}

#[test]
fn bad_ranges_are_refused_with_the_key() {
    let hover = "env.name=\"hover3d\"";
    for (set, needles) in [
        (
            "randomize.mass=[1.2, 0.8]",
            vec!["randomize.mass", "min <= max"],
        ),
        (
            "randomize.motor_tau=[-1.0, 1.0]",
            vec!["randomize.motor_tau", ">= 0"],
        ),
        ("quad3d.motor_tau=-0.05", vec!["quad3d.motor_tau", ">= 0"]),
        (
            "randomize.latency_steps=[0, 60]",
            vec!["randomize.latency_steps", "not shorter than the episode"],
        ),
        (
            "randomize.rotor_asymmetry=[0.0, 1.5]",
            vec!["randomize.rotor_asymmetry"],
        ),
        ("quad3d.action_history=0", vec!["quad3d.action_history"]),
        ("quad3d.motor_expo=1", vec!["quad3d.motor_expo", "[0, 1)"]),
        ("quad3d.action_map=\"pwm\"", vec!["quad3d.action_map"]),
    ] {
        let mut args = vec!["train", "--set", hover, "--set", set];
        if set.contains("latency") {
            args.extend(["--set", "quad3d.hover.duration_s=1.0"]);
        }
        let out = bin().args(&args).output().unwrap();
        assert_one_clear_line(&out, &needles);
    }
}

#[test]
fn worlds_restarted_at_strength_zero_fly_the_nominal_airframe_from_their_first_episode() {
    use flightschool::worlds::VecEnv;
    let randomized = hover_config(RandomizeConfig {
        mass: [1.3, 1.3],
        position_noise: [0.05, 0.05],
        wind: [0.2, 0.2],
        ramp_start: 1000,
        ..RandomizeConfig::default()
    });
    let nominal = hover_config(RandomizeConfig::default());
    let make = |c: &Config| VecEnv::new((0..3).map(|_| make_world(c)).collect(), 7);
    let bits = |e: &VecEnv| e.obs.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let mut held = make(&randomized);
    let mut plain = make(&nominal);
    assert_ne!(
        bits(&held),
        bits(&plain),
        "the first episodes start at full strength"
    );
    held.restart_at_strength(randomized.randomize.strength_at(0));
    let hover = vec![0.0f32; 12];
    for t in 0..60 {
        assert_eq!(bits(&held), bits(&plain), "step {t}");
        held.step(&hover);
        plain.step(&hover);
    }
}

#[test]
fn a_ramped_vector_of_worlds_restores_its_episodes_in_progress_exactly() {
    use flightschool::snapshot::Snapshot;
    use flightschool::worlds::VecEnv;
    use rand::{Rng, SeedableRng};
    let mut config = hover_config(RandomizeConfig {
        mass: [0.8, 1.2],
        latency_steps: [0, 2],
        position_noise: [0.0, 0.01],
        wind: [0.0, 0.1],
        gust: [0.0, 0.05],
        ramp_steps: 1000,
        ..RandomizeConfig::default()
    });
    config.quad3d.hover.duration_s = 1.0;
    let make = || VecEnv::new((0..3).map(|_| make_world(&config)).collect(), 42);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut actions = || -> Vec<f32> { (0..12).map(|_| rng.random_range(-1.0f32..1.0)).collect() };
    let mut a = make();
    for t in 0..200u64 {
        a.set_randomize_strength(config.randomize.strength_at(t * 3));
        a.step(&actions());
    }
    let mut state = Snapshot::new();
    a.save_state(&mut state, "env.");
    let mut b = make();
    assert!(b.restore_state(&state, "env.").unwrap(), "replay differs");
    for t in 200..400u64 {
        let s = config.randomize.strength_at(t * 3);
        a.set_randomize_strength(s);
        b.set_randomize_strength(s);
        let act = actions();
        a.step(&act);
        b.step(&act);
        let bits = |e: &VecEnv| e.obs.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a), bits(&b), "step {t}");
    }
}

#[test]
fn the_ramp_narrows_every_range_towards_nominal() {
    let full = RandomizeConfig {
        mass: [0.8, 1.2],
        latency_steps: [0, 2],
        wind: [0.0, 0.1],
        ramp_steps: 100,
        ..RandomizeConfig::default()
    };
    assert_eq!(full.strength_at(0), 0.0);
    assert_eq!(full.strength_at(50), 0.5);
    assert_eq!(full.strength_at(100), 1.0);
    let half = full.at_strength(0.5);
    assert!((half.mass[0] - 0.9).abs() < 1e-6 && (half.mass[1] - 1.1).abs() < 1e-6);
    assert_eq!(half.latency_steps, [0, 1]);
    assert!((half.wind[1] - 0.05).abs() < 1e-6);
    assert_eq!(full.at_strength(0.0).mass, [1.0, 1.0]);
    assert_eq!(full.at_strength(1.0), full);
}

#[test]
fn a_ramp_start_holds_the_nominal_airframe_until_the_ramp_begins() {
    let late = RandomizeConfig {
        mass: [0.8, 1.2],
        ramp_steps: 100,
        ramp_start: 1000,
        ..RandomizeConfig::default()
    };
    assert_eq!(late.strength_at(0), 0.0);
    assert_eq!(late.strength_at(999), 0.0);
    assert_eq!(late.strength_at(1000), 0.0);
    assert_eq!(late.strength_at(1050), 0.5);
    assert_eq!(late.strength_at(1100), 1.0);
    assert_eq!(late.at_strength(late.strength_at(500)).mass, [1.0, 1.0]);
    let sudden = RandomizeConfig {
        ramp_steps: 0,
        ..late.clone()
    };
    assert_eq!(sudden.strength_at(999), 0.0);
    assert_eq!(sudden.strength_at(1000), 1.0);
}
