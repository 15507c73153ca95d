//! PPO with a clipped ratio (Schulman et al. 2017), following CleanRL's `ppo.py`.

use super::on_policy::{LossTime, OnPolicy};
use super::optim::{data_parallel_grads, Optim};
use super::rollout::{gather_rows, pick_rows, Rollout};
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::{Config, PpoConfig};
use crate::parallel::Lanes;
use crate::policy::{ActorCritic, LossData, LossSpec, Surrogate, ValueTerm};
use crate::snapshot::Snapshot;
use crate::worlds::VecEnv;
use candle_core::backprop::GradStore;
use candle_core::{Result, Var};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};

/// The PPO learner: its hyperparameters, optimiser and rollout buffer.
pub struct Ppo {
    cfg: PpoConfig,
    state: OnPolicy,
}

/// The value term's factor inside the loss: ½·MSE, as CleanRL's `ppo.py` and
/// Stable-Baselines3's PPO write it (`v_loss = 0.5 * ((newvalue - b_returns) ** 2).mean()`),
/// so `ppo.value_coef = 0.5` weighs the value error by ¼ overall. A2C and REINFORCE use plain
/// MSE ([`super::a2c::VALUE_LOSS_SCALE`]).
pub const VALUE_LOSS_SCALE: f32 = 0.5;

/// Loss terms of a slice, for the update's statistics.
#[derive(Debug, Clone, Copy, Default)]
struct LossTerms {
    policy_loss: f32,
    value_loss: f32,
    entropy: f32,
}

impl LossTerms {
    fn scaled(&self, k: f32) -> LossTerms {
        LossTerms {
            policy_loss: self.policy_loss * k,
            value_loss: self.value_loss * k,
            entropy: self.entropy * k,
        }
    }
    fn plus(&self, o: &LossTerms) -> LossTerms {
        LossTerms {
            policy_loss: self.policy_loss + o.policy_loss,
            value_loss: self.value_loss + o.value_loss,
            entropy: self.entropy + o.entropy,
        }
    }
}

/// What one slice of a minibatch measured besides its gradients.
struct SliceStats {
    stats: LossTerms,
    log_ratios: Vec<f32>,
    forward_time: Duration,
}

/// The clipped-surrogate loss of samples `idx` (with their normalised advantages `adv`) and
/// entropy-bonus weight `ent_coef`, back-propagated.
fn slice_grads(
    policy: &ActorCritic,
    r: &Rollout,
    c: &PpoConfig,
    ent_coef: f32,
    idx: &[usize],
    adv: &[f32],
) -> Result<(GradStore, SliceStats)> {
    let t0 = Instant::now();
    let obs = gather_rows(&r.obs, policy.obs_dim, idx)?;
    let pick = |v: &[f32]| pick_rows(v, 1, idx);
    let data = LossData {
        actions: pick_rows(&r.actions, policy.action_width(), idx),
        advantages: adv.to_vec(),
        old_logp: pick(&r.logp),
        returns: pick(&r.returns),
        old_values: pick(&r.values),
    };
    let spec = LossSpec {
        kind: policy.kind,
        surrogate: Surrogate::Clipped { clip: c.clip },
        ent_coef,
        value: Some(ValueTerm {
            coef: c.value_coef,
            scale: VALUE_LOSS_SCALE,
            clip: c.value_clip,
        }),
    };
    let (loss, stats) = policy.loss(spec, data, &obs)?;
    let forward_time = t0.elapsed();
    let grads = loss.backward()?;
    let measured = SliceStats {
        stats: LossTerms {
            policy_loss: stats.policy_loss,
            value_loss: stats.value_loss,
            entropy: stats.entropy,
        },
        log_ratios: stats.log_ratios,
        forward_time,
    };
    Ok((grads, measured))
}

/// What one minibatch measured: its loss terms (the slices' size-weighted mean) and what its
/// probability ratios say about how far the policy moved.
struct Minibatch {
    terms: LossTerms,
    /// CleanRL's approximate KL, mean((ratio − 1) − log ratio).
    approx_kl: f32,
    /// Fraction of samples with |ratio − 1| > clip.
    clip_fraction: f32,
    /// Largest |ratio − 1|.
    max_ratio_dev: f32,
}

/// The gradient of minibatch `mb` (advantages `adv`): `ppo.gradient_shards` slices computed
/// across `lanes` and merged (see [`data_parallel_grads`]), with what the minibatch measured and
/// the time its loss took.
#[allow(clippy::too_many_arguments)]
fn minibatch_grads(
    policy: &ActorCritic,
    r: &Rollout,
    c: &PpoConfig,
    ent_coef: f32,
    mb: &[usize],
    adv: &[f32],
    lanes: &Lanes,
    vars: &[Var],
) -> Result<(GradStore, Minibatch, LossTime)> {
    let t0 = Instant::now();
    let (grads, parts) = data_parallel_grads(mb.len(), c.gradient_shards, lanes, vars, |s| {
        slice_grads(policy, r, c, ent_coef, &mb[s.clone()], &adv[s])
    })?;
    // Slices run side by side on several lanes, one after another on one.
    let forward = if lanes.threads() > 1 {
        parts[0].1.forward_time
    } else {
        parts.iter().map(|(_, p)| p.forward_time).sum()
    };
    let time = LossTime {
        forward,
        backward: t0.elapsed().saturating_sub(forward),
    };
    let n = mb.len() as f32;
    let mut terms = LossTerms::default();
    let mut log_ratios = Vec::with_capacity(mb.len());
    for (k, (size, part)) in parts.iter().enumerate() {
        let scaled = part.stats.scaled(*size as f32 / n);
        terms = if k == 0 { scaled } else { terms.plus(&scaled) };
        log_ratios.extend_from_slice(&part.log_ratios);
    }
    let dev = |l: f32| (l.exp() - 1.0).abs();
    let measured = Minibatch {
        terms,
        approx_kl: log_ratios.iter().map(|&l| (l.exp() - 1.0) - l).sum::<f32>() / n,
        clip_fraction: log_ratios.iter().filter(|&&l| dev(l) > c.clip).count() as f32 / n,
        max_ratio_dev: log_ratios.iter().map(|&l| dev(l)).fold(0.0, f32::max),
    };
    Ok((grads, measured, time))
}

/// The update's statistics summed over its minibatches.
#[derive(Default)]
struct Sums {
    stats: UpdateStats,
    count: f32,
    first_ratio_dev: f32,
}

impl Sums {
    /// Adds a minibatch and the gradient norm of its step.
    fn add(&mut self, m: &Minibatch, grad_norm: f32) {
        if self.count == 0.0 {
            self.first_ratio_dev = m.max_ratio_dev;
        }
        let s = &mut self.stats;
        s.policy_loss += m.terms.policy_loss;
        s.value_loss += m.terms.value_loss;
        s.entropy += m.terms.entropy;
        s.approx_kl += m.approx_kl;
        s.clip_fraction += m.clip_fraction;
        s.grad_norm += grad_norm;
        self.count += 1.0;
    }

    /// The minibatches' means, with the batch's explained variance and the learning rate.
    fn means(&self, explained_variance: f32, learning_rate: f64) -> UpdateStats {
        let mean = |x: f32| x / self.count.max(1.0);
        let s = &self.stats;
        UpdateStats {
            policy_loss: mean(s.policy_loss),
            value_loss: mean(s.value_loss),
            entropy: mean(s.entropy),
            approx_kl: mean(s.approx_kl),
            clip_fraction: mean(s.clip_fraction),
            explained_variance,
            learning_rate: learning_rate as f32,
            grad_norm: mean(s.grad_norm),
            ..UpdateStats::default()
        }
    }
}

/// The entropy-bonus weight at `progress` ∈ [0, 1] of the run: `ent_coef`, decayed linearly to
/// 0 when `ent_decay` is set.
fn entropy_weight(c: &PpoConfig, progress: f64) -> f32 {
    if c.ent_decay {
        c.ent_coef * (1.0 - progress).clamp(0.0, 1.0) as f32
    } else {
        c.ent_coef
    }
}

/// [`super::REGISTRY`]'s builder: `[ppo]` of `config`, over `env.num_envs` worlds.
pub fn build(config: &Config, policy: &ActorCritic) -> Result<Box<dyn Algorithm>> {
    Ok(Box::new(Ppo::new(
        config.ppo.clone(),
        policy,
        config.env.num_envs,
    )?))
}

impl Ppo {
    /// A learner with Adam (ε from the config, no weight decay) over all of `policy`'s variables,
    /// for `num_envs` worlds. Its minibatch gradients run on the threads of the worlds it is
    /// given ([`VecEnv::lanes`]).
    pub fn new(cfg: PpoConfig, policy: &ActorCritic, num_envs: usize) -> Result<Ppo> {
        let optim = Optim::adam(
            policy.vars(),
            cfg.learning_rate,
            cfg.adam_eps,
            0.0,
            policy.fused,
        )?;
        let state = OnPolicy::new(optim, cfg.normalize_rewards, num_envs);
        Ok(Ppo { cfg, state })
    }
}

impl Algorithm for Ppo {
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
        let (policy, lanes): (&ActorCritic, &Lanes) = (policy, env.lanes());
        let ent_coef = entropy_weight(c, progress);
        let r = &self.state.rollout;
        let vars = policy.vars();
        let mut idx: Vec<usize> = (0..r.len()).collect();
        let mut sums = Sums::default();
        let mut time = LossTime::default();
        for _ in 0..c.epochs {
            idx.shuffle(rng);
            let mut approx_kl = 0.0;
            for mb in idx.chunks(c.minibatch_size.min(r.len())) {
                let mut adv: Vec<f32> = mb.iter().map(|&i| r.advantages[i]).collect();
                if c.normalize_advantages {
                    super::normalize(&mut adv);
                }
                let (mut grads, m, t) =
                    minibatch_grads(policy, r, c, ent_coef, mb, &adv, lanes, &vars)?;
                let norm = self
                    .state
                    .optim
                    .clip_step(&mut grads, &vars, c.max_grad_norm)?;
                approx_kl = m.approx_kl;
                sums.add(&m, norm);
                time.add(t);
            }
            // Early stop as CleanRL's ppo.py does it: after the epoch, on the approximate KL of
            // its last minibatch. (No shipped config sets target_kl > 0.)
            if c.target_kl > 0.0 && approx_kl > c.target_kl {
                break;
            }
        }
        let update = Update {
            env_steps: r.len() as u64,
            episodes: batch.episodes,
            stats: sums.means(
                explained_variance(&r.values, &r.returns),
                batch.learning_rate,
            ),
            first_ratio_deviation: Some(sums.first_ratio_dev),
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

#[cfg(test)]
mod tests {
    use super::{entropy_weight, Ppo};
    use crate::algos::Algorithm;
    use crate::config::Config;
    use crate::policy::ActorCritic;
    use crate::worlds::VecEnv;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn entropy_weight_decays_linearly_to_zero_only_when_asked() {
        let mut c = crate::config::PpoConfig {
            ent_coef: 0.01,
            ..Default::default()
        };
        assert_eq!(entropy_weight(&c, 0.75), 0.01);
        c.ent_decay = true;
        assert_eq!(entropy_weight(&c, 0.0), 0.01);
        assert!((entropy_weight(&c, 0.75) - 0.0025).abs() < 1e-9);
        assert_eq!(entropy_weight(&c, 1.0), 0.0);
        assert_eq!(entropy_weight(&c, 1.5), 0.0);
    }

    #[test]
    fn ppo_ratio_is_one_on_the_first_minibatch_of_the_first_epoch() {
        let mut config = Config::default();
        config.env.num_envs = 2;
        config.ppo.n_steps = 64;
        config.ppo.minibatch_size = 32;
        config.ppo.epochs = 2;
        // As `train::build` seeds a run (algos sit below train).
        let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed);
        let lanes = std::sync::Arc::new(crate::parallel::Lanes::new(2).unwrap());
        let mut env = VecEnv::from_config(&config, config.env.num_envs, rng.random(), Some(lanes));
        let mut policy =
            ActorCritic::new(&config.policy, env.obs_dim(), env.action_space(), &mut rng).unwrap();
        policy.fused = config.train.fused;
        let mut ppo = Ppo::new(config.ppo.clone(), &policy, config.env.num_envs).unwrap();
        for _ in 0..3 {
            let update = ppo.update(&mut env, &mut policy, &mut rng, 0.0).unwrap();
            assert_eq!(update.env_steps, 128);
            let dev = update.first_ratio_deviation.unwrap();
            assert!(dev < 1e-5, "max |ratio − 1| = {dev}");
            assert!(update.stats.approx_kl >= 0.0);
        }
    }

    #[test]
    fn a_run_is_the_same_bit_for_bit_on_one_two_and_three_threads() {
        for shards in [1, 2, 3] {
            let one = run_on(1, shards);
            assert_eq!(one, run_on(2, shards), "{shards} gradient slices");
            assert_eq!(one, run_on(3, shards), "{shards} gradient slices");
        }
    }

    /// Policy variables and observations after three small landing2d updates.
    fn run_on(threads: usize, shards: usize) -> Vec<Vec<f32>> {
        let mut config = Config::default();
        config.env.num_envs = 4;
        config.ppo.n_steps = 64;
        config.ppo.minibatch_size = 64;
        config.ppo.epochs = 2;
        config.train.threads = threads;
        config.ppo.gradient_shards = shards;
        // As `train::build` seeds a run: the generator, then the worlds' seed, then the weights.
        let mut rng = ChaCha8Rng::seed_from_u64(config.train.seed);
        let lanes = std::sync::Arc::new(crate::parallel::Lanes::new(threads).unwrap());
        let mut env = VecEnv::from_config(&config, config.env.num_envs, rng.random(), Some(lanes));
        let mut policy =
            ActorCritic::new(&config.policy, env.obs_dim(), env.action_space(), &mut rng).unwrap();
        let mut ppo = Ppo::new(config.ppo.clone(), &policy, config.env.num_envs).unwrap();
        for u in 0..3 {
            ppo.update(&mut env, &mut policy, &mut rng, u as f64 / 3.0)
                .unwrap();
        }
        let mut out: Vec<Vec<f32>> = policy
            .vars()
            .iter()
            .map(|v| v.as_tensor().flatten_all().unwrap().to_vec1().unwrap())
            .collect();
        out.push(env.obs.clone());
        out
    }
}
