//! A whole MLP as one candle op over one flat parameter vector: `y = net(x; θ)` forward, and
//! `∂L/∂x`, `∂L/∂θ` backward from the activations it cached. One graph node where the composed
//! network has five or more per layer.

use super::kernels::{f32_contiguous, matmul, with_f32, Mat};
use super::math;
use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};
use std::sync::{Arc, Mutex};

/// LayerNorm ε (PyTorch's default), as written in checkpoint metadata.
pub const LAYER_NORM_EPS_F64: f64 = 1e-5;
/// LayerNorm ε as the kernels use it.
pub const LAYER_NORM_EPS: f32 = LAYER_NORM_EPS_F64 as f32;

/// One step of a network, with the offsets of its parameters in the flat vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetStep {
    /// y = x·Wᵀ + b; W is row-major `[out, inp]` at `w`, b is `[out]` at `b`.
    Linear {
        /// Offset of the weight.
        w: usize,
        /// Offset of the bias.
        b: usize,
        /// Input width.
        inp: usize,
        /// Output width.
        out: usize,
    },
    /// LayerNorm over each row, then scale at `w` and shift at `b`, both `[size]`.
    LayerNorm {
        /// Offset of the scale.
        w: usize,
        /// Offset of the shift.
        b: usize,
        /// Row width.
        size: usize,
    },
    /// tanh, elementwise.
    Tanh,
    /// max(0, x), elementwise.
    Relu,
}

/// The shape of a network over a flat parameter vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetLayout {
    /// The steps in order.
    pub steps: Vec<NetStep>,
    /// Input width.
    pub in_dim: usize,
    /// Output width.
    pub out_dim: usize,
    /// Length of the flat parameter vector.
    pub n_params: usize,
}

/// What the backward pass needs from the forward pass.
#[derive(Debug, Default)]
pub struct NetCache {
    batch: usize,
    /// One buffer per linear layer: its output after the LayerNorm and activation that follow.
    blocks: Vec<Vec<f32>>,
    /// Per LayerNorm: the normalised rows x̂ and each row's 1/σ.
    norms: Vec<(Vec<f32>, Vec<f32>)>,
}

impl NetCache {
    /// Rows of the pass it holds.
    pub fn batch(&self) -> usize {
        self.batch
    }
}

impl NetLayout {
    /// Checks that every step fits the flat vector and the widths chain.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let mut width = self.in_dim;
        for step in &self.steps {
            match *step {
                NetStep::Linear { w, b, inp, out } => {
                    if inp != width {
                        return Err(format!(
                            "linear layer takes {inp} inputs after width {width}"
                        ));
                    }
                    if w + inp * out > self.n_params || b + out > self.n_params {
                        return Err("linear layer outside the parameter vector".into());
                    }
                    width = out;
                }
                NetStep::LayerNorm { w, b, size } => {
                    if size != width || w + size > self.n_params || b + size > self.n_params {
                        return Err("layer norm does not fit".into());
                    }
                }
                NetStep::Tanh | NetStep::Relu => {}
            }
        }
        if width != self.out_dim {
            return Err(format!(
                "network ends at width {width}, not {}",
                self.out_dim
            ));
        }
        Ok(())
    }

    /// Runs the network on `batch` rows of `x`, returning the output rows; with `cache`, keeps
    /// what [`Self::backward`] needs.
    pub fn forward(
        &self,
        params: &[f32],
        x: &[f32],
        batch: usize,
        mut cache: Option<&mut NetCache>,
    ) -> Vec<f32> {
        debug_assert_eq!(x.len(), batch * self.in_dim);
        let mut blocks: Vec<Vec<f32>> = Vec::new();
        let mut norms = Vec::new();
        for step in &self.steps {
            match *step {
                NetStep::Linear { w, b, inp, out } => {
                    let input: &[f32] = blocks.last().map(Vec::as_slice).unwrap_or(x);
                    let bias = &params[b..b + out];
                    let mut y = Vec::with_capacity(batch * out);
                    for _ in 0..batch {
                        y.extend_from_slice(bias);
                    }
                    matmul(
                        batch,
                        out,
                        inp,
                        &mut y,
                        true,
                        Mat::rows(input, inp),
                        Mat::transposed(&params[w..w + out * inp], inp),
                    );
                    blocks.push(y);
                }
                NetStep::LayerNorm { w, b, size } => {
                    let y = blocks
                        .last_mut()
                        .expect("a layer norm follows a linear layer");
                    let (scale, shift) = (&params[w..w + size], &params[b..b + size]);
                    let keep = cache.is_some();
                    let mut xhat = if keep {
                        vec![0.0; batch * size]
                    } else {
                        Vec::new()
                    };
                    let mut rstds = Vec::with_capacity(if keep { batch } else { 0 });
                    for (r, row) in y.chunks_mut(size).enumerate() {
                        let mean = row.iter().sum::<f32>() / size as f32;
                        let var =
                            row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / size as f32;
                        let rstd = 1.0 / (var + LAYER_NORM_EPS).sqrt();
                        for (j, v) in row.iter_mut().enumerate() {
                            let n = (*v - mean) * rstd;
                            if keep {
                                xhat[r * size + j] = n;
                            }
                            *v = n * scale[j] + shift[j];
                        }
                        if keep {
                            rstds.push(rstd);
                        }
                    }
                    if keep {
                        norms.push((xhat, rstds));
                    }
                }
                NetStep::Tanh => {
                    math::tanh_in_place(blocks.last_mut().expect("an activation follows a layer"))
                }
                NetStep::Relu => {
                    math::relu_in_place(blocks.last_mut().expect("an activation follows a layer"))
                }
            }
        }
        let out = match &mut cache {
            Some(_) => blocks.last().cloned().unwrap_or_else(|| x.to_vec()),
            None => blocks.pop().unwrap_or_else(|| x.to_vec()),
        };
        if let Some(c) = cache {
            c.batch = batch;
            c.blocks = blocks;
            c.norms = norms;
        }
        out
    }

    /// Back-propagates `grad_out` (`batch × out_dim`) through the forward pass that cached
    /// `cache` on input rows `x`: returns ∂L/∂θ (the flat vector's length) and, when `want_dx`,
    /// ∂L/∂x.
    pub fn backward(
        &self,
        params: &[f32],
        x: &[f32],
        cache: &NetCache,
        grad_out: &[f32],
        want_dx: bool,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        self.backward_parts(params, x, cache, grad_out, true, want_dx)
    }

    /// ∂L/∂x alone (no parameter gradient is computed): what a critic passes back to the actor
    /// that feeds it.
    pub fn backward_input(
        &self,
        params: &[f32],
        x: &[f32],
        cache: &NetCache,
        grad_out: &[f32],
    ) -> Vec<f32> {
        self.backward_parts(params, x, cache, grad_out, false, true)
            .1
            .expect("asked for ∂L/∂x")
    }

    /// [`Self::backward`], skipping ∂L/∂θ (returned as zeros) unless `want_dparams`.
    fn backward_parts(
        &self,
        params: &[f32],
        x: &[f32],
        cache: &NetCache,
        grad_out: &[f32],
        want_dparams: bool,
        want_dx: bool,
    ) -> (Vec<f32>, Option<Vec<f32>>) {
        let batch = cache.batch;
        let mut dparams = vec![0.0f32; if want_dparams { self.n_params } else { 0 }];
        let mut g = grad_out.to_vec();
        let mut block = cache.blocks.len();
        let mut norm = cache.norms.len();
        for step in self.steps.iter().rev() {
            match *step {
                NetStep::Tanh => {
                    for (g, y) in g.iter_mut().zip(&cache.blocks[block - 1]) {
                        *g *= 1.0 - y * y;
                    }
                }
                NetStep::Relu => {
                    for (g, y) in g.iter_mut().zip(&cache.blocks[block - 1]) {
                        if *y <= 0.0 {
                            *g = 0.0;
                        }
                    }
                }
                NetStep::LayerNorm { w, b, size } => {
                    norm -= 1;
                    let (xhat, rstds) = &cache.norms[norm];
                    let scale = &params[w..w + size];
                    if want_dparams {
                        let dw = &mut dparams[w..w + size];
                        for (gr, xr) in g.chunks(size).zip(xhat.chunks(size)) {
                            for j in 0..size {
                                dw[j] += gr[j] * xr[j];
                            }
                        }
                        let db = &mut dparams[b..b + size];
                        for gr in g.chunks(size) {
                            for j in 0..size {
                                db[j] += gr[j];
                            }
                        }
                    }
                    for ((gr, xr), &rstd) in g.chunks_mut(size).zip(xhat.chunks(size)).zip(rstds) {
                        let mut mean_d = 0.0f32;
                        let mut mean_dx = 0.0f32;
                        for j in 0..size {
                            let d = gr[j] * scale[j];
                            mean_d += d;
                            mean_dx += d * xr[j];
                        }
                        mean_d /= size as f32;
                        mean_dx /= size as f32;
                        for j in 0..size {
                            let d = gr[j] * scale[j];
                            gr[j] = rstd * (d - mean_d - xr[j] * mean_dx);
                        }
                    }
                }
                NetStep::Linear { w, b, inp, out } => {
                    block -= 1;
                    let input: &[f32] = if block == 0 {
                        x
                    } else {
                        &cache.blocks[block - 1]
                    };
                    if want_dparams {
                        // dW[out × inp] = gᵀ · x
                        matmul(
                            out,
                            inp,
                            batch,
                            &mut dparams[w..w + out * inp],
                            false,
                            Mat::transposed(&g, out),
                            Mat::rows(input, inp),
                        );
                        let db = &mut dparams[b..b + out];
                        for row in g.chunks(out) {
                            for (d, v) in db.iter_mut().zip(row) {
                                *d += v;
                            }
                        }
                    }
                    if block == 0 && !want_dx {
                        return (dparams, None);
                    }
                    // dx[batch × inp] = g · W
                    let mut dx = vec![0.0f32; batch * inp];
                    matmul(
                        batch,
                        inp,
                        out,
                        &mut dx,
                        false,
                        Mat::rows(&g, out),
                        Mat::rows(&params[w..w + out * inp], inp),
                    );
                    g = dx;
                }
            }
        }
        (dparams, want_dx.then_some(g))
    }
}

/// The network as a candle op on (x `[batch, in]`, θ `[n_params]`).
pub struct NetOp {
    layout: Arc<NetLayout>,
    cache: Mutex<NetCache>,
}

impl NetOp {
    /// An op for one forward pass (it caches that pass for its backward).
    pub fn new(layout: Arc<NetLayout>) -> NetOp {
        NetOp {
            layout,
            cache: Mutex::new(NetCache::default()),
        }
    }
}

const NET_OP: &str = "fused-mlp";

/// The batch size of input `lx`, or an error (naming `op`) unless it and parameters `lparams` fit
/// `layout`.
pub(super) fn check_shapes(
    op: &str,
    layout: &NetLayout,
    lx: &Layout,
    lparams: &Layout,
) -> Result<usize> {
    let (batch, width) = lx.shape().dims2()?;
    if width != layout.in_dim || lparams.shape().elem_count() != layout.n_params {
        candle_core::bail!(
            "{op}: input {:?} and parameters {:?} do not fit a {}-input network with {} parameters",
            lx.shape(),
            lparams.shape(),
            layout.in_dim,
            layout.n_params
        );
    }
    Ok(batch)
}

impl CustomOp2 for NetOp {
    fn name(&self) -> &'static str {
        NET_OP
    }

    fn cpu_fwd(
        &self,
        sx: &CpuStorage,
        lx: &Layout,
        sp: &CpuStorage,
        lparams: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let batch = check_shapes(NET_OP, &self.layout, lx, lparams)?;
        let x = f32_contiguous(sx, lx, NET_OP)?;
        let p = f32_contiguous(sp, lparams, NET_OP)?;
        let mut cache = self.cache.lock().expect("net cache poisoned");
        let y = self.layout.forward(p, x, batch, Some(&mut cache));
        Ok((
            CpuStorage::F32(y),
            Shape::from((batch, self.layout.out_dim)),
        ))
    }

    fn bwd(
        &self,
        x: &Tensor,
        params: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let cache = self.cache.lock().expect("net cache poisoned");
        let want_dx = x.track_op();
        let (dp, dx) = with_f32(params, NET_OP, |p| {
            with_f32(grad_res, NET_OP, |g| {
                with_f32(x, NET_OP, |x| {
                    self.layout.backward(p, x, &cache, g, want_dx)
                })
            })
        })???;
        let dp = Tensor::from_vec(dp, params.shape(), params.device())?;
        let dx = match dx {
            Some(v) => Some(Tensor::from_vec(v, x.shape(), x.device())?),
            None => None,
        };
        Ok((dx, Some(dp)))
    }
}

/// Applies `layout` to `x` with parameters `params` inside the autograd graph.
pub fn net_forward(layout: &Arc<NetLayout>, x: &Tensor, params: &Tensor) -> Result<Tensor> {
    x.apply_op2(params, NetOp::new(layout.clone()))
}

/// Applies `layout` to raw rows outside any graph (rollouts and evaluation).
pub fn net_forward_rows(layout: &NetLayout, params: &Tensor, x: &[f32]) -> Result<Vec<f32>> {
    let batch = x.len() / layout.in_dim.max(1);
    with_f32(params, NET_OP, |p| layout.forward(p, x, batch, None))
}

/// The same network composed from plain candle ops over views of `params` (matmul, broadcast
/// add, LayerNorm from primitives, tanh, relu): the reference the fused op is tested against.
pub fn net_forward_plain(layout: &NetLayout, x: &Tensor, params: &Tensor) -> Result<Tensor> {
    use candle_core::D;
    let view = |off: usize, shape: &[usize]| -> Result<Tensor> {
        let len: usize = shape.iter().product();
        params.narrow(0, off, len)?.reshape(shape)
    };
    let mut h = x.clone();
    for step in &layout.steps {
        h = match *step {
            NetStep::Linear { w, b, inp, out } => h
                .matmul(&view(w, &[out, inp])?.t()?)?
                .broadcast_add(&view(b, &[out])?)?,
            NetStep::LayerNorm { w, b, size } => {
                let mean = h.mean_keepdim(D::Minus1)?;
                let centred = h.broadcast_sub(&mean)?;
                let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
                let normed = centred.broadcast_div(&(var + LAYER_NORM_EPS as f64)?.sqrt()?)?;
                normed
                    .broadcast_mul(&view(w, &[size])?)?
                    .broadcast_add(&view(b, &[size])?)?
            }
            NetStep::Tanh => crate::policy::fast_tanh::tanh(&h)?,
            NetStep::Relu => h.relu()?,
        };
    }
    Ok(h)
}
