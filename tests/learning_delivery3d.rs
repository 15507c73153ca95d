//! A short, bounded learning check (release build: about 20 s): PPO on `delivery3d` with the
//! shipped config, cut to its landing phase with nothing in the way — every training episode
//! starts at rest 0.2–1.0 m above the destination pad — must land on the pad (a touchdown near
//! its centre, slow and upright, then 0.5 s on it) from held-out starts. Neither a random policy
//! nor the untrained one ever delivers: they drift, tilt and hit the pad too hard.

mod common;

use flightschool::config::Config;
use flightschool::eval::{eval_episode_seed, policy_actor, random_actor, ActFn, EvalOptions};
use flightschool::train::build;
use flightschool::worlds::quad3d::Quad3d;
use flightschool::worlds::{Outcome, World};

/// Training steps of the reduced run.
const STEPS: u64 = 800_000;
/// Held-out landings flown after it.
const EPISODES: u64 = 40;

/// The share of `EPISODES` held-out landing-phase episodes of `config` that `act` delivers.
fn delivered_share(config: &Config, act: &mut ActFn<'_>) -> f64 {
    let mut world = Quad3d::from_config(config).unwrap();
    let mut obs = vec![0.0; World::obs_dim(&world)];
    let mut actions = Vec::new();
    let mut delivered = 0;
    for k in 0..EPISODES {
        world.reset(eval_episode_seed(config.train.seed.wrapping_add(1), k), &mut obs);
        loop {
            act(&obs, &mut actions).unwrap();
            let s = world.step(&actions, &mut obs);
            if s.terminated || s.truncated {
                delivered += (s.info.outcome == Some(Outcome::Delivered)) as u32;
                break;
            }
        }
    }
    delivered as f64 / EPISODES as f64
}

#[test]
fn ppo_learns_to_land_on_the_pad() {
    let mut config = common::shipped_config("delivery3d-open-ppo.toml", STEPS, 10);
    config.delivery3d.obstacle_count = [0, 0];
    config.delivery3d.air_start_fraction = 1.0;
    config.delivery3d.air_start_weights = [0.0, 0.0, 1.0];
    config.delivery3d.landing_start_height = [0.2, 1.0];
    let opts = EvalOptions::default();
    let world = Quad3d::from_config(&config).unwrap();
    let mut random = random_actor(World::action_space(&world), World::obs_dim(&world), 7);
    let random_share = delivered_share(&config, &mut random);
    let (mut untrained, _, _) = build(&config).unwrap();
    let untrained_share = delivered_share(&config, &mut policy_actor(&mut untrained, &opts));

    let (report, mut trained) = common::train_and_load(&config, "delivery3d");
    let trained_share = delivered_share(&config, &mut policy_actor(&mut trained, &opts));
    println!(
        "delivered from the landing phase: random {:.0}%, untrained {:.0}%, trained {:.0}% ({} env steps, {:.1} s)",
        100.0 * random_share,
        100.0 * untrained_share,
        100.0 * trained_share,
        report.env_steps,
        report.wall_s
    );
    assert_eq!(random_share, 0.0);
    assert!(untrained_share <= 0.1, "{untrained_share}");
    assert!(trained_share >= 0.7, "{trained_share}");
}
