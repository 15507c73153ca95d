//! The delivery world `delivery3d`: layouts drawn per episode (and flown: the range readings see
//! them), the landing rule (delivered, crashed, landed off the pad), the touchdown report, the
//! PID baseline delivering when nothing is in the way, and the config errors of a layout.

use flightschool::config::Config;
use flightschool::control::{Pid, PidGains};
use flightschool::eval::{run_episodes_with, summarise, EvalOptions};
use flightschool::worlds::quad3d::{delivery3d, Quad3d};
use flightschool::worlds::{Outcome, ReplayView, Step, World};
use rapier3d::prelude::Vector;

fn config(sets: &[&str]) -> Config {
    let mut overrides = vec!["env.name=delivery3d".to_string()];
    overrides.extend(sets.iter().map(|s| s.to_string()));
    Config::from_toml_str("", "delivery.toml", &overrides).unwrap()
}

/// The weighted reward term `name` of step `s`.
fn term(s: &Step, name: &str) -> f32 {
    let k = flightschool::worlds::quad3d::REWARD_TERMS
        .iter()
        .position(|t| *t == name)
        .unwrap();
    s.info.terms[k]
}

/// Flies `w` with the constant action `a` until the episode ends (at most `steps` steps).
fn fly(w: &mut Quad3d, a: [f32; 4], steps: usize) -> Option<Step> {
    let mut obs = vec![0.0; World::obs_dim(w)];
    (0..steps)
        .map(|_| w.step(&a, &mut obs))
        .find(|s| s.terminated || s.truncated)
}

/// Flies `w` straight down at about `speed` m/s (a proportional loop on the vertical speed,
/// level) until the episode ends.
fn descend(w: &mut Quad3d, speed: f32) -> Option<Step> {
    let mut obs = vec![0.0; World::obs_dim(w)];
    for _ in 0..600 {
        let vz = w.sim().state().velocity.z;
        let a = (3.0 * (-speed - vz)).clamp(-1.0, 1.0);
        let s = w.step(&[a; 4], &mut obs);
        if s.terminated || s.truncated {
            return Some(s);
        }
    }
    None
}

#[test]
fn every_episode_draws_its_own_layout_and_the_scene_holds_it() {
    let c = config(&[]);
    let mut w = delivery3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    assert_eq!(w.observation_names().len(), obs.len());
    let mut pads = Vec::new();
    for seed in 0..5 {
        w.reset(seed, &mut obs);
        let l = w.layout().unwrap().clone();
        pads.push(l.pad);
        assert!((2.0..=5.0).contains(&l.pad.length()));
        assert!(!l.obstacles.is_empty());
        // The scene is this layout: the distance to its obstacles is the layout's.
        let o = l.obstacles[0].centre();
        let p = Vector::new(o[0], o[1], o[2]) + Vector::new(0.0, 0.0, 5.0);
        let expected = flightschool::worlds::quad3d::layout::nearest(&l.obstacles, p);
        assert!((w.sim().distance_to_obstacles(p) - expected).abs() < 1e-3);
        // The first goal is above the start pad, the last on the destination pad.
        assert!((w.goal() - Vector::new(0.0, 0.0, 1.0)).length() < 1e-6);
        let g = w.episode_geometry();
        assert_eq!(g["pads"].as_array().unwrap().len(), 2);
        assert_eq!(g["obstacles"].as_array().unwrap().len(), l.obstacles.len());
    }
    pads.dedup();
    assert_eq!(pads.len(), 5);
    w.reset(3, &mut obs);
    let again = w.layout().unwrap().pad;
    assert_eq!(again, pads[3]);
}

/// A world with nothing in the way, its drone put at rest `dz` above the pad plus `dxy`.
fn above_the_pad(dxy: Vector, dz: f32) -> Quad3d {
    above_the_pad_with(dxy, dz, &[])
}

/// [`above_the_pad`] with more config overrides.
fn above_the_pad_with(dxy: Vector, dz: f32, sets: &[&str]) -> Quad3d {
    let mut all = vec!["delivery3d.obstacle_count=[0, 0]"];
    all.extend_from_slice(sets);
    let c = config(&all);
    let mut w = delivery3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(11, &mut obs);
    let pad = w.layout().unwrap().pad;
    w.reset_to(
        pad + dxy + Vector::new(0.0, 0.0, w.rest_height() + dz),
        &mut obs,
    );
    w
}

#[test]
fn a_gentle_touchdown_on_the_pad_delivers_and_others_do_not() {
    // From 0.8 m (the delivery is under way past half the cruise height), down at 0.15 m/s.
    let mut w = above_the_pad(Vector::ZERO, 0.8);
    let end = descend(&mut w, 0.15).unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::Delivered), "{end:?}");
    assert!(end.info.success && end.terminated);
    let t = end.info.touchdown.unwrap();
    assert!(t.vertical_speed > 0.05 && t.vertical_speed <= 0.3, "{t:?}");
    assert!(t.distance < 0.02, "{t:?}");
    // The delivery pays the rest of the episode.
    assert!(end.reward > 100.0, "{}", end.reward);

    let mut w = above_the_pad(Vector::new(0.4, 0.0, 0.0), 0.8);
    let end = descend(&mut w, 0.15).unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::LandedOffPad), "{end:?}");
    assert!(!end.info.success);

    // Down at 0.6 m/s onto the pad: too fast.
    let mut w = above_the_pad(Vector::ZERO, 0.8);
    let end = descend(&mut w, 0.6).unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::Crashed), "{end:?}");
    assert!(end.info.touchdown.unwrap().vertical_speed > 0.3);
}

#[test]
fn the_rest_of_the_episode_is_paid_discounted_by_rest_discount() {
    // The same delivery, the lump undiscounted and at 0.99: the stage term differs by the
    // full rate times (remaining − Σ 0.99^k over the remaining steps).
    let lump = |sets: &[&str]| {
        let mut w = above_the_pad_with(Vector::ZERO, 0.8, sets);
        let end = descend(&mut w, 0.15).unwrap();
        assert_eq!(end.info.outcome, Some(Outcome::Delivered), "{end:?}");
        term(&end, "stage")
    };
    let full = lump(&[]);
    let discounted = lump(&["delivery3d.rest_discount=0.99"]);
    // 25 s at 30 Hz less a landing of about 6 s leaves some 560 steps; discounted at 0.99 they
    // weigh under 100 steps, so the lump shrinks to under a quarter of itself.
    assert!(discounted > 100.0, "{discounted}");
    assert!(discounted < 0.25 * full, "{discounted} against {full}");
    let err = Config::from_toml_str(
        "",
        "delivery.toml",
        &[
            "env.name=delivery3d".into(),
            "delivery3d.rest_discount=1.5".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("delivery3d.rest_discount"), "{err}");
}

#[test]
fn resting_on_the_start_pad_is_no_touchdown() {
    let c = config(&[]);
    let mut w = delivery3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(2, &mut obs);
    // Too little thrust to lift off: the episode runs to its time limit.
    let end = fly(&mut w, [-0.5; 4], 2000).unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::Timeout));
    assert!(end.info.touchdown.is_none());
}

#[test]
fn a_delivery_that_does_not_take_off_in_time_ends_as_a_timeout() {
    let c = config(&["delivery3d.takeoff_within_s=1.5"]);
    let mut w = delivery3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(2, &mut obs);
    // Resting on the start pad: ended (terminated, not truncated) 1.5 s = 45 steps in.
    let mut steps = 0;
    let end = (0..2000)
        .map(|_| {
            steps += 1;
            w.step(&[-0.5; 4], &mut obs)
        })
        .find(|s| s.terminated || s.truncated)
        .unwrap();
    assert_eq!((steps, end.terminated), (45, true));
    assert_eq!(end.info.outcome, Some(Outcome::Timeout));
    // A climb that leaves half the cruise height behind in time is not ended by it.
    w.reset(2, &mut obs);
    let climbed = (0..44).map(|_| w.step(&[1.0; 4], &mut obs)).last().unwrap();
    assert!(
        w.sim().state().position.z > 0.5,
        "{}",
        w.sim().state().position.z
    );
    assert!(!climbed.terminated);
    let later = w.step(&[0.0; 4], &mut obs);
    assert!(!later.terminated && !later.truncated);
}

#[test]
fn the_training_margin_ends_a_close_pass_as_a_collision_and_evaluation_ignores_it() {
    // A ball of 0.2 m at (0, 1.5, 1); the drone put at rest 0.1 m from its surface, clear of
    // touching it (the body's half-diagonal is 0.066 m).
    let toml = "[delivery3d]\nobstacle_count = [0, 0]\n\
        obstacles = [{ shape = \"sphere\", centre = [0.0, 1.5, 1.0], radius = 0.2 }]\n";
    let close_pass = |sets: &[&str], for_evaluation: bool| {
        let mut overrides = vec!["env.name=delivery3d".to_string()];
        overrides.extend(sets.iter().map(|s| s.to_string()));
        let mut c = Config::from_toml_str(toml, "delivery.toml", &overrides).unwrap();
        if for_evaluation {
            c = c.for_evaluation();
        }
        let mut w = delivery3d(&c);
        let mut obs = vec![0.0; World::obs_dim(&w)];
        w.reset(4, &mut obs);
        w.reset_to(Vector::new(0.0, 1.2, 1.0), &mut obs);
        w.step(&[0.0; 4], &mut obs)
    };
    let margin = ["delivery3d.train_margin=0.1"];
    let ended = close_pass(&margin, false);
    assert!(ended.terminated);
    assert_eq!(ended.info.outcome, Some(Outcome::Collided));
    // Without the margin, or in an evaluation of the same config, the pass goes on.
    for flown in [close_pass(&[], false), close_pass(&margin, true)] {
        assert!(
            !flown.terminated && !flown.truncated,
            "{:?}",
            flown.info.outcome
        );
    }
    // A margin past 1 m is refused by its key.
    let overrides = [
        "env.name=delivery3d".to_string(),
        "delivery3d.train_margin=1.5".to_string(),
    ];
    let err = Config::from_toml_str("", "delivery.toml", &overrides).unwrap_err();
    assert!(err.to_string().contains("delivery3d.train_margin"), "{err}");
}

#[test]
fn the_pid_delivers_when_nothing_is_in_the_way() {
    let c = config(&["delivery3d.obstacle_count=[0, 0]"]);
    let opts = EvalOptions {
        episodes: 10,
        ..EvalOptions::default()
    };
    let pid = Pid::new(&c, PidGains::default()).unwrap();
    let results = run_episodes_with(&c, &opts, &mut pid.into_actor()).unwrap();
    let report = summarise(&results, &opts);
    assert!(report.success_rate >= 0.8, "{report:?}");
    assert!(report.median_delivered_touchdown_speed_mps.unwrap() <= 0.3);
    assert!(report.median_delivered_touchdown_distance_m.unwrap() <= 0.1);
}

#[test]
fn bad_layouts_are_refused_by_key() {
    let err = |sets: &[&str]| {
        let mut overrides = vec!["env.name=delivery3d".to_string()];
        overrides.extend(sets.iter().map(|s| s.to_string()));
        flightschool::memory::config_from_toml_str("", "delivery.toml", &overrides).unwrap_err()
    };
    let e = err(&["delivery3d.path_clearance=4"]);
    assert_eq!(e.key, "delivery3d.obstacle_count");
    assert!(e.to_string().contains("no layout with a clear path"), "{e}");
    let text = "[env]\nname = \"delivery3d\"\n[[delivery3d.obstacles]]\nshape = \"sphere\"\n\
                centre = [0.1, 0.0, 0.5]\nradius = 0.2\n";
    let e = flightschool::memory::config_from_toml_str(text, "delivery.toml", &[]).unwrap_err();
    assert_eq!(e.key, "delivery3d.obstacles");
    assert!(e.to_string().contains("start pad"), "{e}");
    let e = err(&["delivery3d.pad_distance=[0.0, 3.0]"]);
    assert_eq!(e.key, "delivery3d.pad_distance");
    let e = err(&["delivery3d.obstacle_count=[5, 2]"]);
    assert_eq!(e.key, "delivery3d.obstacle_count");
    let e = err(&["delivery3d.air_start_weights=[0.0, 0.0, 0.0]"]);
    assert_eq!(e.key, "delivery3d.air_start_weights");
    let e = err(&["delivery3d.landing_start_height=[0.5, 0.2]"]);
    assert_eq!(e.key, "delivery3d.landing_start_height");
    let e = err(&["delivery3d.landing_speed=0"]);
    assert_eq!(e.key, "delivery3d.landing_speed");
    let e = err(&["delivery3d.switch_floor=1.5"]);
    assert_eq!(e.key, "delivery3d.switch_floor");
    assert!(e.to_string().contains("cruise_height"), "{e}");
}

/// A world whose every episode starts in the landing phase, `h` above resting on the pad.
fn landing_starts(h: f32) -> Quad3d {
    let c = config(&[
        "delivery3d.obstacle_count=[0, 0]",
        "delivery3d.air_start_fraction=1.0",
        "delivery3d.air_start_weights=[0.0, 0.0, 1.0]",
        &format!("delivery3d.landing_start_height=[{h}, {h}]"),
    ]);
    delivery3d(&c)
}

#[test]
fn landing_starts_begin_above_the_pad_with_the_touchdown_as_goal() {
    let mut obs = Vec::new();
    for h in [0.0, 0.6] {
        let mut w = landing_starts(h);
        obs.resize(World::obs_dim(&w), 0.0);
        for seed in 0..5 {
            w.reset(seed, &mut obs);
            let pad = w.layout().unwrap().pad;
            let p = w.sim().state().position;
            assert!((p.z - w.rest_height() - h).abs() < 1e-4, "{p:?}");
            let off = (p.x - pad.x).hypot(p.y - pad.y);
            // At rest on the pad: within the touchdown radius; in the air within 0.2 m a side.
            assert!(off <= if h == 0.0 { 0.05 } else { 0.29 }, "{off}");
            assert_eq!(w.goal(), *w.episode_goals().last().unwrap());
        }
    }
    // Without air starts the curriculum's weights change nothing: evaluation starts on the pad.
    let c = config(&["delivery3d.air_start_weights=[0.0, 0.0, 1.0]"]);
    let mut w = delivery3d(&c);
    w.reset(1, &mut obs);
    assert!(w.sim().state().position.length() < 0.1);
}

#[test]
fn the_landing_term_pays_a_slow_centred_descent_and_resting_on_the_pad() {
    // Before the goal is the touchdown the term pays nothing.
    let mut w = above_the_pad(Vector::ZERO, 0.6);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    let hover = w.step(&[0.0; 4], &mut obs);
    assert_eq!(term(&hover, "landing"), 0.0, "not yet the landing's goal");
    let mut w = landing_starts(0.6);
    w.reset(3, &mut obs);
    let pad = w.layout().unwrap().pad;
    w.reset_to(pad + Vector::new(0.0, 0.0, w.rest_height() + 0.6), &mut obs);
    // reset_to keeps the episode's goal: still the touchdown. Waiting above the pad pays
    // (almost) nothing.
    let weight = 3.0;
    let hover = w.step(&[0.0; 4], &mut obs);
    assert!(
        term(&hover, "landing") < 0.1 * weight,
        "{}",
        term(&hover, "landing")
    );
    // Descending at about landing_speed pays close to the full weight.
    let mut best: f32 = 0.0;
    for _ in 0..200 {
        let vz = w.sim().state().velocity.z;
        let a = (3.0 * (-0.15 - vz)).clamp(-1.0, 1.0);
        let s = w.step(&[a; 4], &mut obs);
        if s.terminated {
            assert_eq!(s.info.outcome, Some(Outcome::Delivered), "{s:?}");
            break;
        }
        best = best.max(term(&s, "landing"));
    }
    assert!(best > 0.95 * weight, "{best}");
}

#[test]
fn a_drone_resting_on_the_pad_with_thrust_near_its_weight_is_delivered() {
    // Its contact comes and goes with the thrust near its weight; it has not left the pad.
    let mut w = landing_starts(0.0);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(4, &mut obs);
    let end = fly(&mut w, [0.0; 4], 100).unwrap();
    assert_eq!(end.info.outcome, Some(Outcome::Delivered), "{end:?}");
    // Climbing away instead is not.
    w.reset(4, &mut obs);
    let s = fly(&mut w, [0.6; 4], 40);
    assert!(s.is_none(), "{s:?}");
}

#[test]
fn the_progress_term_pays_the_closing_speed_up_to_its_cap() {
    let progress = |s: &Step| term(s, "progress");
    // Off by default.
    let mut w = delivery3d(&config(&[]));
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(1, &mut obs);
    assert_eq!(progress(&w.step(&[1.0; 4], &mut obs)), 0.0);
    // Climbing at full thrust towards the first goal, 1 m above the start pad: the term is the
    // climb rate (the goal is straight up), until the cap.
    let c = config(&[
        "quad3d.reward.progress=2.0",
        "quad3d.reward.progress_speed=0.5",
    ]);
    let mut w = delivery3d(&c);
    w.reset(1, &mut obs);
    let mut seen = Vec::new();
    for _ in 0..20 {
        let s = w.step(&[1.0; 4], &mut obs);
        let vz = w.sim().state().velocity.z;
        seen.push((progress(&s), vz));
    }
    let (early, vz) = seen[3];
    assert!(
        early > 0.0 && (early - 2.0 * vz.min(0.5)).abs() < 0.1,
        "{seen:?}"
    );
    let (late, vz) = *seen.last().unwrap();
    assert!(vz > 0.5 && (late - 1.0).abs() < 1e-4, "{seen:?}");
}

#[test]
fn the_route_frame_turns_the_observation_and_the_rays_with_the_episodes_bearing() {
    let world = config(&[]);
    let route = config(&["delivery3d.route_frame=true"]);
    let (mut w, mut r) = (delivery3d(&world), delivery3d(&route));
    assert_eq!(World::obs_dim(&w), World::obs_dim(&r));
    assert_eq!(w.observation_names(), r.observation_names());
    let names = r.observation_names();
    let at = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (mut ow, mut or) = (vec![0.0; World::obs_dim(&w)], vec![0.0; World::obs_dim(&r)]);
    let mut hits = 0;
    for seed in 0..10 {
        w.reset(seed, &mut ow);
        r.reset(seed, &mut or);
        // The same episode: the same layout, the same state.
        let pad = r.layout().unwrap().pad;
        assert_eq!(w.layout().unwrap().pad, pad);
        let bearing = pad.y.atan2(pad.x);
        // Resting level on the pad, the body's x axis seen from the route's frame points at
        // minus the bearing; in the world's frame at 0.
        let (c, s) = (bearing.cos(), bearing.sin());
        assert!((or[at("rotation_0")] - c).abs() < 1e-5, "seed {seed}");
        assert!((or[at("rotation_3")] + s).abs() < 1e-5, "seed {seed}");
        assert!((ow[at("rotation_0")] - 1.0).abs() < 1e-5);
        // The first horizontal ray looks along the route.
        let range = route.quad3d.ray_range;
        let p = r.sim().state().position;
        let dir = Vector::new(c, s, 0.0);
        let expected = r.sim().cast_ray(p, dir, range) / range;
        assert!((or[at("range_0")] - expected).abs() < 1e-6, "seed {seed}");
        hits += (expected < 1.0) as usize;
    }
    // The obstacles stand along the route, so that ray sees some of them.
    assert!(hits > 0);
}

#[test]
fn the_overspeed_penalty_starts_at_the_speed_limit_and_the_altitude_term_at_its_scale() {
    let c = config(&[
        "quad3d.reward.overspeed=2.0",
        "quad3d.reward.speed_limit=0.5",
        "quad3d.reward.altitude=1.0",
        "quad3d.reward.altitude_scale=0.25",
    ]);
    let mut w = delivery3d(&c);
    let mut obs = vec![0.0; World::obs_dim(&w)];
    w.reset(1, &mut obs);
    let mut slow_seen = false;
    let mut fast_seen = false;
    for _ in 0..30 {
        let s = w.step(&[1.0; 4], &mut obs);
        let state = w.sim().state();
        let speed = state.velocity.length();
        let expected = -2.0 * (speed - 0.5).max(0.0).powi(2);
        assert!((term(&s, "overspeed") - expected).abs() < 1e-4, "{speed}");
        slow_seen |= speed < 0.5;
        fast_seen |= speed > 1.0;
        // The first goal is 1 m above the start pad.
        let dz = (1.0 - state.position.z) / 0.25;
        assert!((term(&s, "altitude") - (-dz * dz).exp()).abs() < 1e-4);
    }
    assert!(slow_seen && fast_seen);
    // Off by default.
    let mut w = delivery3d(&config(&[]));
    w.reset(1, &mut obs);
    for _ in 0..30 {
        assert_eq!(term(&w.step(&[1.0; 4], &mut obs), "overspeed"), 0.0);
    }
}

#[test]
fn the_goal_lookahead_caps_the_observed_goal_error_and_not_the_reward() {
    let far = config(&[]);
    let near = config(&["delivery3d.goal_lookahead=0.5"]);
    let (mut w, mut l) = (delivery3d(&far), delivery3d(&near));
    let names = w.observation_names();
    let at = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (mut ow, mut ol) = (vec![0.0; World::obs_dim(&w)], vec![0.0; World::obs_dim(&l)]);
    w.reset(2, &mut ow);
    l.reset(2, &mut ol);
    let error = |o: &[f32]| {
        Vector::new(
            o[at("goal_error_x")],
            o[at("goal_error_y")],
            o[at("goal_error_z")],
        )
    };
    // Resting on the start pad, the first goal is about 1 m up: capped at 0.5 m, same direction.
    let (e, c) = (error(&ow), error(&ol));
    assert!(e.length() > 0.9, "{e:?}");
    assert!((c.length() - 0.5).abs() < 1e-5, "{c:?}");
    assert!((c.normalize() - e.normalize()).length() < 1e-5);
    // The same step earns the same reward: the reward measures the true goal.
    let (sw, sl) = (w.step(&[0.3; 4], &mut ow), l.step(&[0.3; 4], &mut ol));
    assert_eq!(sw.reward, sl.reward);
    assert_ne!(w.observation_frame(), l.observation_frame());
}

#[test]
fn the_descent_starts_over_the_pad_and_not_below_the_switch_floor() {
    // The take-off waypoint counts as reached anywhere (a 10 m radius), so a drone put over the
    // destination pad is on its way there: within the switch radius its goal becomes the
    // touchdown, unless it is below the switch floor.
    for (floor, dz, descends) in [(0.0, 0.3, true), (0.8, 0.3, false), (0.8, 0.85, true)] {
        let w = above_the_pad_with(
            Vector::new(0.05, 0.0, 0.0),
            dz,
            &[
                "delivery3d.takeoff_radius=10",
                &format!("delivery3d.switch_floor={floor}"),
            ],
        );
        let goals = w.episode_goals();
        let expected = if descends { goals[2] } else { goals[1] };
        assert_eq!(w.goal(), expected, "floor {floor}, {dz} m up");
    }
    // Out of the switch radius nothing switches, at any height.
    let w = above_the_pad_with(
        Vector::new(0.3, 0.0, 0.0),
        0.9,
        &[
            "delivery3d.takeoff_radius=10",
            "delivery3d.switch_floor=0.8",
        ],
    );
    assert_eq!(w.goal(), w.episode_goals()[1]);
}
