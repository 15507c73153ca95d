//! TD3: twin delayed DDPG (Fujimoto, van Hoof, Meger 2018, "Addressing Function Approximation
//! Error in Actor-Critic Methods"), following CleanRL's `td3_continuous_action.py`: a
//! deterministic tanh actor explored with Gaussian noise, twin critics regressed on the smaller
//! of their targets' values at a smoothed target action, and the actor and every target network
//! updated once per `policy_delay` critic updates.

use super::off_policy::losses::{self, ActorGrads};
use super::off_policy::nets::FlatNet;
use super::off_policy::{collect_and_learn, plain, ActorStats, OffPolicy, OffPolicyLearner};
use super::{Algorithm, Update};
use crate::config::{Config, Td3Config};
use crate::parallel::Lanes;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use candle_core::Result;
use rand_chacha::ChaCha8Rng;

/// The TD3 learner.
pub struct Td3 {
    cfg: Td3Config,
    base: OffPolicy,
    actor: FlatNet,
    actor_target: FlatNet,
}

/// [`super::REGISTRY`]'s builder: `[td3]` of `config`.
pub fn build(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    Ok(Box::new(Td3::new(config, policy)?))
}

impl Td3 {
    /// A learner over `policy`'s actor (which ends in tanh), with fresh twin critics. The
    /// policy's log-std becomes the exploration noise, so that a checkpoint's stochastic action
    /// is TD3's behaviour.
    pub fn new(config: &Config, policy: &ActorCritic) -> Result<Td3> {
        let cfg = config.td3.clone();
        let base = OffPolicy::new(
            cfg.off_policy(),
            &config.policy,
            policy,
            config.train.seed,
            config.train.fused,
        )?;
        let actor = FlatNet::from_mlp(policy.actor_net())?;
        policy.set_log_std(&vec![cfg.exploration_noise.ln(); base.act_dim])?;
        Ok(Td3 {
            cfg,
            base,
            actor_target: actor.clone(),
            actor,
        })
    }
}

impl OffPolicyLearner for Td3 {
    fn base(&mut self) -> &mut OffPolicy {
        &mut self.base
    }

    /// The behaviour: clip(π(s) + N(0, σ²), −1, 1) on normalised observations `obs`.
    fn act(&self, obs: &[f32], rng: &mut ChaCha8Rng) -> Vec<f32> {
        let mut a = self.actor.forward(obs);
        let noise = OffPolicy::normal(rng, a.len());
        for (a, n) in a.iter_mut().zip(noise) {
            *a = (*a + self.cfg.exploration_noise * n).clamp(-1.0, 1.0);
        }
        a
    }

    /// One critic update on a fresh batch, then, every `policy_delay`-th, the actor's and the
    /// targets'.
    fn learn(&mut self, policy: &ActorCritic, rng: &mut ChaCha8Rng, lanes: &Lanes) -> Result<()> {
        let b = &mut self.base;
        b.draw(policy, rng);
        let (c, clip) = (self.cfg.policy_noise, self.cfg.noise_clip);
        let noise: Vec<f32> = OffPolicy::normal(rng, b.batch.size * b.act_dim)
            .into_iter()
            .map(|e| (e * c).clamp(-clip, clip))
            .collect();
        let gamma = self.cfg.gamma;
        let (halves, ranges) = b.halves();
        let (w, actor_t, fused) = (b.act_dim, &self.actor_target, b.fused);
        b.update_critics(&halves, &ranges, lanes, |k, targets| {
            let (half, noise) = (&halves[k], OffPolicy::rows_of(&noise, w, &ranges[k]));
            if fused {
                Ok(losses::td3_targets(actor_t, targets, half, &noise, gamma))
            } else {
                plain::td3_targets(actor_t, targets, half, &noise, gamma)
            }
        })?;
        if !b
            .critic_updates
            .is_multiple_of(self.cfg.policy_delay as u64)
        {
            return Ok(());
        }
        if b.actor_trains() {
            let (actor, critic, value) = (&self.actor, &b.critics[0], &b.value);
            let [a1, a2] = losses::both(lanes, |k| -> Result<ActorGrads> {
                let obs = &halves[k].obs;
                if fused {
                    Ok(losses::td3_actor_grads(actor, critic, value, obs))
                } else {
                    plain::td3_actor_grads(actor, critic, value, obs)
                }
            });
            let a = ActorGrads::merge([a1?, a2?], [ranges[0].len(), ranges[1].len()]);
            self.actor
                .adam_step(&a.actor, self.cfg.actor_lr, self.cfg.adam_eps);
            b.value
                .adam_step(&a.value, self.cfg.actor_lr, self.cfg.adam_eps);
            b.record_actor(ActorStats {
                loss: a.loss,
                entropy: 0.0,
            });
            self.actor_target.polyak_towards(&self.actor, self.cfg.tau);
        }
        b.polyak_critics();
        Ok(())
    }
}

impl Algorithm for Td3 {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        _progress: f64,
    ) -> Result<Update> {
        let n = env.num_envs();
        collect_and_learn(self, env, policy, rng, self.cfg.n_steps)?;
        policy.actor_net().set_params(&self.actor.params)?;
        self.base.sync_value(policy)?;
        Ok(Update {
            env_steps: (n * self.cfg.n_steps) as u64,
            episodes: env.take_finished(),
            stats: self.base.take_stats(self.cfg.critic_lr, None),
            first_ratio_deviation: None,
        })
    }

    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.base.save_state(s, "td3.");
        self.actor.save_state(s, "td3.actor.");
        self.actor_target.save_state(s, "td3.actor_target.");
        Ok(())
    }

    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.base.load_state(s, "td3.")?;
        self.actor.load_state(s, "td3.actor.")?;
        self.actor_target.load_state(s, "td3.actor_target.")
    }
}
