//! REINFORCE with a baseline, exactly as the seed notebook (000) trains its landing drone:
//! one complete episode from each of N worlds per batch, discounted returns, the batch's mean
//! return (or a learned V(s)) as baseline, normalised advantages, one AdamW step with global
//! gradient-norm clipping.

use super::gae::discounted_returns;
use super::optim::Optim;
use super::rollout::gather_rows;
use super::{explained_variance, Algorithm, Update, UpdateStats};
use crate::config::{Baseline, Config, ReinforceConfig};
use crate::policy::ActorCritic;
use crate::worlds::{EpisodeRecord, VecEnv};
use candle_core::{Device, Result, Tensor};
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
        let optim = Optim::adam(vars, cfg.learning_rate, 1e-8, cfg.weight_decay)?;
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
        let actions_t = gather_rows(&actions, w, &all)?;
        let (head, value) = policy.forward(&obs_t)?;
        let (logp, entropy) = policy.log_prob_entropy(&head, &actions_t)?;
        let values: Vec<f32> = value.to_vec1()?;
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
        let adv_t = Tensor::from_vec(adv, total, &Device::Cpu)?;
        let pg_loss = (&logp * &adv_t)?.mean_all()?.neg()?;
        let (loss, v_loss, vars) = match self.cfg.baseline {
            Baseline::Mean => (pg_loss.clone(), 0.0, policy.actor_vars()),
            Baseline::Value => {
                let ret_t = Tensor::from_slice(&returns, total, &Device::Cpu)?;
                let v_loss = (&value - &ret_t)?.sqr()?.mean_all()?;
                let loss = (&pg_loss + (&v_loss * self.cfg.value_coef as f64)?)?;
                (loss, v_loss.to_scalar::<f32>()?, policy.vars())
            }
        };
        let norm = self
            .optim
            .backward_clip_step(&loss, &vars, self.cfg.max_grad_norm)?;
        Ok(Update {
            env_steps: total as u64,
            episodes: trajs.iter().filter_map(|t| t.record).collect(),
            stats: UpdateStats {
                policy_loss: pg_loss.to_scalar()?,
                value_loss: v_loss,
                entropy: entropy.mean_all()?.to_scalar()?,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&values, &returns),
                learning_rate: self.cfg.learning_rate as f32,
                grad_norm: norm,
            },
        })
    }
}
