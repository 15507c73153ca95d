//! A short, bounded learning check (release build: about 40 s): PPO on `waypoints3d` with the
//! quadrotor and the shipped config, cut to 400k env steps, must pick up targets on held-out
//! episodes where a uniformly random policy crashes within about a second and picks up none.

mod common;

use flightschool::eval::{run_random_episodes, summarise, EvalOptions};

#[test]
fn ppo_learns_to_pick_up_targets_with_the_quadrotor() {
    let config = common::shipped_config("waypoints3d-quad-ppo.toml", 400_000, 32);
    let opts = EvalOptions {
        episodes: 32,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: 16,
        lanes: None,
        progress: None,
    };
    let random = summarise(&run_random_episodes(&config, &opts).unwrap(), &opts);
    let report = common::train_in_temp(&config, "waypoints3d");
    let after = &report.final_eval;
    println!(
        "random: {:.2} targets, return {:.1}, length {:.0}; trained: {:.2} targets, return {:.1}, \
         length {:.0}, {:.0}% with ≥ 5",
        random.mean_targets,
        random.mean_return,
        random.mean_length,
        after.mean_targets,
        after.mean_return,
        after.mean_length,
        100.0 * after.success_rate
    );
    assert_eq!(random.mean_targets, 0.0, "random policy picked up targets");
    assert!(
        after.mean_targets >= 2.0,
        "trained policy picks up {:.2} targets per episode",
        after.mean_targets
    );
    assert!(
        after.mean_length > 5.0 * random.mean_length,
        "trained flies {:.0} steps, random {:.0}",
        after.mean_length,
        random.mean_length
    );
}
