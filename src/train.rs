//! The `train` command's body: config → world, policy, algorithm → update loop with logging,
//! periodic held-out evaluation, checkpoints, and the learning-curve plot.

use crate::algos::make_algorithm;
use crate::checkpoint::{load_policy, save_policy};
use crate::config::Config;
use crate::eval::{evaluate, EvalOptions, EvalReport};
use crate::metrics::{CsvLog, EpisodeWindow, MetricsRow};
use crate::policy::ActorCritic;
use crate::worlds::{make_world, VecEnv};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// How to run `train` beyond what the config says.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Run directory; default `<train.run_root>/<env>-<algo>-s<seed>`.
    pub run_dir: Option<PathBuf>,
    /// Continue from this checkpoint's weights, normaliser and step count.
    pub resume: Option<PathBuf>,
    /// Show a progress bar.
    pub progress: bool,
    /// Set from outside (Ctrl-C) to stop after the current update; the run still saves.
    pub stop: Option<Arc<AtomicBool>>,
    /// Incremented by the env steps of each update (a sweep's overall progress bar).
    pub step_counter: Option<Arc<AtomicU64>>,
}

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall-clock seconds of the training loop.
    pub wall_s: f64,
    /// Whether Ctrl-C stopped the run early.
    pub interrupted: bool,
    /// Held-out evaluation of the final policy.
    pub final_eval: EvalReport,
    /// Best held-out success rate seen (its policy is `best.safetensors`).
    pub best_success_rate: f64,
    /// The per-update metrics.
    pub rows: Vec<MetricsRow>,
}

/// Default run directory name: `<world label>-<algo>-s<seed>` under `train.run_root`.
pub fn default_run_dir(config: &Config) -> PathBuf {
    Path::new(&config.train.run_root).join(format!(
        "{}-{}-s{}",
        config.world_label(),
        config.train.algo.as_str(),
        config.train.seed
    ))
}

/// Creates the run directory (`--run-dir` or the default) and writes the resolved config into it.
pub fn prepare_run_dir(config: &Config, opts: &TrainOptions) -> Result<PathBuf> {
    let run_dir = opts
        .run_dir
        .clone()
        .unwrap_or_else(|| default_run_dir(config));
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("{}: cannot create run directory", run_dir.display()))?;
    std::fs::write(run_dir.join("config.toml"), config.to_toml())
        .with_context(|| format!("{}: cannot write config.toml", run_dir.display()))?;
    Ok(run_dir)
}

/// Builds the seeded policy and vectorised world of a run.
pub fn build(config: &Config) -> Result<(ActorCritic, VecEnv, ChaCha8Rng)> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed);
    let worlds: Vec<_> = (0..config.env.num_envs)
        .map(|_| make_world(config))
        .collect();
    let env = VecEnv::new(worlds, rng.random());
    let policy = ActorCritic::new(&config.policy, env.obs_dim(), env.action_space(), &mut rng)?;
    Ok((policy, env, rng))
}

/// Trains as `config` says, writing the run directory. See the module docs.
pub fn train(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
    if config.train.algo == crate::config::AlgoName::Mc {
        return crate::tabular::train_mc(config, opts);
    }
    let run_dir = prepare_run_dir(config, opts)?;

    let (mut policy, mut env, mut rng) = build(config)?;
    let mut env_steps = 0u64;
    if let Some(path) = &opts.resume {
        let (loaded, loaded_cfg, ckpt) = load_policy(path)?;
        if loaded_cfg.world_label() != config.world_label() || loaded_cfg.policy != config.policy {
            bail!(
                "{}: --resume needs the same world, vehicle and [policy] section as the config",
                path.display()
            );
        }
        for (name, tensor) in loaded.named_tensors()? {
            let values: Vec<f32> = tensor.flatten_all()?.to_vec1()?;
            policy.set_tensor(&name, &values)?;
        }
        env_steps = ckpt.meta("env_steps")?.parse().unwrap_or(0);
    }
    let mut algo = make_algorithm(config, &policy)?;
    let mut log = CsvLog::create(&run_dir.join("metrics.csv"))
        .with_context(|| format!("{}: cannot write metrics.csv", run_dir.display()))?;

    let total = config.train.total_steps;
    let bar = crate::progress::bar(total, "steps", opts.progress);
    let eval_opts = EvalOptions {
        episodes: config.train.eval_episodes,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: 16,
    };
    let best_path = run_dir.join("best.safetensors");
    let mut best = -1.0f64;
    let mut window = EpisodeWindow::default();
    let mut rows = Vec::new();
    let mut next_eval = if config.train.eval_every > 0 {
        env_steps + config.train.eval_every
    } else {
        u64::MAX
    };
    let start = Instant::now();
    let start_steps = env_steps;
    let mut interrupted = false;
    while env_steps < total {
        if opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
            interrupted = true;
            break;
        }
        let progress = env_steps as f64 / total as f64;
        let update = algo.update(&mut env, &mut policy, &mut rng, progress)?;
        env_steps += update.env_steps;
        if let Some(c) = &opts.step_counter {
            c.fetch_add(update.env_steps, Ordering::Relaxed);
        }
        window.extend(&update.episodes);
        let (mean_return, success_rate, mean_length) = window.means();
        let wall = start.elapsed().as_secs_f64();
        let mut row = MetricsRow {
            env_steps,
            episodes: window.total,
            mean_return,
            success_rate,
            mean_length,
            mean_targets: window.mean_targets(),
            stats: update.stats,
            steps_per_second: ((env_steps - start_steps) as f64 / wall.max(1e-9)) as f32,
            wall_s: wall as f32,
            eval_success_rate: None,
        };
        if env_steps >= next_eval {
            next_eval += config.train.eval_every;
            let report = evaluate(&mut policy, config, &eval_opts)?;
            row.eval_success_rate = Some(report.success_rate as f32);
            if report.success_rate >= best {
                best = report.success_rate;
                save_policy(&best_path, &policy, config, env_steps)?;
            }
        }
        log.write(&row)
            .with_context(|| format!("{}: cannot write metrics.csv", run_dir.display()))?;
        bar.set_position(env_steps.min(total));
        bar.set_message(format!(
            "return {:8.2}  success {:5.1}%{}",
            mean_return,
            100.0 * success_rate,
            row.eval_success_rate
                .map(|v| format!("  held-out {:5.1}%", 100.0 * v))
                .unwrap_or_default()
        ));
        rows.push(row);
    }
    let wall_s = start.elapsed().as_secs_f64();
    bar.finish_and_clear();

    save_policy(
        &run_dir.join("final.safetensors"),
        &policy,
        config,
        env_steps,
    )?;
    let final_eval = evaluate(&mut policy, config, &eval_opts)?;
    if final_eval.success_rate >= best {
        best = final_eval.success_rate;
        save_policy(&best_path, &policy, config, env_steps)?;
    }
    if let Some(last) = rows.last_mut() {
        last.eval_success_rate = Some(final_eval.success_rate as f32);
    }
    let title = format!(
        "{} / {} / seed {}",
        config.env.name.as_str(),
        config.train.algo.as_str(),
        config.train.seed
    );
    crate::plot::learning_curves(&run_dir.join("curves.svg"), &title, &rows)
        .map_err(|e| anyhow::anyhow!("{}: cannot draw curves.svg: {e}", run_dir.display()))?;
    Ok(TrainReport {
        run_dir,
        env_steps,
        wall_s,
        interrupted,
        final_eval,
        best_success_rate: best,
        rows,
    })
}
