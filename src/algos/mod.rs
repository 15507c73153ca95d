//! Learning algorithms. Each reads top to bottom like its CleanRL counterpart: collect, compute
//! advantages, update, report.

pub mod a2c;
pub mod fused_optim;
pub mod gae;
pub mod off_policy;
pub mod on_policy;
pub mod optim;
pub mod ppo;
pub mod reinforce;
pub mod rollout;
pub mod sac;
pub mod td3;

pub use crate::metrics::UpdateStats;

use crate::config::{AlgoName, Config};
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::Result;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

/// Where an algorithm's time went, accumulated since it was built (for `flightschool bench`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Profile {
    /// Stepping the worlds (rapier).
    pub physics: Duration,
    /// The batched policy forward and sampling during rollouts.
    pub policy_act: Duration,
    /// Building the loss (forward pass in the graph) during updates.
    pub loss_forward: Duration,
    /// Back-propagation.
    pub backward: Duration,
    /// Gradient-norm computation and clipping.
    pub grad_clip: Duration,
    /// The optimiser's step.
    pub optimizer: Duration,
}

impl Profile {
    /// Field-wise sum.
    pub fn add(&self, o: &Profile) -> Profile {
        Profile {
            physics: self.physics + o.physics,
            policy_act: self.policy_act + o.policy_act,
            loss_forward: self.loss_forward + o.loss_forward,
            backward: self.backward + o.backward,
            grad_clip: self.grad_clip + o.grad_clip,
            optimizer: self.optimizer + o.optimizer,
        }
    }
}

/// The result of one update: env steps consumed, episodes finished, statistics.
#[derive(Debug, Clone, Default)]
pub struct Update {
    /// Environment steps (summed over worlds) collected for this update.
    pub env_steps: u64,
    /// Episodes that finished while collecting.
    pub episodes: Vec<EpisodeRecord>,
    /// Loss and optimiser statistics.
    pub stats: UpdateStats,
    /// PPO: the largest |ratio − 1| on the first minibatch of the first epoch, which is 0 up to
    /// float rounding (the policy has not moved yet, so the old log-probabilities the rollout
    /// stored must match the loss's); `None` for the algorithms without a ratio.
    pub first_ratio_deviation: Option<f32>,
}

/// A learner: one call collects experience with `policy` and improves it (on-policy: one
/// rollout and its update; off-policy: `n_steps` steps of every world with the gradient updates
/// they owe).
pub trait Algorithm {
    /// Collects a batch from `env` and updates `policy`; `progress` ∈ [0, 1] is the fraction of
    /// the run done (for learning-rate decay).
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        progress: f64,
    ) -> Result<Update>;

    /// Where the time went so far.
    fn profile(&self) -> Profile {
        Profile::default()
    }

    /// Saves what the learner carries from one update to the next (optimiser moments, reward
    /// normaliser) into `s`, for an exact resume.
    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()>;

    /// Restores what [`Algorithm::save_state`] saved.
    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()>;
}

/// Builds an algorithm from the run's config, with its optimiser over the policy's variables.
pub type Build = fn(&Config, &ActorCritic) -> Result<Box<dyn Algorithm>>;

/// The network algorithms, one registration line each. (The tabular `mc` has no network and
/// trains through `tabular::train_mc`.)
pub const REGISTRY: &[(AlgoName, Build)] = &[
    (AlgoName::Reinforce, reinforce::build),
    (AlgoName::A2c, a2c::build),
    (AlgoName::Ppo, ppo::build),
    (AlgoName::Sac, sac::build),
    (AlgoName::Td3, td3::build),
];

/// Builds the algorithm the config names, with its optimiser over `policy`'s variables.
pub fn make_algorithm(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    let name = config.train.algo;
    match REGISTRY.iter().find(|(n, _)| *n == name) {
        Some((_, build)) => build(config, policy),
        None => candle_core::bail!("`{}` is not a network algorithm", name.as_str()),
    }
}

/// 1 − Var(returns − values) / Var(returns); NaN-free (0 when the returns are constant).
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let n = returns.len() as f64;
    if n == 0.0 {
        return 0.0;
    }
    let mean = |x: &mut dyn Iterator<Item = f64>| x.sum::<f64>() / n;
    let mr = mean(&mut returns.iter().map(|&r| r as f64));
    let vr = mean(&mut returns.iter().map(|&r| (r as f64 - mr).powi(2)));
    let diffs: Vec<f64> = returns
        .iter()
        .zip(values)
        .map(|(&r, &v)| (r - v) as f64)
        .collect();
    let md = diffs.iter().sum::<f64>() / n;
    let vd = diffs.iter().map(|d| (d - md).powi(2)).sum::<f64>() / n;
    if vr == 0.0 {
        0.0
    } else {
        (1.0 - vd / vr) as f32
    }
}

/// Normalises `x` to zero mean and unit (sample) standard deviation, in place.
pub fn normalize(x: &mut [f32]) {
    let n = x.len() as f64;
    if n < 2.0 {
        return;
    }
    let mean = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = x.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let std = var.sqrt() + 1e-8;
    for v in x.iter_mut() {
        *v = ((*v as f64 - mean) / std) as f32;
    }
}
