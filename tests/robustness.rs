//! `robustness` and `eval --controller pid` end to end: a tiny hover3d policy and the PID flown
//! through part of the grid (CSV, JSON and SVG written and readable, one row per source and
//! condition), and bad input (an unknown condition, a 2D world, a missing checkpoint) answered
//! with one clear line.

mod cli_support;
use cli_support::{assert_ok, assert_one_clear_line, bin};

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("robustness", name)
}

/// A tiny hover3d run (one short PPO update), trained once.
fn checkpoint() -> &'static Path {
    static CKPT: OnceLock<PathBuf> = OnceLock::new();
    CKPT.get_or_init(|| {
        let dir = scratch("run");
        let out = bin()
            .args(["train", "--quiet", "--config", "configs/hover3d-ppo.toml"])
            .args(["--total-steps", "2048", "--set", "train.eval_episodes=2"])
            .args(["--set", "train.eval_every=0", "--run-dir"])
            .arg(&dir)
            .output()
            .unwrap();
        assert_ok(&out);
        dir.join("final.safetensors")
    })
}

fn read_rows(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("robustness.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "source,condition,episodes,success_pct,median_final_distance_m,crash_pct,timeout_pct,out_of_bounds_pct"
    );
    lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn a_checkpoint_and_the_pid_fly_the_grid_side_by_side() {
    let out_dir = scratch("compare");
    let html = out_dir.join("replay.html");
    let out = bin()
        .arg("robustness")
        .arg(checkpoint())
        .args(["--controller", "pid", "--episodes", "4", "--quiet"])
        .args(["--condition", "nominal", "--condition", "mass x1.2"])
        .args(["--replay-condition", "mass x1.2", "--replay-episodes", "1"])
        .arg("--out")
        .arg(&out_dir)
        .arg("--replay")
        .arg(&html)
        .output()
        .unwrap();
    assert_ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("mass x1.2") && stdout.contains("pid"),
        "{stdout}"
    );
    let rows = read_rows(&out_dir);
    let ckpt = checkpoint().display().to_string();
    let cells: Vec<(&str, &str)> = rows.iter().map(|r| (&*r[0], &*r[1])).collect();
    assert_eq!(
        cells,
        [
            (ckpt.as_str(), "nominal"),
            (ckpt.as_str(), "mass x1.2"),
            ("pid", "nominal"),
            ("pid", "mass x1.2"),
        ]
    );
    for r in &rows {
        assert_eq!(r[2], "4");
        let success: f64 = r[3].parse().unwrap();
        assert!((0.0..=100.0).contains(&success));
        assert!(r[4].parse::<f64>().unwrap() >= 0.0);
    }
    // The PID hovers the nominal airframe.
    assert_eq!(rows[2][3], "100.0", "{rows:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("robustness.json")).unwrap())
            .unwrap();
    assert_eq!(json["episodes"], 4);
    assert_eq!(json["sources"].as_array().unwrap().len(), 2);
    assert_eq!(json["sources"][1]["controller"], "pid");
    assert_eq!(json["conditions"][1]["name"], "mass x1.2");
    assert_eq!(
        json["conditions"][1]["overrides"][0],
        "randomize.mass=[1.2, 1.2]"
    );
    assert_eq!(json["results"].as_array().unwrap().len(), 4);
    let svg = std::fs::read_to_string(out_dir.join("robustness.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("mass x1.2") && svg.contains("pid"));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("mass x1.2"), "the replay names its condition");
}

#[test]
fn the_pid_alone_flies_two_conditions_and_eval_flies_it_too() {
    let dir = scratch("pid");
    let out = bin()
        .current_dir(&dir)
        .arg("robustness")
        .args(["--controller", "pid", "--config"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hover3d-ppo.toml"))
        .args(["--episodes", "4", "--quiet"])
        .args(["--condition", "motor lag 0.05 s", "--condition", "nominal"])
        .output()
        .unwrap();
    assert_ok(&out);
    let rows = read_rows(&dir.join("checkpoints/robustness/pid"));
    assert_eq!(rows.len(), 2);
    assert_eq!(
        (&*rows[0][1], &*rows[1][1]),
        ("nominal", "motor lag 0.05 s")
    );
    assert!(rows.iter().all(|r| r[3] == "100.0"), "{rows:?}");

    let out = bin()
        .args([
            "eval",
            "--controller",
            "pid",
            "--config",
            "configs/hover3d-ppo.toml",
        ])
        .args(["--episodes", "8", "--json"])
        .output()
        .unwrap();
    assert_ok(&out);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["success_rate"], 1.0);
}

#[test]
fn bad_input_gets_one_clear_line() {
    let dir = scratch("bad");
    let run = |args: &[&str]| {
        bin()
            .current_dir(&dir)
            .arg("robustness")
            .args(args)
            .output()
            .unwrap()
    };
    let hover = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hover3d-ppo.toml");
    let hover = hover.to_str().unwrap();
    let out = run(&[
        "--controller",
        "pid",
        "--config",
        hover,
        "--condition",
        "mass x2",
    ]);
    assert_one_clear_line(&out, &["--condition", "\"mass x2\"", "\"mass x1.2\""]);
    let out = run(&["--controller", "pid"]);
    assert_one_clear_line(&out, &["landing2d", "2D world"]);
    let out = run(&["no-such.safetensors"]);
    assert_one_clear_line(&out, &["no-such.safetensors"]);
    let out = bin()
        .args(["eval", "--controller", "pid", "--config"])
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/targets2d-ppo.toml"))
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["--controller pid", "targets2d"]);
    assert!(!dir.join("checkpoints/robustness/pid").exists());
}

#[test]
fn the_help_names_every_condition() {
    let out = bin().args(["robustness", "--help"]).output().unwrap();
    assert_ok(&out);
    let help = String::from_utf8_lossy(&out.stdout);
    for c in flightschool::robustness::CONDITIONS {
        assert!(help.contains(&format!("\"{}\"", c.name)), "{}", c.name);
    }
}
