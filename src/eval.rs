//! Evaluation: run a policy for a fixed set of held-out episodes and summarise how they ended.

use crate::config::Config;
use crate::parallel::Lanes;
use crate::policy::ActorCritic;
use crate::progress::Progress;
use crate::worlds::{
    make_world, ActionSpace, EpisodeRecord, Info, Outcome, TouchdownStats, TrackingStats, VecEnv,
};
use candle_core::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::Arc;

/// How to evaluate.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Number of episodes.
    pub episodes: usize,
    /// Seed of the evaluation episodes (and of action sampling when stochastic).
    pub seed: u64,
    /// Sample actions instead of taking the deterministic ones.
    pub stochastic: bool,
    /// Worlds stepped side by side.
    pub num_envs: usize,
    /// The threads the worlds step on (`None`: the calling thread). The episodes are the same
    /// on any number.
    pub lanes: Option<Arc<Lanes>>,
    /// Counts finished episodes (`eval`'s progress); `None`: silent.
    pub progress: Option<Progress>,
}

/// Worlds that held-out evaluation steps side by side.
pub const EVAL_WORLDS: usize = 16;
/// Mixed into an evaluation's seed to seed the generator that samples a policy's actions
/// (`--stochastic`): `eval`, replays and the tabular evaluation use it, so they fly the same
/// episodes.
pub const POLICY_ACTION_SALT: u64 = 0x5A5A;
/// Mixed into an evaluation's seed to seed the uniformly random policy (`eval --random`).
pub const RANDOM_ACTION_SALT: u64 = 0xA11CE;

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            episodes: 200,
            seed: 0,
            stochastic: false,
            num_envs: EVAL_WORLDS,
            lanes: None,
            progress: None,
        }
    }
}

impl EvalOptions {
    /// These options with the worlds stepping on `threads` threads (one: the calling thread).
    pub fn on_threads(mut self, threads: usize) -> Result<EvalOptions> {
        if threads > 1 {
            let lanes = Lanes::new(threads).map_err(candle_core::Error::msg)?;
            self.lanes = Some(Arc::new(lanes));
        }
        Ok(self)
    }
}

/// One evaluated episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeResult {
    /// The episode's seed.
    pub seed: u64,
    /// Undiscounted return.
    pub ret: f32,
    /// Control steps.
    pub length: u32,
    /// How it ended.
    #[serde(serialize_with = "outcome_name")]
    pub outcome: Outcome,
    /// Success by the world's definition.
    pub success: bool,
    /// Targets (goals, waypoints) reached in the episode, for worlds that have them.
    pub targets: u32,
    /// Distance to the goal at the episode's end, m, for worlds that report one.
    pub final_distance: Option<f32>,
    /// How closely the episode followed its reference, for worlds that have one (`track3d`).
    pub tracking: Option<TrackingStats>,
    /// The episode's last touchdown, for worlds that land (`delivery3d`).
    pub touchdown: Option<TouchdownStats>,
}

impl EpisodeResult {
    /// Episode `seed`, which returned `ret` over `length` steps and ended with `last`.
    pub fn ended(seed: u64, ret: f32, length: u32, last: &Info) -> EpisodeResult {
        let r = EpisodeRecord::ended(ret, length, last);
        EpisodeResult {
            seed,
            ret,
            length,
            outcome: r.outcome,
            success: r.success,
            targets: r.targets,
            final_distance: last.distance,
            tracking: last.tracking,
            touchdown: last.touchdown,
        }
    }
}

fn outcome_name<S: serde::Serializer>(o: &Outcome, s: S) -> std::result::Result<S::Ok, S::Error> {
    s.serialize_str(o.as_str())
}

/// The evaluation summary (`eval --json`).
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: usize,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
    /// Standard deviation of the return.
    pub std_return: f64,
    /// Mean episode length in control steps.
    pub mean_length: f64,
    /// Fraction that crashed or collided.
    pub crash_rate: f64,
    /// Fraction that hit the time limit.
    pub timeout_rate: f64,
    /// Fraction of each outcome.
    pub outcomes: BTreeMap<&'static str, f64>,
    /// Mean number of targets reached per episode (0 in worlds without targets).
    pub mean_targets: f64,
    /// Fraction of episodes by number of targets reached (empty in worlds without targets).
    pub targets_reached: BTreeMap<u32, f64>,
    /// Mean over the episodes of each one's position RMSE after its settling time, m (worlds
    /// with a moving reference: `track3d`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_rmse_m: Option<f64>,
    /// Median of the episodes' position RMSE, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_position_rmse_m: Option<f64>,
    /// Mean of the episodes' largest position error after settling, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_error_m: Option<f64>,
    /// Largest position error of any episode after settling, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worst_error_m: Option<f64>,
    /// Mean speed flown after settling, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_speed_mps: Option<f64>,
    /// Median speed at touchdown over the episodes that touched down, m/s (worlds that land:
    /// `delivery3d`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_touchdown_speed_mps: Option<f64>,
    /// Median horizontal distance of those touchdowns from the pad's centre, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_touchdown_distance_m: Option<f64>,
    /// Median speed at touchdown over the delivered episodes, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_delivered_touchdown_speed_mps: Option<f64>,
    /// Median distance from the pad's centre over the delivered episodes, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub median_delivered_touchdown_distance_m: Option<f64>,
    /// Whether actions were deterministic.
    pub deterministic: bool,
    /// The evaluation seed.
    pub seed: u64,
}

/// Seed of evaluation episode `k`: a stream separate from the training spawns (those are drawn
/// from ChaCha generators seeded by the run seed), so evaluation episodes are held out.
pub fn eval_episode_seed(seed: u64, k: u64) -> u64 {
    let mut z = seed
        .wrapping_add(0xE7A1_5EED_0000_0000)
        .wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs `opts.episodes` episodes of the world in `config` with `policy`.
pub fn run_episodes(
    policy: &mut ActorCritic,
    config: &Config,
    opts: &EvalOptions,
) -> Result<Vec<EpisodeResult>> {
    run_episodes_with(config, opts, &mut policy_actor(policy, opts))
}

/// `policy` as the action chooser of an evaluation (`opts.stochastic`: sampled actions, from a
/// generator seeded by `opts.seed` and [`POLICY_ACTION_SALT`]; otherwise the deterministic
/// ones): what [`run_episodes`] and the replays fly.
///
/// Each world's row goes through the networks on its own. A matrix product's kernel depends on
/// how many rows it multiplies, so a row's actions batched with 15 others differ from its
/// actions alone in the last bits, and a flight near the edge of its outcome can end
/// otherwise: row by row, an episode flies the same in `eval`, in a replay (one world) and on
/// any batching, as a deployed policy flies it (one observation at a time).
pub fn policy_actor<'a>(
    policy: &'a mut ActorCritic,
    opts: &EvalOptions,
) -> impl FnMut(&[f32], &mut Vec<f32>) -> Result<()> + 'a {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ POLICY_ACTION_SALT);
    let (mut obs, mut row_actions) = (Vec::new(), Vec::new());
    let deterministic = !opts.stochastic;
    move |raw, actions| {
        actions.clear();
        for row in raw.chunks(policy.obs_dim.max(1)) {
            policy.act_env(
                row,
                false,
                deterministic,
                &mut rng,
                &mut obs,
                &mut row_actions,
            )?;
            actions.extend_from_slice(&row_actions);
        }
        Ok(())
    }
}

/// Runs episodes with a uniformly random policy (each bit on with p = ½, throttles uniform in
/// their bounds, choices uniform): the baseline a learning test must beat.
pub fn run_random_episodes(config: &Config, opts: &EvalOptions) -> Result<Vec<EpisodeResult>> {
    run_episodes_with(config, opts, &mut random_policy(config, opts))
}

/// The uniformly random policy of [`run_random_episodes`] (and of `eval --random`'s replay):
/// [`random_actor`] for the world of `config`, seeded by `opts.seed` and [`RANDOM_ACTION_SALT`].
pub fn random_policy(
    config: &Config,
    opts: &EvalOptions,
) -> impl FnMut(&[f32], &mut Vec<f32>) -> Result<()> {
    let world = make_world(config);
    random_actor(
        world.action_space(),
        world.obs_dim(),
        opts.seed ^ RANDOM_ACTION_SALT,
    )
}

/// A uniformly random action chooser (each bit on with p = ½, throttles uniform in their
/// bounds, choices uniform) for worlds of `obs_dim` observations and action space `space`,
/// drawing from a generator seeded by `seed`, world by world: the one way random actions are
/// drawn (evaluation's baseline, replays, `bench`).
pub fn random_actor(
    space: ActionSpace,
    obs_dim: usize,
    seed: u64,
) -> impl FnMut(&[f32], &mut Vec<f32>) -> Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    move |raw, actions| {
        let n = raw.len() / obs_dim;
        actions.clear();
        for _ in 0..n {
            match &space {
                ActionSpace::MultiBinary(k) => {
                    actions.extend((0..*k).map(|_| rng.random_bool(0.5) as u8 as f32))
                }
                ActionSpace::Box { low, high } => {
                    actions.extend(low.iter().zip(high).map(|(l, h)| rng.random_range(*l..=*h)))
                }
                ActionSpace::Discrete(k) => actions.push(rng.random_range(0..*k) as f32),
            }
        }
        Ok(())
    }
}

/// Chooses every world's action: `act(raw observations, actions out)`.
pub type ActFn<'a> = dyn FnMut(&[f32], &mut Vec<f32>) -> Result<()> + 'a;

/// The shared episode loop, with `act` choosing the actions.
pub fn run_episodes_with(
    config: &Config,
    opts: &EvalOptions,
    act: &mut ActFn<'_>,
) -> Result<Vec<EpisodeResult>> {
    let n = opts.num_envs.clamp(1, opts.episodes.max(1));
    let config = &config.for_evaluation();
    let mut env = VecEnv::from_config(config, n, opts.seed, opts.lanes.clone());
    let mut current: Vec<Option<(u64, f32, u32)>> = vec![None; n];
    let mut next = 0u64;
    for (i, slot) in current.iter_mut().enumerate() {
        if (next as usize) < opts.episodes {
            let s = eval_episode_seed(opts.seed, next);
            env.reset_world(i, s);
            *slot = Some((s, 0.0, 0));
            next += 1;
        }
    }
    let mut results = Vec::with_capacity(opts.episodes);
    let mut actions = Vec::new();
    while current.iter().any(Option::is_some) {
        act(&env.obs, &mut actions)?;
        env.step(&actions);
        for (i, slot) in current.iter_mut().enumerate() {
            let Some((s, ret, len)) = slot.as_mut() else {
                continue;
            };
            let step = env.steps[i];
            *ret += step.reward;
            *len += 1;
            if step.terminated || step.truncated {
                results.push(EpisodeResult::ended(*s, *ret, *len, &step.info));
                if let Some(progress) = &opts.progress {
                    progress.inc(1);
                }
                if (next as usize) < opts.episodes {
                    let s = eval_episode_seed(opts.seed, next);
                    env.reset_world(i, s);
                    *slot = Some((s, 0.0, 0));
                    next += 1;
                } else {
                    *slot = None;
                }
            }
        }
    }
    results.sort_by_key(|r| r.seed);
    Ok(results)
}

/// Summarises episodes into the `eval` report.
pub fn summarise(results: &[EpisodeResult], opts: &EvalOptions) -> EvalReport {
    let n = results.len().max(1) as f64;
    let mean_return = results.iter().map(|r| r.ret as f64).sum::<f64>() / n;
    let var = results
        .iter()
        .map(|r| (r.ret as f64 - mean_return).powi(2))
        .sum::<f64>()
        / n;
    let rate =
        |f: &dyn Fn(&EpisodeResult) -> bool| results.iter().filter(|r| f(r)).count() as f64 / n;
    let outcomes = Outcome::ALL
        .iter()
        .map(|&o| (o.as_str(), rate(&|r| r.outcome == o)))
        .filter(|(_, v)| *v > 0.0)
        .collect();
    EvalReport {
        episodes: results.len(),
        success_rate: rate(&|r| r.success),
        mean_return,
        std_return: var.sqrt(),
        mean_length: results.iter().map(|r| r.length as f64).sum::<f64>() / n,
        crash_rate: rate(&|r| matches!(r.outcome, Outcome::Crashed | Outcome::Collided)),
        timeout_rate: rate(&|r| r.outcome == Outcome::Timeout),
        outcomes,
        mean_targets: results.iter().map(|r| r.targets as f64).sum::<f64>() / n,
        targets_reached: if results.iter().any(|r| r.targets > 0) {
            let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
            for r in results {
                *counts.entry(r.targets).or_insert(0) += 1;
            }
            counts.into_iter().map(|(k, c)| (k, c as f64 / n)).collect()
        } else {
            BTreeMap::new()
        },
        position_rmse_m: mean_of(results, |t| t.rmse),
        median_position_rmse_m: median_of(results, |t| t.rmse),
        max_error_m: mean_of(results, |t| t.max_error),
        worst_error_m: tracked(results, |t| t.max_error)
            .into_iter()
            .reduce(f64::max),
        mean_speed_mps: mean_of(results, |t| t.mean_speed),
        median_touchdown_speed_mps: median(touchdowns(results, false, |t| t.speed)),
        median_touchdown_distance_m: median(touchdowns(results, false, |t| t.distance)),
        median_delivered_touchdown_speed_mps: median(touchdowns(results, true, |t| t.speed)),
        median_delivered_touchdown_distance_m: median(touchdowns(results, true, |t| t.distance)),
        deterministic: !opts.stochastic,
        seed: opts.seed,
    }
}

/// `field` of every episode that reports tracking statistics.
fn tracked(results: &[EpisodeResult], field: fn(&TrackingStats) -> f32) -> Vec<f64> {
    results
        .iter()
        .filter_map(|r| r.tracking.as_ref().map(|t| field(t) as f64))
        .collect()
}

/// The mean of `field` over the episodes that report tracking statistics (`None` without any).
fn mean_of(results: &[EpisodeResult], field: fn(&TrackingStats) -> f32) -> Option<f64> {
    let v = tracked(results, field);
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// `field` of every episode's touchdown (only the delivered episodes' with `delivered`).
fn touchdowns(
    results: &[EpisodeResult],
    delivered: bool,
    field: fn(&TouchdownStats) -> f32,
) -> Vec<f64> {
    results
        .iter()
        .filter(|r| !delivered || r.outcome == Outcome::Delivered)
        .filter_map(|r| r.touchdown.as_ref().map(|t| field(t) as f64))
        .collect()
}

/// The median of `field` over the episodes that report tracking statistics.
fn median_of(results: &[EpisodeResult], field: fn(&TrackingStats) -> f32) -> Option<f64> {
    median(tracked(results, field))
}

/// The median of `v` (`None` when empty).
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

/// Runs and summarises in one call.
pub fn evaluate(
    policy: &mut ActorCritic,
    config: &Config,
    opts: &EvalOptions,
) -> Result<EvalReport> {
    let results = run_episodes(policy, config, opts)?;
    Ok(summarise(&results, opts))
}
