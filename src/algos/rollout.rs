//! The on-policy rollout buffer over N worlds × T steps, shared by PPO and A2C.

use super::gae::gae;
use super::Profile;
use crate::policy::ActorCritic;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::Result;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// One batch of experience, laid out `[step][world]`, with advantages computed once.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    /// Steps per world.
    pub n_steps: usize,
    /// Worlds.
    pub n_envs: usize,
    /// Normalised observations the policy acted on, `[step][world][obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions as sampled, `[step][world][width]`.
    pub actions: Vec<f32>,
    /// Log-probabilities of the actions under the acting policy.
    pub logp: Vec<f32>,
    /// V(s) under the acting policy.
    pub values: Vec<f32>,
    /// Rewards; truncated steps include γ·V(final observation).
    pub rewards: Vec<f32>,
    /// Whether the world's episode ended at that step.
    pub dones: Vec<bool>,
    /// GAE advantages.
    pub advantages: Vec<f32>,
    /// Value targets (advantages + values).
    pub returns: Vec<f32>,
    /// Time spent stepping worlds and acting.
    pub profile: Profile,
    scratch: Vec<f32>,
}

impl Rollout {
    /// Samples in the batch.
    pub fn len(&self) -> usize {
        self.n_steps * self.n_envs
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Collects `n_steps` from every world of `env` with `policy` (folding observations into
    /// its normaliser), then computes GAE(γ, λ). Returns the episodes that finished.
    pub fn collect(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        n_steps: usize,
        gamma: f32,
        lambda: f32,
    ) -> Result<Vec<EpisodeRecord>> {
        let n = env.num_envs();
        let d = env.obs_dim();
        let w = policy.action_width();
        self.n_steps = n_steps;
        self.n_envs = n;
        self.obs.clear();
        self.actions.clear();
        self.logp.clear();
        self.values.clear();
        self.rewards.clear();
        self.dones.clear();
        let mut env_actions = vec![0.0; n * w];
        let mut final_rows = Vec::new();
        let mut final_norm = Vec::new();
        for _ in 0..n_steps {
            let t0 = Instant::now();
            policy.prepare_obs(&env.obs, true, &mut self.scratch);
            self.obs.extend_from_slice(&self.scratch);
            let out = policy.act(&self.scratch, false, rng)?;
            env_actions.copy_from_slice(&out.actions);
            policy.clip_actions(&mut env_actions);
            let t1 = Instant::now();
            env.step(&env_actions);
            self.profile.policy_act += t1 - t0;
            self.profile.physics += t1.elapsed();
            self.actions.extend_from_slice(&out.actions);
            self.logp.extend_from_slice(&out.logp);
            self.values.extend_from_slice(&out.values);
            let base = self.rewards.len();
            final_rows.clear();
            for i in 0..n {
                let step = env.steps[i];
                self.rewards.push(step.reward);
                self.dones.push(step.terminated || step.truncated);
                if step.truncated && !step.terminated {
                    final_rows.extend_from_slice(&env.final_obs[i * d..(i + 1) * d]);
                }
            }
            if !final_rows.is_empty() {
                policy.prepare_obs(&final_rows, false, &mut final_norm);
                let v = policy.values(&final_norm)?;
                let truncated =
                    (0..n).filter(|&i| env.steps[i].truncated && !env.steps[i].terminated);
                for (i, vi) in truncated.zip(v) {
                    self.rewards[base + i] += gamma * vi;
                }
            }
        }
        policy.prepare_obs(&env.obs, false, &mut self.scratch);
        let last_values = policy.values(&self.scratch)?;
        let (adv, ret) = gae(
            &self.rewards,
            &self.values,
            &self.dones,
            &last_values,
            gamma,
            lambda,
        );
        self.advantages = adv;
        self.returns = ret;
        Ok(env.take_finished())
    }
}
