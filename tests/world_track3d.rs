//! The tracking world `track3d`: the reference it draws per episode, what its observation says
//! about it, the flying start, the tracking metrics, the PID baseline flying it, and the config
//! errors of a reference the airframe cannot fly.

use flightschool::config::{Config, TrajectoryShape};
use flightschool::control::{Pid, PidGains};
use flightschool::eval::{run_episodes_with, summarise, EvalOptions};
use flightschool::worlds::quad3d::{track3d, Quad3d};
use flightschool::worlds::{Outcome, ReplayView, World};

fn config(sets: &[&str]) -> Config {
    let mut overrides = vec!["env.name=track3d".to_string()];
    overrides.extend(sets.iter().map(|s| s.to_string()));
    Config::from_toml_str("", "track.toml", &overrides).unwrap()
}

fn field(world: &Quad3d, obs: &[f32], name: &str) -> f32 {
    let names = world.observation_names();
    obs[names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("{name}"))]
}

#[test]
fn the_observation_carries_the_reference_its_velocity_and_the_points_ahead() {
    let c = config(&["track3d.future_points=2", "track3d.start_jitter=0"]);
    let mut w = track3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    assert_eq!(w.observation_names().len(), obs.len());
    w.reset(5, &mut obs);
    let r = w.reference().unwrap().clone();
    let s = w.sim().state();
    // A flying start: on the curve, at its velocity, with no error.
    assert!((s.position - r.position(0.0)).length() < 1e-5);
    assert!((s.velocity - r.velocity(0.0)).length() < 1e-4);
    assert!(field(&w, &obs, "goal_error_x").abs() < 1e-5);
    assert!((field(&w, &obs, "reference_velocity_y") - r.velocity(0.0).y).abs() < 1e-5);
    let ahead = r.position(2.0 * c.track3d.future_step_s) - s.position;
    assert!((field(&w, &obs, "reference_error_t+2_x") - ahead.x).abs() < 1e-5);
    // Its thrust axis points along the acceleration the curve asks for.
    let thrust = r.acceleration(0.0) + rapier3d::prelude::Vector::new(0.0, 0.0, 9.8);
    let up = s.rotation * rapier3d::prelude::Vector::Z;
    assert!(up.dot(thrust.normalize()) > 0.9999);
    // One step later the goal has moved on along the curve.
    w.step(&[0.0; 4], &mut obs);
    let dt = 1.0 / c.quad3d.control_hz as f32;
    assert!((w.goal() - r.position(dt)).length() < 1e-6);
}

#[test]
fn each_seed_draws_its_own_curve_and_the_same_seed_the_same_one() {
    let c = config(&["track3d.shape=\"random\"", "track3d.period_s=8"]);
    let mut w = track3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(1, &mut obs);
    let a = w.reference().unwrap().position(2.0);
    w.reset(2, &mut obs);
    let b = w.reference().unwrap().position(2.0);
    w.reset(1, &mut obs);
    assert_eq!(w.reference().unwrap().position(2.0), a);
    assert_ne!(a, b);
    // Training draws its shapes and periods from the lists; evaluation flies `shape` at
    // `period_s`.
    let t = config(&[
        "track3d.train_shapes=[\"lissajous\", \"random\"]",
        "track3d.train_period_s=[8.0, 12.0]",
    ]);
    let mut w = track3d(&t);
    for seed in 0..20 {
        w.reset(seed, &mut obs);
        let r = w.reference().unwrap();
        assert_ne!(r.shape(), TrajectoryShape::FigureEight);
        assert!((8.0..=12.0).contains(&r.period()), "{}", r.period());
    }
    let mut w = track3d(&t.for_evaluation());
    w.reset(3, &mut obs);
    let r = w.reference().unwrap();
    assert_eq!(r.shape(), TrajectoryShape::FigureEight);
    assert!((r.period() - 5.5).abs() < 1e-4);
}

#[test]
fn an_episode_reports_its_rmse_and_the_pid_follows_the_slow_figure_eight() {
    let c = config(&["track3d.period_s=15", "track3d.duration_s=6"]);
    let opts = EvalOptions {
        episodes: 8,
        ..EvalOptions::default()
    };
    let pid = Pid::new(&c, PidGains::default()).unwrap();
    let results = run_episodes_with(&c, &opts, &mut pid.into_actor()).unwrap();
    for r in &results {
        let t = r.tracking.expect("a track3d episode reports its tracking");
        assert!(t.rmse > 0.0 && t.rmse <= t.max_error, "{t:?}");
        assert!((t.mean_speed - 0.41).abs() < 0.1, "{t:?}");
        assert_eq!(r.outcome, Outcome::Tracked);
    }
    let report = summarise(&results, &opts);
    let rmse = report.position_rmse_m.unwrap();
    assert!(rmse < 0.1, "PID RMSE {rmse}");
    // Holding still at the start is no tracking: it ends as a timeout with a large error.
    let d = World::obs_dim(&track3d(&c));
    let mut still = |raw: &[f32], a: &mut Vec<f32>| -> candle_core::Result<()> {
        a.clear();
        a.resize(raw.len() / d * 4, 0.0);
        Ok(())
    };
    let hold = run_episodes_with(&c, &opts, &mut still).unwrap();
    let still = summarise(&hold, &opts);
    assert!(still.position_rmse_m.unwrap() > 3.0 * rmse, "{still:?}");
    assert_eq!(still.success_rate, 0.0);
}

#[test]
fn the_replay_draws_the_reference_curve() {
    let c = config(&[]);
    let q = track3d(&c);
    let geometry = q.episode_geometry();
    let points = geometry["reference"].as_array().unwrap();
    assert_eq!(points.len(), q.task().max_steps as usize + 1);
    assert_eq!(geometry["shape"], "figure_eight");
}

#[test]
fn a_reference_the_airframe_cannot_fly_is_refused_by_key() {
    let err = |sets: &[&str]| {
        let mut overrides = vec!["env.name=track3d".to_string()];
        overrides.extend(sets.iter().map(|s| s.to_string()));
        Config::from_toml_str("", "track.toml", &overrides).unwrap_err()
    };
    let e = err(&["track3d.period_s=0"]);
    assert_eq!(e.key, "track3d.period_s");
    assert!(e.expected.contains("> 0"), "{e}");
    let e = err(&["track3d.period_s=2"]);
    assert_eq!(e.key, "track3d.period_s");
    assert!(e.to_string().contains("faster than the airframe"), "{e}");
    // The same curve is fine with more thrust authority.
    Config::from_toml_str(
        "",
        "track.toml",
        &[
            "env.name=track3d".into(),
            "track3d.period_s=3".into(),
            "quad3d.motor_range=0.4".into(),
        ],
    )
    .unwrap();
    let e = err(&["track3d.train_period_s=[3.0, 10.0]"]);
    assert_eq!(e.key, "track3d.period_s");
    let e = err(&["track3d.height=0.1", "track3d.shape=\"lissajous\""]);
    assert_eq!(e.key, "track3d.height");
    let e = err(&["track3d.shape=\"circle\""]);
    assert_eq!(e.key, "track3d.shape");
    let e = err(&["track3d.settle_s=20"]);
    assert_eq!(e.key, "track3d.settle_s");
    // Another world's config does not fly the reference, so does not check it.
    Config::from_toml_str("", "x.toml", &["track3d.period_s=1".into()]).unwrap();
}
