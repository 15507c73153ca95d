//! Action distributions: Bernoulli (independent bits, from logits), diagonal Gaussian
//! (state-independent log-std) and categorical. Tensor versions carry gradients for training;
//! the row versions sample during rollouts from plain `f32` without touching the graph.

use candle_core::{DType, Result, Tensor, D};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f32::consts::PI;

/// Bounds of a Gaussian policy's log standard deviation.
pub const LOG_STD_RANGE: (f32, f32) = (-20.0, 2.0);

/// Which distribution a policy head parameterises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistKind {
    /// Independent Bernoulli bits; the head outputs one logit per bit.
    Bernoulli,
    /// Diagonal Gaussian; the head outputs the mean, the log-std is a separate parameter.
    Gaussian,
    /// Categorical over `n` choices; the head outputs `n` logits.
    Categorical,
}

impl DistKind {
    /// Name used in checkpoint metadata.
    pub fn as_str(self) -> &'static str {
        match self {
            DistKind::Bernoulli => "bernoulli",
            DistKind::Gaussian => "gaussian",
            DistKind::Categorical => "categorical",
        }
    }
}

/// softplus(x) = log(1 + eˣ), stably: relu(x) + log(1 + e^−|x|).
pub fn softplus(x: &Tensor) -> Result<Tensor> {
    x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?
}

/// Log-probability of `actions` and entropy, both of shape `[batch]`.
///
/// `params` is the head's output `[batch, k]`; `log_std` (Gaussian only) has shape `[k]`;
/// `actions` is `[batch, width]` as the world takes it (bits, values, or the choice index).
pub fn log_prob_entropy(
    kind: DistKind,
    params: &Tensor,
    log_std: Option<&Tensor>,
    actions: &Tensor,
) -> Result<(Tensor, Tensor)> {
    match kind {
        DistKind::Bernoulli => {
            let sp = softplus(params)?;
            let logp = ((actions * params)? - &sp)?.sum(D::Minus1)?;
            let ent = (&sp - (params * candle_nn::ops::sigmoid(params)?)?)?.sum(D::Minus1)?;
            Ok((logp, ent))
        }
        DistKind::Gaussian => {
            let log_std = log_std
                .expect("a Gaussian head has a log-std")
                .clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1)?;
            let inv_std = log_std.neg()?.exp()?;
            let z = actions.sub(params)?.broadcast_mul(&inv_std)?;
            let k = params.dim(1)? as f64;
            let c = 0.5 * (2.0 * PI as f64).ln();
            let norm = (log_std.sum_all()? + k * c)?;
            let logp = (z.sqr()?.sum(D::Minus1)? * -0.5)?.broadcast_sub(&norm)?;
            let ent_row = (log_std.sum_all()? + k * (0.5 + c))?;
            let ent = ent_row.broadcast_as(logp.shape())?;
            Ok((logp, ent))
        }
        DistKind::Categorical => {
            let lsm = candle_nn::ops::log_softmax(params, D::Minus1)?;
            let idx = actions.to_dtype(DType::U32)?;
            let logp = lsm.gather(&idx, D::Minus1)?.squeeze(D::Minus1)?;
            let ent = (lsm.exp()? * &lsm)?.sum(D::Minus1)?.neg()?;
            Ok((logp, ent))
        }
    }
}

fn softplus_f(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// Samples (or picks deterministically: p > 0.5, the mean, the argmax) one action from one
/// row of head output, writing it into `action`, and returns its log-probability.
pub fn sample_row(
    kind: DistKind,
    params: &[f32],
    log_std: &[f32],
    deterministic: bool,
    rng: &mut impl Rng,
    action: &mut [f32],
) -> f32 {
    match kind {
        DistKind::Bernoulli => {
            let mut logp = 0.0;
            for (a, &l) in action.iter_mut().zip(params) {
                let p = 1.0 / (1.0 + (-l).exp());
                let bit = if deterministic {
                    p > 0.5
                } else {
                    rng.random::<f32>() < p
                };
                *a = bit as u8 as f32;
                logp += *a * l - softplus_f(l);
            }
            logp
        }
        DistKind::Gaussian => {
            let mut logp = 0.0;
            for ((a, &mu), &ls) in action.iter_mut().zip(params).zip(log_std) {
                let ls = ls.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1);
                let eps: f32 = if deterministic {
                    0.0
                } else {
                    StandardNormal.sample(rng)
                };
                *a = mu + ls.exp() * eps;
                logp += -0.5 * eps * eps - ls - 0.5 * (2.0 * PI).ln();
            }
            logp
        }
        DistKind::Categorical => {
            let max = params.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let sum: f32 = params.iter().map(|l| (l - max).exp()).sum();
            let log_z = max + sum.ln();
            let choice = if deterministic {
                params
                    .iter()
                    .enumerate()
                    .fold((0, f32::NEG_INFINITY), |best, (i, &l)| {
                        if l > best.1 {
                            (i, l)
                        } else {
                            best
                        }
                    })
                    .0
            } else {
                let u = rng.random::<f32>();
                let mut acc = 0.0;
                let mut pick = params.len() - 1;
                for (i, &l) in params.iter().enumerate() {
                    acc += (l - log_z).exp();
                    if u < acc {
                        pick = i;
                        break;
                    }
                }
                pick
            };
            action[0] = choice as f32;
            params[choice] - log_z
        }
    }
}
