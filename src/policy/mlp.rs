//! A candle MLP whose parameters are named like a PyTorch `nn.Sequential`'s state dict.

use crate::config::Activation;
use candle_core::{Device, Result, Tensor, Var, D};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// All trainable variables of a policy, by state-dict name (sorted, so order is stable).
pub type Params = BTreeMap<String, Var>;

/// LayerNorm ε (PyTorch's default).
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// One module of the sequence.
#[derive(Debug, Clone)]
pub enum Layer {
    /// y = x·Wᵀ + b, with W of shape `[out, in]`.
    Linear {
        /// Weight tensor name.
        weight: String,
        /// Bias tensor name.
        bias: String,
        /// Weight (a variable, or its detached view).
        w: Tensor,
        /// Bias.
        b: Tensor,
    },
    /// LayerNorm over the last dimension, built from primitive ops so that it has a backward.
    LayerNorm {
        /// Scale tensor name.
        weight: String,
        /// Shift tensor name.
        bias: String,
        /// Scale.
        w: Tensor,
        /// Shift.
        b: Tensor,
    },
    /// Elementwise activation.
    Act(Activation),
}

/// How one linear layer's initial values are drawn.
pub type InitFn<'a> = dyn FnMut(usize, usize, bool) -> (Vec<f32>, Vec<f32>) + 'a;

/// A sequence of layers.
#[derive(Debug, Clone)]
pub struct Mlp {
    layers: Vec<Layer>,
}

fn new_var(params: &mut Params, name: String, data: Vec<f32>, shape: &[usize]) -> Result<Tensor> {
    let var = Var::from_tensor(&Tensor::from_vec(data, shape, &Device::Cpu)?)?;
    let t = var.as_tensor().clone();
    params.insert(name, var);
    Ok(t)
}

impl Mlp {
    /// Builds `in → hidden… → out` under `prefix` (`policy.0.weight`, …), registering the
    /// variables in `params`. Hidden linear layers are followed by an optional LayerNorm and the
    /// activation; with `out = None` the sequence ends after the last hidden activation (a trunk).
    /// `init(out, in, is_last)` returns the weight (row-major `[out, in]`) and the bias.
    pub fn build(
        prefix: &str,
        in_dim: usize,
        hidden: &[usize],
        out: Option<usize>,
        activation: Activation,
        layer_norm: bool,
        params: &mut Params,
        init: &mut InitFn<'_>,
    ) -> Result<Mlp> {
        let mut layers = Vec::new();
        let mut index = 0;
        let mut width = in_dim;
        let mut sizes: Vec<(usize, bool)> = hidden.iter().map(|&h| (h, false)).collect();
        if let Some(o) = out {
            sizes.push((o, true));
        }
        for (size, is_last) in sizes {
            let (w, b) = init(size, width, is_last);
            let weight = format!("{prefix}.{index}.weight");
            let bias = format!("{prefix}.{index}.bias");
            let wt = new_var(params, weight.clone(), w, &[size, width])?;
            let bt = new_var(params, bias.clone(), b, &[size])?;
            layers.push(Layer::Linear {
                weight,
                bias,
                w: wt,
                b: bt,
            });
            index += 1;
            width = size;
            if is_last {
                break;
            }
            if layer_norm {
                let weight = format!("{prefix}.{index}.weight");
                let bias = format!("{prefix}.{index}.bias");
                let wt = new_var(params, weight.clone(), vec![1.0; size], &[size])?;
                let bt = new_var(params, bias.clone(), vec![0.0; size], &[size])?;
                layers.push(Layer::LayerNorm {
                    weight,
                    bias,
                    w: wt,
                    b: bt,
                });
                index += 1;
            }
            layers.push(Layer::Act(activation));
            index += 1;
        }
        Ok(Mlp { layers })
    }

    /// The same network reading the same storage, outside the autograd graph (for rollouts).
    pub fn detached(&self) -> Mlp {
        let layers = self
            .layers
            .iter()
            .map(|l| match l {
                Layer::Linear { weight, bias, w, b } => Layer::Linear {
                    weight: weight.clone(),
                    bias: bias.clone(),
                    w: w.detach(),
                    b: b.detach(),
                },
                Layer::LayerNorm { weight, bias, w, b } => Layer::LayerNorm {
                    weight: weight.clone(),
                    bias: bias.clone(),
                    w: w.detach(),
                    b: b.detach(),
                },
                Layer::Act(a) => Layer::Act(*a),
            })
            .collect();
        Mlp { layers }
    }

    /// Forward pass on a `[batch, in]` tensor.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        for layer in &self.layers {
            h = match layer {
                Layer::Linear { w, b, .. } => h.matmul(&w.t()?)?.broadcast_add(b)?,
                Layer::LayerNorm { w, b, .. } => layer_norm(&h, w, b)?,
                Layer::Act(Activation::Relu) => h.relu()?,
                Layer::Act(Activation::Tanh) => tanh(&h)?,
            };
        }
        Ok(h)
    }

    /// The layers in order, for checkpoint metadata (enough to rebuild the forward pass).
    pub fn describe(&self) -> Value {
        let mut index = 0;
        let items: Vec<Value> = self
            .layers
            .iter()
            .map(|l| {
                let v = match l {
                    Layer::Linear {
                        weight, bias, w, ..
                    } => {
                        let (o, i) = w.dims2().unwrap_or((0, 0));
                        json!({"index": index, "type": "linear", "in": i, "out": o,
                               "weight": weight, "bias": bias})
                    }
                    Layer::LayerNorm {
                        weight, bias, w, ..
                    } => {
                        json!({"index": index, "type": "layer_norm", "size": w.dims1().unwrap_or(0),
                               "eps": LAYER_NORM_EPS, "weight": weight, "bias": bias})
                    }
                    Layer::Act(a) => json!({"index": index, "type": "activation",
                                            "activation": a.as_str()}),
                };
                index += 1;
                v
            })
            .collect();
        Value::Array(items)
    }
}

/// tanh as one fused op (see [`super::fast_tanh`]).
pub fn tanh(x: &Tensor) -> Result<Tensor> {
    super::fast_tanh::tanh(x)
}

/// LayerNorm over the last dimension from differentiable primitives.
pub fn layer_norm(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    let mean = x.mean_keepdim(D::Minus1)?;
    let centred = x.broadcast_sub(&mean)?;
    let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
    let normed = centred.broadcast_div(&(var + LAYER_NORM_EPS)?.sqrt()?)?;
    normed.broadcast_mul(w)?.broadcast_add(b)
}
