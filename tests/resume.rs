//! Runs that survive: a run killed with SIGKILL at random moments and resumed each time ends
//! with the uninterrupted run's final weights and metrics; a sweep killed mid-run resumes its
//! half-finished run; a full disk while the state is written leaves the previous state
//! loadable; a diverging run stops with one line and leaves its last good state (a fault the
//! test injects in process, then `--resume` from the binary); states of
//! another run or version are refused.

mod cli_support;
use cli_support::{assert_ok, assert_one_clear_line, bin};

use flightschool::checkpoint::read;
use flightschool::checkpoint::POLICY_FORMAT;
use flightschool::config::Config;
use flightschool::snapshot::Snapshot;
use flightschool::train::{train, Fault, TrainOptions};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("resume", name)
}

/// The short run every test here trains: the default PPO, 100 updates, a state every 3 updates,
/// an evaluation every 8, on one thread (the tests run side by side, and a run is the same bit
/// for bit on any number of threads).
const RUN: [&str; 10] = [
    "--total-steps",
    "204800",
    "--set",
    "train.checkpoint_every=6144",
    "--set",
    "train.eval_every=16384",
    "--set",
    "train.eval_episodes=16",
    "--set",
    "train.threads=1",
];

fn start_run(dir: &Path) -> Command {
    let mut cmd = bin();
    cmd.args(["train", "--quiet", "--run-dir"])
        .arg(dir)
        .args(RUN);
    cmd
}

fn resume_cmd(dir: &Path) -> Command {
    let mut cmd = bin();
    cmd.args(["train", "--quiet", "--resume"]).arg(dir);
    cmd
}

/// The uninterrupted run (trained once for all tests).
fn reference() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = scratch("reference");
        assert_ok(&start_run(&dir).output().unwrap());
        dir
    })
}

fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv")).map_or(0, |s| s.lines().count())
}

/// Waits until `dir/metrics.csv` has more than `rows_past` rows (or the child exits), then
/// `jitter` more, then kills the child with SIGKILL. Returns the rows seen and whether it was
/// still running when killed.
fn kill_after(child: &mut Child, dir: &Path, rows_past: usize, jitter: Duration) -> (usize, bool) {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return (rows(dir), false);
        }
        if rows(dir) > rows_past {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run stalled"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(jitter);
    let seen = rows(dir);
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    (seen, running)
}

/// Asserts two policy files hold the same tensors, bit for bit.
fn assert_same_weights(a: &Path, b: &Path) {
    let (ra, rb) = (
        read(a, POLICY_FORMAT).unwrap(),
        read(b, POLICY_FORMAT).unwrap(),
    );
    assert_eq!(ra.tensors.len(), rb.tensors.len());
    for (name, (shape, values)) in &ra.tensors {
        let (shape_b, values_b) = &rb.tensors[name];
        assert_eq!(shape, shape_b, "{name}");
        let same = values
            .iter()
            .zip(values_b)
            .all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(
            same,
            "tensor {name} of {} differs from {}",
            a.display(),
            b.display()
        );
    }
}

/// `metrics.csv` without its two timing columns (steps_per_second, wall_s).
fn metrics_without_timing(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let drop: Vec<usize> = ["steps_per_second", "wall_s"]
        .iter()
        .map(|c| header.iter().position(|h| h == c).unwrap())
        .collect();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn five_kills_at_random_moments_then_resume_give_the_uninterrupted_weights() {
    let reference = reference();
    let dir = scratch("killed");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed);
    let mut seen = 0;
    let mut kills = 0;
    let mut first = true;
    while kills < 5 {
        let mut child = if first {
            start_run(&dir)
        } else {
            resume_cmd(&dir)
        }
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
        first = false;
        let past = seen + rng.random_range(1..12);
        let jitter = Duration::from_micros(rng.random_range(0..40_000));
        let (now, running) = kill_after(&mut child, &dir, past, jitter);
        assert!(running, "the run finished before kill {}", kills + 1);
        seen = seen.max(now);
        kills += 1;
    }
    let out = resume_cmd(&dir).output().unwrap();
    assert_ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("resuming"));
    assert_same_weights(
        &reference.join("final.safetensors"),
        &dir.join("final.safetensors"),
    );
    assert_same_weights(
        &reference.join("best.safetensors"),
        &dir.join("best.safetensors"),
    );
    assert_eq!(
        metrics_without_timing(reference),
        metrics_without_timing(&dir),
        "metrics.csv holds the whole run, as the uninterrupted one does"
    );
    assert_eq!(
        rows(&dir),
        101,
        "header + one row per update, none lost or repeated"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp."))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn a_full_disk_while_the_state_is_written_leaves_the_previous_state() {
    let reference = reference();
    let dir = scratch("full-disk");
    let mut child = start_run(&dir).spawn().unwrap();
    let state = dir.join("state.safetensors");
    let start = Instant::now();
    while !state.exists() {
        assert!(start.elapsed() < Duration::from_secs(120), "no state saved");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = std::fs::read(&state).unwrap();
    // Files may grow to `limit` bytes; the state (weights + two Adam moments) is larger, the
    // metrics log and the policy files are smaller. RLIMIT_FSIZE makes the kernel refuse the
    // write past it (EFBIG) as a full disk refuses it (ENOSPC), without needing a mount.
    let limit = before.len() as u64 * 2 / 3;
    assert!(std::fs::metadata(dir.join("best.safetensors")).map_or(0, |m| m.len()) < limit);
    let mut cmd = resume_cmd(&dir);
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let lim = libc::rlimit {
                rlim_cur: limit,
                rlim_max: limit,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(
        stderr.contains("state.safetensors: cannot write") && stderr.contains("intact"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(&state).unwrap(),
        before,
        "the previous state is untouched"
    );
    Snapshot::read(&state).expect("the previous state still loads");
    assert_ok(&resume_cmd(&dir).output().unwrap());
    assert_same_weights(
        &reference.join("final.safetensors"),
        &dir.join("final.safetensors"),
    );
}

/// The settings of the diverging runs: 20 updates, a state and an evaluation every update, one
/// thread.
const DIVERGE: [&str; 5] = [
    "train.total_steps=40960",
    "train.checkpoint_every=2048",
    "train.eval_every=2048",
    "train.eval_episodes=4",
    "train.threads=1",
];

/// Trains the binary with [`DIVERGE`] and `extra` settings into `dir` and expects the
/// divergence guard's one line; returns it.
fn diverge(dir: &Path, extra: &[&str]) -> String {
    let mut cmd = bin();
    cmd.args(["train", "--quiet", "--run-dir"]).arg(dir);
    for setting in DIVERGE.iter().chain(extra) {
        cmd.args(["--set", setting]);
    }
    let out = cmd.output().unwrap();
    assert_one_clear_line(&out, &["training stopped"]);
    assert!(!dir.join("final.safetensors").exists());
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// Trains the default config with [`DIVERGE`] into `dir` in this process, with `fault`
/// injected, and expects the divergence guard's error, one line; returns it.
fn diverge_with(dir: &Path, fault: Fault) -> String {
    let settings: Vec<String> = DIVERGE.iter().map(|s| s.to_string()).collect();
    let config = Config::load(None, &settings).unwrap();
    let opts = TrainOptions {
        run_dir: Some(dir.to_path_buf()),
        fault: Some(fault),
        ..TrainOptions::default()
    };
    let line = format!("{:#}", train(&config, &opts).unwrap_err());
    assert_eq!(line.trim_end().lines().count(), 1, "one line: {line}");
    assert!(line.contains("training stopped"), "{line}");
    assert!(!dir.join("final.safetensors").exists());
    line
}

#[test]
fn a_diverging_run_stops_with_one_line() {
    // A learning rate of 1e20 overflows the value loss within the first update.
    let dir = scratch("diverge-lr");
    let line = diverge(&dir, &["ppo.learning_rate=1e20"]);
    assert!(
        line.contains("update 1 (env step 2048): the value loss is"),
        "{line}"
    );
    assert!(line.contains("No state was saved yet"), "{line}");
}

#[test]
fn a_run_that_diverges_later_keeps_its_last_good_state_and_best() {
    let dir = scratch("diverge-late");
    let line = diverge_with(&dir, Fault::NanAfterUpdate(6));
    assert!(
        line.contains("update 6 (env step 12288): parameter vector 0 holds"),
        "{line}"
    );
    assert!(line.contains("The last good state is"), "{line}");
    assert!(line.contains("(env step 10240)"), "{line}");
    // What was kept is finite and loads: the state of update 5 and the best policy.
    let best = read(&dir.join("best.safetensors"), POLICY_FORMAT).unwrap();
    assert!(best
        .tensors
        .values()
        .all(|(_, v)| v.iter().all(|x| x.is_finite())));
    let state = Snapshot::read(&dir.join("state.safetensors")).unwrap();
    assert_eq!(state.meta("env_steps").unwrap(), "10240");
    assert!(state
        .get::<f32>("policy.var0")
        .unwrap()
        .iter()
        .all(|x| x.is_finite()));
    // And the run continues from it (the fault is gone: it goes on to the end).
    assert_ok(&resume_cmd(&dir).output().unwrap());
    assert!(dir.join("final.safetensors").exists());
}

#[test]
fn a_state_of_another_run_or_version_is_refused() {
    let reference = reference();
    let state = Snapshot::read(&reference.join("state.safetensors")).unwrap();
    // Another run: the same state beside a different config.
    let other = scratch("other-run");
    std::fs::create_dir_all(&other).unwrap();
    let config = std::fs::read_to_string(reference.join("config.toml")).unwrap();
    std::fs::write(
        other.join("config.toml"),
        config.replace("seed = 1", "seed = 2"),
    )
    .unwrap();
    state
        .write_atomic(&other.join("state.safetensors"))
        .unwrap();
    let out = resume_cmd(&other).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("belongs to another run")
            && stderr.contains("train.seed is 1 there, 2 here"),
        "{stderr}"
    );
    // Another version.
    let older = scratch("other-version");
    std::fs::create_dir_all(&older).unwrap();
    std::fs::copy(reference.join("config.toml"), older.join("config.toml")).unwrap();
    let mut s = state.clone();
    s.set_meta("version", "0.0.1");
    s.write_atomic(&older.join("state.safetensors")).unwrap();
    let out = resume_cmd(&older).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("saved by flightschool 0.0.1"), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    // `inspect` shows a state's counters and arrays.
    let out = bin()
        .arg("inspect")
        .arg(reference.join("state.safetensors"))
        .output()
        .unwrap();
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("flightschool-state/1") && text.contains("optim.m0"),
        "{text}"
    );
    // --init-from into a directory that holds a run would overwrite its history: refused.
    let out = bin()
        .args(["train", "--quiet", "--init-from"])
        .arg(reference.join("best.safetensors"))
        .arg("--run-dir")
        .arg(reference)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("already holds a run"),
        "{stderr}"
    );
    // A policy file given to --resume.
    let out = resume_cmd(&reference.join("final.safetensors"))
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--init-from"));
}

#[test]
fn a_killed_sweep_resumes_its_half_finished_run() {
    let dir = scratch("sweep");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sweep.toml");
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/landing2d-ppo.toml");
    std::fs::write(
        &file,
        format!(
            "[sweep]\nname = \"kill\"\nconfigs = [{:?}]\nseeds = [1, 2]\njobs = 1\n\n\
             [sweep.set]\n\"train.total_steps\" = 61440\n\"train.checkpoint_every\" = 4096\n\
             \"train.eval_every\" = 0\n\"train.eval_episodes\" = 8\n",
            configs.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let mut child = bin()
        .args(["sweep", "--quiet", "--out"])
        .arg(&out)
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let states = || -> Vec<PathBuf> {
        std::fs::read_dir(out.join("runs"))
            .map(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .filter(|p| p.join("state.safetensors").exists() && rows(p) > 8)
                    .collect()
            })
            .unwrap_or_default()
    };
    while states().is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no run saved a state"
        );
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended first");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let half = states().remove(0);
    assert!(!half.join("result.json").exists());
    let resumed = bin()
        .args(["sweep", "--quiet", "--resume", "--out"])
        .arg(&out)
        .arg(&file)
        .output()
        .unwrap();
    assert_ok(&resumed);
    let stdout = String::from_utf8_lossy(&resumed.stdout);
    let id = half.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        stdout.contains(&format!("resuming {id} from env step")),
        "{stdout}"
    );
    assert!(half.join("result.json").exists());
    // The resumed run's log runs from the first update to the last without a gap or repeat.
    let steps: Vec<u64> = std::fs::read_to_string(half.join("metrics.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let expected: Vec<u64> = (1..=30).map(|k| k * 2048).collect();
    assert_eq!(steps, expected);
}

/// Every world kind rebuilds its episodes in progress exactly from a saved state: two vectors,
/// one restored from the other's state mid-episode, then step on identically, bit for bit.
#[test]
fn every_world_replays_its_episodes_in_progress_exactly() {
    use flightschool::config::Config;
    use flightschool::worlds::{make_world, VecEnv};
    let configs = [
        "landing2d-ppo.toml",
        "landing2d-ppo-continuous.toml",
        "targets2d-ppo.toml",
        "hover3d-ppo.toml",
        "navigate3d-ppo.toml",
        "mission3d-ppo.toml",
        "waypoints3d-quad-ppo.toml",
        "waypoints3d-tailsitter-ppo.toml",
    ];
    for file in configs {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(file);
        let config = Config::load(Some(&path), &[]).unwrap();
        let make = || VecEnv::new((0..3).map(|_| make_world(&config)).collect(), 42);
        let mut a = make();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let width = a.action_space().width();
        let mut random_actions = |n: usize| -> Vec<f32> {
            (0..n * width)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect()
        };
        for _ in 0..700 {
            a.step(&random_actions(3));
        }
        let mut state = Snapshot::new();
        a.save_state(&mut state, "env.");
        let state = Snapshot::from_bytes(&state.to_bytes().unwrap()).unwrap();
        let mut b = make();
        for _ in 0..5 {
            b.step(&random_actions(3)); // a different past, overwritten by the restore
        }
        assert!(
            b.restore_state(&state, "env.").unwrap(),
            "{file}: replay differs"
        );
        assert!(!a.take_finished().is_empty(), "{file}: no episode ended");
        for t in 0..300 {
            let act = random_actions(3);
            a.step(&act);
            b.step(&act);
            let same = a
                .obs
                .iter()
                .zip(&b.obs)
                .all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(
                same,
                "{file}: observations differ {t} steps after the restore"
            );
            for i in 0..3 {
                assert_eq!(a.steps[i], b.steps[i], "{file}: step {t}, world {i}");
            }
            assert_eq!(
                a.take_finished(),
                b.take_finished(),
                "{file}: episodes at step {t}"
            );
        }
    }
}

/// A short off-policy run of `algo` on hover3d: 12 logged updates of 1,024 env steps, a state
/// after every one, a replay buffer that wraps (6,000 transitions), on one thread.
fn off_policy_run(algo: &str, dir: &Path) -> Command {
    let config = format!("configs/hover3d-{algo}.toml");
    let mut cmd = bin();
    cmd.args(["train", "--quiet", "--config", &config, "--run-dir"])
        .arg(dir)
        .args(["--total-steps", "12288"]);
    for set in [
        format!("{algo}.learning_starts=1024"),
        format!("{algo}.actor_starts=2048"),
        format!("{algo}.buffer_size=6000"),
        format!("{algo}.updates_per_step=0.25"),
        "train.checkpoint_every=1024".into(),
        "train.eval_every=4096".into(),
        "train.eval_episodes=4".into(),
        "train.threads=1".into(),
    ] {
        cmd.args(["--set", &set]);
    }
    cmd
}

#[test]
fn sac_and_td3_killed_twice_then_resumed_give_the_uninterrupted_weights() {
    for algo in ["sac", "td3"] {
        let reference = scratch(&format!("{algo}-reference"));
        assert_ok(&off_policy_run(algo, &reference).output().unwrap());
        let dir = scratch(&format!("{algo}-killed"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x0ff);
        let mut seen = 0;
        for kill in 0..2 {
            let mut child = if kill == 0 {
                off_policy_run(algo, &dir)
            } else {
                resume_cmd(&dir)
            }
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
            let past = seen + rng.random_range(2..5);
            let jitter = Duration::from_micros(rng.random_range(0..20_000));
            let (now, running) = kill_after(&mut child, &dir, past, jitter);
            assert!(running, "{algo}: the run finished before kill {}", kill + 1);
            seen = seen.max(now);
        }
        assert_ok(&resume_cmd(&dir).output().unwrap());
        assert_same_weights(
            &reference.join("final.safetensors"),
            &dir.join("final.safetensors"),
        );
        assert_eq!(
            metrics_without_timing(&reference),
            metrics_without_timing(&dir),
            "{algo}: metrics.csv holds the whole run"
        );
    }
}
