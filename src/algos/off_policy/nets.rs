//! A network the off-policy learners train outside candle's graph: one flat parameter vector run
//! by the fused kernels ([`NetLayout::forward`] and [`NetLayout::backward`], the same ones the
//! fused candle ops call), with its Adam moments, and Polyak averaging for target copies.

use crate::algos::fused_optim::{adam_update, AdamStep};
use crate::policy::fused::net::{NetCache, NetLayout};
use crate::policy::mlp::Mlp;
use crate::snapshot::Snapshot;
use std::sync::Arc;

/// A flat-vector network with Adam's running moments.
#[derive(Debug, Clone)]
pub struct FlatNet {
    /// Its shape over the flat vector.
    pub layout: Arc<NetLayout>,
    /// The parameters.
    pub params: Vec<f32>,
    m: Vec<f32>,
    v: Vec<f32>,
    /// Adam steps taken, counting the next (from 1).
    t: f64,
}

/// A forward pass kept for its backward pass: the input rows, and the activations.
#[derive(Debug, Default)]
pub struct Pass {
    /// The input rows.
    pub x: Vec<f32>,
    /// The output rows.
    pub y: Vec<f32>,
    cache: NetCache,
}

impl FlatNet {
    /// A copy of `mlp`'s shape and parameters, with fresh moments.
    pub fn from_mlp(mlp: &Mlp) -> candle_core::Result<FlatNet> {
        let params = mlp.params()?;
        Ok(FlatNet::new(mlp.layout().clone(), params))
    }

    /// `layout` over `params`, with fresh moments.
    pub fn new(layout: Arc<NetLayout>, params: Vec<f32>) -> FlatNet {
        let n = params.len();
        FlatNet {
            layout,
            params,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 1.0,
        }
    }

    /// Output rows for `x` (`batch × in_dim`), nothing kept.
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let batch = x.len() / self.layout.in_dim;
        self.layout.forward(&self.params, x, batch, None)
    }

    /// A forward pass on `x` kept for [`FlatNet::backward`].
    pub fn forward_kept(&self, x: Vec<f32>) -> Pass {
        let batch = x.len() / self.layout.in_dim;
        let mut cache = NetCache::default();
        let y = self
            .layout
            .forward(&self.params, &x, batch, Some(&mut cache));
        Pass { x, y, cache }
    }

    /// ∂L/∂θ and, when `want_dx`, ∂L/∂x, for ∂L/∂y = `grad_out` of pass `p`.
    pub fn backward(
        &self,
        p: &Pass,
        grad_out: &[f32],
        want_dx: bool,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        self.layout
            .backward(&self.params, &p.x, &p.cache, grad_out, want_dx)
    }

    /// ∂L/∂x alone for ∂L/∂y = `grad_out` of pass `p` (no parameter gradient).
    pub fn backward_input(&self, p: &Pass, grad_out: &[f32]) -> Vec<f32> {
        self.layout
            .backward_input(&self.params, &p.x, &p.cache, grad_out)
    }

    /// One Adam step (β 0.9, 0.999, no weight decay) on gradient `g`.
    pub fn adam_step(&mut self, g: &[f32], lr: f64, eps: f64) {
        let step = AdamStep {
            lr,
            eps,
            beta_1: 0.9,
            beta_2: 0.999,
            weight_decay: 0.0,
            t: self.t,
        };
        adam_update(&mut self.params, g, &mut self.m, &mut self.v, 1.0, &step);
        self.t += 1.0;
    }

    /// θ_self ← τ·θ_source + (1 − τ)·θ_self: a target network trailing `source`.
    pub fn polyak_towards(&mut self, source: &FlatNet, tau: f32) {
        for (t, &s) in self.params.iter_mut().zip(&source.params) {
            *t = tau * s + (1.0 - tau) * *t;
        }
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.params.iter().all(|x| x.is_finite())
    }

    /// Saves the parameters and the moments under `prefix`.
    pub fn save_state(&self, s: &mut Snapshot, prefix: &str) {
        s.put(&format!("{prefix}params"), &self.params);
        s.put(&format!("{prefix}m"), &self.m);
        s.put(&format!("{prefix}v"), &self.v);
        s.put_scalar(&format!("{prefix}t"), self.t);
    }

    /// Restores what [`FlatNet::save_state`] saved into a network of the same shape.
    pub fn load_state(&mut self, s: &Snapshot, prefix: &str) -> anyhow::Result<()> {
        let n = self.params.len();
        self.params = s.get_len(&format!("{prefix}params"), n)?;
        self.m = s.get_len(&format!("{prefix}m"), n)?;
        self.v = s.get_len(&format!("{prefix}v"), n)?;
        self.t = s.get_scalar(&format!("{prefix}t"))?;
        Ok(())
    }
}

/// Rows `[a_i, b_i]`: `a` of width `wa` beside `b` of width `wb` (a critic's (s, a) input).
pub fn concat_rows(a: &[f32], wa: usize, b: &[f32], wb: usize) -> Vec<f32> {
    let rows = a.len() / wa.max(1);
    let mut out = Vec::with_capacity(rows * (wa + wb));
    for r in 0..rows {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
    out
}

/// Columns `from..from + w` of every row of `x` (row width `width`).
pub fn columns(x: &[f32], width: usize, from: usize, w: usize) -> Vec<f32> {
    x.chunks(width)
        .flat_map(|row| row[from..from + w].iter().copied())
        .collect()
}
