//! `eval --replay`: the page carries the episodes `eval` just ran (outcomes, returns, reward
//! terms that sum to them), three.js only for 3D worlds, obstacle and vehicle geometry; and the
//! reward-term breakdown of training (metrics.csv columns, the curves.svg panel). The page's
//! behaviour in a real browser is checked by `tests/replay/check.py` (CI).

mod cli_support;
use cli_support::bin;

use base64::Engine;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Output;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("replay", name)
}

fn assert_ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn config(file: &str) -> String {
    format!("{}/configs/{file}", env!("CARGO_MANIFEST_DIR"))
}

/// The base64 + gzip content of `<script id="{id}">` in a replay page, decoded.
fn embedded(html: &str, id: &str) -> String {
    let open = format!("<script id=\"{id}\" type=\"application/octet-stream\">");
    let start = html.find(&open).unwrap_or_else(|| panic!("no {id}")) + open.len();
    let len = html[start..].find("</script>").unwrap();
    let b64 = html[start..start + len].trim();
    if b64.is_empty() {
        return String::new();
    }
    let gz = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let mut text = String::new();
    flate2::read::GzDecoder::new(&gz[..])
        .read_to_string(&mut text)
        .unwrap();
    text
}

fn payload(path: &Path) -> (serde_json::Value, String) {
    let html = std::fs::read_to_string(path).unwrap();
    assert!(
        !html.contains("src=\"http"),
        "the page must not load anything"
    );
    let data = serde_json::from_str(&embedded(&html, "payload")).unwrap();
    (data, embedded(&html, "three-src"))
}

/// A channel decoded as the player does: running sum of the deltas over the scale.
fn channel(data: &serde_json::Value, ep: &serde_json::Value, name: &str) -> Vec<f64> {
    let scale = data["scales"][name].as_f64().unwrap();
    let mut acc = 0i64;
    ep["ch"][name]
        .as_array()
        .unwrap_or_else(|| panic!("no channel {name}"))
        .iter()
        .map(|d| {
            acc += d.as_i64().unwrap();
            acc as f64 / scale
        })
        .collect()
}

#[test]
fn a_trained_policy_replays_the_episodes_eval_ran_and_training_logs_reward_terms() {
    let dir = scratch("landing");
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "4096", "--run-dir"])
        .arg(&dir)
        .args(["--set", "train.eval_episodes=4"])
        .output()
        .unwrap();
    assert_ok(&out);
    // The reward-term breakdown: one term_<name> column per term after the old columns, and a
    // curves.svg panel.
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "env_steps");
    let cols = flightschool::metrics::COLUMNS.len();
    assert_eq!(header[cols - 1], "eval_mean_return");
    assert_eq!(
        &header[cols..],
        &["term_progress", "term_landed", "term_failure"]
    );
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    assert_eq!(last.len(), header.len());
    let failure: f64 = last[cols + 2].parse().unwrap();
    assert!(failure < 0.0, "an untrained lander crashes: {failure}");
    let rows = flightschool::metrics::read_metrics(&dir.join("metrics.csv")).unwrap();
    assert_eq!(rows.len(), csv.lines().count() - 1);
    let svg = std::fs::read_to_string(dir.join("curves.svg")).unwrap();
    assert!(svg.contains("reward terms (mean per episode)") && svg.contains("progress"));

    let page = dir.join("replay.html");
    let out = bin()
        .arg("eval")
        .arg(dir.join("final.safetensors"))
        .args(["--episodes", "6", "--seed", "3", "--json", "--replay"])
        .arg(&page)
        .output()
        .unwrap();
    assert_ok(&out);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (data, three) = payload(&page);
    assert!(three.is_empty(), "a 2D page carries no three.js");
    assert_eq!(data["world"], "landing2d");
    assert_eq!(data["scene"]["dim"], 2);
    let eps = data["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 6);
    // The same episodes as the evaluation: outcome shares and mean return agree.
    let mean: f64 = eps
        .iter()
        .map(|e| e["return"].as_f64().unwrap())
        .sum::<f64>()
        / 6.0;
    let want = report["mean_return"].as_f64().unwrap();
    assert!((mean - want).abs() < 0.02, "replay {mean} vs eval {want}");
    for (name, rate) in report["outcomes"].as_object().unwrap() {
        let n = eps
            .iter()
            .filter(|e| e["outcome"] == *name.as_str())
            .count();
        assert!(
            (n as f64 / 6.0 - rate.as_f64().unwrap()).abs() < 1e-9,
            "{name}"
        );
    }
    let dt = data["dt"].as_f64().unwrap();
    let stride = data["stride"].as_u64().unwrap();
    assert!(stride >= 2, "60 Hz is downsampled");
    for e in eps {
        let steps = e["steps"].as_u64().unwrap();
        let x = channel(&data, e, "x");
        assert_eq!(
            x.len() as u64,
            steps / stride + 1 + (steps % stride != 0) as u64
        );
        assert!(x.iter().all(|v| (-1.0..=9.0).contains(v)));
        for name in [
            "y", "ang", "spd", "tilt", "a0", "a1", "a2", "fuel", "r0", "r1", "r2",
        ] {
            assert_eq!(channel(&data, e, name).len(), x.len(), "{name}");
        }
        // The reward terms, cumulated, end at the episode's return.
        let total: f64 = (0..3)
            .map(|t| *channel(&data, e, &format!("r{t}")).last().unwrap())
            .sum();
        let ret = e["return"].as_f64().unwrap();
        assert!((total - ret).abs() < 0.05, "terms {total} vs return {ret}");
        let fuel = channel(&data, e, "fuel");
        assert!(fuel[0] >= *fuel.last().unwrap());
        assert!(e["geometry"]["platform"].as_array().unwrap().len() == 2);
        assert!(steps as f64 * dt > 0.0);
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_3d_replay_carries_three_js_the_vehicle_and_the_obstacles() {
    let dir = scratch("3d");
    let page = dir.join("tailsitter.html");
    let out = bin()
        .args(["eval", "--random", "--episodes", "2", "--config"])
        .arg(config("waypoints3d-tailsitter-ppo.toml"))
        .arg("--replay")
        .arg(&page)
        .output()
        .unwrap();
    assert_ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("KB"));
    let (data, three) = payload(&page);
    assert!(three.starts_with("/* three.js") && three.contains("WebGLRenderer"));
    assert_eq!(data["world"], "waypoints3d-tailsitter");
    assert_eq!(data["scene"]["vehicle"], "tailsitter");
    assert_eq!(data["scene"]["actuators"].as_array().unwrap().len(), 4);
    for e in data["episodes"].as_array().unwrap() {
        let q: Vec<Vec<f64>> = ["qx", "qy", "qz", "qw"]
            .iter()
            .map(|c| channel(&data, e, c))
            .collect();
        for i in 0..q[0].len() {
            let n = q.iter().map(|c| c[i] * c[i]).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-3, "unit quaternion, got {n}");
        }
        assert!(!e["visited"].as_array().unwrap().is_empty(), "a target");
        let a2 = channel(&data, e, "a2");
        assert!(a2.iter().all(|v| (-1.0..=1.0).contains(v)));
    }
    let nav = dir.join("navigate.html");
    let out = bin()
        .args(["eval", "--random", "--episodes", "1", "--config"])
        .arg(config("navigate3d-ppo.toml"))
        .arg("--replay")
        .arg(&nav)
        .output()
        .unwrap();
    assert_ok(&out);
    let (data, _) = payload(&nav);
    assert_eq!(data["scene"]["obstacles"].as_array().unwrap().len(), 4);
    assert_eq!(data["scene"]["vehicle"], "quadrotor");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn an_unwritable_replay_path_is_one_clear_line() {
    let out = bin()
        .args([
            "eval",
            "--random",
            "--episodes",
            "1",
            "--replay",
            "/dev/null/replay.html",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("/dev/null"), "{stderr}");
}
