//! PPO with a clipped ratio (Schulman et al. 2017), following CleanRL's `ppo.py`.

use super::optim::Optim;
use super::rollout::Rollout;
use super::{explained_variance, Algorithm, Profile, Update, UpdateStats};
use crate::config::PpoConfig;
use crate::policy::ActorCritic;
use crate::worlds::VecEnv;
use candle_core::{Device, Result, Tensor};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// The PPO learner: its hyperparameters, optimiser and rollout buffer.
pub struct Ppo {
    cfg: PpoConfig,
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

impl Ppo {
    /// A learner with Adam (ε from the config, no weight decay) over all of `policy`'s variables.
    pub fn new(cfg: PpoConfig, policy: &ActorCritic) -> Result<Ppo> {
        let optim = Optim::adam(policy.vars(), cfg.learning_rate, cfg.adam_eps, 0.0)?;
        Ok(Ppo {
            cfg,
            optim,
            rollout: Rollout::default(),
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
        let d = policy.obs_dim;
        let w = policy.action_width();
        let vars = policy.vars();
        let mut idx: Vec<usize> = (0..batch).collect();
        let mut sums = UpdateStats::default();
        let mut count = 0.0f32;
        'epochs: for epoch in 0..c.epochs {
            idx.shuffle(rng);
            for (m, mb) in idx.chunks(c.minibatch_size.min(batch)).enumerate() {
                let t_loss = std::time::Instant::now();
                let obs = gather_rows(&r.obs, d, mb)?;
                let actions = gather_rows(&r.actions, w, mb)?;
                let pick = |v: &[f32]| mb.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let mut adv = pick(&r.advantages);
                if c.normalize_advantages {
                    super::normalize(&mut adv);
                }
                let n = mb.len();
                let adv = Tensor::from_vec(adv, n, &Device::Cpu)?;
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
                    let v_clipped = (&old_values
                        + (&value - &old_values)?.clamp(-c.value_clip, c.value_clip)?)?;
                    let v_err_clipped = (v_clipped - &returns)?.sqr()?;
                    (v_err.maximum(&v_err_clipped)?.mean_all()? * 0.5)?
                } else {
                    (v_err.mean_all()? * 0.5)?
                };
                let ent = entropy.mean_all()?;
                let loss =
                    ((&pg_loss - (&ent * c.ent_coef as f64)?)? + (&v_loss * c.value_coef as f64)?)?;
                self.loss_forward += t_loss.elapsed();
                let norm = self
                    .optim
                    .backward_clip_step(&loss, &vars, c.max_grad_norm)?;

                let lr_vals: Vec<f32> = log_ratio.to_vec1()?;
                let kl = lr_vals.iter().map(|&l| (l.exp() - 1.0) - l).sum::<f32>() / n as f32;
                let clip_frac = lr_vals
                    .iter()
                    .filter(|&&l| (l.exp() - 1.0).abs() > c.clip)
                    .count() as f32
                    / n as f32;
                if epoch == 0 && m == 0 {
                    self.first_minibatch_ratio_dev = lr_vals
                        .iter()
                        .map(|&l| (l.exp() - 1.0).abs())
                        .fold(0.0, f32::max);
                }
                sums.policy_loss += pg_loss.to_scalar::<f32>()?;
                sums.value_loss += v_loss.to_scalar::<f32>()?;
                sums.entropy += ent.to_scalar::<f32>()?;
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
