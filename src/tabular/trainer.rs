//! The Monte Carlo trainer: `train` with `algo = "mc"` learns a Q-table over targets2d and writes
//! its run directory (config, episode log, table, curves).

use super::mc::{evaluate_table, save_table, McEpisode, McLearner};
use super::{check_world, rolling_mean, ROLLING_WINDOW};
use crate::config::Config;
use crate::eval::EvalOptions;
use crate::fsio::{self, Fixed};
use crate::run_dir::{prepare_run_dir, TrainOptions, TrainReport};
use crate::viz::{draw_panels, Line, Panel};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Trains a Q-table as `config` says (`mc.episodes` episodes; `train.total_steps` is not used),
/// writing `config.toml`, `episodes.csv`, `final.safetensors` (= `best.safetensors`: tabular runs
/// have no periodic evaluation) and `curves.svg` to the run directory.
pub fn train_mc(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
    check_world(config)?;
    let run_dir = prepare_run_dir(config, opts)?;
    let total = config.mc.episodes;
    let bar = crate::progress::Progress::detect(
        total,
        "episodes",
        opts.progress,
        config.train.progress_every_s,
    );
    let mut learner = McLearner::new(&config.targets2d, &config.mc, config.train.seed);
    let mut episodes: Vec<McEpisode> = Vec::with_capacity(total as usize);
    let start = Instant::now();
    let mut interrupted = false;
    for k in 0..total {
        if opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
            interrupted = true;
            break;
        }
        episodes.push(learner.run_episode());
        if k % 100 == 99 || k + 1 == total {
            let tail = &episodes[episodes.len().saturating_sub(ROLLING_WINDOW)..];
            let n = tail.len() as f32;
            bar.set_message(format!(
                "return {:8.2}  targets {:4.2}  ε {:.3}",
                tail.iter().map(|e| e.ret).sum::<f32>() / n,
                tail.iter().map(|e| e.targets as f32).sum::<f32>() / n,
                learner.epsilon
            ));
            bar.set_position(k + 1);
        }
    }
    write_episodes(&run_dir.join("episodes.csv"), &episodes)?;
    let wall_s = start.elapsed().as_secs_f64();
    bar.finish();

    let n_eps = episodes.len() as u64;
    for name in ["final.safetensors", "best.safetensors"] {
        save_table(
            &run_dir.join(name),
            &learner.table,
            config,
            learner.env_steps,
            n_eps,
        )?;
    }
    let eval_opts = EvalOptions {
        episodes: config.train.eval_episodes,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: 1,
        lanes: None,
        progress: None,
    };
    let final_eval = evaluate_table(&learner.table, config, &eval_opts);
    draw_curves(&run_dir.join("curves.svg"), &episodes, config.train.seed)?;
    Ok(TrainReport {
        run_dir,
        env_steps: learner.env_steps,
        wall_s,
        interrupted,
        best_success_rate: final_eval.success_rate,
        final_eval,
        rows: Vec::new(),
    })
}

/// The columns of `episodes.csv`, in order.
const EPISODE_COLUMNS: [&str; 6] = [
    "episode", "return", "length", "targets", "outcome", "epsilon",
];

/// One row of `episodes.csv`: a training episode.
#[derive(Serialize)]
struct EpisodeRow {
    episode: usize,
    #[serde(rename = "return")]
    ret: Fixed,
    length: u32,
    targets: u32,
    outcome: &'static str,
    epsilon: Fixed,
}

/// Writes `episodes.csv` (one row per training episode) atomically.
fn write_episodes(path: &Path, episodes: &[McEpisode]) -> Result<()> {
    let rows = episodes.iter().enumerate().map(|(k, e)| EpisodeRow {
        episode: k,
        ret: Fixed(e.ret as f64, 3),
        length: e.length,
        targets: e.targets,
        outcome: e.outcome.as_str(),
        epsilon: Fixed(e.epsilon as f64, 5),
    });
    fsio::write_atomic(path, fsio::csv_bytes(&EPISODE_COLUMNS, rows)?)
}

/// Draws `curves.svg`: rolling means of the return and of the targets reached, and ε, over the
/// training episodes of the run with `seed`.
fn draw_curves(path: &Path, episodes: &[McEpisode], seed: u64) -> Result<()> {
    let returns: Vec<f32> = episodes.iter().map(|e| e.ret).collect();
    let targets: Vec<f32> = episodes.iter().map(|e| e.targets as f32).collect();
    let eps: Vec<f32> = episodes.iter().map(|e| e.epsilon).collect();
    let window = ROLLING_WINDOW.min(episodes.len().max(1));
    let line = |v: &[f32], w: usize| Line {
        label: String::new(),
        points: rolling_mean(v, w)
            .into_iter()
            .enumerate()
            .map(|(i, y)| ((i + w) as f64, y))
            .collect(),
        band: Vec::new(),
    };
    let panel = |title: &str, l: Line| Panel {
        title: title.to_string(),
        x_label: "episode".to_string(),
        lines: vec![l],
    };
    let panels = [
        panel(
            &format!("return (rolling mean over {window})"),
            line(&returns, window),
        ),
        panel(
            &format!("targets reached (rolling mean over {window})"),
            line(&targets, window),
        ),
        panel("ε", line(&eps, 1)),
    ];
    let title = format!("targets2d / mc / seed {seed}");
    draw_panels(path, &title, &panels, 3)
}
