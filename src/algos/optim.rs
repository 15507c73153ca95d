//! Optimisers (from candle-optimisers) behind one type, and global gradient-norm clipping.

use super::Profile;
use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};
use candle_nn::Optimizer as _;
use candle_optimisers::adam::{Adam, ParamsAdam};
use candle_optimisers::rmsprop::{ParamsRMSprop, RMSprop};
use candle_optimisers::Decay;
use std::time::Instant;

/// One of the optimisers the algorithms use, with the time spent in it.
pub struct Optim {
    kind: OptimKind,
    /// Time spent in backward, clipping and stepping.
    pub profile: Profile,
}

enum OptimKind {
    Adam(Adam),
    RmsProp(RMSprop),
}

impl Optim {
    /// Adam with ε (PPO: 1e-5) and decoupled weight decay (0 = plain Adam; AdamW otherwise).
    pub fn adam(vars: Vec<Var>, lr: f64, eps: f64, weight_decay: f64) -> Result<Optim> {
        let params = ParamsAdam {
            lr,
            eps,
            weight_decay: (weight_decay > 0.0).then_some(Decay::DecoupledWeightDecay(weight_decay)),
            ..Default::default()
        };
        Ok(Optim {
            kind: OptimKind::Adam(Adam::new(vars, params)?),
            profile: Profile::default(),
        })
    }

    /// RMSprop with PyTorch semantics (ε outside the square root).
    pub fn rmsprop(vars: Vec<Var>, lr: f64, alpha: f64, eps: f64) -> Result<Optim> {
        let params = ParamsRMSprop {
            lr,
            alpha,
            eps,
            ..Default::default()
        };
        Ok(Optim {
            kind: OptimKind::RmsProp(RMSprop::new(vars, params)?),
            profile: Profile::default(),
        })
    }

    /// Sets the learning rate.
    pub fn set_lr(&mut self, lr: f64) {
        match &mut self.kind {
            OptimKind::Adam(o) => o.set_learning_rate(lr),
            OptimKind::RmsProp(o) => o.set_learning_rate(lr),
        }
    }

    /// Back-propagates `loss`, clips the global gradient norm of `vars` to `max_norm`, steps.
    /// Returns the norm before clipping.
    pub fn backward_clip_step(
        &mut self,
        loss: &Tensor,
        vars: &[Var],
        max_norm: f32,
    ) -> Result<f32> {
        let t0 = Instant::now();
        let mut grads = loss.backward()?;
        let t1 = Instant::now();
        let norm = clip_grad_norm(&mut grads, vars, max_norm)?;
        let t2 = Instant::now();
        match &mut self.kind {
            OptimKind::Adam(o) => o.step(&grads)?,
            OptimKind::RmsProp(o) => o.step(&grads)?,
        }
        let p = &mut self.profile;
        p.backward += t1 - t0;
        p.grad_clip += t2 - t1;
        p.optimizer += t2.elapsed();
        Ok(norm)
    }
}

/// Global L2 norm of the gradients of `vars` (the store also holds intermediates; only the
/// variables count).
pub fn grad_norm(grads: &GradStore, vars: &[Var]) -> Result<f32> {
    let mut total = 0.0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            total += g.sqr()?.sum_all()?.to_scalar::<f32>()? as f64;
        }
    }
    Ok(total.sqrt() as f32)
}

/// Scales the gradients of `vars` so that their global norm is at most `max_norm`, as
/// `torch.nn.utils.clip_grad_norm_` does (coefficient max_norm / (norm + 1e-6)). Returns the
/// norm before clipping.
pub fn clip_grad_norm(grads: &mut GradStore, vars: &[Var], max_norm: f32) -> Result<f32> {
    let norm = grad_norm(grads, vars)?;
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        for v in vars {
            if let Some(g) = grads.remove(v.as_tensor()) {
                grads.insert(v.as_tensor(), (g * coef as f64)?);
            }
        }
    }
    Ok(norm)
}
