//! The fused gradients of TD3 and SAC: every network runs through the fused kernels on flat
//! vectors, and the losses' derivatives are written out by hand. [`super::plain`] computes the
//! same quantities as a composition of candle ops with candle's autograd (the reference the
//! tests hold these to, with finite differences besides).
//!
//! The random draws (TD3's target-policy noise, SAC's reparameterisation noise) come in as
//! arguments, drawn by the learner from the run's seeded generator, so both paths see the same
//! numbers.

use super::nets::{columns, concat_rows, FlatNet, Pass};
use super::replay::Batch;
use crate::parallel::Lanes;
use crate::policy::fused::math::tanh;

/// Lower bound of SAC's log-std (CleanRL's `LOG_STD_MIN`).
pub const SAC_LOG_STD_MIN: f32 = -5.0;
/// Upper bound of SAC's log-std (CleanRL's `LOG_STD_MAX`).
pub const SAC_LOG_STD_MAX: f32 = 2.0;
/// Added inside the tanh correction's logarithm, log(1 − tanh(u)² + ε) (CleanRL's 1e-6).
pub const SQUASH_EPS: f32 = 1e-6;
/// ½·log(2π).
const HALF_LOG_TWO_PI: f32 = 0.918_938_5;

/// The twin critics' gradients on one batch.
#[derive(Debug, Clone, Default)]
pub struct CriticGrads {
    /// mean((Q₁ − y)²) + mean((Q₂ − y)²).
    pub loss: f32,
    /// The mean of Q₁ and Q₂ over the batch.
    pub q_mean: f32,
    /// ∂loss/∂θ of each critic.
    pub grads: [Vec<f32>; 2],
}

/// The actor's gradient on one batch, with the value head's distillation beside it.
#[derive(Debug, Clone, Default)]
pub struct ActorGrads {
    /// The actor's loss: TD3 −mean Q₁(s, π(s)); SAC mean(α·log π − min Q).
    pub loss: f32,
    /// ∂loss/∂θ of the actor.
    pub actor: Vec<f32>,
    /// mean((V(s) − target)²), the value head fitted to the actor's value estimate.
    pub value_loss: f32,
    /// ∂value_loss/∂θ of the value head.
    pub value: Vec<f32>,
    /// SAC: mean log π of the actions drawn (0 for TD3).
    pub logp_mean: f32,
    /// SAC: mean log-std of the actor over the batch (0 for TD3).
    pub log_std_mean: f32,
}

/// The gradient of a mean over rows from its two halves' (each a mean over its own rows):
/// the size-weighted mean, in a fixed order, so the result does not depend on the lanes.
fn weighted(a: &[f32], na: usize, b: &[f32], nb: usize) -> Vec<f32> {
    let n = (na + nb) as f32;
    let (ka, kb) = (na as f32 / n, nb as f32 / n);
    a.iter().zip(b).map(|(x, y)| ka * x + kb * y).collect()
}

fn weighted1(a: f32, na: usize, b: f32, nb: usize) -> f32 {
    weighted(&[a], na, &[b], nb)[0]
}

impl CriticGrads {
    /// The whole batch's gradients from those of its two halves of `sizes` rows.
    pub fn merge([a, b]: [CriticGrads; 2], [na, nb]: [usize; 2]) -> CriticGrads {
        CriticGrads {
            loss: weighted1(a.loss, na, b.loss, nb),
            q_mean: weighted1(a.q_mean, na, b.q_mean, nb),
            grads: [
                weighted(&a.grads[0], na, &b.grads[0], nb),
                weighted(&a.grads[1], na, &b.grads[1], nb),
            ],
        }
    }
}

impl ActorGrads {
    /// The whole batch's gradients from those of its two halves of `sizes` rows.
    pub fn merge([a, b]: [ActorGrads; 2], [na, nb]: [usize; 2]) -> ActorGrads {
        ActorGrads {
            loss: weighted1(a.loss, na, b.loss, nb),
            actor: weighted(&a.actor, na, &b.actor, nb),
            value_loss: weighted1(a.value_loss, na, b.value_loss, nb),
            value: weighted(&a.value, na, &b.value, nb),
            logp_mean: weighted1(a.logp_mean, na, b.logp_mean, nb),
            log_std_mean: weighted1(a.log_std_mean, na, b.log_std_mean, nb),
        }
    }
}

/// The two halves of `n` rows (the first takes the odd row).
pub fn halves(n: usize) -> [std::ops::Range<usize>; 2] {
    let h = n.div_ceil(2);
    [0..h, h..n]
}

/// `f(0)` and `f(1)`, side by side when `lanes` has two.
pub fn both<R: Send>(lanes: &Lanes, f: impl Fn(usize) -> R + Sync) -> [R; 2] {
    let mut v = lanes.map(2, f).into_iter();
    let a = v.next().expect("two results");
    let b = v.next().expect("two results");
    [a, b]
}

/// Bellman targets y = r + γ·(1 − terminated)·next for next-state values `next`.
fn bellman(b: &Batch, next: impl Iterator<Item = f32>, gamma: f32) -> Vec<f32> {
    b.rewards
        .iter()
        .zip(&b.terminated)
        .zip(next)
        .map(|((&r, &t), n)| r + gamma * (1.0 - t) * n)
        .collect()
}

/// TD3's targets: a′ = clip(π′(s′) + noise, −1, 1) with the target actor, then
/// y = r + γ·(1 − terminated)·min(Q′₁, Q′₂)(s′, a′). `noise` is the already clipped smoothing
/// noise, `size × width`.
pub fn td3_targets(
    actor_target: &FlatNet,
    critic_targets: [&FlatNet; 2],
    b: &Batch,
    noise: &[f32],
    gamma: f32,
) -> Vec<f32> {
    let d = actor_target.layout.in_dim;
    let w = actor_target.layout.out_dim;
    let mut next_actions = actor_target.forward(&b.next_obs);
    for (a, n) in next_actions.iter_mut().zip(noise) {
        *a = (*a + n).clamp(-1.0, 1.0);
    }
    let x = concat_rows(&b.next_obs, d, &next_actions, w);
    let [q1, q2] = [0, 1].map(|i| critic_targets[i].forward(&x));
    bellman(b, q1.iter().zip(&q2).map(|(a, b)| a.min(*b)), gamma)
}

/// The twin critics' squared errors against targets `y` on the batch's (s, a), and their
/// gradients.
pub fn critic_grads(critics: [&FlatNet; 2], b: &Batch, y: &[f32]) -> CriticGrads {
    let w = b.actions.len() / b.size.max(1);
    let d = critics[0].layout.in_dim - w;
    let x = concat_rows(&b.obs, d, &b.actions, w);
    let n = b.size as f32;
    let parts = [0, 1].map(|i| {
        let pass = critics[i].forward_kept(x.clone());
        let g: Vec<f32> = pass
            .y
            .iter()
            .zip(y)
            .map(|(q, y)| 2.0 * (q - y) / n)
            .collect();
        let loss = pass
            .y
            .iter()
            .zip(y)
            .map(|(q, y)| (q - y) * (q - y))
            .sum::<f32>()
            / n;
        let q_mean = pass.y.iter().sum::<f32>() / n;
        let (grad, _) = critics[i].backward(&pass, &g, false);
        (loss, q_mean, grad)
    });
    let [(l1, m1, g1), (l2, m2, g2)] = parts;
    CriticGrads {
        loss: l1 + l2,
        q_mean: 0.5 * (m1 + m2),
        grads: [g1, g2],
    }
}

/// Fits the value head to `target` (detached) on observations `obs`: its loss and gradient.
fn value_fit(value: &FlatNet, obs: &[f32], target: &[f32]) -> (f32, Vec<f32>) {
    let n = target.len() as f32;
    let pass = value.forward_kept(obs.to_vec());
    let g: Vec<f32> = pass
        .y
        .iter()
        .zip(target)
        .map(|(v, t)| 2.0 * (v - t) / n)
        .collect();
    let loss = pass
        .y
        .iter()
        .zip(target)
        .map(|(v, t)| (v - t) * (v - t))
        .sum::<f32>()
        / n;
    (loss, value.backward(&pass, &g, false).0)
}

/// TD3's actor loss −mean Q₁(s, π(s)) on normalised observations `obs` and its gradient
/// through the critic into the actor; the value head is fitted to Q₁(s, π(s)) beside it.
pub fn td3_actor_grads(
    actor: &FlatNet,
    critic: &FlatNet,
    value: &FlatNet,
    obs: &[f32],
) -> ActorGrads {
    let d = actor.layout.in_dim;
    let w = actor.layout.out_dim;
    let pa = actor.forward_kept(obs.to_vec());
    let pq = critic.forward_kept(concat_rows(obs, d, &pa.y, w));
    let n = pq.y.len() as f32;
    let loss = -pq.y.iter().sum::<f32>() / n;
    let dx = critic.backward_input(&pq, &vec![-1.0 / n; pq.y.len()]);
    let da = columns(&dx, d + w, d, w);
    let (g_actor, _) = actor.backward(&pa, &da, false);
    let (value_loss, g_value) = value_fit(value, obs, &pq.y);
    ActorGrads {
        loss,
        actor: g_actor,
        value_loss,
        value: g_value,
        ..ActorGrads::default()
    }
}

/// Actions drawn from SAC's squashed Gaussian, with what the gradient needs.
#[derive(Debug, Clone, Default)]
pub struct Squashed {
    /// a = tanh(μ + σ·ε), `rows × width`.
    pub actions: Vec<f32>,
    /// log π(a | s) per row, with the tanh correction.
    pub logp: Vec<f32>,
    /// σ per element.
    std: Vec<f32>,
    /// tanh of the raw log-std per element (the log-std's squashing into its bounds).
    t: Vec<f32>,
    /// The log-std per element.
    pub log_std: Vec<f32>,
}

/// Samples SAC's policy from the actor's output rows `out` (`rows × 2·width`: means, then raw
/// log-stds) with standard-normal noise `eps` (`rows × width`), as CleanRL's `get_action`:
/// log σ = min + ½(max − min)(tanh(raw) + 1), a = tanh(μ + σ·ε),
/// log π = Σ [−ε²/2 − log σ − ½ log 2π − log(1 − a² + 10⁻⁶)].
pub fn squash(out: &[f32], eps: &[f32], width: usize) -> Squashed {
    let rows = eps.len() / width.max(1);
    let mut s = Squashed {
        actions: Vec::with_capacity(rows * width),
        logp: Vec::with_capacity(rows),
        std: Vec::with_capacity(rows * width),
        t: Vec::with_capacity(rows * width),
        log_std: Vec::with_capacity(rows * width),
    };
    let half_range = 0.5 * (SAC_LOG_STD_MAX - SAC_LOG_STD_MIN);
    for r in 0..rows {
        let row = &out[r * 2 * width..(r + 1) * 2 * width];
        let mut logp = 0.0f32;
        for j in 0..width {
            let e = eps[r * width + j];
            let t = tanh(row[width + j]);
            let log_std = SAC_LOG_STD_MIN + half_range * (t + 1.0);
            let std = log_std.exp();
            let a = tanh(row[j] + std * e);
            logp += -0.5 * e * e - log_std - HALF_LOG_TWO_PI - (1.0 - a * a + SQUASH_EPS).ln();
            s.actions.push(a);
            s.std.push(std);
            s.t.push(t);
            s.log_std.push(log_std);
        }
        s.logp.push(logp);
    }
    s
}

/// SAC's targets: a′ ~ π(·|s′) with noise `eps`, then
/// y = r + γ·(1 − terminated)·(min(Q′₁, Q′₂)(s′, a′) − α·log π(a′|s′)).
pub fn sac_targets(
    actor: &FlatNet,
    critic_targets: [&FlatNet; 2],
    b: &Batch,
    eps: &[f32],
    alpha: f32,
    gamma: f32,
) -> Vec<f32> {
    let d = actor.layout.in_dim;
    let w = actor.layout.out_dim / 2;
    let s = squash(&actor.forward(&b.next_obs), eps, w);
    let x = concat_rows(&b.next_obs, d, &s.actions, w);
    let [q1, q2] = [0, 1].map(|i| critic_targets[i].forward(&x));
    let next = q1
        .iter()
        .zip(&q2)
        .zip(&s.logp)
        .map(|((a, b), lp)| a.min(*b) - alpha * lp);
    bellman(b, next, gamma)
}

/// SAC's actor loss mean(α·log π(a|s) − min(Q₁, Q₂)(s, a)), a = the reparameterised sample with
/// noise `eps`, and its gradient into the actor (through both critics' inputs, the tanh, the
/// correction and the log-std's squashing); the value head is fitted to the soft value
/// min Q − α·log π beside it when `fit_value` (else its loss and gradient are zero).
pub fn sac_actor_grads(
    actor: &FlatNet,
    critics: [&FlatNet; 2],
    value: &FlatNet,
    obs: &[f32],
    eps: &[f32],
    alpha: f32,
    fit_value: bool,
) -> ActorGrads {
    let d = actor.layout.in_dim;
    let w = actor.layout.out_dim / 2;
    let pa = actor.forward_kept(obs.to_vec());
    let s = squash(&pa.y, eps, w);
    let x = concat_rows(obs, d, &s.actions, w);
    let passes: [Pass; 2] = [0, 1].map(|i| critics[i].forward_kept(x.clone()));
    let rows = s.logp.len();
    let n = rows as f32;
    // ∂(−min)/∂Q_i: the smaller critic takes the gradient (a tie splits it, as candle's
    // `minimum` does).
    let mut g = [vec![0.0f32; rows], vec![0.0f32; rows]];
    let mut soft = Vec::with_capacity(rows);
    let mut loss = 0.0f32;
    for (r, (&q1, &q2)) in passes[0].y.iter().zip(&passes[1].y).enumerate() {
        let q = q1.min(q2);
        if q1 < q2 {
            g[0][r] = -1.0 / n;
        } else if q2 < q1 {
            g[1][r] = -1.0 / n;
        } else {
            g[0][r] = -0.5 / n;
            g[1][r] = -0.5 / n;
        }
        loss += alpha * s.logp[r] - q;
        soft.push(q - alpha * s.logp[r]);
    }
    loss /= n;
    let dxs = [0, 1].map(|i| critics[i].backward_input(&passes[i], &g[i]));
    let [dx1, dx2] = dxs.map(|dx| columns(&dx, d + w, d, w));
    let half_range = 0.5 * (SAC_LOG_STD_MAX - SAC_LOG_STD_MIN);
    let mut g_out = vec![0.0f32; rows * 2 * w];
    for r in 0..rows {
        for j in 0..w {
            let k = r * w + j;
            let a = s.actions[k];
            // ∂L/∂a: through the critics, and through the correction −log(1 − a² + ε).
            let da = dx1[k] + dx2[k] + (alpha / n) * 2.0 * a / (1.0 - a * a + SQUASH_EPS);
            let du = da * (1.0 - a * a);
            // u = μ + σ·ε; log π has −log σ.
            let dlog_std = du * s.std[k] * eps[k] - alpha / n;
            g_out[r * 2 * w + j] = du;
            g_out[r * 2 * w + w + j] = dlog_std * half_range * (1.0 - s.t[k] * s.t[k]);
        }
    }
    let (g_actor, _) = actor.backward(&pa, &g_out, false);
    let (value_loss, g_value) = if fit_value {
        value_fit(value, obs, &soft)
    } else {
        (0.0, vec![0.0; value.params.len()])
    };
    ActorGrads {
        loss,
        actor: g_actor,
        value_loss,
        value: g_value,
        logp_mean: s.logp.iter().sum::<f32>() / n,
        log_std_mean: s.log_std.iter().sum::<f32>() / s.log_std.len().max(1) as f32,
    }
}

/// ∂/∂log α of CleanRL's temperature loss −mean(α·(log π + target entropy)), α = e^{log α}, on
/// log-probabilities `logp` (detached): −α·mean(log π + target).
pub fn alpha_grad(log_alpha: f32, logp: &[f32], target_entropy: f32) -> f32 {
    let n = logp.len().max(1) as f32;
    -log_alpha.exp() * logp.iter().map(|l| l + target_entropy).sum::<f32>() / n
}
