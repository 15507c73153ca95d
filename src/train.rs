//! The `train` command's body: config → world, policy, algorithm → update loop with logging,
//! periodic held-out evaluation, checkpoints, and the learning-curve plot.

use crate::algos::make_algorithm;
use crate::checkpoint::{load_policy, save_policy};
use crate::config::Config;
use crate::eval::{evaluate, EvalOptions};
use crate::metrics::{CsvLog, EpisodeWindow, MetricsRow};
use crate::policy::ActorCritic;
use crate::worlds::{make_world, VecEnv};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::Ordering;
use std::time::Instant;

pub use crate::run_dir::{default_run_dir, prepare_run_dir, TrainOptions, TrainReport};

/// Builds the seeded policy and vectorised world of a run.
pub fn build(config: &Config) -> Result<(ActorCritic, VecEnv, ChaCha8Rng)> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed);
    let worlds: Vec<_> = (0..config.env.num_envs)
        .map(|_| make_world(config))
        .collect();
    let env = VecEnv::new(worlds, rng.random());
    let mut policy = ActorCritic::new(&config.policy, env.obs_dim(), env.action_space(), &mut rng)?;
    policy.fused = config.train.fused;
    Ok((policy, env, rng))
}

/// Trains as `config` says, writing the run directory: the one entry of both training paths
/// (the tabular `mc` goes to [`crate::tabular::train_mc`], every network algorithm to
/// [`train_network`]).
pub fn train(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
    if config.train.algo.is_tabular() {
        crate::tabular::train_mc(config, opts)
    } else {
        train_network(config, opts)
    }
}

/// The network training loop (see the module docs).
pub fn train_network(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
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
        let steps = ckpt.meta("env_steps")?;
        env_steps = steps.parse().with_context(|| {
            format!(
                "{}: metadata env_steps `{steps}` is not a step count",
                path.display()
            )
        })?;
    }
    let mut algo = make_algorithm(config, &policy)?;
    let mut log = CsvLog::create_with_terms(&run_dir.join("metrics.csv"), env.reward_terms())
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
            terms: window.term_means(env.reward_terms()),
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
    crate::viz::learning_curves(&run_dir.join("curves.svg"), &title, &rows)?;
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
