//! A bounded learning check (release build: about a minute on two threads, so it runs with the
//! longer checks, `cargo test --release -- --ignored`): PPO on `delivery3d` with the shipped
//! open-sky config, cut to 2M env steps of shorter deliveries (the destination pad 1.5–2 m away
//! instead of 2–5 m), must take off, fly to the pad and land on it in most held-out episodes.
//! Neither a random nor the untrained policy ever delivers. Measured on this reduced task
//! (2026-12-24, 20 held-out episodes each): seeds 1–4 deliver 100%; before the take-off
//! waypoint had its own radius, seeds 1–3 hovered short of a waypoint at 2M steps.

mod common;

#[test]
#[ignore = "longer learning check (about a minute): cargo test --release -- --ignored"]
fn ppo_learns_a_short_delivery() {
    let mut config = common::shipped_config("delivery3d-open-ppo.toml", 2_000_000, 20);
    config.delivery3d.pad_distance = [1.5, 2.0];
    let common::Compared {
        random,
        untrained: before,
        trained: after,
    } = common::train_and_compare(&config, "delivery3d", 20);
    let delivered = |r: &flightschool::eval::EvalReport| r.success_rate;
    println!(
        "delivered: random {:.0}%, untrained {:.0}%, trained {:.0}% ({:?})",
        100.0 * delivered(&random),
        100.0 * delivered(&before),
        100.0 * delivered(&after),
        after.outcomes
    );
    assert_eq!(delivered(&random), 0.0, "{random:?}");
    assert_eq!(delivered(&before), 0.0, "{before:?}");
    assert!(delivered(&after) >= 0.8, "{after:?}");
}
