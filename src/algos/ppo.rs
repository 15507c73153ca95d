//! PPO with a clipped ratio (Schulman et al. 2017), following CleanRL's `ppo.py`.

use super::optim::Optim;
use super::rollout::{RewardNorm, Rollout};
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::PpoConfig;
use crate::policy::ActorCritic;
use crate::worlds::VecEnv;
use candle_core::backprop::GradStore;
use candle_core::{Device, Result, Tensor};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};

/// The PPO learner: its hyperparameters, optimiser and rollout buffer.
pub struct Ppo {
    cfg: PpoConfig,
    threads: usize,
    optim: Optim,
    rollout: Rollout,
    loss_forward: std::time::Duration,
    /// Largest |ratio − 1| on the first minibatch of the first epoch of the latest update
    /// (0 up to float rounding: the policy has not moved yet).
    pub first_minibatch_ratio_dev: f32,
}

/// Rows `idx` of a row-major `[_, width]` buffer, as a `[idx.len(), width]` tensor.
pub(crate) fn gather_rows(src: &[f32], width: usize, idx: &[usize]) -> Result<Tensor> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&src[i * width..(i + 1) * width]);
    }
    Tensor::from_vec(out, (idx.len(), width), &Device::Cpu)
}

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

/// The gradients of one slice of a minibatch, and what it measured.
struct SliceGrads {
    grads: GradStore,
    n: usize,
    stats: LossTerms,
    log_ratios: Vec<f32>,
    forward_time: Duration,
}

/// The clipped-surrogate loss of samples `idx` (with their normalised advantages `adv`),
/// back-propagated.
fn slice_grads(
    policy: &ActorCritic,
    r: &Rollout,
    c: &PpoConfig,
    idx: &[usize],
    adv: &[f32],
) -> Result<SliceGrads> {
    let t0 = Instant::now();
    let n = idx.len();
    let obs = gather_rows(&r.obs, policy.obs_dim, idx)?;
    let actions = gather_rows(&r.actions, policy.action_width(), idx)?;
    let pick = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<f32>>();
    let adv = Tensor::from_slice(adv, n, &Device::Cpu)?;
    let old_logp = Tensor::from_vec(pick(&r.logp), n, &Device::Cpu)?;
    let returns = Tensor::from_vec(pick(&r.returns), n, &Device::Cpu)?;
    let old_values = Tensor::from_vec(pick(&r.values), n, &Device::Cpu)?;

    let (head, value) = policy.forward(&obs)?;
    let (logp, entropy) = policy.log_prob_entropy(&head, &actions)?;
    let log_ratio = (&logp - &old_logp)?;
    let ratio = log_ratio.exp()?;
    let clipped = ratio.clamp(1.0 - c.clip, 1.0 + c.clip)?;
    let pg_loss = (&ratio * &adv)?
        .minimum(&(&clipped * &adv)?)?
        .mean_all()?
        .neg()?;
    let v_err = (&value - &returns)?.sqr()?;
    let v_loss = if c.value_clip > 0.0 {
        let v_clipped =
            (&old_values + (&value - &old_values)?.clamp(-c.value_clip, c.value_clip)?)?;
        let v_err_clipped = (v_clipped - &returns)?.sqr()?;
        (v_err.maximum(&v_err_clipped)?.mean_all()? * 0.5)?
    } else {
        (v_err.mean_all()? * 0.5)?
    };
    let ent = entropy.mean_all()?;
    let loss = ((&pg_loss - (&ent * c.ent_coef as f64)?)? + (&v_loss * c.value_coef as f64)?)?;
    let forward_time = t0.elapsed();
    let grads = loss.backward()?;
    Ok(SliceGrads {
        grads,
        n,
        stats: LossTerms {
            policy_loss: pg_loss.to_scalar()?,
            value_loss: v_loss.to_scalar()?,
            entropy: ent.to_scalar()?,
        },
        log_ratios: log_ratio.to_vec1()?,
        forward_time,
    })
}

impl Ppo {
    /// A learner with Adam (ε from the config, no weight decay) over all of `policy`'s variables.
    /// `threads` computes each minibatch's gradient data-parallel on that many threads;
    /// `num_envs` is the number of worlds it will collect from.
    pub fn new(
        cfg: PpoConfig,
        policy: &ActorCritic,
        threads: usize,
        num_envs: usize,
    ) -> Result<Ppo> {
        let optim = Optim::adam(policy.vars(), cfg.learning_rate, cfg.adam_eps, 0.0)?;
        let reward_norm = cfg.normalize_rewards.then(|| RewardNorm::new(num_envs));
        Ok(Ppo {
            threads: threads.max(1),
            cfg,
            optim,
            rollout: Rollout::new(reward_norm),
            loss_forward: std::time::Duration::ZERO,
            first_minibatch_ratio_dev: f32::NAN,
        })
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
        let batch = r.len();
        let vars = policy.vars();
        let mut idx: Vec<usize> = (0..batch).collect();
        let mut sums = UpdateStats::default();
        let mut count = 0.0f32;
        let policy: &ActorCritic = policy;
        'epochs: for epoch in 0..c.epochs {
            idx.shuffle(rng);
            for (m, mb) in idx.chunks(c.minibatch_size.min(batch)).enumerate() {
                let t_loss = Instant::now();
                let mut adv: Vec<f32> = mb.iter().map(|&i| r.advantages[i]).collect();
                if c.normalize_advantages {
                    super::normalize(&mut adv);
                }
                // Data-parallel: each thread takes a slice of the minibatch; the minibatch's
                // gradient is the size-weighted mean of the slices' gradients.
                let parts = self.threads.clamp(1, mb.len());
                let size = mb.len().div_ceil(parts);
                let slices: Vec<(&[usize], &[f32])> =
                    mb.chunks(size).zip(adv.chunks(size)).collect();
                let results: Vec<Result<SliceGrads>> = if slices.len() == 1 {
                    vec![slice_grads(policy, r, c, slices[0].0, slices[0].1)]
                } else {
                    std::thread::scope(|scope| {
                        // The calling thread takes the first slice itself.
                        let handles: Vec<_> = slices[1..]
                            .iter()
                            .map(|(ix, a)| scope.spawn(move || slice_grads(policy, r, c, ix, a)))
                            .collect();
                        let first = slice_grads(policy, r, c, slices[0].0, slices[0].1);
                        std::iter::once(first)
                            .chain(
                                handles
                                    .into_iter()
                                    .map(|h| h.join().expect("a gradient thread panicked")),
                            )
                            .collect()
                    })
                };
                let results = results.into_iter().collect::<Result<Vec<_>>>()?;
                let n = mb.len() as f32;
                let mut parts_iter = results.into_iter();
                let first = parts_iter.next().expect("at least one slice");
                self.loss_forward += first.forward_time;
                self.optim.profile.backward += t_loss.elapsed().saturating_sub(first.forward_time);
                let mut grads = first.grads;
                let mut stats = first.stats.scaled(first.n as f32 / n);
                let mut log_ratios = first.log_ratios;
                let rest: Vec<SliceGrads> = parts_iter.collect();
                if !rest.is_empty() {
                    for var in &vars {
                        let t = var.as_tensor();
                        let Some(g0) = grads.remove(t) else { continue };
                        let mut acc = g0.affine(first.n as f64 / n as f64, 0.0)?;
                        for part in &rest {
                            if let Some(g) = part.grads.get(t) {
                                acc = (acc + g.affine(part.n as f64 / n as f64, 0.0)?)?;
                            }
                        }
                        grads.insert(t, acc);
                    }
                    for part in &rest {
                        stats = stats.plus(&part.stats.scaled(part.n as f32 / n));
                        log_ratios.extend_from_slice(&part.log_ratios);
                    }
                }
                let norm = self.optim.clip_step(&mut grads, &vars, c.max_grad_norm)?;

                let kl = log_ratios.iter().map(|&l| (l.exp() - 1.0) - l).sum::<f32>() / n;
                let clip_frac = log_ratios
                    .iter()
                    .filter(|&&l| (l.exp() - 1.0).abs() > c.clip)
                    .count() as f32
                    / n;
                if epoch == 0 && m == 0 {
                    self.first_minibatch_ratio_dev = log_ratios
                        .iter()
                        .map(|&l| (l.exp() - 1.0).abs())
                        .fold(0.0, f32::max);
                }
                sums.policy_loss += stats.policy_loss;
                sums.value_loss += stats.value_loss;
                sums.entropy += stats.entropy;
                sums.approx_kl += kl;
                sums.clip_fraction += clip_frac;
                sums.grad_norm += norm;
                count += 1.0;
                if c.target_kl > 0.0 && kl > c.target_kl {
                    break 'epochs;
                }
            }
        }
        let mean = |x: f32| x / count.max(1.0);
        Ok(Update {
            env_steps: batch as u64,
            episodes,
            stats: UpdateStats {
                policy_loss: mean(sums.policy_loss),
                value_loss: mean(sums.value_loss),
                entropy: mean(sums.entropy),
                approx_kl: mean(sums.approx_kl),
                clip_fraction: mean(sums.clip_fraction),
                explained_variance: explained_variance(&r.values, &r.returns),
                learning_rate: lr as f32,
                grad_norm: mean(sums.grad_norm),
            },
        })
    }

    fn profile(&self) -> Profile {
        let mut p = self.rollout.profile.add(&self.optim.profile);
        p.loss_forward = self.loss_forward;
        p
    }
}
