//! Adam and RMSprop as one pass over each flat parameter vector, with the global gradient-norm
//! clip folded into the same pass. Same update rules as candle-optimisers' `Adam` (with
//! decoupled weight decay) and `RMSprop` — PyTorch's semantics, ε outside the square root — to
//! float rounding (`x·x` and `sqrt` where they call `powf`); the tests step both side by side.

use crate::policy::fused::kernels::with_f32;
use crate::snapshot::Snapshot;
use candle_core::backprop::GradStore;
use candle_core::{Result, Tensor, Var};

/// The constants of one Adam step.
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    /// Learning rate.
    pub lr: f64,
    /// ε, outside the square root.
    pub eps: f64,
    /// β₁.
    pub beta_1: f64,
    /// β₂.
    pub beta_2: f64,
    /// Decoupled weight decay (0 = none).
    pub weight_decay: f64,
    /// The step's number, counting from 1 (for the bias corrections).
    pub t: f64,
}

/// One Adam step of one flat vector `theta` with gradient `g` and moments `m`, `v`, each
/// gradient first scaled by `coef` when `coef < 1` (a folded norm clip): the one pass every
/// fused optimiser makes.
pub fn adam_update(
    theta: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    coef: f32,
    s: &AdamStep,
) {
    let (lr, eps) = (s.lr as f32, s.eps as f32);
    let (b1, b2) = (s.beta_1 as f32, s.beta_2 as f32);
    let (c1, c2) = ((1.0 - s.beta_1) as f32, (1.0 - s.beta_2) as f32);
    let hat_1 = (1.0 / (1.0 - s.beta_1.powf(s.t))) as f32;
    let hat_2 = (1.0 / (1.0 - s.beta_2.powf(s.t))) as f32;
    let decay = (s.lr.mul_add(-s.weight_decay, 1.0)) as f32;
    let decays = s.weight_decay > 0.0;
    for (((th, &g), m), v) in theta.iter_mut().zip(g).zip(m).zip(v) {
        let g = if coef < 1.0 { g * coef } else { g };
        if decays {
            *th *= decay;
        }
        *m = b1 * *m + c1 * g;
        *v = b2 * *v + c2 * (g * g);
        let m_hat = *m * hat_1;
        let v_hat = *v * hat_2;
        *th -= (m_hat * lr) / (v_hat.sqrt() + eps);
    }
}

/// The update rule and its running statistics.
#[derive(Debug, Clone)]
enum Rule {
    Adam {
        beta_1: f64,
        beta_2: f64,
        /// Decoupled weight decay (AdamW), 0 = none.
        weight_decay: f64,
        /// First moments, one vector per variable.
        m: Vec<Vec<f32>>,
        /// Second moments.
        v: Vec<Vec<f32>>,
        /// Steps taken, counting this one (starts at 1 as in candle-optimisers).
        t: f64,
    },
    RmsProp {
        alpha: f64,
        /// Running mean of squared gradients.
        v: Vec<Vec<f32>>,
    },
}

/// A fused optimiser over a few flat variables.
#[derive(Debug, Clone)]
pub struct FusedOptimizer {
    vars: Vec<Var>,
    lr: f64,
    eps: f64,
    rule: Rule,
}

impl FusedOptimizer {
    /// Adam (β 0.9, 0.999) with ε and decoupled weight decay (0 = plain Adam).
    pub fn adam(vars: Vec<Var>, lr: f64, eps: f64, weight_decay: f64) -> FusedOptimizer {
        let zeros = |vars: &[Var]| vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        FusedOptimizer {
            rule: Rule::Adam {
                beta_1: 0.9,
                beta_2: 0.999,
                weight_decay,
                m: zeros(&vars),
                v: zeros(&vars),
                t: 1.0,
            },
            vars,
            lr,
            eps,
        }
    }

    /// RMSprop with smoothing `alpha` and ε outside the square root.
    pub fn rmsprop(vars: Vec<Var>, lr: f64, alpha: f64, eps: f64) -> FusedOptimizer {
        let v = vars.iter().map(|v| vec![0.0; v.elem_count()]).collect();
        FusedOptimizer {
            rule: Rule::RmsProp { alpha, v },
            vars,
            lr,
            eps,
        }
    }

    /// Sets the learning rate.
    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// Global L2 norm of the variables' gradients in `grads`.
    pub fn grad_norm(&self, grads: &GradStore) -> Result<f32> {
        let mut total = 0.0f64;
        for var in &self.vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                total += with_f32(g, "grad-norm", |g| {
                    g.iter().map(|&x| (x * x) as f64).sum::<f64>()
                })?;
            }
        }
        Ok(total.sqrt() as f32)
    }

    /// One step on `grads`, each gradient first scaled by `coef` when `coef < 1` (the clip).
    pub fn step(&mut self, grads: &GradStore, coef: f32) -> Result<()> {
        let lr = self.lr as f32;
        let eps = self.eps as f32;
        for (i, var) in self.vars.iter().enumerate() {
            let Some(grad) = grads.get(var.as_tensor()) else {
                continue;
            };
            let mut theta: Vec<f32> = var.as_tensor().flatten_all()?.to_vec1()?;
            with_f32(grad, "fused-optimizer", |g| match &mut self.rule {
                Rule::Adam {
                    beta_1,
                    beta_2,
                    weight_decay,
                    m,
                    v,
                    t,
                } => {
                    let step = AdamStep {
                        lr: self.lr,
                        eps: self.eps,
                        beta_1: *beta_1,
                        beta_2: *beta_2,
                        weight_decay: *weight_decay,
                        t: *t,
                    };
                    adam_update(&mut theta, g, &mut m[i], &mut v[i], coef, &step);
                }
                Rule::RmsProp { alpha, v } => {
                    let (a, c) = (*alpha as f32, (1.0 - *alpha) as f32);
                    for ((th, &g), v) in theta.iter_mut().zip(g).zip(&mut v[i]) {
                        let g = if coef < 1.0 { g * coef } else { g };
                        *v = a * *v + c * (g * g);
                        *th -= lr * (g / (v.sqrt() + eps));
                    }
                }
            })?;
            var.set(&Tensor::from_vec(theta, var.shape(), var.device())?)?;
        }
        if let Rule::Adam { t, .. } = &mut self.rule {
            *t += 1.0;
        }
        Ok(())
    }
}

impl FusedOptimizer {
    /// Saves the running statistics (moments, step count) under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        match &self.rule {
            Rule::Adam { m, v, t, .. } => {
                s.set_meta(&format!("{prefix}rule"), "adam");
                for (i, (m, v)) in m.iter().zip(v).enumerate() {
                    s.put(&format!("{prefix}m{i}"), m);
                    s.put(&format!("{prefix}v{i}"), v);
                }
                s.put_scalar(&format!("{prefix}t"), *t);
            }
            Rule::RmsProp { v, .. } => {
                s.set_meta(&format!("{prefix}rule"), "rmsprop");
                for (i, v) in v.iter().enumerate() {
                    s.put(&format!("{prefix}v{i}"), v);
                }
            }
        }
    }

    /// Restores what [`FusedOptimizer::save_state`] saved from an optimiser of the same rule
    /// over variables of the same sizes.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        let sizes: Vec<usize> = self.vars.iter().map(|v| v.elem_count()).collect();
        let rule = s.meta(&format!("{prefix}rule"))?;
        match &mut self.rule {
            Rule::Adam { m, v, t, .. } if rule == "adam" => {
                for (i, &n) in sizes.iter().enumerate() {
                    m[i] = s.get_len(&format!("{prefix}m{i}"), n)?;
                    v[i] = s.get_len(&format!("{prefix}v{i}"), n)?;
                }
                *t = s.get_scalar(&format!("{prefix}t"))?;
            }
            Rule::RmsProp { v, .. } if rule == "rmsprop" => {
                for (i, &n) in sizes.iter().enumerate() {
                    v[i] = s.get_len(&format!("{prefix}v{i}"), n)?;
                }
            }
            _ => anyhow::bail!(
                "metadata `{prefix}rule` is `{rule}`, another optimiser than this run's"
            ),
        }
        Ok(())
    }
}
