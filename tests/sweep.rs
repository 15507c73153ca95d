//! `sweep`: grid expansion, sharding, resume, merging shards, summary statistics, bad files.

mod cli_support;

use flightschool::sweep::{self, mean_std_ci, parse_shard, shard, SweepOptions};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("sweep", name)
}

/// A sweep file beside copies of two shipped configs, with tiny runs.
fn write_sweep(dir: &Path, seeds: &str, grid: &str) -> PathBuf {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    for f in ["landing2d-ppo.toml", "landing2d-a2c.toml"] {
        std::fs::copy(configs.join(f), dir.join(f)).unwrap();
    }
    let text = format!(
        r#"[sweep]
name = "tiny"
configs = ["landing2d-ppo.toml", "landing2d-a2c.toml"]
seeds = {seeds}
jobs = 2

[sweep.set]
"train.total_steps" = 1024
"train.eval_every" = 0
"train.eval_episodes" = 2
"env.num_envs" = 2
"ppo.n_steps" = 256
"ppo.minibatch_size" = 256
"ppo.epochs" = 1

[sweep.grid]
{grid}
"#
    );
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_grid_expands_in_order_and_every_run_is_in_exactly_one_shard() {
    let dir = scratch("grid");
    let path = write_sweep(&dir, "[1, 2, 3]", "\"ppo.ent_coef\" = [0.0, 0.01]");
    let s = sweep::load(&path).unwrap();
    assert_eq!(s.runs.len(), 2 * 2 * 3);
    let ids: BTreeSet<_> = s.runs.iter().map(|r| r.id.clone()).collect();
    assert_eq!(ids.len(), 12, "ids are unique");
    assert_eq!(s.runs[0].cell, "landing2d-ppo ppo.ent_coef=0.0");
    assert_eq!(s.runs[0].seed, 1);
    assert_eq!(s.runs[3].cell, "landing2d-ppo ppo.ent_coef=0.01");
    assert_eq!(s.axes, ["ppo.ent_coef"]);
    let grid: Vec<(&str, &str)> = s.runs[3]
        .grid
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    assert_eq!(grid, [("ppo.ent_coef", "0.01")]);
    assert_eq!(s.runs[6].config.train.algo.as_str(), "a2c");
    assert_eq!(s.runs[3].config.ppo.ent_coef, 0.01);
    assert_eq!(s.runs[5].config.train.seed, 3);
    assert_eq!(s.runs[5].config.train.total_steps, 1024);
    for n in 1..=5 {
        let mut seen = vec![0; s.runs.len()];
        for i in 0..n {
            for r in shard(&s.runs, i, n) {
                seen[r.index] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "n = {n}: {seen:?}");
    }
    assert_eq!(parse_shard("1/4"), Ok((1, 4)));
    assert!(parse_shard("4/4").is_err() && parse_shard("x").is_err());
}

#[test]
fn resume_skips_finished_runs_and_shards_merge() {
    let dir = scratch("resume");
    let path = write_sweep(&dir, "[1, 2]", "");
    let s = sweep::load(&path).unwrap();
    let out = dir.join("out");
    let opts = |shard, resume| SweepOptions {
        shard,
        resume,
        out: Some(out.clone()),
        ..SweepOptions::default()
    };
    // A partial sweep: only shard 0 of 2 ran.
    let first = sweep::run(&s, &opts(Some((0, 2)), false)).unwrap();
    assert_eq!(first.results.len(), 2);
    let result_of =
        |id: &str| std::fs::read(out.join("runs").join(id).join("result.json")).unwrap();
    let kept: Vec<(String, Vec<u8>)> = first
        .results
        .iter()
        .map(|r| (r.id.clone(), result_of(&r.id)))
        .collect();
    // Resuming runs only what is missing, leaving finished runs untouched.
    let all = sweep::run(&s, &opts(None, true)).unwrap();
    assert_eq!(all.results.len(), 4);
    for (id, bytes) in kept {
        assert_eq!(result_of(&id), bytes, "{id} was run again");
    }
    assert_eq!(all.cells.len(), 2);
    assert!(all.cells.iter().all(|c| c.runs == 2));
    for f in ["results.csv", "summary.md", "curves.svg"] {
        assert!(out.join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);

    // Shards run into separate directories merge into one summary.
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (i, d) in [(0, &a), (1, &b)] {
        let o = SweepOptions {
            shard: Some((i, 2)),
            out: Some(d.clone()),
            ..SweepOptions::default()
        };
        sweep::run(&s, &o).unwrap();
    }
    let merged = sweep::summarise(&[a, b], &dir.join("merged"), &[]).unwrap();
    assert_eq!(merged.results.len(), 4);
}

#[test]
fn summary_statistics_match_hand_computed_values() {
    let (m, s, h) = mean_std_ci(&[0.5, 0.7, 0.9]);
    assert!((m - 0.7).abs() < 1e-12);
    assert!((s - 0.2).abs() < 1e-12);
    // t(0.975, 2) = 4.303: 4.303 · 0.2 / √3.
    assert!((h - 4.303 * 0.2 / 3f64.sqrt()).abs() < 1e-9);
    let (m, s, h) = mean_std_ci(&[1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(m, 3.0);
    assert!((s - 2.5f64.sqrt()).abs() < 1e-12);
    assert!((h - 2.776 * 2.5f64.sqrt() / 5f64.sqrt()).abs() < 1e-9);
    let (_, s, h) = mean_std_ci(&[0.4]);
    assert_eq!(s, 0.0);
    assert!(h.is_nan());
}

#[test]
fn malformed_sweep_files_are_refused_with_one_line() {
    let dir = scratch("bad");
    let cases = [
        (
            "unknown.toml",
            "[sweep]\nname = \"x\"\nseeds = [1]\nworkers = 2\n",
            "workers",
        ),
        (
            "noseeds.toml",
            "[sweep]\nname = \"x\"\nseeds = []\n",
            "sweep.seeds",
        ),
        (
            "badkey.toml",
            "[sweep]\nname = \"x\"\nseeds = [1]\n[sweep.grid]\n\"ppo.nope\" = [1]\n",
            "nope",
        ),
        (
            "badvalue.toml",
            "[sweep]\nname = \"x\"\nseeds = [1]\n[sweep.grid]\n\"ppo.clip\" = [-1.0]\n",
            "ppo.clip",
        ),
    ];
    for (name, text, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_flightschool"))
            .arg("sweep")
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} accepted");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains(name) && stderr.contains(needle),
            "{name}: {stderr}"
        );
    }
}

#[test]
fn merged_shards_of_a_one_axis_grid_get_the_scaling_plot() {
    let dir = scratch("axis");
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    std::fs::copy(
        configs.join("landing2d-ppo.toml"),
        dir.join("landing2d-ppo.toml"),
    )
    .unwrap();
    let path = dir.join("axis.toml");
    std::fs::write(
        &path,
        r#"[sweep]
name = "axis"
configs = ["landing2d-ppo.toml"]
seeds = [1]
[sweep.set]
"train.total_steps" = 512
"train.eval_every" = 0
"train.eval_episodes" = 2
"ppo.n_steps" = 64
"ppo.epochs" = 1
[sweep.grid]
"env.num_envs" = [2, 4]
"#,
    )
    .unwrap();
    let s = sweep::load(&path).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (i, d) in [(0, &a), (1, &b)] {
        let o = SweepOptions {
            shard: Some((i, 2)),
            out: Some(d.clone()),
            ..SweepOptions::default()
        };
        sweep::run(&s, &o).unwrap();
    }
    let merged = dir.join("merged");
    let summary = sweep::summarise(&[a, b], &merged, &[]).unwrap();
    assert_eq!(summary.cells.len(), 2);
    assert_eq!(summary.cells[0].cell, "landing2d-ppo env.num_envs=2");
    assert_eq!(summary.cells[1].grid["env.num_envs"], "4");
    assert_eq!(summary.results[0].grid["env.num_envs"], "2");
    assert!(merged.join("scaling.svg").exists());
}

#[test]
fn every_shipped_sweep_file_expands() {
    use flightschool::config::RotorResponse;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !(name.starts_with("sweep") && name.ends_with(".toml")) {
            continue;
        }
        let s = sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(!s.runs.is_empty(), "{name}: no runs");
        n += 1;
        if name == "sweep-waypoints3d-quad.toml" || name == "sweep-waypoints3d-tailsitter.toml" {
            // The rotor studies: both rotor models, each over the same seeds, on the right vehicle's section.
            let response = |r: &sweep::RunSpec| {
                if name.contains("tailsitter") {
                    r.config.tailsitter.rotor_response
                } else {
                    r.config.quad3d.rotor_response
                }
            };
            for want in [RotorResponse::Instant, RotorResponse::RateLimited] {
                let seeds: Vec<u64> = s
                    .runs
                    .iter()
                    .filter(|r| response(r) == want)
                    .map(|r| r.seed)
                    .collect();
                assert_eq!(seeds, [1, 2, 3, 4, 5], "{name}: {want:?}");
            }
        }
    }
    assert!(n >= 4, "found {n} sweep files");
}
