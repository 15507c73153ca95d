//! What A2C and PPO share around their losses: the optimiser, the rollout buffer with its reward
//! scaling, the learning-rate schedule, collection, the loss's weighted sum and the profile.

use super::optim::Optim;
use super::rollout::{RewardNorm, Rollout};
use super::Profile;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::Result;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

/// How an on-policy learner collects: rollout length, discounting and the learning-rate schedule.
#[derive(Debug, Clone, Copy)]
pub struct Collect {
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Decay it linearly to 0 over the run.
    pub lr_decay: bool,
    /// Steps per world per batch.
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
}

/// The optimiser and rollout buffer of an on-policy learner, and the time its loss took.
pub struct OnPolicy {
    /// The optimiser over the policy's variables.
    pub optim: Optim,
    /// The latest batch.
    pub rollout: Rollout,
    /// Time spent building the loss.
    pub loss_forward: Duration,
}

impl OnPolicy {
    /// Learner state with `optim`, scaling rewards over `num_envs` worlds when `normalize_rewards`.
    pub fn new(optim: Optim, normalize_rewards: bool, num_envs: usize) -> OnPolicy {
        let reward_norm = normalize_rewards.then(|| RewardNorm::new(num_envs));
        OnPolicy {
            optim,
            rollout: Rollout::new(reward_norm),
            loss_forward: Duration::ZERO,
        }
    }

    /// The update's prologue: sets the learning rate for `progress` ∈ [0, 1] of the run, then
    /// collects a batch (with GAE) from `env`. Returns the learning rate and the finished episodes.
    pub fn collect(
        &mut self,
        c: &Collect,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        progress: f64,
    ) -> Result<(f64, Vec<EpisodeRecord>)> {
        let lr = if c.lr_decay {
            c.learning_rate * (1.0 - progress).max(0.0)
        } else {
            c.learning_rate
        };
        self.optim.set_lr(lr);
        let episodes = self
            .rollout
            .collect(env, policy, rng, c.n_steps, c.gamma, c.gae_lambda)?;
        Ok((lr, episodes))
    }

    /// Saves the optimiser's statistics and the reward normaliser (the rollout buffer is refilled
    /// by every update, so it is not state).
    pub fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.optim.save_state(s, "optim.")?;
        if let Some(n) = &self.rollout.reward_norm {
            n.save_state(s, "reward_norm.");
        }
        Ok(())
    }

    /// Restores what [`OnPolicy::save_state`] saved.
    pub fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.optim.load_state(s, "optim.")?;
        if let Some(n) = &mut self.rollout.reward_norm {
            n.load_state(s, "reward_norm.")?;
        }
        Ok(())
    }

    /// Where the time went: rollouts, optimiser, loss.
    pub fn profile(&self) -> Profile {
        let mut p = self.rollout.profile.add(&self.optim.profile);
        p.loss_forward = self.loss_forward;
        p
    }
}
