//! SAC: soft actor-critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
//! Applications"), following CleanRL's `sac_continuous_action.py`: a squashed Gaussian actor
//! with a state-dependent log-std (bounded by a tanh to [−5, 2]) and the tanh correction of the
//! log-probability, twin critics regressed on the soft target
//! r + γ·(min Q′(s′, a′) − α·log π(a′|s′)), target critics averaged after every critic update,
//! `policy_delay` actor updates every `policy_delay` critic updates, and the temperature α tuned
//! towards an entropy of −dim(A) (scaled by `target_entropy_scale`).
//!
//! The actor has one output layer of 2·dim(A) rows (the means, then the raw log-stds: CleanRL's
//! `fc_mean` and `fc_logstd` side by side). The run's [`ActorCritic`] holds its deterministic
//! part: the same hidden layers, the mean rows, and a tanh, so a checkpoint's action is
//! tanh(μ(s)), SAC's deterministic action; its `policy.log_std` is the actor's mean log-std over
//! the last batch.

use super::fused_optim::{adam_update, AdamStep};
use super::off_policy::losses::{self, squash, ActorGrads};
use super::off_policy::nets::FlatNet;
use super::off_policy::replay::Batch;
use super::off_policy::{collect_and_learn, plain, ActorStats, OffPolicy, OffPolicyLearner};
use super::{Algorithm, Update};
use crate::config::{Config, SacConfig};
use crate::parallel::Lanes;
use crate::policy::actor_critic::gaussian_actor_network;
use crate::policy::fused::net::NetStep;
use crate::policy::ActorCritic;
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use candle_core::Result;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// A seed for the actor's initial weights, derived from the run's seed.
const ACTOR_SEED_SALT: u64 = 0x5ac_ac70;

/// The SAC learner.
pub struct Sac {
    cfg: SacConfig,
    base: OffPolicy,
    actor: FlatNet,
    /// log α and its Adam moments (m, v) and step count.
    log_alpha: [f32; 3],
    alpha_t: f64,
    target_entropy: f32,
    /// The actor's mean log-std over the last actor batch.
    log_std_mean: f32,
}

/// [`super::REGISTRY`]'s builder: `[sac]` of `config`.
pub fn build(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    Ok(Box::new(Sac::new(config, policy)?))
}

/// The deterministic part of SAC's actor parameters `full` (output rows 2·`w`): the hidden
/// layers, then the first `w` rows of the output layer's weight and bias, as the
/// [`ActorCritic`]'s squashed policy network lays them out.
pub fn deterministic_params(actor: &FlatNet, w: usize) -> Vec<f32> {
    let last = actor
        .layout
        .steps
        .iter()
        .rev()
        .find_map(|s| match *s {
            NetStep::Linear { w, b, inp, .. } => Some((w, b, inp)),
            _ => None,
        })
        .expect("an actor has an output layer");
    let (wo, bo, inp) = last;
    let p = &actor.params;
    let mut out = p[..wo].to_vec();
    out.extend_from_slice(&p[wo..wo + w * inp]);
    out.extend_from_slice(&p[bo..bo + w]);
    out
}

impl Sac {
    /// A learner with a fresh squashed Gaussian actor and twin critics for `policy`'s world.
    pub fn new(config: &Config, policy: &ActorCritic) -> Result<Sac> {
        let cfg = config.sac.clone();
        let base = OffPolicy::new(
            cfg.off_policy(),
            &config.policy,
            policy,
            config.train.seed,
            config.train.fused,
        )?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed ^ ACTOR_SEED_SALT);
        let w = base.act_dim;
        let actor = FlatNet::from_mlp(&gaussian_actor_network(
            &config.policy,
            base.obs_dim,
            w,
            &mut rng,
        )?)?;
        let sac = Sac {
            log_alpha: [cfg.alpha.ln(), 0.0, 0.0],
            alpha_t: 1.0,
            target_entropy: cfg.target_entropy_scale * w as f32,
            log_std_mean: 0.0,
            cfg,
            base,
            actor,
        };
        sac.sync(policy)?;
        Ok(sac)
    }

    fn alpha(&self) -> f32 {
        self.log_alpha[0].exp()
    }

    /// Writes the deterministic actor, its mean log-std and the value head into `policy`.
    fn sync(&self, policy: &ActorCritic) -> Result<()> {
        let w = self.base.act_dim;
        policy
            .actor_net()
            .set_params(&deterministic_params(&self.actor, w))?;
        policy.set_log_std(&vec![self.log_std_mean; w])?;
        self.base.sync_value(policy)
    }

    /// One actor update (with the value head's when `fit_value`: once per round) and one
    /// temperature update on the last batch, drawn as `halves` (its rows `ranges`).
    fn actor_step(
        &mut self,
        halves: &[Batch; 2],
        ranges: &[Range<usize>; 2],
        fit_value: bool,
        rng: &mut ChaCha8Rng,
        lanes: &Lanes,
    ) -> Result<()> {
        let alpha = self.alpha();
        let b = &mut self.base;
        let w = b.act_dim;
        let eps = OffPolicy::normal(rng, b.batch.size * w);
        let critics = [&b.critics[0], &b.critics[1]];
        let (actor, value, fused) = (&self.actor, &b.value, b.fused);
        let [a1, a2] = losses::both(lanes, |k| -> Result<ActorGrads> {
            let (obs, eps) = (&halves[k].obs, OffPolicy::rows_of(&eps, w, &ranges[k]));
            if fused {
                Ok(losses::sac_actor_grads(
                    actor, critics, value, obs, &eps, alpha, fit_value,
                ))
            } else {
                plain::sac_actor_grads(actor, critics, value, obs, &eps, alpha, fit_value)
            }
        });
        let a = ActorGrads::merge([a1?, a2?], [ranges[0].len(), ranges[1].len()]);
        self.actor
            .adam_step(&a.actor, self.cfg.actor_lr, self.cfg.adam_eps);
        if fit_value {
            b.value
                .adam_step(&a.value, self.cfg.actor_lr, self.cfg.adam_eps);
        }
        self.log_std_mean = a.log_std_mean;
        b.record_actor(ActorStats {
            loss: a.loss,
            entropy: -a.logp_mean,
        });
        if self.cfg.autotune {
            // On the actor step's own log-probabilities (taken before its step), as
            // Stable-Baselines3 does; the loss's gradient needs only their mean.
            let logp = [a.logp_mean];
            let g = if b.fused {
                losses::alpha_grad(self.log_alpha[0], &logp, self.target_entropy)
            } else {
                plain::alpha_grad(self.log_alpha[0], &logp, self.target_entropy)?
            };
            let step = AdamStep {
                lr: self.cfg.critic_lr,
                eps: self.cfg.adam_eps,
                beta_1: 0.9,
                beta_2: 0.999,
                weight_decay: 0.0,
                t: self.alpha_t,
            };
            let [mut la, mut m, mut v] = self.log_alpha;
            adam_update(
                std::slice::from_mut(&mut la),
                &[g],
                std::slice::from_mut(&mut m),
                std::slice::from_mut(&mut v),
                1.0,
                &step,
            );
            self.log_alpha = [la, m, v];
            self.alpha_t += 1.0;
        }
        Ok(())
    }
}

impl OffPolicyLearner for Sac {
    fn base(&mut self) -> &mut OffPolicy {
        &mut self.base
    }

    /// The behaviour: a = tanh(μ + σ·ε) on normalised observations `obs`.
    fn act(&self, obs: &[f32], rng: &mut ChaCha8Rng) -> Vec<f32> {
        let out = self.actor.forward(obs);
        let rows = obs.len() / self.base.obs_dim;
        let eps = OffPolicy::normal(rng, rows * self.base.act_dim);
        squash(&out, &eps, self.base.act_dim).actions
    }

    /// One critic update on a fresh batch and the targets' averaging; every `policy_delay`-th,
    /// `policy_delay` actor and temperature updates.
    fn learn(&mut self, policy: &ActorCritic, rng: &mut ChaCha8Rng, lanes: &Lanes) -> Result<()> {
        let alpha = self.alpha();
        let b = &mut self.base;
        b.draw(policy, rng);
        let eps = OffPolicy::normal(rng, b.batch.size * b.act_dim);
        let gamma = self.cfg.gamma;
        let (halves, ranges) = b.halves();
        let (w, actor, fused) = (b.act_dim, &self.actor, b.fused);
        b.update_critics(&halves, &ranges, lanes, |k, targets| {
            let (half, eps) = (&halves[k], OffPolicy::rows_of(&eps, w, &ranges[k]));
            if fused {
                Ok(losses::sac_targets(
                    actor, targets, half, &eps, alpha, gamma,
                ))
            } else {
                plain::sac_targets(actor, targets, half, &eps, alpha, gamma)
            }
        })?;
        if b.critic_updates
            .is_multiple_of(self.cfg.policy_delay as u64)
            && b.actor_trains()
        {
            let rounds = if self.cfg.compensate_delay {
                self.cfg.policy_delay
            } else {
                1
            };
            for k in 0..rounds {
                self.actor_step(&halves, &ranges, k == 0, rng, lanes)?;
            }
        }
        self.base.polyak_critics();
        Ok(())
    }
}

impl Algorithm for Sac {
    fn update(
        &mut self,
        env: &mut VecEnv,
        policy: &mut ActorCritic,
        rng: &mut ChaCha8Rng,
        _progress: f64,
    ) -> Result<Update> {
        let n = env.num_envs();
        collect_and_learn(self, env, policy, rng, self.cfg.n_steps)?;
        self.sync(policy)?;
        Ok(Update {
            env_steps: (n * self.cfg.n_steps) as u64,
            episodes: env.take_finished(),
            stats: self.base.take_stats(self.cfg.critic_lr, Some(self.alpha())),
            first_ratio_deviation: None,
        })
    }

    fn save_state(&self, s: &mut Snapshot) -> anyhow::Result<()> {
        self.base.save_state(s, "sac.");
        self.actor.save_state(s, "sac.actor.");
        s.put("sac.log_alpha", &self.log_alpha);
        s.put_scalar("sac.alpha_t", self.alpha_t);
        s.put_scalar("sac.log_std_mean", self.log_std_mean);
        Ok(())
    }

    fn load_state(&mut self, s: &Snapshot) -> anyhow::Result<()> {
        self.base.load_state(s, "sac.")?;
        self.actor.load_state(s, "sac.actor.")?;
        let la = s.get_len::<f32>("sac.log_alpha", 3)?;
        self.log_alpha = [la[0], la[1], la[2]];
        self.alpha_t = s.get_scalar("sac.alpha_t")?;
        self.log_std_mean = s.get_scalar("sac.log_std_mean")?;
        Ok(())
    }
}
