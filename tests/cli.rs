//! The command line end to end: train → eval → inspect → act → resume, Ctrl-C, and bad input
//! (truncated, reshaped, foreign, missing checkpoints; typo'd keys and out-of-range values)
//! answered with one clear line and a non-zero exit, never a panic.

mod cli_support;
use cli_support::{assert_ok, assert_one_clear_line, bin};

use flightschool::checkpoint::{read, write_atomic, POLICY_FORMAT};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("cli", name)
}

/// Trains two PPO updates (4096 env steps) into `dir` with `extra` arguments; asserts success.
fn train_tiny(dir: &Path, extra: &[&str]) {
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "4096", "--run-dir"])
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    assert_ok(&out);
}

/// A small trained run shared by the tests (trained once).
fn run_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = scratch("run");
        train_tiny(&dir, &["--set", "train.eval_episodes=8"]);
        dir
    })
}

#[test]
fn train_writes_the_run_directory() {
    let dir = run_dir();
    for f in [
        "config.toml",
        "metrics.csv",
        "final.safetensors",
        "best.safetensors",
        "curves.svg",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "env_steps",
        "episodes",
        "mean_return",
        "success_rate",
        "mean_length",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clip_fraction",
        "explained_variance",
        "learning_rate",
        "steps_per_second",
    ] {
        assert!(header.split(',').any(|c| c == col), "column {col}");
    }
    assert_eq!(
        csv.lines().count(),
        3,
        "header + two PPO updates of 2048 steps"
    );
    let svg = std::fs::read_to_string(dir.join("curves.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("success rate"));
}

#[test]
fn eval_reports_the_spec_json() {
    let out = bin()
        .arg("eval")
        .arg(run_dir().join("final.safetensors"))
        .args(["--episodes", "20", "--json"])
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "episodes",
        "success_rate",
        "mean_return",
        "std_return",
        "mean_length",
        "crash_rate",
        "timeout_rate",
    ] {
        assert!(v.get(key).is_some(), "{key} missing from {v}");
    }
    assert_eq!(v["episodes"], 20);
}

#[test]
fn inspect_shows_metadata_and_shapes() {
    let out = bin()
        .arg("inspect")
        .arg(run_dir().join("final.safetensors"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for s in [
        "flightschool-policy/1",
        "landing2d",
        "policy.0.weight",
        "[64, 15]",
        "value.4.weight",
        "obs_norm.mean",
    ] {
        assert!(text.contains(s), "`{s}` missing from:\n{text}");
    }
}

#[test]
fn checkpoint_metadata_follows_the_spec() {
    let ckpt = read(&run_dir().join("final.safetensors"), POLICY_FORMAT).unwrap();
    for key in [
        "format",
        "env",
        "algo",
        "obs_dim",
        "action",
        "architecture",
        "config",
        "env_steps",
        "seed",
        "version",
    ] {
        assert!(ckpt.metadata.contains_key(key), "{key}");
    }
    let action: serde_json::Value = serde_json::from_str(&ckpt.metadata["action"]).unwrap();
    assert_eq!(action["kind"], "bernoulli");
    assert_eq!(action["size"], 3);
    assert_eq!(ckpt.metadata["env_steps"], "4096");
}

#[test]
fn init_from_continues_from_the_checkpoint() {
    let dir = scratch("resume");
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "6144", "--run-dir"])
        .arg(&dir)
        .args(["--set", "train.eval_episodes=4", "--init-from"])
        .arg(run_dir().join("final.safetensors"))
        .output()
        .unwrap();
    assert_ok(&out);
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "one more update from 4096 to 6144");
    assert!(csv.lines().nth(1).unwrap().starts_with("6144,"));
}

#[test]
fn init_from_a_file_that_has_trained_the_whole_budget_is_refused() {
    let dir = scratch("init-spent");
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "4096", "--run-dir"])
        .arg(&dir)
        .arg("--init-from")
        .arg(run_dir().join("final.safetensors"))
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["--init-from", "train.total_steps", "4096"]);
}

#[test]
fn ctrl_c_saves_and_exits_cleanly() {
    let dir = scratch("ctrlc");
    let mut child = bin()
        .args([
            "train",
            "--quiet",
            "--total-steps",
            "100000000",
            "--run-dir",
        ])
        .arg(&dir)
        .spawn()
        .unwrap();
    let csv = dir.join("metrics.csv");
    let start = std::time::Instant::now();
    while std::fs::read_to_string(&csv).map_or(0, |s| s.lines().count()) < 3 {
        assert!(start.elapsed().as_secs() < 60, "training never logged");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let status = child.wait().unwrap();
    assert!(status.success(), "exit status {status:?}");
    let ckpt = read(&dir.join("final.safetensors"), POLICY_FORMAT).unwrap();
    assert!(ckpt.metadata["env_steps"].parse::<u64>().unwrap() >= 4096);
}

#[test]
fn a_truncated_checkpoint_is_refused() {
    let dir = scratch("truncated");
    let bytes = std::fs::read(run_dir().join("final.safetensors")).unwrap();
    let path = dir.join("torn.safetensors");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let out = bin().arg("eval").arg(&path).output().unwrap();
    assert_one_clear_line(&out, &["torn.safetensors", "truncated"]);
}

#[test]
fn a_checkpoint_with_a_wrong_tensor_shape_is_refused() {
    let dir = scratch("shape");
    let ckpt = read(&run_dir().join("final.safetensors"), POLICY_FORMAT).unwrap();
    let device = candle_core::Device::Cpu;
    let tensors = ckpt
        .tensors
        .iter()
        .map(|(name, (shape, values))| {
            let t = if name == "policy.0.weight" {
                candle_core::Tensor::zeros((64, 14), candle_core::DType::F32, &device).unwrap()
            } else {
                candle_core::Tensor::from_slice(values, shape.as_slice(), &device).unwrap()
            };
            (name.clone(), t)
        })
        .collect();
    let path = dir.join("reshaped.safetensors");
    write_atomic(&path, tensors, ckpt.metadata.clone().into_iter().collect()).unwrap();
    let out = bin().arg("eval").arg(&path).output().unwrap();
    assert_one_clear_line(
        &out,
        &[
            "reshaped.safetensors",
            "policy.0.weight",
            "[64, 14]",
            "[64, 15]",
        ],
    );
}

#[test]
fn foreign_and_missing_checkpoints_are_refused() {
    let dir = scratch("foreign");
    let path = dir.join("other.safetensors");
    let t =
        candle_core::Tensor::zeros(3, candle_core::DType::F32, &candle_core::Device::Cpu).unwrap();
    write_atomic(&path, vec![("w".into(), t)], Default::default()).unwrap();
    let out = bin().arg("inspect").arg(&path).output().unwrap();
    assert_one_clear_line(
        &out,
        &["other.safetensors", "not a flightschool checkpoint"],
    );

    let ckpt = read(&run_dir().join("final.safetensors"), POLICY_FORMAT).unwrap();
    let tensors = ckpt
        .tensors
        .iter()
        .map(|(n, (s, v))| {
            let t = candle_core::Tensor::from_slice(v, s.as_slice(), &candle_core::Device::Cpu);
            (n.clone(), t.unwrap())
        })
        .collect::<Vec<_>>();
    let mut meta: std::collections::HashMap<String, String> =
        ckpt.metadata.clone().into_iter().collect();
    meta.insert("format".into(), "flightschool-policy/9".into());
    let path = dir.join("future.safetensors");
    write_atomic(&path, tensors.clone(), meta.clone()).unwrap();
    let out = bin().arg("eval").arg(&path).output().unwrap();
    assert_one_clear_line(
        &out,
        &["future.safetensors", "version", "flightschool-policy/9"],
    );

    meta.insert("format".into(), POLICY_FORMAT.into());
    meta.insert("env".into(), "targets2d".into());
    let path = dir.join("elsewhere.safetensors");
    write_atomic(&path, tensors, meta).unwrap();
    let out = bin().arg("eval").arg(&path).output().unwrap();
    assert_one_clear_line(&out, &["elsewhere.safetensors", "world"]);

    let out = bin()
        .arg("eval")
        .arg(dir.join("nothing-here.safetensors"))
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["nothing-here.safetensors", "cannot read"]);
}

fn train_with_config(name: &str, text: &str) -> Output {
    let dir = scratch(name);
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    bin()
        .args(["train", "--quiet", "--config"])
        .arg(&path)
        .arg("--run-dir")
        .arg(dir.join("run"))
        .output()
        .unwrap()
}

#[test]
fn a_typo_in_a_config_key_is_refused() {
    let out = train_with_config("typo", "[ppo]\nlerning_rate = 1e-3\n");
    assert_one_clear_line(&out, &["typo.toml", "ppo", "lerning_rate", "learning_rate"]);
}

#[test]
fn a_negative_learning_rate_is_refused() {
    let out = train_with_config("negative", "[ppo]\nlearning_rate = -0.001\n");
    assert_one_clear_line(
        &out,
        &["negative.toml", "ppo.learning_rate", "> 0", "-0.001"],
    );
}

#[test]
fn bad_off_policy_settings_are_refused_with_their_key() {
    let hover = "[env]\nname = \"hover3d\"\n[train]\nalgo = \"sac\"\n";
    let cases: [(&str, String, &[&str]); 5] = [
        (
            "huge-buffer",
            format!("{hover}[sac]\nbuffer_size = 4_000_000_000\n"),
            &["sac.buffer_size", "4000000000 transitions", "available"],
        ),
        (
            "big-batch",
            format!("{hover}[sac]\nbuffer_size = 100\nbatch_size = 256\n"),
            &["sac.batch_size", "at most sac.buffer_size (100)", "256"],
        ),
        (
            "zero-ratio",
            "[env]\nname = \"hover3d\"\n[train]\nalgo = \"td3\"\n[td3]\nupdates_per_step = 0\n"
                .to_string(),
            &["td3.updates_per_step", "> 0", "got 0"],
        ),
        (
            "discrete",
            "[env]\nname = \"targets2d\"\n[train]\nalgo = \"td3\"\n".to_string(),
            &[
                "train.algo",
                "td3",
                "continuous actions in [-1, 1]",
                "discrete choices",
            ],
        ),
        (
            "bits",
            "[train]\nalgo = \"sac\"\n".to_string(),
            &["train.algo", "sac", "landing2d", "on/off bits"],
        ),
    ];
    for (name, text, needles) in cases {
        let out = train_with_config(name, &text);
        let mut all = vec![name];
        all.extend_from_slice(needles);
        assert_one_clear_line(&out, &all);
    }
}

#[test]
fn wrong_types_bad_toml_and_bad_overrides_are_refused() {
    let out = train_with_config("wrongtype", "[env]\nnum_envs = \"eight\"\n");
    assert_one_clear_line(&out, &["wrongtype.toml", "env.num_envs"]);
    let out = train_with_config("badtoml", "[ppo\nclip = 0.2\n");
    assert_one_clear_line(&out, &["badtoml.toml", "TOML", "line 1"]);
    let out = bin()
        .args(["train", "--quiet", "--set", "ppo.clip=-1"])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["ppo.clip", "> 0"]);
    let out = bin()
        .args(["train", "--quiet", "--set", "env.name=\"mars\""])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["env.name", "mars"]);
    // --env is a value enum: clap names the allowed worlds.
    let out = bin()
        .args(["train", "--quiet", "--env", "mars"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert!(
        stderr.contains("'mars'") && stderr.contains("hover3d, navigate3d"),
        "{stderr}"
    );
    let out = bin()
        .args(["train", "--quiet", "--config", "no/such/file.toml"])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["no/such/file.toml", "cannot read"]);
}

#[test]
fn every_config_file_loads() {
    let mut n = 0;
    let dir = format!("{}/configs", env!("CARGO_MANIFEST_DIR"));
    let entries = std::fs::read_dir(dir).unwrap();
    for entry in entries {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.extension().is_some_and(|e| e == "toml") && !name.starts_with("sweep") {
            flightschool::memory::load_config(Some(&path), &[]).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 5, "found {n} configs");
}

#[test]
fn waypoints_train_eval_and_trajectories_end_to_end() {
    let dir = scratch("waypoints");
    let config = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/waypoints3d-tailsitter-ppo.toml"
    );
    train_tiny(
        &dir,
        &["--config", config, "--set", "train.eval_episodes=2"],
    );
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("mean_targets"));
    let svg = dir.join("flights.svg");
    let out = bin()
        .arg("eval")
        .arg(dir.join("final.safetensors"))
        .args([
            "--episodes",
            "2",
            "--json",
            "--trajectory-episodes",
            "1",
            "--trajectories",
        ])
        .arg(&svg)
        .output()
        .unwrap();
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("mean_targets").is_some(), "{v}");
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("tailsitter") && text.contains("episode 0"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn rollout_prints_the_trajectory_and_refuses_bad_actions() {
    let dir = scratch("rollout");
    let actions = dir.join("actions.json");
    std::fs::write(&actions, "[[1, 0, 0, 0, 1, 0], [0, 0, 1, 1, 1, 1]]").unwrap();
    let run = |file: &Path| {
        bin()
            .args([
                "rollout",
                "--env",
                "landing2d",
                "--num-envs",
                "2",
                "--seed",
                "4",
            ])
            .arg("--actions")
            .arg(file)
            .output()
            .unwrap()
    };
    let out = run(&actions);
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["reset_obs"].as_array().unwrap().len(), 2 * 15);
    assert_eq!(v["steps"].as_array().unwrap().len(), 2);
    assert_eq!(v["steps"][1]["reward"].as_array().unwrap().len(), 2);
    assert_eq!(v["steps"][0]["terms"][0].as_array().unwrap().len(), 3); // progress, landed, failure
    std::fs::write(&actions, "[[1, 0, 0]]").unwrap();
    assert_one_clear_line(&run(&actions), &["actions.json", "step 0", "expected 6"]);
    std::fs::write(&actions, "{\"not\": \"a list\"}").unwrap();
    assert_one_clear_line(&run(&actions), &["actions.json", "expected a JSON list"]);
    assert_one_clear_line(
        &run(&dir.join("missing.json")),
        &["missing.json", "cannot read"],
    );
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_the_command_quietly() {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    // A long trajectory printed into a pipe whose reader stops after a few bytes, as `| head`
    // does: the command must end without a panic or a backtrace.
    let dir = scratch("pipe");
    let actions = dir.join("actions.json");
    let steps = vec!["[0, 0, 0]"; 5000].join(", ");
    std::fs::write(&actions, format!("[{steps}]")).unwrap();
    let mut child = bin()
        .args(["rollout", "--env", "landing2d", "--actions"])
        .arg(&actions)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut first).unwrap();
    // The read end is dropped here.
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
        "{:?}: {stderr}",
        out.status
    );
}

#[test]
fn probe_writes_one_row_per_episode_and_refuses_other_worlds() {
    let dir = scratch("probe");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/hover3d-ppo.toml");
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "2048", "--run-dir"])
        .arg(&dir)
        .arg("--config")
        .arg(&config)
        .args([
            "--set",
            "train.eval_episodes=2",
            "--set",
            "train.eval_every=0",
        ])
        .output()
        .unwrap();
    assert_ok(&out);
    let out = bin()
        .arg("probe")
        .arg(dir.join("final.safetensors"))
        .args(["--episodes", "3"])
        .output()
        .unwrap();
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    assert_eq!(lines[0], flightschool::cli::PROBE_HEADER);
    assert!(lines[1].starts_with("0,"), "{text}");
    let out = bin()
        .arg("probe")
        .arg(run_dir().join("final.safetensors"))
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["probe flies the quadrotor worlds", "landing2d"]);
}

/// `train` with the default run directory, run from `cwd`, with `extra` arguments.
fn train_default_dir(cwd: &Path, extra: &[&str]) -> Output {
    bin()
        .current_dir(cwd)
        .args(["train", "--quiet", "--total-steps", "2048"])
        .args(["--set", "train.eval_episodes=2"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_run_is_never_overwritten_without_force() {
    let cwd = scratch("no-overwrite");
    // The default directory: the second run takes the next free suffix, as rl-zoo numbers runs.
    assert_ok(&train_default_dir(&cwd, &[]));
    let first = cwd.join("checkpoints/landing2d-ppo-s1");
    let first_metrics = std::fs::read(first.join("metrics.csv")).unwrap();
    let out = train_default_dir(&cwd, &["--set", "ppo.ent_coef=0.0"]);
    assert_ok(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("landing2d-ppo-s1_1"));
    assert!(cwd
        .join("checkpoints/landing2d-ppo-s1_1/final.safetensors")
        .exists());
    assert_eq!(
        std::fs::read(first.join("metrics.csv")).unwrap(),
        first_metrics
    );
    assert_ok(&train_default_dir(&cwd, &[]));
    assert!(cwd
        .join("checkpoints/landing2d-ppo-s1_2/final.safetensors")
        .exists());
    // An explicit --run-dir that holds a run: refused, and left as it was.
    let out = train_default_dir(&cwd, &["--run-dir", "checkpoints/landing2d-ppo-s1"]);
    assert_one_clear_line(
        &out,
        &[
            "landing2d-ppo-s1",
            "already holds a run",
            "--resume",
            "--force",
        ],
    );
    assert_eq!(
        std::fs::read(first.join("metrics.csv")).unwrap(),
        first_metrics
    );
    // --force overwrites it on purpose: a fresh run, old TensorBoard files gone.
    let old_events = event_files(&first);
    assert_eq!(old_events.len(), 1);
    let out = train_default_dir(
        &cwd,
        &[
            "--run-dir",
            "checkpoints/landing2d-ppo-s1",
            "--force",
            "--seed",
            "2",
        ],
    );
    assert_ok(&out);
    let config = std::fs::read_to_string(first.join("config.toml")).unwrap();
    assert!(config.contains("seed = 2"), "{config}");
    let new_events = event_files(&first);
    assert_eq!(new_events.len(), 1);
    assert_ne!(new_events, old_events);
}

/// The TensorBoard event files in `dir`.
fn event_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("events.out.tfevents."))
        .collect();
    names.sort();
    names
}

#[test]
fn progress_goes_to_a_log_as_plain_lines_with_whole_rates() {
    let dir = scratch("progress");
    // stderr is a pipe here, not a terminal: plain lines every train.progress_every_s.
    let out = bin()
        .args(["train", "--total-steps", "40960", "--run-dir"])
        .arg(&dir)
        .args(["--set", "train.progress_every_s=0.05"])
        .args(["--set", "train.eval_episodes=2"])
        .output()
        .unwrap();
    assert_ok(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| l.contains(" steps/s")).collect();
    assert!(lines.len() >= 3, "{stderr}");
    for line in &lines {
        // `[    1s] 4,096/40,960 steps (10%)  3,512 steps/s  ETA 9s  return … success …%`
        let rate = line
            .split("  ")
            .find(|part| part.ends_with(" steps/s"))
            .unwrap_or_else(|| panic!("no rate in {line}"));
        let digits = rate.trim_end_matches(" steps/s").replace(',', "");
        assert!(digits.parse::<u64>().is_ok(), "not a whole number: {line}");
        assert!(
            line.contains("/40,960 steps") && line.contains("success "),
            "{line}"
        );
    }
    assert!(lines[..lines.len() - 1].iter().all(|l| l.contains("ETA ")));
    assert!(lines.last().unwrap().contains("done"), "{stderr}");
    // --quiet prints none.
    let quiet = scratch("progress-quiet");
    let out = bin()
        .args(["train", "--quiet", "--total-steps", "4096", "--run-dir"])
        .arg(&quiet)
        .args(["--set", "train.progress_every_s=0.01"])
        .output()
        .unwrap();
    assert_ok(&out);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("steps/s"));
}

#[test]
fn the_cli_lists_its_choices_completes_and_shows_the_config() {
    let out = bin().args(["train", "--help"]).output().unwrap();
    assert_ok(&out);
    let help = String::from_utf8_lossy(&out.stdout);
    for name in [
        "landing2d",
        "waypoints3d",
        "ppo",
        "sac",
        "td3",
        "mc",
        "Examples:",
    ] {
        assert!(help.contains(name), "`{name}` missing from train --help");
    }
    let out = bin().args(["train", "--algo", "dqn"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("possible values"),
        "{stderr}"
    );
    for shell in ["bash", "zsh", "fish"] {
        let out = bin().args(["completions", shell]).output().unwrap();
        assert_ok(&out);
        let script = String::from_utf8_lossy(&out.stdout);
        assert!(script.contains("flightschool") && script.contains("robustness"));
    }
    // config --show prints every key, resolved, and reads back as the same config.
    let out = bin()
        .args([
            "config",
            "--show",
            "--env",
            "hover3d",
            "--set",
            "train.seed=7",
        ])
        .output()
        .unwrap();
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let config = flightschool::config::Config::from_toml_str(&text, "config --show", &[]).unwrap();
    assert_eq!(config.train.seed, 7);
    assert_eq!(config.env.name.as_str(), "hover3d");
    assert!(
        text.contains("progress_every_s") && text.contains("[ppo]"),
        "{text}"
    );
    let dir = scratch("config-show");
    std::fs::write(dir.join("shown.toml"), &text).unwrap();
    let again = bin()
        .args(["config", "--show", "--config"])
        .arg(dir.join("shown.toml"))
        .output()
        .unwrap();
    assert_ok(&again);
    assert_eq!(String::from_utf8_lossy(&again.stdout), text);
    let out = bin()
        .args(["config", "--show", "--set", "train.nope=1"])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["train.nope"]);
}

/// `eval CHECKPOINT --set`: a world key changes the evaluation (the zoo's navigate3d policy,
/// which reaches its trained target, misses a moved one), and keys the network depends on are
/// refused by name with one line.
#[test]
fn eval_set_changes_the_world_and_refuses_what_the_network_depends_on() {
    let zoo = Path::new(env!("CARGO_MANIFEST_DIR")).join("zoo");
    let success = |policy: &str, sets: &[&str]| -> f64 {
        let mut cmd = bin();
        cmd.arg("eval")
            .arg(zoo.join(policy))
            .args(["--episodes", "10", "--json", "--quiet"]);
        for s in sets {
            cmd.args(["--set", s]);
        }
        let out = cmd.output().unwrap();
        assert_ok(&out);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["success_rate"].as_f64().unwrap()
    };
    let trained = success("navigate3d-ppo.safetensors", &[]);
    let moved = success(
        "navigate3d-ppo.safetensors",
        &["quad3d.navigate.target=[-1.0, 1.0, 1.5]"],
    );
    assert!(trained >= 0.9, "trained target: {trained}");
    assert!(moved < 0.5, "a moved target made no difference: {moved}");
    // A randomise range is a world key: the nominal hover policy, made 20% heavier under the
    // same commands, no longer holds.
    let heavy = success("hover3d-ppo.safetensors", &["randomize.mass=[1.2, 1.2]"]);
    assert!(heavy < 0.5, "randomize.mass made no difference: {heavy}");

    let refused = |policy: &str, set: &str, words: &[&str]| {
        let out = bin()
            .arg("eval")
            .arg(zoo.join(policy))
            .args(["--episodes", "2", "--set", set])
            .output()
            .unwrap();
        assert_one_clear_line(&out, words);
    };
    for (set, words) in [
        (
            "quad3d.action_history=4",
            &["quad3d.action_history", "observation"][..],
        ),
        (
            "policy.hidden=[32]",
            &["policy.hidden", "world's sections"][..],
        ),
        ("env.name=landing2d", &["env.name", "world's sections"][..]),
        (
            "quad3d.mass=0.0324",
            &["quad3d.mass", "rotor commands", "randomize"][..],
        ),
        ("quad3d.mass=-1", &["quad3d.mass", "> 0"][..]),
        (
            "quad3d.motor_expo=0.5",
            &["quad3d.motor_expo", "rotor commands", "expo"][..],
        ),
        (
            "quad3d.hover.nope=1",
            &["quad3d.hover.nope", "unknown field"][..],
        ),
    ] {
        refused("hover3d-ppo.safetensors", set, words);
    }
    // The observation's frame is part of what the network was trained on, and so is what its
    // values measure: a capped goal error, range-finder beams.
    for (set, words) in [
        (
            "delivery3d.route_frame=true",
            &["delivery3d.route_frame", "frame", "world", "route"][..],
        ),
        (
            "delivery3d.goal_lookahead=1",
            &["delivery3d.goal_lookahead", "capped"][..],
        ),
        ("quad3d.ray_radius=0.1", &["quad3d.ray_radius", "beams"][..]),
        (
            "quad3d.ray_fan=3",
            &["quad3d.ray_fan", "nearest of 3 rays"][..],
        ),
    ] {
        refused("delivery3d-open-ppo.safetensors", set, words);
    }
}

#[test]
fn eval_reports_the_tracking_rmse_of_one_policy_at_two_periods_and_beats_the_pid() {
    let zoo = Path::new(env!("CARGO_MANIFEST_DIR")).join("zoo");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/track3d-ppo.toml");
    let rmse = |args: &[&str], period: &str| -> f64 {
        let out = bin()
            .arg("eval")
            .args(args)
            .args(["--episodes", "16", "--json", "--quiet", "--set"])
            .arg(format!("track3d.period_s={period}"))
            .output()
            .unwrap();
        assert_ok(&out);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["success_rate"].as_f64(), Some(1.0), "{v}");
        v["position_rmse_m"].as_f64().unwrap()
    };
    let policy = zoo.join("track3d-ppo.safetensors");
    let policy = policy.to_str().unwrap();
    let pid = ["--controller", "pid", "--config", config.to_str().unwrap()];
    for (period, goal) in [("15", 0.03), ("5.5", 0.08)] {
        let (learned, classical) = (rmse(&[policy], period), rmse(&pid, period));
        assert!(learned <= goal, "{period} s: RMSE {learned} m");
        assert!(
            learned < classical,
            "{period} s: {learned} m vs the PID's {classical} m"
        );
    }
    // The number of points ahead is part of the observation, so it is refused.
    let out = bin()
        .arg("eval")
        .arg(policy)
        .args(["--episodes", "2", "--set", "track3d.future_points=5"])
        .output()
        .unwrap();
    assert_one_clear_line(&out, &["track3d.future_points", "observation"]);
}
