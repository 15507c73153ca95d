//! Optimisers behind one type — candle-optimisers' on the plain path, our fused one-pass
//! versions on the fused path — and global gradient-norm clipping.

use super::fused_optim::FusedOptimizer;
use super::Profile;
use crate::parallel::Lanes;
use crate::snapshot::Snapshot;
use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};
use candle_nn::Optimizer as _;
use candle_optimisers::adam::{Adam, ParamsAdam};
use candle_optimisers::rmsprop::{ParamsRMSprop, RMSprop};
use candle_optimisers::Decay;
use std::ops::Range;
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
    Fused(FusedOptimizer),
}

impl Optim {
    /// Adam with ε (PPO: 1e-5) and decoupled weight decay (0 = plain Adam; AdamW otherwise);
    /// `fused` steps each variable in one pass (see [`FusedOptimizer`]).
    pub fn adam(
        vars: Vec<Var>,
        lr: f64,
        eps: f64,
        weight_decay: f64,
        fused: bool,
    ) -> Result<Optim> {
        if fused {
            return Ok(Optim {
                kind: OptimKind::Fused(FusedOptimizer::adam(vars, lr, eps, weight_decay)),
                profile: Profile::default(),
            });
        }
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

    /// RMSprop with PyTorch semantics (ε outside the square root); `fused` as for Adam.
    pub fn rmsprop(vars: Vec<Var>, lr: f64, alpha: f64, eps: f64, fused: bool) -> Result<Optim> {
        if fused {
            return Ok(Optim {
                kind: OptimKind::Fused(FusedOptimizer::rmsprop(vars, lr, alpha, eps)),
                profile: Profile::default(),
            });
        }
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
            OptimKind::Fused(o) => o.set_lr(lr),
        }
    }

    /// Saves the optimiser's running statistics under `prefix`. Only the fused optimisers expose
    /// them (candle-optimisers keeps its moments private), so a run on the plain path
    /// (`train.fused = false`) cannot save an exact training state.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) -> anyhow::Result<()> {
        match &self.kind {
            OptimKind::Fused(o) => {
                o.save_state(s, prefix);
                Ok(())
            }
            _ => anyhow::bail!(
                "the plain path's optimiser (train.fused = false) cannot save its moments; \
                 exact resume needs train.fused = true"
            ),
        }
    }

    /// Restores what [`Optim::save_state`] saved.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        match &mut self.kind {
            OptimKind::Fused(o) => o.load_state(s, prefix),
            _ => anyhow::bail!("exact resume needs train.fused = true"),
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
        self.profile.backward += t0.elapsed();
        self.clip_step(&mut grads, vars, max_norm)
    }

    /// Clips the global gradient norm of `vars` in `grads` to `max_norm` and steps. Returns the
    /// norm before clipping.
    pub fn clip_step(&mut self, grads: &mut GradStore, vars: &[Var], max_norm: f32) -> Result<f32> {
        let t1 = Instant::now();
        let (norm, t2) = match &mut self.kind {
            OptimKind::Fused(o) => {
                // The clip is folded into the step's pass over the gradients.
                let norm = o.grad_norm(grads)?;
                let t2 = Instant::now();
                o.step(grads, max_norm / (norm + 1e-6))?;
                (norm, t2)
            }
            OptimKind::Adam(o) => {
                let norm = clip_grad_norm(grads, vars, max_norm)?;
                let t2 = Instant::now();
                o.step(grads)?;
                (norm, t2)
            }
            OptimKind::RmsProp(o) => {
                let norm = clip_grad_norm(grads, vars, max_norm)?;
                let t2 = Instant::now();
                o.step(grads)?;
                (norm, t2)
            }
        };
        let p = &mut self.profile;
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

/// Data-parallel gradients of one minibatch of `len` samples: splits `0..len` into `shards`
/// contiguous slices, runs `f` on each across `lanes`, and merges the slices' gradients of
/// `vars` into their size-weighted mean — the minibatch's gradient, up to the order of float
/// sums. The split depends on `shards` alone, so a run is the same on any number of threads.
/// With one slice the gradient is `f`'s own, untouched. Returns the merged gradients and each
/// slice's (size, what `f` measured besides), in order.
pub fn data_parallel_grads<T: Send>(
    len: usize,
    shards: usize,
    lanes: &Lanes,
    vars: &[Var],
    f: impl Fn(Range<usize>) -> Result<(GradStore, T)> + Sync,
) -> Result<(GradStore, Vec<(usize, T)>)> {
    let parts = shards.clamp(1, len.max(1));
    let size = len.div_ceil(parts).max(1);
    let slices: Vec<Range<usize>> = (0..len)
        .step_by(size)
        .map(|a| a..(a + size).min(len))
        .collect();
    let results: Vec<Result<(GradStore, T)>> = if slices.len() > 1 {
        lanes.map(slices.len(), |k| f(slices[k].clone()))
    } else {
        vec![f(0..len)]
    };
    let mut parts = results.into_iter().collect::<Result<Vec<_>>>()?.into_iter();
    let sizes: Vec<usize> = slices.iter().map(|r| r.len()).collect();
    let (mut grads, first) = parts.next().expect("at least one slice");
    let rest: Vec<(GradStore, T)> = parts.collect();
    let n = len as f64;
    if !rest.is_empty() {
        for var in vars {
            let t = var.as_tensor();
            let Some(g0) = grads.remove(t) else { continue };
            let mut acc = g0.affine(sizes[0] as f64 / n, 0.0)?;
            for (k, (g, _)) in rest.iter().enumerate() {
                if let Some(g) = g.get(t) {
                    acc = (acc + g.affine(sizes[k + 1] as f64 / n, 0.0)?)?;
                }
            }
            grads.insert(t, acc);
        }
    }
    let extras = std::iter::once(first)
        .chain(rest.into_iter().map(|(_, e)| e))
        .zip(sizes)
        .map(|(e, k)| (k, e))
        .collect();
    Ok((grads, extras))
}
