//! Refusals: checkpoints that are non-finite or whose metadata disagrees with their tensors or
//! their own config, and configs whose buffers would not fit in memory or pass a sane bound.
//! Each is answered with one clear line and a non-zero exit, never a panic.

mod cli_support;
use cli_support::{assert_ok, assert_one_clear_line, bin};

use candle_core::{Device, Tensor};
use flightschool::checkpoint::{read_unchecked, save_policy, write_atomic, POLICY_FORMAT};
use flightschool::config::Config;
use flightschool::policy::ActorCritic;
use flightschool::worlds::{make_world, VecEnv};
use rand::SeedableRng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("refusals", name)
}

/// A freshly built (untrained) default policy saved as a checkpoint, once.
fn good_checkpoint() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let config = Config::load(None, &[]).unwrap();
        let world = make_world(&config);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let policy = ActorCritic::new(
            &config.policy,
            world.obs_dim(),
            &world.action_space(),
            &mut rng,
        )
        .unwrap();
        let path = scratch("good").join("fresh.safetensors");
        save_policy(&path, &policy, &config, 0).unwrap();
        path
    })
}

/// The good checkpoint's metadata and tensors (shape, values).
type Parts = (
    HashMap<String, String>,
    Vec<(String, (Vec<usize>, Vec<f32>))>,
);

fn parts() -> Parts {
    let ckpt = read_unchecked(good_checkpoint(), POLICY_FORMAT).unwrap();
    (
        ckpt.metadata.into_iter().collect(),
        ckpt.tensors.into_iter().collect(),
    )
}

/// Writes `parts` as `name` in a scratch folder and returns its path.
fn write(name: &str, (meta, tensors): Parts) -> PathBuf {
    let path = scratch(name).join(format!("{name}.safetensors"));
    let tensors = tensors
        .into_iter()
        .map(|(n, (shape, v))| (n, Tensor::from_vec(v, shape, &Device::Cpu).unwrap()))
        .collect();
    write_atomic(&path, tensors, meta).unwrap();
    path
}

/// The good checkpoint with metadata `key` set to `value`.
fn with_meta(name: &str, key: &str, value: &str) -> PathBuf {
    let (mut meta, tensors) = parts();
    meta.insert(key.into(), value.into());
    write(name, (meta, tensors))
}

/// Runs `args` with `path` after them.
fn run_on(args: &[&str], path: &Path) -> Output {
    bin().args(args).arg(path).output().unwrap()
}

/// `eval` and `inspect` (which still prints the file first) both refuse `path` with one line
/// holding every needle (and the file's name).
fn refused_by_eval_and_inspect(path: &Path, needles: &[&str]) {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let mut all = vec![name.as_str()];
    all.extend_from_slice(needles);
    assert_one_clear_line(&run_on(&["eval", "--episodes", "2"], path), &all);
    let out = run_on(&["inspect"], path);
    assert_one_clear_line(&out, &all);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("tensors:"), "inspect printed: {stdout}");
}

#[test]
fn a_good_checkpoint_loads_everywhere() {
    let path = good_checkpoint();
    assert_ok(&run_on(&["eval", "--episodes", "2"], path));
    assert_ok(&run_on(&["inspect"], path));
}

#[test]
fn a_nan_checkpoint_is_refused_by_every_loader() {
    let (meta, mut tensors) = parts();
    for (_, (_, v)) in &mut tensors {
        v.iter_mut().for_each(|x| *x = f32::NAN);
    }
    let path = write("all-nan", (meta, tensors));
    // Tensors are checked in name order: `obs_norm.count` (1 value) is the first.
    refused_by_eval_and_inspect(&path, &["obs_norm.count", "non-finite", "1 of 1 (1 NaN"]);
    let obs = path.with_file_name("obs.json");
    std::fs::write(&obs, format!("[{:?}]", vec![0.0; 15])).unwrap();
    let out = bin()
        .arg("act")
        .arg(&path)
        .arg("--obs")
        .arg(&obs)
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["all-nan.safetensors", "non-finite"]);
    let onnx = path.with_file_name("x.onnx");
    let out = bin()
        .arg("export")
        .arg(&path)
        .arg("--onnx")
        .arg(&onnx)
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["all-nan.safetensors", "non-finite"]);
    assert!(!onnx.exists());

    let (meta, mut tensors) = parts();
    let w = tensors
        .iter_mut()
        .find(|(n, _)| n == "policy.0.weight")
        .unwrap();
    w.1 .1.iter_mut().for_each(|x| *x = f32::NAN);
    let path = write("weights-nan", (meta, tensors));
    refused_by_eval_and_inspect(&path, &["policy.0.weight", "960 of 960 (960 NaN, 0 ±inf)"]);
}

#[test]
fn an_infinite_weight_is_refused() {
    let (meta, mut tensors) = parts();
    let b = tensors
        .iter_mut()
        .find(|(n, _)| n == "value.2.bias")
        .unwrap();
    b.1 .1[7] = f32::INFINITY;
    b.1 .1[9] = f32::NEG_INFINITY;
    let path = write("inf", (meta, tensors));
    refused_by_eval_and_inspect(&path, &["value.2.bias", "2 of 64 (0 NaN, 2 ±inf)"]);
}

#[test]
fn an_obs_dim_that_is_not_a_number_is_refused() {
    let path = with_meta("banana", "obs_dim", "banana");
    refused_by_eval_and_inspect(
        &path,
        &["metadata `obs_dim`", "\"banana\"", "a whole number"],
    );
    let path = with_meta("steps", "env_steps", "lots");
    refused_by_eval_and_inspect(
        &path,
        &["metadata `env_steps`", "\"lots\"", "a whole number"],
    );
    let (mut meta, tensors) = parts();
    meta.remove("version");
    let path = write("no-version", (meta, tensors));
    refused_by_eval_and_inspect(&path, &["no `version`"]);
}

#[test]
fn an_obs_dim_that_disagrees_with_the_tensors_or_config_is_refused() {
    // The metadata says 14; the tensors and the embedded config's world say 15.
    let path = with_meta("obs14", "obs_dim", "14");
    refused_by_eval_and_inspect(
        &path,
        &["metadata `obs_dim` is 14", "expected 15", "landing2d"],
    );
    // The metadata and the config say 15; the first layers take 14 inputs.
    let (meta, mut tensors) = parts();
    for (name, (shape, v)) in &mut tensors {
        if name.ends_with(".0.weight") {
            *shape = vec![64, 14];
            v.truncate(64 * 14);
        }
    }
    let path = write("narrow", (meta, tensors));
    refused_by_eval_and_inspect(
        &path,
        &[
            "policy.0.weight",
            "[64, 14]",
            "[64, 15]",
            "14 inputs, metadata `obs_dim` is 15",
        ],
    );
}

#[test]
fn an_action_kind_or_size_that_disagrees_is_refused() {
    let path = with_meta(
        "kind",
        "action",
        r#"{"kind":"categorical","size":3,"bounds":null}"#,
    );
    refused_by_eval_and_inspect(
        &path,
        &[
            "metadata `action`",
            "kind `categorical` of size 3",
            "kind `bernoulli` of size 3",
        ],
    );
    let path = with_meta(
        "size",
        "action",
        r#"{"kind":"bernoulli","size":4,"bounds":null}"#,
    );
    refused_by_eval_and_inspect(&path, &["metadata `action`", "size 4", "size 3"]);
    let path = with_meta("garbled", "action", "{\"kind\": 7}");
    refused_by_eval_and_inspect(&path, &["metadata `action`", "a JSON object with `kind`"]);
}

#[test]
fn an_architecture_that_disagrees_is_refused() {
    let (mut meta, tensors) = parts();
    let mut arch: serde_json::Value = serde_json::from_str(&meta["architecture"]).unwrap();
    arch["policy"][1]["activation"] = "relu".into();
    meta.insert("architecture".into(), arch.to_string());
    let path = write("relu", (meta, tensors));
    refused_by_eval_and_inspect(
        &path,
        &[
            "metadata `architecture`",
            "\"relu\" at `policy[1].activation`",
            "\"tanh\"",
        ],
    );
    let path = with_meta("arch-junk", "architecture", "not json");
    refused_by_eval_and_inspect(&path, &["metadata `architecture`", "not valid JSON"]);
}

#[test]
fn a_billion_worlds_are_refused_at_once_with_the_estimate() {
    let t0 = Instant::now();
    let out = train_briefly(&["env.num_envs=1000000000"]);
    // A guard against allocating first, not a speed target.
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert_one_clear_line(
        &out,
        &[
            "env.num_envs",
            "1000000000",
            "over the limit of 65536",
            "would need about",
            "TB",
        ],
    );
    for args in [
        &["eval", "--random", "--set", "env.num_envs=1000000000"][..],
        &["bench", "--set", "env.num_envs=1000000000"],
    ] {
        let out = bin().args(args).output().unwrap();
        assert_one_clear_line(&out, &["env.num_envs", "would need about"]);
    }
}

#[test]
fn a_value_past_a_sane_bound_is_refused() {
    for (sets, needles) in [
        (
            &["ppo.epochs=5000"][..],
            &["ppo.epochs", "5000 is over the limit of 1000"][..],
        ),
        (
            &["ppo.gradient_shards=1000"],
            &[
                "ppo.gradient_shards",
                "1000 is over the limit of 256 slices",
            ],
        ),
        (
            &["train.eval_episodes=10000000"],
            &["train.eval_episodes", "limit of 1000000"],
        ),
        (
            &["policy.hidden=[64, 100000]"],
            &["policy.hidden", "limit of 16384"],
        ),
        (
            &["ppo.n_steps=2000000"],
            &["ppo.n_steps", "limit of 1048576 steps per world"],
        ),
        (
            &["a2c.n_steps=2000000"],
            &["a2c.n_steps", "limit of 1048576 steps per world"],
        ),
        (
            &["env.num_envs=4096", "ppo.n_steps=8192"],
            &[
                "ppo.n_steps",
                "4096 × 8192 = 33554432 samples",
                "limit of 16777216",
            ],
        ),
        (
            &["mc.state_clamp=5000"],
            &["mc.state_clamp", "over the limit of 1000"],
        ),
        (
            &["train.threads=1000"],
            &["train.threads", "over the limit of 256"],
        ),
    ] {
        let out = train_briefly(sets);
        assert_one_clear_line(&out, needles);
    }
}

/// `train` for one env step in a scratch run directory with `sets` overrides (so that a bound
/// that wrongly lets a run through costs a second, not a training run).
fn train_briefly(sets: &[&str]) -> Output {
    let mut cmd = bin();
    cmd.args([
        "train",
        "--quiet",
        "--total-steps",
        "1",
        "--set",
        "train.eval_episodes=1",
    ]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let dir = scratch(&format!(
        "brief-{}",
        sets.join("-").replace(['=', '[', ']', ' ', ','], "_")
    ));
    cmd.arg("--run-dir").arg(&dir).output().unwrap()
}

#[test]
fn the_bounds_do_not_refuse_what_fits() {
    for sets in [
        &["env.num_envs=4096", "ppo.n_steps=4"][..],
        &["policy.hidden=[1024]", "ppo.n_steps=4"],
    ] {
        let out = train_briefly(sets);
        assert!(
            out.status.success(),
            "{sets:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// MemAvailable of this machine, bytes.
fn mem_available() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? * 1024.0)
}

#[test]
fn a_config_that_does_not_fit_in_memory_is_refused() {
    // Within every bound, but 8 layers of 16384 units are about 86 GB with optimiser state.
    if mem_available().is_none_or(|m| m > 80e9) {
        eprintln!("skipped: MemAvailable unreadable or over 80 GB");
        return;
    }
    let hidden = format!("policy.hidden=[{}]", ["16384"; 8].join(", "));
    let out = train_briefly(&[&hidden]);
    assert_one_clear_line(
        &out,
        &[
            "policy.hidden",
            "needs about",
            "GB",
            "network",
            "available (MemAvailable",
        ],
    );
}

#[test]
fn every_shipped_config_and_sweep_passes_the_limits() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with(".toml") {
            continue;
        }
        if name.starts_with("sweep") {
            let sweep = flightschool::sweep::load(&path).unwrap_or_else(|e| panic!("{e}"));
            n += sweep.runs.len();
        } else {
            flightschool::memory::load_config(Some(&path), &[]).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    flightschool::memory::load_config(None, &[]).unwrap();
    assert!(n > 20, "{n} configs");
}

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
