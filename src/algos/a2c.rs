//! A2C: synchronous advantage actor-critic, following Stable-Baselines3's `A2C`.

use super::on_policy::{LossTime, OnPolicy};
use super::optim::Optim;
use super::rollout::{gather_rows, Rollout};
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::{A2cConfig, Config};
use crate::policy::{ActorCritic, LossData, LossSpec, LossStats, Surrogate, ValueTerm};
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use candle_core::{Result, Tensor};
use rand_chacha::ChaCha8Rng;

/// The A2C learner: N worlds × `n_steps`, one RMSprop step per batch.
pub struct A2c {
    cfg: A2cConfig,
    state: OnPolicy,
}

/// The value term's factor inside the loss: plain MSE, as Stable-Baselines3's A2C writes it
/// (`value_loss = F.mse_loss(returns, values)`, weighted by `vf_coef`). PPO halves it
/// ([`super::ppo::VALUE_LOSS_SCALE`]), so the same `value_coef = 0.5` weighs A2C's value error
/// twice as much as PPO's.
pub const VALUE_LOSS_SCALE: f32 = 1.0;

/// [`super::REGISTRY`]'s builder: `[a2c]` of `config`, over `env.num_envs` worlds.
pub fn build(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    Ok(Box::new(A2c::new(
        config.a2c.clone(),
        policy,
        config.env.num_envs,
    )?))
}

impl A2c {
    /// A learner with RMSprop over all of `policy`'s variables, collecting from `num_envs` worlds.
    pub fn new(cfg: A2cConfig, policy: &ActorCritic, num_envs: usize) -> Result<A2c> {
        let optim = Optim::rmsprop(
            policy.vars(),
            cfg.learning_rate,
            cfg.rms_alpha,
            cfg.rms_eps,
            policy.fused,
        )?;
        let state = OnPolicy::new(optim, cfg.normalize_rewards, num_envs);
        Ok(A2c { cfg, state })
    }
}

/// The loss over the whole batch `r` with advantages `adv`: the plain policy gradient, the
/// entropy bonus and the value term.
fn batch_loss(
    policy: &ActorCritic,
    r: &Rollout,
    c: &A2cConfig,
    adv: Vec<f32>,
) -> Result<(Tensor, LossStats)> {
    let all: Vec<usize> = (0..r.len()).collect();
    let obs = gather_rows(&r.obs, policy.obs_dim, &all)?;
    let data = LossData {
        actions: r.actions.clone(),
        advantages: adv,
        returns: r.returns.clone(),
        ..LossData::default()
    };
    let spec = LossSpec {
        kind: policy.kind,
        surrogate: Surrogate::Plain,
        ent_coef: c.ent_coef,
        value: Some(ValueTerm {
            coef: c.value_coef,
            scale: VALUE_LOSS_SCALE,
            clip: 0.0,
        }),
    };
    policy.loss(spec, data, &obs)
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
        let batch = self
            .state
            .collect(&c.on_policy(), env, policy, rng, progress)?;
        let r = &self.state.rollout;
        let mut time = LossTime::default();
        let (loss, stats) = time.forward(|| {
            let mut adv = r.advantages.clone();
            if c.normalize_advantages {
                super::normalize(&mut adv);
            }
            batch_loss(policy, r, c, adv)
        })?;
        let norm = self
            .state
            .optim
            .backward_clip_step(&loss, &policy.vars(), c.max_grad_norm)?;
        let update = Update {
            env_steps: r.len() as u64,
            episodes: batch.episodes,
            stats: UpdateStats {
                policy_loss: stats.policy_loss,
                value_loss: stats.value_loss,
                entropy: stats.entropy,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&r.values, &r.returns),
                learning_rate: batch.learning_rate as f32,
                grad_norm: norm,
                ..UpdateStats::default()
            },
            first_ratio_deviation: None,
        };
        self.state.record(time);
        Ok(update)
    }

    fn profile(&self) -> Profile {
        self.state.profile()
    }

    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.state.save_state(s)
    }

    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.state.load_state(s)
    }
}
