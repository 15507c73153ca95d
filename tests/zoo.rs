//! The committed zoo (`zoo/`): every shipped training config has its final policy there, each
//! loads with this build, and each still meets the figure `zoo/index.toml` records for it on
//! the same 200 held-out episodes (about a second a policy), clearly above a random policy's
//! score — so a change to the checkpoint format, a world or a policy cannot break them
//! silently.

use flightschool::checkpoint::{load_policy, peek_format, TABLE_FORMAT};
use flightschool::eval::{evaluate, run_random_episodes, summarise, EvalOptions, EvalReport};
use std::path::{Path, PathBuf};

/// Held-out episodes of the check: the figure's own (`eval FILE --episodes 200 --seed 0`).
const EPISODES: usize = 200;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// One `[[policy]]` of `zoo/index.toml`.
#[derive(Debug, serde::Deserialize)]
struct Entry {
    config: String,
    file: String,
    measure: String,
    figure: f64,
}

#[derive(Debug, serde::Deserialize)]
struct Index {
    policy: Vec<Entry>,
}

fn index() -> Index {
    let text = std::fs::read_to_string(root().join("zoo/index.toml")).unwrap();
    toml::from_str(&text).unwrap()
}

/// The shipped training configs: `configs/*.toml` without the sweeps.
fn shipped_configs() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root().join("configs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml") && !n.starts_with("sweep-"))
        .map(|n| n.trim_end_matches(".toml").to_string())
        .collect();
    names.sort();
    names
}

/// The held-out evaluation of the checkpoint at `path` (a network or a Q-table), and a
/// uniformly random policy's on the same episodes of the same world.
fn evaluate_with_random(path: &Path) -> (EvalReport, EvalReport) {
    let opts = EvalOptions {
        episodes: EPISODES,
        seed: 0,
        ..EvalOptions::default()
    }
    .on_threads(2)
    .unwrap();
    let (report, config) = if peek_format(path).unwrap().as_deref() == Some(TABLE_FORMAT) {
        let (table, config) = flightschool::tabular::mc::load_table(path).unwrap();
        (
            flightschool::tabular::mc::evaluate_table(&table, &config, &opts),
            config,
        )
    } else {
        let (mut policy, config, _) = load_policy(path).unwrap();
        (evaluate(&mut policy, &config, &opts).unwrap(), config)
    };
    let random = summarise(&run_random_episodes(&config, &opts).unwrap(), &opts);
    (report, random)
}

#[test]
fn every_shipped_config_has_a_small_zoo_policy() {
    let index = index();
    let listed: Vec<&str> = index.policy.iter().map(|e| e.config.as_str()).collect();
    for name in shipped_configs() {
        assert!(
            listed.contains(&name.as_str()),
            "configs/{name}.toml has no zoo policy in zoo/index.toml (python3 zoo/build.py --bin \
             target/release/flightschool --only {name})"
        );
    }
    let mut total = 0;
    for e in &index.policy {
        let path: PathBuf = root().join("zoo").join(&e.file);
        let bytes = std::fs::metadata(&path)
            .unwrap_or_else(|_| panic!("{} is missing", path.display()))
            .len();
        assert!(bytes < 256 << 10, "{}: {bytes} bytes", path.display());
        total += bytes;
    }
    assert!(total < 2 << 20, "the zoo holds {total} bytes");
}

#[test]
fn every_zoo_policy_loads_and_meets_its_figure() {
    let mut failures = Vec::new();
    for e in index().policy {
        let (report, random) = evaluate_with_random(&root().join("zoo").join(&e.file));
        // The same episodes as the figure: on this build the same number; the margin is for
        // another CPU, whose float rounding may turn an episode or two.
        let (got, floor, random) = match e.measure.as_str() {
            "success" => (report.success_rate, e.figure - 0.03, random.success_rate),
            "targets" => (
                report.mean_targets,
                e.figure - (0.05 * e.figure).max(0.05),
                random.mean_targets,
            ),
            other => panic!("{}: unknown measure {other}", e.file),
        };
        println!(
            "{}: {} {got:.3} (figure {:.3}, random {random:.3})",
            e.file, e.measure, e.figure
        );
        if got < floor || floor <= random {
            failures.push(format!(
                "{}: {} {got:.3} on {EPISODES} held-out episodes; it must reach {floor:.3} (its \
                 figure is {:.3}), and that must beat the random policy's {random:.3}",
                e.file, e.measure, e.figure
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
