//! The `train` command's body: config → world, policy, algorithm → update loop with logging,
//! periodic held-out evaluation, checkpoints, the training state that `--resume` continues
//! from exactly (see [`state`] for the contract), a guard that stops a diverging run, and the
//! learning-curve plot.

use crate::algos::{make_algorithm, Algorithm};
use crate::checkpoint::{load_policy, save_policy};
use crate::config::Config;
use crate::eval::{evaluate, EvalOptions, EvalReport};
use crate::metrics::{read_metrics_with_terms, CsvLog, MetricsRow, UpdateStats};
use crate::parallel::Lanes;
use crate::policy::ActorCritic;
use crate::progress::Progress;
use crate::tensorboard::EventWriter;
use crate::worlds::VecEnv;
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

pub mod state;
use state::{LoopState, RunParts, STATE_FILE};

pub use crate::run_dir::{
    default_run_dir, holds_run, prepare_run_dir, resolve_run_dir, Fault, TrainOptions, TrainReport,
};

/// Builds the seeded policy and vectorised world of a run; the worlds step, and the gradients
/// are computed, on `train.threads` threads.
pub fn build(config: &Config) -> Result<(ActorCritic, VecEnv, ChaCha8Rng)> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed);
    let lanes = Lanes::new(config.train.threads).map_err(anyhow::Error::msg)?;
    let env = VecEnv::from_config(
        config,
        config.env.num_envs,
        rng.random(),
        Some(Arc::new(lanes)),
    );
    let mut policy = ActorCritic::for_algo(
        &config.policy,
        config.train.algo,
        env.obs_dim(),
        env.action_space(),
        &mut rng,
    )?;
    policy.fused = config.train.fused;
    Ok((policy, env, rng))
}

/// Trains as `config` says, writing the run directory: the one entry of both training paths
/// (the tabular `mc` goes to [`crate::tabular::train_mc`], every network algorithm to
/// [`train_network`]).
pub fn train(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
    if config.train.algo.is_tabular() {
        if opts.resume {
            bail!("--resume: the tabular `mc` trainer saves no training state; train it again (it takes seconds)");
        }
        crate::tabular::train_mc(config, opts)
    } else {
        train_network(config, opts)
    }
}

/// The network training loop (see the module docs): set up or resume, update until the step
/// budget is spent (or the run is stopped), write the final files.
pub fn train_network(config: &Config, opts: &TrainOptions) -> Result<TrainReport> {
    let mut run = Run::start(config, opts)?;
    while run.lp.env_steps < config.train.total_steps {
        if opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst)) {
            run.interrupted = true;
            break;
        }
        run.update()?;
    }
    run.finish()
}

/// A network run under way: what it trains, where it writes, and where its loop stands.
struct Run<'a> {
    config: &'a Config,
    opts: &'a TrainOptions,
    run_dir: PathBuf,
    state_path: PathBuf,
    metrics_path: PathBuf,
    best_path: PathBuf,
    policy: ActorCritic,
    env: VecEnv,
    rng: ChaCha8Rng,
    algo: Box<dyn Algorithm>,
    lp: LoopState,
    log: CsvLog,
    /// The metrics rows so far (for the learning-curve plot and the report).
    rows: Vec<MetricsRow>,
    bar: Progress,
    /// The TensorBoard event file (`train.tensorboard`).
    events: Option<EventWriter>,
    eval_opts: EvalOptions,
    /// When this session started, and the env steps it started from.
    start: Instant,
    start_steps: u64,
    /// The env steps of the last saved state.
    last_state: Option<u64>,
    interrupted: bool,
    /// Whether the run saves training states (the fused path only).
    stateful: bool,
}

impl<'a> Run<'a> {
    /// Set-up: the run directory, the seeded policy, worlds and algorithm, then either the saved
    /// state (`--resume`) or a fresh loop (from `--init-from`'s weights when given).
    fn start(config: &'a Config, opts: &'a TrainOptions) -> Result<Run<'a>> {
        let run_dir = prepare_run_dir(config, opts)?;
        let (mut policy, mut env, mut rng) = build(config)?;
        let mut algo = make_algorithm(config, &policy)?;
        let state_path = run_dir.join(STATE_FILE);
        let metrics_path = run_dir.join("metrics.csv");
        let resuming = opts.resume && state_path.exists();
        let (lp, log, rows) = if resuming {
            let parts = RunParts {
                policy: &mut policy,
                algo: algo.as_mut(),
                env: &mut env,
                rng: &mut rng,
            };
            resume(&run_dir, config, parts)?
        } else {
            let fresh = fresh(config, opts, &metrics_path, &mut policy, env.reward_terms())?;
            // The worlds' first episodes fly the curriculum's strength, not the full ranges.
            env.restart_at_strength(config.randomize.strength_at(fresh.0.env_steps));
            fresh
        };
        let total = config.train.total_steps;
        let bar = Progress::detect(total, "steps", opts.progress, config.train.progress_every_s);
        bar.start_at(lp.env_steps.min(total));
        let events = if config.train.tensorboard {
            Some(EventWriter::create(
                &run_dir,
                resuming.then_some(lp.env_steps),
            )?)
        } else {
            None
        };
        // The plain reference path's optimiser (candle-optimisers) keeps its moments private, so
        // only the fused path saves a training state.
        let stateful = config.train.fused;
        if !stateful && opts.resume {
            bail!(
                "{}: --resume needs train.fused = true (the plain path saves no training state)",
                run_dir.display()
            );
        }
        let lanes = env.lanes().clone();
        Ok(Run {
            config,
            opts,
            best_path: run_dir.join("best.safetensors"),
            state_path,
            metrics_path,
            start_steps: lp.env_steps,
            last_state: resuming.then_some(lp.env_steps),
            run_dir,
            policy,
            env,
            rng,
            algo,
            lp,
            log,
            rows,
            bar,
            events,
            eval_opts: eval_options(config, lanes),
            start: Instant::now(),
            interrupted: false,
            stateful,
        })
    }

    /// The loop's body: one update, the divergence guard, a metrics row (with the periodic
    /// evaluation), the periodic state, the progress bar.
    fn update(&mut self) -> Result<()> {
        let progress = self.lp.env_steps as f64 / self.config.train.total_steps as f64;
        let strength = self.config.randomize.strength_at(self.lp.env_steps);
        self.env.set_randomize_strength(strength);
        let update = self
            .algo
            .update(&mut self.env, &mut self.policy, &mut self.rng, progress)?;
        self.lp.env_steps += update.env_steps;
        self.lp.updates += 1;
        self.inject_fault()?;
        self.stop_if_diverged(&update.stats)?;
        if let Some(c) = &self.opts.step_counter {
            c.fetch_add(update.env_steps, Ordering::Relaxed);
        }
        self.lp.window.extend(&update.episodes);
        let mut row = self.metrics_row(update.stats);
        if let Some(report) = self.evaluate_periodically()? {
            row.eval_success_rate = Some(report.success_rate as f32);
            row.eval_mean_return = Some(report.mean_return as f32);
        }
        self.log
            .write(&row)
            .with_context(|| format!("{}: cannot write", self.metrics_path.display()))?;
        if let Some(events) = &mut self.events {
            events.row(&row)?;
        }
        if self.stateful && self.lp.env_steps >= self.lp.next_checkpoint {
            self.lp.next_checkpoint += self.config.train.checkpoint_every;
            self.last_state = Some(self.save_state()?);
        }
        self.show(&row);
        self.rows.push(row);
        Ok(())
    }

    /// The test hook [`Fault`]: after its update the policy's first parameter vector turns NaN.
    fn inject_fault(&mut self) -> Result<()> {
        if self.opts.fault == Some(Fault::NanAfterUpdate(self.lp.updates)) {
            let var = &self.policy.vars()[0];
            var.set(&var.as_tensor().affine(0.0, f64::NAN)?)?;
        }
        Ok(())
    }

    /// The divergence guard: stops the run with one line when the update left a non-finite
    /// loss, gradient norm or parameter, before anything of it is saved.
    fn stop_if_diverged(&self, stats: &UpdateStats) -> Result<()> {
        let Some(problem) = non_finite(stats, &self.policy)? else {
            return Ok(());
        };
        bail!(
            "{}: update {} (env step {}): {problem}; training stopped. {}; \
             best.safetensors is untouched. Lower the learning rate or tighten \
             max_grad_norm and train again",
            self.run_dir.display(),
            self.lp.updates,
            self.lp.env_steps,
            match self.last_state {
                Some(n) => format!(
                    "The last good state is {} (env step {n})",
                    self.state_path.display()
                ),
                None => "No state was saved yet".to_string(),
            }
        );
    }

    /// This update's metrics row (without the evaluation).
    fn metrics_row(&self, stats: UpdateStats) -> MetricsRow {
        let lp = &self.lp;
        let (mean_return, success_rate, mean_length) = lp.window.means();
        let session = self.start.elapsed().as_secs_f64();
        MetricsRow {
            env_steps: lp.env_steps,
            episodes: lp.window.total,
            mean_return,
            success_rate,
            mean_length,
            mean_targets: lp.window.mean_targets(),
            stats,
            steps_per_second: ((lp.env_steps - self.start_steps) as f64 / session.max(1e-9)) as f32,
            wall_s: (lp.wall_s + session) as f32,
            eval_success_rate: None,
            eval_mean_return: None,
            terms: lp.window.term_means(self.env.reward_terms()),
        }
    }

    /// Every `train.eval_every` steps: the held-out evaluation (and `best.safetensors` when
    /// it is the best so far); `None` between evaluations.
    fn evaluate_periodically(&mut self) -> Result<Option<EvalReport>> {
        if self.lp.env_steps < self.lp.next_eval {
            return Ok(None);
        }
        self.lp.next_eval += self.config.train.eval_every;
        let report = evaluate(&mut self.policy, self.config, &self.eval_opts)?;
        self.keep_if_best(report.success_rate)?;
        Ok(Some(report))
    }

    /// Saves the policy as `best.safetensors` when `success_rate` is at least the best so far.
    fn keep_if_best(&mut self, success_rate: f64) -> Result<()> {
        if success_rate >= self.lp.best {
            self.lp.best = success_rate;
            save_policy(
                &self.best_path,
                &self.policy,
                self.config,
                self.lp.env_steps,
            )?;
        }
        Ok(())
    }

    /// Saves the training state (after syncing the metrics it counts); returns its env steps.
    fn save_state(&mut self) -> Result<u64> {
        self.log
            .sync()
            .with_context(|| format!("{}: cannot write", self.metrics_path.display()))?;
        let mut saved = self.lp.clone();
        saved.metrics_bytes = self.log.bytes()?;
        saved.wall_s += self.start.elapsed().as_secs_f64();
        let parts = RunParts {
            policy: &mut self.policy,
            algo: self.algo.as_mut(),
            env: &mut self.env,
            rng: &mut self.rng,
        };
        state::save(&self.run_dir, self.config, &parts, &saved)?;
        self.lp.metrics_bytes = saved.metrics_bytes;
        Ok(self.lp.env_steps)
    }

    /// The progress display's message and position after `row`.
    fn show(&self, row: &MetricsRow) {
        let total = self.config.train.total_steps;
        self.bar.set_message(format!(
            "return {:.2}  success {:.1}%{}",
            row.mean_return,
            100.0 * row.success_rate,
            row.eval_success_rate
                .map(|v| format!("  held-out {:.1}%", 100.0 * v))
                .unwrap_or_default()
        ));
        self.bar.set_position(self.lp.env_steps.min(total));
    }

    /// The end of the run: the last state, then the final write-out.
    fn finish(mut self) -> Result<TrainReport> {
        if self.stateful {
            self.save_state()?;
        }
        let wall_s = self.lp.wall_s + self.start.elapsed().as_secs_f64();
        self.bar.finish();
        self.write_out(wall_s)
    }

    /// The final write-out: `final.safetensors`, the final held-out evaluation (and
    /// `best.safetensors` when it is the best), the learning curves, the report.
    fn write_out(mut self, wall_s: f64) -> Result<TrainReport> {
        let (config, env_steps) = (self.config, self.lp.env_steps);
        save_policy(
            &self.run_dir.join("final.safetensors"),
            &self.policy,
            config,
            env_steps,
        )?;
        let final_eval = evaluate(&mut self.policy, config, &self.eval_opts)?;
        self.keep_if_best(final_eval.success_rate)?;
        if let Some(last) = self.rows.last_mut() {
            last.eval_success_rate = Some(final_eval.success_rate as f32);
            last.eval_mean_return = Some(final_eval.mean_return as f32);
        }
        let title = format!(
            "{} / {} / seed {}",
            config.env.name.as_str(),
            config.train.algo.as_str(),
            config.train.seed
        );
        crate::viz::learning_curves(&self.run_dir.join("curves.svg"), &title, &self.rows)?;
        Ok(TrainReport {
            run_dir: self.run_dir,
            env_steps,
            wall_s,
            interrupted: self.interrupted,
            final_eval,
            best_success_rate: self.lp.best,
            rows: self.rows,
        })
    }
}

/// A fresh loop: from step 0, or from `--init-from`'s weights and step count, with a new
/// metrics log (columns for the reward `terms`).
fn fresh(
    config: &Config,
    opts: &TrainOptions,
    metrics_path: &Path,
    policy: &mut ActorCritic,
    terms: &[&str],
) -> Result<(LoopState, CsvLog, Vec<MetricsRow>)> {
    let env_steps = match &opts.init_from {
        Some(path) => init_from(path, config, policy)?,
        None => 0,
    };
    let log = CsvLog::create_with_terms(metrics_path, terms)
        .with_context(|| format!("{}: cannot write", metrics_path.display()))?;
    Ok((LoopState::fresh(config, env_steps), log, Vec::new()))
}

/// The held-out evaluation a run does, periodically and at its end.
/// Its worlds step on the training's `lanes` (both cores).
fn eval_options(config: &Config, lanes: Arc<Lanes>) -> EvalOptions {
    EvalOptions {
        episodes: config.train.eval_episodes,
        seed: config.train.seed.wrapping_add(1),
        stochastic: false,
        num_envs: crate::eval::EVAL_WORLDS,
        lanes: Some(lanes),
        progress: None,
    }
}

/// Restores the run in `run_dir` from its training state into `parts`, warning when its
/// episodes in progress replayed differently; returns the loop state, the reopened metrics log
/// and its rows so far.
fn resume(
    run_dir: &Path,
    config: &Config,
    parts: RunParts<'_>,
) -> Result<(LoopState, CsvLog, Vec<MetricsRow>)> {
    let state_path = run_dir.join(STATE_FILE);
    let metrics_path = run_dir.join("metrics.csv");
    let terms = parts.env.reward_terms();
    let snap = state::read(&state_path, config)?;
    let (lp, exact) = state::restore(&state_path, &snap, parts)?;
    if !exact {
        eprintln!(
            "warning: {}: the worlds' episodes in progress replayed differently (another \
             build or CPU?); the run continues, but not bit for bit",
            state_path.display()
        );
    }
    state::remove_stale_temporaries(run_dir);
    let log = CsvLog::resume(&metrics_path, lp.metrics_bytes)?;
    let rows = read_metrics_with_terms(&metrics_path, terms)?;
    Ok((lp, log, rows))
}

/// Fills `policy` with a policy file's weights and normaliser (`--init-from`), refusing one of
/// another world or architecture, or one that has trained the config's whole step budget;
/// returns the env steps the file had trained.
fn init_from(path: &Path, config: &Config, policy: &mut ActorCritic) -> Result<u64> {
    let (loaded, loaded_cfg, ckpt) = load_policy(path)?;
    if loaded_cfg.world_label() != config.world_label() || loaded_cfg.policy != config.policy {
        bail!(
            "{}: --init-from needs the same world, vehicle and [policy] section as the config",
            path.display()
        );
    }
    for (name, tensor) in loaded.named_tensors()? {
        let values: Vec<f32> = tensor.flatten_all()?.to_vec1()?;
        policy.set_tensor(&name, &values)?;
    }
    let steps = ckpt.meta("env_steps")?;
    let trained: u64 = steps.parse().with_context(|| {
        format!(
            "{}: metadata env_steps `{steps}` is not a step count",
            path.display()
        )
    })?;
    let total = config.train.total_steps;
    if trained >= total {
        bail!(
            "{}: --init-from: the file has trained {trained} env steps and train.total_steps is \
             {total}, so nothing is left to train (the count goes on from the file's); expected \
             a train.total_steps above {trained}",
            path.display()
        );
    }
    Ok(trained)
}

/// The first non-finite quantity of an update, described (`the gradient norm is NaN`), or
/// `None` when the losses, the gradient norm and every parameter are finite.
fn non_finite(stats: &UpdateStats, policy: &ActorCritic) -> Result<Option<String>> {
    let checks = [
        ("the policy loss", stats.policy_loss),
        ("the value loss", stats.value_loss),
        ("the entropy", stats.entropy),
        ("the gradient norm", stats.grad_norm),
    ];
    if let Some((what, v)) = checks.iter().find(|(_, v)| !v.is_finite()) {
        return Ok(Some(format!("{what} is {v}")));
    }
    Ok(policy
        .first_non_finite_var()?
        .map(|(i, bad)| format!("parameter vector {i} holds {bad} non-finite values")))
}
