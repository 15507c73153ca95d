//! `sweep` on Slurm without a cluster: the generated sbatch script, and array tasks taking their
//! shard from the environment Slurm sets (tests/slurm/run.sh runs both on a real Slurm).

mod cli_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    cli_support::scratch("slurm", name)
}

/// Two configs × two seeds of tiny runs (grid indices 0..4: ppo s1, ppo s2, a2c s1, a2c s2).
fn write_sweep(dir: &Path) -> PathBuf {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    for f in ["landing2d-ppo.toml", "landing2d-a2c.toml"] {
        std::fs::copy(configs.join(f), dir.join(f)).unwrap();
    }
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        r#"[sweep]
name = "tiny"
configs = ["landing2d-ppo.toml", "landing2d-a2c.toml"]
seeds = [1, 2]
jobs = 1
[sweep.set]
"train.total_steps" = 1024
"train.eval_every" = 0
"train.eval_episodes" = 2
"env.num_envs" = 2
"ppo.n_steps" = 256
"ppo.minibatch_size" = 256
"ppo.epochs" = 1
"#,
    )
    .unwrap();
    path
}

const IDS: [&str; 4] = [
    "landing2d-ppo_s1",
    "landing2d-ppo_s2",
    "landing2d-a2c_s1",
    "landing2d-a2c_s2",
];

/// Runs the binary with exactly the given Slurm variables (none inherited from a real job).
fn flightschool(args: &[&str], slurm: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_flightschool"));
    cmd.args(args);
    for (k, _) in std::env::vars() {
        if k.starts_with("SLURM_") {
            cmd.env_remove(k);
        }
    }
    cmd.envs(slurm.iter().copied());
    cmd.output().unwrap()
}

fn finished(out: &Path) -> Vec<bool> {
    IDS.iter()
        .map(|id| out.join("runs").join(id).join("result.json").exists())
        .collect()
}

#[test]
fn sbatch_writes_a_script_for_the_whole_sweep() {
    let dir = scratch("sbatch");
    let file = write_sweep(&dir);
    let script = dir.join("tiny.sh");
    let out = dir.join("out");
    let o = flightschool(
        &[
            "sweep",
            file.to_str().unwrap(),
            "--sbatch",
            script.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--tasks",
            "3",
            "--mem",
            "800M",
        ],
        &[],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains(&format!("submit it with:  bash {}", script.display())),
        "{stdout}"
    );
    assert!(
        stdout.contains("private to one node"),
        "a /tmp run directory is flagged: {stdout}"
    );
    let text = std::fs::read_to_string(&script).unwrap();
    let logs = out.join("slurm");
    assert!(logs.is_dir(), "the log directory exists before submission");
    for want in [
        "#SBATCH --array=0-2\n".to_string(),
        "#SBATCH --ntasks=1\n".into(),
        "#SBATCH --cpus-per-task=1\n".into(),
        "#SBATCH --mem=800M\n".into(),
        format!("#SBATCH --output={}/%x-%A_%a.out\n", logs.display()),
        format!("#SBATCH --error={}/%x-%A_%a.err\n", logs.display()),
        "#SBATCH --requeue\n".into(),
        "--dependency=afterok:\"$array_job\"".into(),
        format!("RUN_DIR='{}'\n", out.display()),
        format!("SWEEP='{}'\n", file.display()),
        "sweep --summarise \"$RUN_DIR\" --out \"$RUN_DIR\"".into(),
        "sweep \"$SWEEP\" --out \"$RUN_DIR\" --resume".into(),
    ] {
        assert!(text.contains(&want), "missing `{want}` in:\n{text}");
    }
    // Every #SBATCH line comes before the first command, each option with a comment above it.
    let first_command = text
        .lines()
        .position(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[first_command..]
        .iter()
        .all(|l| !l.starts_with("#SBATCH")));
    for (i, l) in lines.iter().enumerate() {
        if l.starts_with("#SBATCH") && !lines[i - 1].starts_with("#SBATCH") {
            assert!(lines[i - 1].starts_with("# "), "no comment above `{l}`");
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&script).unwrap().permissions().mode();
        assert!(mode & 0o100 != 0, "executable");
    }
    let syntax = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        syntax.status.success(),
        "{}",
        String::from_utf8_lossy(&syntax.stderr)
    );
    // Outside Slurm, `bash script` submits through sbatch: with a stand-in sbatch that records
    // its arguments, the array comes first, then the merge job depending on it.
    let fake = dir.join("bin");
    std::fs::create_dir_all(&fake).unwrap();
    let record = dir.join("sbatch.log");
    std::fs::write(
        fake.join("sbatch"),
        format!(
            "#!/bin/bash\necho \"$*\" >> '{}'\nwc -l < '{}' | tr -d ' '\n",
            record.display(),
            record.display()
        ),
    )
    .unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(fake.join("sbatch"), std::fs::Permissions::from_mode(0o755))
            .unwrap();
    }
    let path = format!("{}:{}", fake.display(), std::env::var("PATH").unwrap());
    let submit = Command::new("bash")
        .arg(&script)
        .env("PATH", path)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(
        submit.status.success(),
        "{}",
        String::from_utf8_lossy(&submit.stderr)
    );
    assert!(String::from_utf8_lossy(&submit.stdout)
        .contains("submitted array job 1 (3 tasks) and merge job 2"));
    let calls = std::fs::read_to_string(&record).unwrap();
    let calls: Vec<&str> = calls.lines().collect();
    assert_eq!(calls.len(), 2, "{calls:?}");
    assert!(calls[0].starts_with("--parsable ") && calls[0].ends_with("tiny.sh"));
    assert!(
        calls[1].contains("--dependency=afterok:1 ")
            && calls[1].contains("--kill-on-invalid-dep=yes")
            && calls[1].contains("sweep --summarise"),
        "{}",
        calls[1]
    );

    // Bad requests: one line each, no panic.
    for (flag, value, needle) in [
        ("--tasks", "0", "--tasks"),
        ("--tasks", "5", "1 to 4"),
        ("--mem", "lots", "--mem"),
    ] {
        let o = flightschool(
            &[
                "sweep",
                file.to_str().unwrap(),
                "--sbatch",
                script.to_str().unwrap(),
                flag,
                value,
            ],
            &[],
        );
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{flag} {value} accepted");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains(needle) && !stderr.contains("panicked"),
            "{stderr}"
        );
    }
}

#[test]
fn an_array_task_takes_its_shard_from_slurm_and_a_requeued_one_skips_finished_runs() {
    let dir = scratch("array");
    let file = write_sweep(&dir);
    let out = dir.join("out");
    let args = [
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    let task = |id: &'static str, restarts: &'static str| {
        vec![
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_JOB_ID", "42"),
            ("SLURM_RESTART_COUNT", restarts),
        ]
    };
    let o = flightschool(&args, &task("1", "0"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout
            .lines()
            .next()
            .unwrap()
            .contains("4 runs (shard 1/2 from Slurm array task 1 of job 42)"),
        "{stdout}"
    );
    assert_eq!(finished(&out), [false, true, false, true]);
    assert!(
        !out.join("results.csv").exists(),
        "an array task leaves the summary to the merge job"
    );

    // Requeued: run 1 finished before the kill, run 3 was cut short (a directory with its
    // training state, no result): it continues from its state.
    let kept = std::fs::read(out.join("runs").join(IDS[1]).join("result.json")).unwrap();
    let cut = out.join("runs").join(IDS[3]);
    std::fs::remove_file(cut.join("result.json")).unwrap();
    std::fs::write(cut.join("stale.txt"), "from the killed attempt").unwrap();
    let o = flightschool(&args, &task("1", "1"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.lines().next().unwrap().contains("requeued 1×"),
        "{stdout}"
    );
    assert!(
        stdout.contains("resume: 1 of 2 runs already finished, 1 to run"),
        "{stdout}"
    );
    assert_eq!(
        std::fs::read(out.join("runs").join(IDS[1]).join("result.json")).unwrap(),
        kept,
        "the finished run was not run again"
    );
    assert!(cut.join("result.json").exists());
    assert!(
        stdout.contains(&format!("resuming {} from env step", IDS[3])),
        "{stdout}"
    );

    // An explicit --shard wins over the array task; the merge covers both halves.
    let mut explicit = args.to_vec();
    explicit.extend(["--shard", "0/2"]);
    let o = flightschool(&explicit, &task("1", "0"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout
            .lines()
            .next()
            .unwrap()
            .contains("shard 0/2 from --shard"),
        "{stdout}"
    );
    assert_eq!(finished(&out), [true; 4]);
    let o = flightschool(
        &[
            "sweep",
            "--summarise",
            out.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success());
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");

    // An array that is not an even range is refused in one line.
    let o = flightschool(
        &args,
        &[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
        ],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("--shard") && !stderr.contains("panicked"),
        "{stderr}"
    );
}
