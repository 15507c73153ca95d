//! REINFORCE with a baseline, exactly as the seed notebook (000) trains its landing drone:
//! one complete episode from each of N worlds per batch, discounted returns, the batch's mean
//! return (or a learned V(s)) as baseline, normalised advantages, one AdamW step with global
//! gradient-norm clipping.

use super::a2c::VALUE_LOSS_SCALE;
use super::gae::discounted_returns;
use super::optim::Optim;
use super::rollout::gather_rows;
use super::{explained_variance, Algorithm, Update, UpdateStats};
use crate::config::{Baseline, Config, ReinforceConfig};
use crate::policy::{ActorCritic, LossData, LossSpec, Surrogate, ValueTerm};
use crate::snapshot::Snapshot;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The REINFORCE learner.
pub struct Reinforce {
    cfg: ReinforceConfig,
    optim: Optim,
    obs_buf: Vec<f32>,
}

/// [`super::REGISTRY`]'s builder: `[reinforce]` of `config`.
pub fn build(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    Ok(Box::new(Reinforce::new(config.reinforce.clone(), policy)?))
}

impl Reinforce {
    /// A learner with AdamW over the policy's variables (and the critic's with a value baseline).
    pub fn new(cfg: ReinforceConfig, policy: &ActorCritic) -> Result<Reinforce> {
        let vars = match cfg.baseline {
            Baseline::Mean => policy.actor_vars(),
            Baseline::Value => policy.vars(),
        };
        let optim = Optim::adam(
            vars,
            cfg.learning_rate,
            1e-8,
            cfg.weight_decay,
            policy.fused,
        )?;
        Ok(Reinforce {
            cfg,
            optim,
            obs_buf: Vec::new(),
        })
    }
}

/// One world's episode as it is collected.
#[derive(Default)]
struct Trajectory {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    record: Option<EpisodeRecord>,
}

/// The batch: every world's episode, one after another.
struct Episodes {
    obs: Vec<f32>,
    actions: Vec<f32>,
    /// The discounted return from each step.
    returns: Vec<f32>,
    records: Vec<EpisodeRecord>,
}

impl Reinforce {
    /// Plays one complete episode in each of `env`'s worlds (reset first) with `policy`'s
    /// sampled actions, and lays them end to end with their discounted returns.
    fn collect(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
    ) -> Result<Episodes> {
        let n = env.num_envs();
        let d = env.obs_dim();
        let w = policy.action_width();
        for i in 0..n {
            env.reset_world(i, rng.random());
        }
        let mut trajs: Vec<Trajectory> = (0..n).map(|_| Trajectory::default()).collect();
        let mut env_actions = Vec::with_capacity(n * w);
        while trajs.iter().any(|t| t.record.is_none()) {
            let out = policy.act_env(
                &env.obs,
                true,
                false,
                rng,
                &mut self.obs_buf,
                &mut env_actions,
            )?;
            env.step(&env_actions);
            for (i, t) in trajs.iter_mut().enumerate() {
                if t.record.is_some() {
                    continue;
                }
                let step = env.steps[i];
                t.obs.extend_from_slice(&self.obs_buf[i * d..(i + 1) * d]);
                t.actions
                    .extend_from_slice(&out.actions[i * w..(i + 1) * w]);
                t.rewards.push(step.reward);
                if step.terminated || step.truncated {
                    t.record = Some(EpisodeRecord::ended(
                        t.rewards.iter().sum(),
                        t.rewards.len() as u32,
                        &step.info,
                    ));
                }
            }
        }
        env.take_finished();
        let mut batch = Episodes {
            obs: Vec::new(),
            actions: Vec::new(),
            returns: Vec::new(),
            records: trajs.iter().filter_map(|t| t.record).collect(),
        };
        for t in &trajs {
            batch.obs.extend_from_slice(&t.obs);
            batch.actions.extend_from_slice(&t.actions);
            batch
                .returns
                .extend(discounted_returns(&t.rewards, self.cfg.gamma));
        }
        Ok(batch)
    }

    /// The returns less the baseline (the batch's mean return or V(s)), normalised if asked.
    fn advantages(&self, returns: &[f32], values: &[f32]) -> Vec<f32> {
        let mut adv: Vec<f32> = match self.cfg.baseline {
            Baseline::Mean => {
                let mean = returns.iter().sum::<f32>() / returns.len() as f32;
                returns.iter().map(|g| g - mean).collect()
            }
            Baseline::Value => returns.iter().zip(values).map(|(g, v)| g - v).collect(),
        };
        if self.cfg.normalize_advantages {
            super::normalize(&mut adv);
        }
        adv
    }
}

impl Algorithm for Reinforce {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        _progress: f64,
    ) -> Result<Update> {
        let batch = self.collect(env, policy, rng)?;
        let values = policy.values(&batch.obs)?;
        let adv = self.advantages(&batch.returns, &values);
        // The critic learns (plain MSE, as A2C's) only with a value baseline.
        let (value, vars) = match self.cfg.baseline {
            Baseline::Mean => (None, policy.actor_vars()),
            Baseline::Value => (
                Some(ValueTerm {
                    coef: self.cfg.value_coef,
                    scale: VALUE_LOSS_SCALE,
                    clip: 0.0,
                }),
                policy.vars(),
            ),
        };
        let spec = LossSpec {
            kind: policy.kind,
            surrogate: Surrogate::Plain,
            ent_coef: 0.0,
            value,
        };
        let data = LossData {
            actions: batch.actions,
            advantages: adv,
            returns: batch.returns.clone(),
            ..LossData::default()
        };
        let all: Vec<usize> = (0..batch.returns.len()).collect();
        let obs = gather_rows(&batch.obs, env.obs_dim(), &all)?;
        let (loss, stats) = policy.loss(spec, data, &obs)?;
        let norm = self
            .optim
            .backward_clip_step(&loss, &vars, self.cfg.max_grad_norm)?;
        Ok(Update {
            env_steps: batch.returns.len() as u64,
            episodes: batch.records,
            stats: UpdateStats {
                policy_loss: stats.policy_loss,
                value_loss: stats.value_loss,
                entropy: stats.entropy,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&values, &batch.returns),
                learning_rate: self.cfg.learning_rate as f32,
                grad_norm: norm,
                ..UpdateStats::default()
            },
            first_ratio_deviation: None,
        })
    }

    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.optim.save_state(s, "optim.")
    }

    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.optim.load_state(s, "optim.")
    }
}
