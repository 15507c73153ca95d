//! The on-policy rollout buffer over N worlds × T steps, shared by PPO and A2C.

use super::gae::gae;
use super::Profile;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::{Device, Result, Tensor};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Rows `idx` of a row-major `[_, width]` buffer, concatenated.
pub fn pick_rows(src: &[f32], width: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&src[i * width..(i + 1) * width]);
    }
    out
}

/// Rows `idx` of a row-major `[_, width]` buffer, as a `[idx.len(), width]` tensor.
pub fn gather_rows(src: &[f32], width: usize, idx: &[usize]) -> Result<Tensor> {
    Tensor::from_vec(pick_rows(src, width, idx), (idx.len(), width), &Device::Cpu)
}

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
    /// Scales rewards by the running std of the discounted return, when enabled.
    pub reward_norm: Option<RewardNorm>,
    scratch: Vec<f32>,
}

/// Reward scaling as Gymnasium's `NormalizeReward` (and Stable-Baselines3's `VecNormalize`) do
/// it: each world keeps its discounted return G ← γ·G + r; rewards are divided by the running
/// standard deviation of G and clipped at ±10. Keeps value targets near unit scale, so the
/// critic's gradient does not dominate the global gradient-norm clip. Episode returns in logs
/// and evaluation stay in the world's own units.
#[derive(Debug, Clone)]
pub struct RewardNorm {
    returns: Vec<f64>,
    mean: f64,
    var: f64,
    count: f64,
}

impl RewardNorm {
    /// Saves the statistics and each world's running return under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        s.put(&format!("{prefix}returns"), &self.returns);
        s.put(
            &format!("{prefix}stats"),
            &[self.mean, self.var, self.count],
        );
    }

    /// Restores what [`RewardNorm::save_state`] saved, for as many worlds.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        self.returns = s.get_len(&format!("{prefix}returns"), self.returns.len())?;
        let st = s.get_len::<f64>(&format!("{prefix}stats"), 3)?;
        (self.mean, self.var, self.count) = (st[0], st[1], st[2]);
        Ok(())
    }

    /// A normaliser for `n` worlds.
    pub fn new(n: usize) -> RewardNorm {
        RewardNorm {
            returns: vec![0.0; n],
            mean: 0.0,
            var: 1.0,
            count: 1e-4,
        }
    }

    /// Folds one step of rewards (one per world, `done` where the episode ended) into the
    /// statistics and returns the scale to divide them by.
    fn observe(&mut self, rewards: &[f32], dones: &[bool], gamma: f32) -> f32 {
        let n = rewards.len() as f64;
        for (g, &r) in self.returns.iter_mut().zip(rewards) {
            *g = *g * gamma as f64 + r as f64;
        }
        let m = self.returns.iter().sum::<f64>() / n;
        let v = self.returns.iter().map(|g| (g - m).powi(2)).sum::<f64>() / n;
        let delta = m - self.mean;
        let total = self.count + n;
        self.mean += delta * n / total;
        self.var = (self.var * self.count + v * n + delta * delta * self.count * n / total) / total;
        self.count = total;
        for (g, &d) in self.returns.iter_mut().zip(dones) {
            if d {
                *g = 0.0;
            }
        }
        (self.var + 1e-8).sqrt() as f32
    }
}

impl Rollout {
    /// An empty buffer, scaling rewards with `reward_norm` when given.
    pub fn new(reward_norm: Option<RewardNorm>) -> Rollout {
        Rollout {
            reward_norm,
            ..Rollout::default()
        }
    }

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
        let mut env_actions = Vec::with_capacity(n * w);
        let mut final_rows = Vec::new();
        let mut final_norm = Vec::new();
        for _ in 0..n_steps {
            let t0 = Instant::now();
            let out = policy.act_env(
                &env.obs,
                true,
                false,
                rng,
                &mut self.scratch,
                &mut env_actions,
            )?;
            self.obs.extend_from_slice(&self.scratch);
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
            if let Some(norm) = &mut self.reward_norm {
                let scale = norm.observe(&self.rewards[base..], &self.dones[base..], gamma);
                for r in &mut self.rewards[base..] {
                    *r = (*r / scale).clamp(-10.0, 10.0);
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
