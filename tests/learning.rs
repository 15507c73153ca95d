//! Learning tests: small seeded runs of bounded length must land the drone on held-out
//! episodes (deterministic actions) far more often than a uniformly random policy does.
//! Random policy: 0.6% landed on these episodes, mean return −123 ± 27.
//!
//! Budgets sit past the steep part of each learning curve, where the outcome no longer hinges
//! on float rounding (runs that differ only in rounding track each other for ~20 updates and then
//! part ways). PPO landed 0–52% over seeds 1–3 after 400k steps but 30–98% after 800k (its
//! learning rate decays to 0 over the run); REINFORCE's landing rate is noisy at any small
//! budget (1.5–15.5% after 200k for two runs that differ in rounding only; 0–7% over seeds 1–3
//! after 300k), so its test asserts the held-out return, which every one of those beat random's
//! by 99 or more. A2C 31.5% after 700k.

mod common;

use flightschool::config::Config;
use flightschool::eval::{run_random_episodes, EpisodeResult, EvalOptions};

/// `config` on one thread: the tests here train side by side on the test runner's threads, and
/// a run is the same bit for bit on any number of threads (two runs of two spinning lanes each
/// on two cores would slow each other down).
fn one_thread(mut config: Config) -> Config {
    config.train.threads = 1;
    config
}

/// A uniformly random policy's episodes on the held-out seeds `train` evaluates on.
fn random_episodes(config: &Config) -> Vec<EpisodeResult> {
    let opts = EvalOptions {
        episodes: 1000,
        seed: config.train.seed.wrapping_add(1),
        stochastic: true,
        num_envs: 16,
        lanes: None,
        progress: None,
    };
    run_random_episodes(config, &opts).unwrap()
}

/// Held-out landing rate of a uniformly random policy on the episodes `train` evaluates on.
fn random_rate(config: &Config) -> f64 {
    let results = random_episodes(config);
    results.iter().filter(|r| r.success).count() as f64 / results.len() as f64
}

/// Trains `file` (under `configs/`) for `steps` env steps and returns (trained, random) rates.
fn trained_and_random(file: &str, steps: u64) -> (f64, f64) {
    let config = one_thread(common::shipped_config(file, steps, 200));
    let report = common::train_in_temp(&config, &format!("learn-{file}"));
    let random = random_rate(&config);
    let trained = report.final_eval.success_rate;
    eprintln!("{file}: {steps} env steps → held-out landing {trained:.3}, random {random:.3}");
    (trained, random)
}

/// Mean held-out return of a uniformly random policy on the config's evaluation episodes.
fn random_return(config: &Config) -> f64 {
    let results = random_episodes(config);
    results.iter().map(|r| r.ret as f64).sum::<f64>() / results.len() as f64
}

#[test]
fn reinforce_learns_far_past_random() {
    let config = one_thread(common::shipped_config(
        "landing2d-reinforce.toml",
        200_000,
        200,
    ));
    let report = common::train_in_temp(&config, "learn-reinforce");
    let (trained, random) = (report.final_eval.mean_return, random_return(&config));
    let landed = report.final_eval.success_rate;
    eprintln!(
        "REINFORCE 200k: held-out return {trained:.1} (landed {landed:.3}), random {random:.1}"
    );
    assert!(
        trained >= random + 60.0,
        "REINFORCE held-out return {trained}, random {random}"
    );
}

/// Trains the default config for `steps` env steps on the fused path or the plain candle
/// composition.
fn fused_or_plain(fused: bool, steps: u64) -> flightschool::train::TrainReport {
    let mut config = one_thread(common::shipped_config("landing2d-ppo.toml", steps, 200));
    config.train.fused = fused;
    common::train_in_temp(&config, &format!("learn-fused-{fused}-{steps}"))
}

/// The first five updates of the fused and plain runs agree to float rounding: identical
/// weights and data, sums in another order.
fn assert_first_updates_agree(
    fused: &flightschool::train::TrainReport,
    plain: &flightschool::train::TrainReport,
) {
    assert!(fused.rows.len() >= 5 && plain.rows.len() >= 5);
    for (f, p) in fused.rows.iter().zip(&plain.rows).take(5) {
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-3 * b.abs().max(1e-3);
        assert_eq!(
            f.episodes, p.episodes,
            "update at {} env steps",
            f.env_steps
        );
        for (name, a, b) in [
            ("policy_loss", f.stats.policy_loss, p.stats.policy_loss),
            ("value_loss", f.stats.value_loss, p.stats.value_loss),
            ("entropy", f.stats.entropy, p.stats.entropy),
            ("approx_kl", f.stats.approx_kl, p.stats.approx_kl),
            ("grad_norm", f.stats.grad_norm, p.stats.grad_norm),
        ] {
            assert!(
                close(a, b),
                "{name} at {} env steps: fused {a}, plain {b}",
                f.env_steps
            );
        }
    }
}

#[test]
fn fused_and_plain_paths_agree_on_the_first_updates() {
    // Five updates of 2,048 env steps each: the part of the run where the two paths still
    // track each other (the learning check below runs both to 300k steps).
    let steps = 5 * 2048;
    assert_first_updates_agree(&fused_or_plain(true, steps), &fused_or_plain(false, steps));
}

#[test]
#[ignore = "longer learning check (about 30 s): cargo test --release -- --ignored"]
fn fused_and_plain_paths_learn_alike() {
    // The same run on both paths: identical weights and data, sums in another order. They agree
    // to float rounding for the first updates, then part ways as any two chaotic runs do, and
    // both must have learned.
    let steps = 300_000;
    let (fused, plain) = (fused_or_plain(true, steps), fused_or_plain(false, steps));
    assert_first_updates_agree(&fused, &plain);
    let random = random_return(&common::shipped_config("landing2d-ppo.toml", steps, 200));
    for (path, r) in [("fused", &fused), ("plain", &plain)] {
        let ret = r.final_eval.mean_return;
        eprintln!("{path}: {steps} env steps → held-out return {ret:.1}, random {random:.1}");
        assert!(
            ret >= random + 60.0,
            "{path} path held-out return {ret}, random {random}"
        );
    }
}

#[test]
fn ppo_clearly_beats_random() {
    let (trained, random) = trained_and_random("landing2d-ppo.toml", 800_000);
    assert!(
        trained >= (10.0 * random).max(0.10),
        "PPO landed {trained}, random {random}"
    );
}

#[test]
fn a2c_clearly_beats_random() {
    let (trained, random) = trained_and_random("landing2d-a2c.toml", 700_000);
    assert!(
        trained >= (10.0 * random).max(0.05),
        "A2C landed {trained}, random {random}"
    );
}
