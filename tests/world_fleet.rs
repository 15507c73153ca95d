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
        ("track3d", of("[env]\nname = \"track3d\"\n")),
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

/// What `steps` steps of `world` from `reset(seed)` produce, bit for bit, flying the actions of
/// a generator seeded with `seed` (the episode ends where the world ends it).
fn episode(world: &mut dyn flightschool::worlds::World, seed: u64, steps: usize) -> Vec<u32> {
    let mut obs = vec![0.0; world.obs_dim()];
    world.reset(seed, &mut obs);
    let mut act = random_actor(world.action_space().clone(), obs.len(), seed);
    let mut actions = Vec::new();
    let mut trace: Vec<u32> = obs.iter().map(|v| v.to_bits()).collect();
    for _ in 0..steps {
        act(&obs, &mut actions).unwrap();
        let s = world.step(&actions, &mut obs);
        trace.extend(obs.iter().map(|v| v.to_bits()));
        trace.extend([s.reward.to_bits(), s.terminated as u32, s.truncated as u32]);
        if s.terminated || s.truncated {
            break;
        }
    }
    trace
}

#[test]
fn an_episode_flies_the_same_whatever_its_world_flew_before() {
    let of = |text: &str| Config::from_toml_str(text, "fleet.toml", &[]).unwrap();
    let mut all = configs();
    // The delivery draws its obstacles per episode, so each world holds its own scene.
    all.push(("delivery3d", of("[env]\nname = \"delivery3d\"\n")));
    all.push((
        "delivery3d open",
        of("[env]\nname = \"delivery3d\"\n[delivery3d]\nobstacle_count = [0, 0]\n"),
    ));
    for (name, config) in all {
        let mut fresh = make_world(&config);
        let expected = episode(fresh.as_mut(), 21, 300);
        let mut used = make_world(&config);
        for before in [3, 8, 13] {
            episode(used.as_mut(), before, 300);
        }
        assert!(
            episode(used.as_mut(), 21, 300) == expected,
            "{name}: an episode depends on the episodes its world flew before"
        );
    }
}
