//! REINFORCE with a baseline, exactly as the seed notebook (000) trains its landing drone:
//! one complete episode from each of N worlds per batch, discounted returns, the batch's mean
//! return (or a learned V(s)) as baseline, normalised advantages, one AdamW step with global
//! gradient-norm clipping.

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

impl Algorithm for Reinforce {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        _progress: f64,
    ) -> Result<Update> {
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

        let mut obs = Vec::new();
        let mut actions = Vec::new();
        let mut returns = Vec::new();
        for t in &trajs {
            obs.extend_from_slice(&t.obs);
            actions.extend_from_slice(&t.actions);
            returns.extend(discounted_returns(&t.rewards, self.cfg.gamma));
        }
        let total = returns.len();
        let all: Vec<usize> = (0..total).collect();
        let obs_t = gather_rows(&obs, d, &all)?;
        let values = policy.values(&obs)?;
        let mut adv: Vec<f32> = match self.cfg.baseline {
            Baseline::Mean => {
                let mean = returns.iter().sum::<f32>() / total as f32;
                returns.iter().map(|g| g - mean).collect()
            }
            Baseline::Value => returns.iter().zip(&values).map(|(g, v)| g - v).collect(),
        };
        if self.cfg.normalize_advantages {
            super::normalize(&mut adv);
        }
        let (value, vars) = match self.cfg.baseline {
            Baseline::Mean => (None, policy.actor_vars()),
            Baseline::Value => (
                Some(ValueTerm {
                    coef: self.cfg.value_coef,
                    scale: 1.0,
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
            actions,
            advantages: adv,
            returns: returns.clone(),
            ..LossData::default()
        };
        let (loss, stats) = policy.loss(spec, data, &obs_t)?;
        let norm = self
            .optim
            .backward_clip_step(&loss, &vars, self.cfg.max_grad_norm)?;
        Ok(Update {
            env_steps: total as u64,
            episodes: trajs.iter().filter_map(|t| t.record).collect(),
            stats: UpdateStats {
                policy_loss: stats.policy_loss,
                value_loss: stats.value_loss,
                entropy: stats.entropy,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&values, &returns),
                learning_rate: self.cfg.learning_rate as f32,
                grad_norm: norm,
            },
        })
    }

    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.optim.save_state(s, "optim.")
    }

    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.optim.load_state(s, "optim.")
    }
}
