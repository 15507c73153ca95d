//! Physics and rules of `targets2d`: hover, turning direction and rate, the target
//! sequence, the 9 m failure, the reward, the time limit, determinism, the tabular state and the
//! config files.

use flightschool::config::{AlgoName, Config, EnvName, Targets2dConfig, TargetsActions};
use flightschool::worlds::planar::targets2d::{
    discrete_index, discrete_throttles, table_state, Targets2d, HOVER_ACTION, NUM_ACTIONS, OBS_DIM,
};
use flightschool::worlds::{ActionSpace, Outcome, Step, World};
use rand::{Rng, SeedableRng};
use std::path::Path;

fn undamped() -> Targets2dConfig {
    Targets2dConfig {
        linear_damping: 0.0,
        angular_damping: 0.0,
        ..Targets2dConfig::default()
    }
}

fn world(cfg: Targets2dConfig, start: (f32, f32), targets: Vec<(f32, f32)>) -> Targets2d {
    let mut w = Targets2d::new(cfg);
    let mut obs = [0.0; OBS_DIM];
    w.reset_to(start, targets, &mut obs);
    w
}

fn act(w: &mut Targets2d, action: usize) -> Step {
    let mut obs = [0.0; OBS_DIM];
    w.step(&[action as f32], &mut obs)
}

#[test]
fn discrete_actions_cover_the_throttle_grid() {
    assert_eq!(
        Targets2d::new(Targets2dConfig::default()).action_space(),
        ActionSpace::Discrete(25)
    );
    assert_eq!(NUM_ACTIONS, 25);
    assert_eq!(discrete_throttles(HOVER_ACTION), (0.5, 0.5));
    assert_eq!(discrete_throttles(0), (0.0, 0.0));
    assert_eq!(discrete_throttles(24), (1.0, 1.0));
    assert_eq!(discrete_throttles(discrete_index(1, 3)), (0.25, 0.75));
}

#[test]
fn equal_half_thrusts_hover() {
    let mut w = world(undamped(), (5.0, 5.0), vec![(9.0, 9.0)]);
    for _ in 0..100 {
        let s = act(&mut w, HOVER_ACTION);
        assert!(!s.terminated);
    }
    let s = w.state();
    assert!(
        (s.x - 5.0).abs() < 1e-3 && (s.y - 5.0).abs() < 1e-3,
        "drifted to ({}, {}) in 10 s of hover",
        s.x,
        s.y
    );
    assert!(s.vx.abs() < 1e-3 && s.vy.abs() < 1e-3 && s.angle.abs() < 1e-6);
}

#[test]
fn full_thrust_climbs_at_one_g_and_none_falls_at_one_g() {
    let cfg = undamped();
    let dt = cfg.control_dt;
    for (action, want) in [(24usize, 9.81f32), (0, -9.81)] {
        let mut w = world(cfg.clone(), (5.0, 5.0), vec![(5.0, 5.0 + 50.0)]);
        for _ in 0..5 {
            act(&mut w, action);
        }
        let a = w.state().vy / (5.0 * dt);
        assert!((a - want).abs() < 0.02 * want.abs(), "a = {a}, want {want}");
    }
}

#[test]
fn stronger_right_propeller_turns_counter_clockwise_at_the_documented_rate() {
    let cfg = undamped();
    // α = (T_right − T_left) × arm / I = 0.5 × m g × 0.25 / 0.05 = 24.5 rad/s².
    let want = 0.5 * cfg.mass * cfg.gravity * cfg.arm / cfg.inertia;
    for ((left, right), sign) in [((1, 3), 1.0f32), ((3, 1), -1.0)] {
        let mut w = world(cfg.clone(), (5.0, 5.0), vec![(5.0, 9.0)]);
        act(&mut w, discrete_index(left, right));
        let s = w.state();
        let alpha = s.angvel / cfg.control_dt;
        assert!(
            (alpha - sign * want).abs() < 0.02 * want,
            "angular acceleration {alpha}, expected {}",
            sign * want
        );
        assert_eq!(s.angle.signum(), sign, "angle {} after one step", s.angle);
    }
    // Tilted counter-clockwise, the thrust pushes the drone to the left (−x).
    let mut w = world(cfg, (5.0, 5.0), vec![(5.0, 9.0)]);
    w.set_motion(0.0, 0.0, 0.3, 0.0);
    act(&mut w, HOVER_ACTION);
    assert!(w.state().vx < -0.1, "vx = {}", w.state().vx);
}

#[test]
fn per_step_reward_is_ten_minus_distance() {
    let mut w = world(undamped(), (5.0, 5.0), vec![(8.0, 9.0)]);
    let s = act(&mut w, HOVER_ACTION);
    assert!(
        (s.reward - 5.0).abs() < 1e-4,
        "reward {} at d = 5",
        s.reward
    );
    assert!((s.info.terms[0] - 5.0).abs() < 1e-4);
    assert_eq!(s.info.terms[1..3], [0.0, 0.0]);
    assert_eq!(s.info.targets, 0);
}

#[test]
fn reaching_a_target_pays_100_and_spawns_the_next() {
    let targets = vec![(5.0, 6.5), (8.0, 6.5), (2.0, 2.0)];
    let mut w = world(undamped(), (5.0, 5.0), targets.clone());
    let mut obs = [0.0; OBS_DIM];
    let mut reached_at = None;
    for i in 0..20 {
        let s = w.step(&[24.0], &mut obs);
        if s.info.targets == 1 {
            reached_at = Some((i, s));
            break;
        }
        assert!(s.reward < 10.0 && s.reward > 0.0);
    }
    let (_, s) = reached_at.expect("full thrust straight up reaches a target 1.5 m above");
    assert_eq!(s.reward, 100.0);
    assert_eq!(s.info.terms[1], 100.0);
    assert!(!s.terminated && !s.truncated && s.info.outcome.is_none());
    assert_eq!(w.current_target(), targets[1]);
    assert_eq!(w.targets_reached(), 1);
    // The observation now points at the second target and counts 2 of 3 remaining.
    let st = w.state();
    assert!((obs[0] * 5.0 - (8.0 - st.x)).abs() < 1e-4);
    assert!((obs[1] * 5.0 - (6.5 - st.y)).abs() < 1e-4);
    assert!((obs[6] - 2.0 / 3.0).abs() < 1e-6);
}

#[test]
fn reaching_the_last_target_ends_in_success() {
    let mut w = world(undamped(), (5.0, 5.0), vec![(5.0, 5.7)]);
    let mut last = None;
    for _ in 0..10 {
        let s = act(&mut w, 24);
        if s.terminated {
            last = Some(s);
            break;
        }
    }
    let s = last.expect("reaches a target 0.7 m above");
    assert_eq!(s.info.outcome, Some(Outcome::Reached));
    assert!(s.info.success && s.info.targets == 1 && s.reward == 100.0);
}

#[test]
fn going_beyond_nine_metres_ends_with_minus_50() {
    let mut w = world(undamped(), (5.0, 5.0), vec![(5.0, 9.5)]);
    let mut end = None;
    for _ in 0..100 {
        let s = act(&mut w, 0);
        if s.terminated || s.truncated {
            end = Some(s);
            break;
        }
        assert!(
            s.reward > 1.0 - 1e-4,
            "d ≤ 9 pays 10 − d ≥ 1, got {}",
            s.reward
        );
    }
    let s = end.expect("free fall ends the episode");
    assert!(s.terminated && !s.truncated);
    assert_eq!(s.reward, -50.0);
    assert_eq!(s.info.terms[2], -50.0);
    assert_eq!(s.info.outcome, Some(Outcome::OutOfBounds));
    assert!(!s.info.success);
    let st = w.state();
    assert!(((5.0 - st.x).powi(2) + (9.5 - st.y).powi(2)).sqrt() > 9.0);
}

#[test]
fn time_limit_truncates() {
    let cfg = Targets2dConfig {
        max_steps: 7,
        ..undamped()
    };
    let mut w = world(cfg, (5.0, 5.0), vec![(8.0, 8.0)]);
    for i in 1..=7 {
        let s = act(&mut w, HOVER_ACTION);
        assert_eq!(s.truncated, i == 7);
        assert!(!s.terminated);
        if i == 7 {
            assert_eq!(s.info.outcome, Some(Outcome::Timeout));
        }
    }
}

fn rollout(w: &mut Targets2d, seed: u64, actions_seed: u64, continuous: bool) -> Vec<f32> {
    let mut obs = [0.0; OBS_DIM];
    w.reset(seed, &mut obs);
    let mut trace = obs.to_vec();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(actions_seed);
    for _ in 0..300 {
        let action: Vec<f32> = if continuous {
            vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]
        } else {
            vec![rng.random_range(0..NUM_ACTIONS) as f32]
        };
        let s = w.step(&action, &mut obs);
        trace.extend_from_slice(&obs);
        trace.push(s.reward);
        if s.terminated || s.truncated {
            break;
        }
    }
    trace
}

#[test]
fn same_seed_same_episode() {
    for continuous in [false, true] {
        let cfg = Targets2dConfig {
            actions: if continuous {
                TargetsActions::Continuous
            } else {
                TargetsActions::Discrete
            },
            ..Targets2dConfig::default()
        };
        let mut a = Targets2d::new(cfg.clone());
        let mut b = Targets2d::new(cfg);
        // b plays another episode first: the reset must rebuild everything.
        rollout(&mut b, 99, 5, continuous);
        let ta = rollout(&mut a, 42, 7, continuous);
        let tb = rollout(&mut b, 42, 7, continuous);
        assert_eq!(
            ta.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            tb.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        let tc = rollout(&mut a, 43, 7, continuous);
        assert_ne!(ta, tc, "another seed draws another start");
    }
}

#[test]
fn episodes_jitter_start_and_targets_within_the_config() {
    let cfg = Targets2dConfig::default();
    let mut w = Targets2d::new(cfg.clone());
    let mut obs = [0.0; OBS_DIM];
    for seed in 0..50 {
        w.reset(seed, &mut obs);
        let s = w.state();
        assert!((s.x - cfg.start[0]).abs() <= cfg.start_jitter);
        assert!((s.y - cfg.start[1]).abs() <= cfg.start_jitter);
        assert_eq!(w.targets().len(), 4);
        for (t, want) in w.targets().iter().zip(&cfg.targets) {
            assert!((t.0 - want[0]).abs() <= cfg.target_jitter);
            assert!((t.1 - want[1]).abs() <= cfg.target_jitter);
        }
        assert_eq!(obs[6], 1.0);
    }
}

#[test]
fn continuous_actions_map_minus_one_one_to_throttles() {
    let cfg = Targets2dConfig {
        actions: TargetsActions::Continuous,
        ..undamped()
    };
    let mut w = world(cfg, (5.0, 5.0), vec![(9.0, 9.0)]);
    assert_eq!(w.throttles(&[0.0, 0.0]), (0.5, 0.5));
    assert_eq!(w.throttles(&[-1.0, 1.0]), (0.0, 1.0));
    assert_eq!(w.throttles(&[-3.0, 3.0]), (0.0, 1.0));
    let mut obs = [0.0; OBS_DIM];
    for _ in 0..20 {
        w.step(&[0.0, 0.0], &mut obs);
    }
    assert!((w.state().y - 5.0).abs() < 1e-3, "zero action hovers");
}

#[test]
fn table_state_truncates_to_whole_metres_and_clamps() {
    assert_eq!(table_state(2.7, -0.4, 9), (2, 0));
    assert_eq!(table_state(-2.7, 0.99, 9), (-2, 0));
    assert_eq!(table_state(-12.0, 9.9, 9), (-9, 9));
    let w = world(undamped(), (5.0, 5.0), vec![(8.5, 3.2)]);
    assert_eq!(w.table_state(9), (3, -1));
}

#[test]
fn config_files_load() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mc = Config::load(Some(&root.join("targets2d-mc.toml")), &[]).unwrap();
    assert_eq!(
        (mc.env.name, mc.train.algo),
        (EnvName::Targets2d, AlgoName::Mc)
    );
    assert_eq!(
        (mc.mc.gamma, mc.mc.alpha, mc.mc.epsilon_decay, mc.mc.q_init),
        (0.9, 0.05, 0.001, 0.1)
    );
    let ppo = Config::load(Some(&root.join("targets2d-ppo.toml")), &[]).unwrap();
    assert_eq!(ppo.train.algo, AlgoName::Ppo);
    assert_eq!(ppo.targets2d.actions, TargetsActions::Discrete);
    let cont = Config::load(Some(&root.join("targets2d-ppo-continuous.toml")), &[]).unwrap();
    assert_eq!(cont.targets2d.actions, TargetsActions::Continuous);
    // Bad input: one line naming the key.
    let e = Config::from_toml_str("[targets2d]\nreach_radius = -1\n", "x.toml", &[]).unwrap_err();
    assert_eq!(e.key, "targets2d.reach_radius");
    let e = Config::from_toml_str("[mc]\nalpah = 0.1\n", "x.toml", &[]).unwrap_err();
    assert!(e.to_string().contains("unknown field") && !e.to_string().contains('\n'));
    let e =
        Config::from_toml_str("[targets2d]\ntargets = [[11.0, 2.0]]\n", "x.toml", &[]).unwrap_err();
    assert_eq!(e.key, "targets2d.targets");
}
