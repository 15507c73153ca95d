//! A2C: synchronous advantage actor-critic, following Stable-Baselines3's `A2C`.

use super::on_policy::{Collect, OnPolicy};
use super::optim::Optim;
use super::rollout::gather_rows;
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::{A2cConfig, Config};
use crate::parallel::OpLanes;
use crate::policy::{ActorCritic, LossData, LossSpec, Surrogate, ValueTerm};
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use candle_core::Result;
use rand_chacha::ChaCha8Rng;

/// The A2C learner: N worlds × `n_steps`, one RMSprop step per batch.
pub struct A2c {
    cfg: A2cConfig,
    state: OnPolicy,
}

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

impl Algorithm for A2c {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        progress: f64,
    ) -> Result<Update> {
        let c = &self.cfg;
        let collect = Collect {
            learning_rate: c.learning_rate,
            lr_decay: c.lr_decay,
            n_steps: c.n_steps,
            gamma: c.gamma,
            gae_lambda: c.gae_lambda,
        };
        let (lr, episodes) = self.state.collect(&collect, env, policy, rng, progress)?;
        // The policy and value networks' passes run side by side on the run's lanes.
        let _op_lanes = OpLanes::enter(env.lanes());
        let r = &self.state.rollout;
        let n = r.len();
        let t_loss = std::time::Instant::now();
        let all: Vec<usize> = (0..n).collect();
        let obs = gather_rows(&r.obs, policy.obs_dim, &all)?;
        let mut adv = r.advantages.clone();
        if c.normalize_advantages {
            super::normalize(&mut adv);
        }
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
                scale: 1.0,
                clip: 0.0,
            }),
        };
        let (loss, stats) = policy.loss(spec, data, &obs)?;
        let vars = policy.vars();
        self.state.loss_forward += t_loss.elapsed();
        let norm = self
            .state
            .optim
            .backward_clip_step(&loss, &vars, c.max_grad_norm)?;
        Ok(Update {
            env_steps: n as u64,
            episodes,
            stats: UpdateStats {
                policy_loss: stats.policy_loss,
                value_loss: stats.value_loss,
                entropy: stats.entropy,
                approx_kl: 0.0,
                clip_fraction: 0.0,
                explained_variance: explained_variance(&r.values, &r.returns),
                learning_rate: lr as f32,
                grad_norm: norm,
            },
        })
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
