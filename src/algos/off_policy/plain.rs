//! The reference path of TD3 and SAC: the same targets, losses and gradients as
//! [`super::losses`], composed from plain candle ops (the networks by
//! [`net_forward_plain`], the losses from primitives) and differentiated by candle's autograd.
//! Slower; the fused path is tested against it, and `train.fused = false` trains with it.

use super::losses::{ActorGrads, CriticGrads, SAC_LOG_STD_MAX, SAC_LOG_STD_MIN, SQUASH_EPS};
use super::nets::{concat_rows, FlatNet};
use super::replay::Batch;
use crate::policy::fused::net::net_forward_plain;
use candle_core::{Device, Result, Tensor, Var, D};

fn tensor(v: &[f32], rows: usize, cols: usize) -> Result<Tensor> {
    Tensor::from_slice(v, (rows, cols), &Device::Cpu)
}

fn var_of(net: &FlatNet) -> Result<Var> {
    Var::from_tensor(&Tensor::from_slice(
        &net.params,
        net.params.len(),
        &Device::Cpu,
    )?)
}

fn constant(net: &FlatNet) -> Result<Tensor> {
    Tensor::from_slice(&net.params, net.params.len(), &Device::Cpu)
}

/// `net` on rows `x` (`[rows, in]`) with parameters `p`, as a `[rows]` column when it has one
/// output.
fn run(net: &FlatNet, x: &Tensor, p: &Tensor) -> Result<Tensor> {
    net_forward_plain(&net.layout, x, p)
}

fn flat(t: &Tensor) -> Result<Vec<f32>> {
    t.flatten_all()?.to_vec1()
}

fn grad_of(grads: &candle_core::backprop::GradStore, v: &Var) -> Result<Vec<f32>> {
    match grads.get(v.as_tensor()) {
        Some(g) => flat(g),
        None => Ok(vec![0.0; v.elem_count()]),
    }
}

fn bellman(b: &Batch, next: &Tensor, gamma: f32) -> Result<Vec<f32>> {
    let n = b.size;
    let r = Tensor::from_slice(&b.rewards, n, &Device::Cpu)?;
    let live =
        (Tensor::from_slice(&b.terminated, n, &Device::Cpu)?.affine(-1.0, 1.0)? * gamma as f64)?;
    flat(&(r + live.mul(next)?)?)
}

/// [`super::losses::td3_targets`] as plain ops.
pub fn td3_targets(
    actor_target: &FlatNet,
    critic_targets: [&FlatNet; 2],
    b: &Batch,
    noise: &[f32],
    gamma: f32,
) -> Result<Vec<f32>> {
    let (d, w, n) = (
        actor_target.layout.in_dim,
        actor_target.layout.out_dim,
        b.size,
    );
    let s2 = tensor(&b.next_obs, n, d)?;
    let a2 = run(actor_target, &s2, &constant(actor_target)?)?
        .add(&tensor(noise, n, w)?)?
        .clamp(-1f32, 1f32)?;
    let x = Tensor::cat(&[&s2, &a2], 1)?;
    let q1 = run(critic_targets[0], &x, &constant(critic_targets[0])?)?.squeeze(1)?;
    let q2 = run(critic_targets[1], &x, &constant(critic_targets[1])?)?.squeeze(1)?;
    bellman(b, &q1.minimum(&q2)?, gamma)
}

/// [`super::losses::critic_grads`] as plain ops.
pub fn critic_grads(critics: [&FlatNet; 2], b: &Batch, y: &[f32]) -> Result<CriticGrads> {
    let n = b.size;
    let w = b.actions.len() / n.max(1);
    let d = critics[0].layout.in_dim - w;
    let x = tensor(&concat_rows(&b.obs, d, &b.actions, w), n, d + w)?;
    let y = Tensor::from_slice(y, n, &Device::Cpu)?;
    let vars = [var_of(critics[0])?, var_of(critics[1])?];
    let q1 = run(critics[0], &x, vars[0].as_tensor())?.squeeze(1)?;
    let q2 = run(critics[1], &x, vars[1].as_tensor())?.squeeze(1)?;
    let l1 = q1.sub(&y)?.sqr()?.mean_all()?;
    let l2 = q2.sub(&y)?.sqr()?.mean_all()?;
    let loss = (&l1 + &l2)?;
    let grads = loss.backward()?;
    let q_mean = (q1.mean_all()?.to_scalar::<f32>()? + q2.mean_all()?.to_scalar::<f32>()?) * 0.5;
    Ok(CriticGrads {
        loss: loss.to_scalar()?,
        q_mean,
        grads: [grad_of(&grads, &vars[0])?, grad_of(&grads, &vars[1])?],
    })
}

/// The value head's fit to `target` (detached): loss and gradient.
fn value_fit(value: &FlatNet, obs: &Tensor, target: &Tensor) -> Result<(f32, Vec<f32>)> {
    let pv = var_of(value)?;
    let v = run(value, obs, pv.as_tensor())?.squeeze(1)?;
    let loss = v.sub(&target.detach())?.sqr()?.mean_all()?;
    let grads = loss.backward()?;
    Ok((loss.to_scalar()?, grad_of(&grads, &pv)?))
}

/// [`super::losses::td3_actor_grads`] as plain ops.
pub fn td3_actor_grads(
    actor: &FlatNet,
    critic: &FlatNet,
    value: &FlatNet,
    obs: &[f32],
) -> Result<ActorGrads> {
    let (d, n) = (actor.layout.in_dim, obs.len() / actor.layout.in_dim);
    let s = tensor(obs, n, d)?;
    let pa = var_of(actor)?;
    let a = run(actor, &s, pa.as_tensor())?;
    let q = run(critic, &Tensor::cat(&[&s, &a], 1)?, &constant(critic)?)?.squeeze(1)?;
    let loss = q.mean_all()?.neg()?;
    let grads = loss.backward()?;
    let (value_loss, g_value) = value_fit(value, &s, &q)?;
    Ok(ActorGrads {
        loss: loss.to_scalar()?,
        actor: grad_of(&grads, &pa)?,
        value_loss,
        value: g_value,
        ..ActorGrads::default()
    })
}

/// SAC's squashed sample as plain ops: (actions, log π per row, log-std) from the actor's output
/// `out` (`[rows, 2·width]`) and noise `eps` (`[rows, width]`).
fn squash(out: &Tensor, eps: &Tensor, w: usize) -> Result<(Tensor, Tensor, Tensor)> {
    let mean = out.narrow(1, 0, w)?;
    let raw = out.narrow(1, w, w)?;
    let half_range = 0.5 * (SAC_LOG_STD_MAX - SAC_LOG_STD_MIN) as f64;
    let log_std = raw
        .tanh()?
        .affine(half_range, half_range + SAC_LOG_STD_MIN as f64)?;
    let u = mean.add(&log_std.exp()?.mul(eps)?)?;
    let a = u.tanh()?;
    let gauss = eps
        .sqr()?
        .affine(-0.5, -0.5 * (2.0 * std::f64::consts::PI).ln())?
        .sub(&log_std)?;
    let correction = a.sqr()?.affine(-1.0, 1.0 + SQUASH_EPS as f64)?.log()?;
    let logp = gauss.sub(&correction)?.sum(D::Minus1)?;
    Ok((a, logp, log_std))
}

/// [`super::losses::sac_targets`] as plain ops.
pub fn sac_targets(
    actor: &FlatNet,
    critic_targets: [&FlatNet; 2],
    b: &Batch,
    eps: &[f32],
    alpha: f32,
    gamma: f32,
) -> Result<Vec<f32>> {
    let (d, w, n) = (actor.layout.in_dim, actor.layout.out_dim / 2, b.size);
    let s2 = tensor(&b.next_obs, n, d)?;
    let out = run(actor, &s2, &constant(actor)?)?;
    let (a2, logp, _) = squash(&out, &tensor(eps, n, w)?, w)?;
    let x = Tensor::cat(&[&s2, &a2], 1)?;
    let q1 = run(critic_targets[0], &x, &constant(critic_targets[0])?)?.squeeze(1)?;
    let q2 = run(critic_targets[1], &x, &constant(critic_targets[1])?)?.squeeze(1)?;
    let next = q1.minimum(&q2)?.sub(&(logp * alpha as f64)?)?;
    bellman(b, &next, gamma)
}

/// [`super::losses::sac_actor_grads`] as plain ops.
pub fn sac_actor_grads(
    actor: &FlatNet,
    critics: [&FlatNet; 2],
    value: &FlatNet,
    obs: &[f32],
    eps: &[f32],
    alpha: f32,
    fit_value: bool,
) -> Result<ActorGrads> {
    let (d, w) = (actor.layout.in_dim, actor.layout.out_dim / 2);
    let n = obs.len() / d;
    let s = tensor(obs, n, d)?;
    let pa = var_of(actor)?;
    let out = run(actor, &s, pa.as_tensor())?;
    let (a, logp, log_std) = squash(&out, &tensor(eps, n, w)?, w)?;
    let x = Tensor::cat(&[&s, &a], 1)?;
    let q1 = run(critics[0], &x, &constant(critics[0])?)?.squeeze(1)?;
    let q2 = run(critics[1], &x, &constant(critics[1])?)?.squeeze(1)?;
    let q = q1.minimum(&q2)?;
    let loss = (&logp * alpha as f64)?.sub(&q)?.mean_all()?;
    let grads = loss.backward()?;
    let soft = q.sub(&(&logp * alpha as f64)?)?;
    let (value_loss, g_value) = if fit_value {
        value_fit(value, &s, &soft)?
    } else {
        (0.0, vec![0.0; value.params.len()])
    };
    Ok(ActorGrads {
        loss: loss.to_scalar()?,
        actor: grad_of(&grads, &pa)?,
        value_loss,
        value: g_value,
        logp_mean: logp.mean_all()?.to_scalar()?,
        log_std_mean: log_std.mean_all()?.to_scalar()?,
    })
}

/// [`super::losses::alpha_grad`] by autograd: ∂/∂log α of −mean(e^{log α}·(log π + target)).
pub fn alpha_grad(log_alpha: f32, logp: &[f32], target_entropy: f32) -> Result<f32> {
    let la = Var::from_tensor(&Tensor::new(&[log_alpha], &Device::Cpu)?)?;
    let lp =
        Tensor::from_slice(logp, logp.len(), &Device::Cpu)?.affine(1.0, target_entropy as f64)?;
    let loss = la
        .as_tensor()
        .exp()?
        .broadcast_mul(&lp)?
        .mean_all()?
        .neg()?;
    let grads = loss.backward()?;
    Ok(grad_of(&grads, &la)?[0])
}
