//! A2C: synchronous advantage actor-critic, following Stable-Baselines3's `A2C`.

use super::optim::Optim;
use super::ppo::gather_rows;
use super::rollout::Rollout;
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::A2cConfig;
use crate::policy::ActorCritic;
use crate::worlds::VecEnv;
use candle_core::{Device, Result, Tensor};
use rand_chacha::ChaCha8Rng;

/// The A2C learner: N worlds × `n_steps`, one RMSprop step per batch.
pub struct A2c {
    cfg: A2cConfig,
    optim: Optim,
    rollout: Rollout,
    loss_forward: std::time::Duration,
}

impl A2c {
    /// A learner with RMSprop over all of `policy`'s variables.
    pub fn new(cfg: A2cConfig, policy: &ActorCritic) -> Result<A2c> {
        let optim = Optim::rmsprop(policy.vars(), cfg.learning_rate, cfg.rms_alpha, cfg.rms_eps)?;
        Ok(A2c {
            cfg,
            optim,
            rollout: Rollout::default(),
            loss_forward: std::time::Duration::ZERO,
        })
    }
}

impl Algorithm for A2c {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        progress: f64,
    ) -> Result<Update> {
        let c = &self.cfg;
        let lr = if c.lr_decay {
            c.learning_rate * (1.0 - progress).max(0.0)
        } else {
            c.learning_rate
        };
        self.optim.set_lr(lr);
        let episodes = self
            .rollout
            .collect(env, policy, rng, c.n_steps, c.gamma, c.gae_lambda)?;
        let r = &self.rollout;
        let n = r.len();
        let t_loss = std::time::Instant::now();
        let all: Vec<usize> = (0..n).collect();
        let obs = gather_rows(&r.obs, policy.obs_dim, &all)?;
        let actions = gather_rows(&r.actions, policy.action_width(), &all)?;
        let mut adv = r.advantages.clone();
        if c.normalize_advantages {
            super::normalize(&mut adv);
        }
        let adv = Tensor::from_vec(adv, n, &Device::Cpu)?;
        let returns = Tensor::from_slice(&r.returns, n, &Device::Cpu)?;
        let (head, value) = policy.forward(&obs)?;
        let (logp, entropy) = policy.log_prob_entropy(&head, &actions)?;
        let pg_loss = (&logp * &adv)?.mean_all()?.neg()?;
        let v_loss = (&value - &returns)?.sqr()?.mean_all()?;
        let ent = entropy.mean_all()?;
        let loss = ((&pg_loss - (&ent * c.ent_coef as f64)?)? + (&v_loss * c.value_coef as f64)?)?;
        let vars = policy.vars();
        self.loss_forward += t_loss.elapsed();
        let norm = self
            .optim
            .backward_clip_step(&loss, &vars, c.max_grad_norm)?;
        Ok(Update {
            env_steps: n as u64,
            episodes,
            stats: UpdateStats {
                policy_loss: pg_loss.to_scalar()?,
                value_loss: v_loss.to_scalar()?,
                entropy: ent.to_scalar()?,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&r.values, &r.returns),
                learning_rate: lr as f32,
                grad_norm: norm,
            },
        })
    }

    fn profile(&self) -> Profile {
        let mut p = self.rollout.profile.add(&self.optim.profile);
        p.loss_forward = self.loss_forward;
        p
    }
}
