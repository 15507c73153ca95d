//! Refusals: checkpoints that are non-finite or whose metadata disagrees with their tensors or
//! their own config, and configs whose buffers would not fit in memory or pass a sane bound.
//! Each is answered with one clear line and a non-zero exit, never a panic.

use flightschool::config::Config;
use flightschool::worlds::{make_world, VecEnv};
use std::path::Path;

/// Resident memory of this process, bytes (VmRSS of /proc/self/status).
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    let kb: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
    kb * 1024
}

/// How the per-world constants in `src/config/limits.rs` were measured: for each world kind,
/// 1000 worlds built, reset and stepped 50 times with zero actions (so rapier's contact and
/// island buffers have grown), every earlier kind kept alive so freed memory is not reused;
/// the growth of RSS divided by 1000. Run with
/// `cargo test --release --test refusals -- --ignored --nocapture measure`.
#[test]
#[ignore]
fn measure_world_footprints() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let kinds = [
        ("landing2d", "landing2d-ppo.toml"),
        ("targets2d", "targets2d-ppo.toml"),
        ("hover3d", "hover3d-ppo.toml"),
        ("navigate3d", "navigate3d-ppo.toml"),
        ("mission3d", "mission3d-ppo.toml"),
        ("waypoints3d-quad", "waypoints3d-quad-ppo.toml"),
        ("waypoints3d-tailsitter", "waypoints3d-tailsitter-ppo.toml"),
    ];
    let n = 1000;
    let mut keep = Vec::new();
    for (label, file) in kinds {
        let config = Config::load(Some(&root.join(file)), &[]).unwrap();
        let before = rss_bytes();
        let worlds = (0..n).map(|_| make_world(&config)).collect();
        let mut env = VecEnv::new(worlds, 7);
        let zeros = vec![0.0; n * env.action_space().width()];
        for _ in 0..50 {
            env.step(&zeros);
        }
        let after = rss_bytes();
        println!(
            "{label:<24} {:>8.1} KB per world",
            (after - before) as f64 / n as f64 / 1024.0
        );
        keep.push(env);
    }
}
