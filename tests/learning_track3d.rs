//! A short, bounded learning check (release build: about 10 s): PPO on `track3d` with the
//! shipped config, cut to 600k env steps of slow figure-eights (10–16 s periods), must follow the
//! 15 s figure-eight to the end on held-out episodes, several times closer than the untrained
//! policy, which a random policy cannot do at all (it tumbles out of the sky).

mod common;

#[test]
fn ppo_learns_to_follow_the_slow_figure_eight() {
    let mut config = common::shipped_config("track3d-ppo.toml", 600_000, 20);
    config.track3d.train_shapes = vec![flightschool::config::TrajectoryShape::FigureEight];
    config.track3d.train_period_s = [10.0, 16.0];
    config.track3d.period_s = 15.0;
    let common::Compared {
        random,
        untrained: before,
        trained: after,
    } = common::train_and_compare(&config, "track3d", 20);
    let rmse = |r: &flightschool::eval::EvalReport| r.position_rmse_m.unwrap_or(f64::INFINITY);
    println!(
        "random: success {:.0}%, crashed {:.0}%; untrained RMSE {:.3} m; trained RMSE {:.3} m, success {:.0}%",
        100.0 * random.success_rate,
        100.0 * random.crash_rate,
        rmse(&before),
        rmse(&after),
        100.0 * after.success_rate
    );
    assert!(random.success_rate == 0.0 && random.crash_rate > 0.5);
    assert!(after.success_rate >= 0.8, "{after:?}");
    assert!(rmse(&after) < 0.15, "{after:?}");
    assert!(
        rmse(&after) < 0.25 * rmse(&before),
        "{after:?} vs {before:?}"
    );
}
