//! An MLP whose parameters live in one flat candle variable, with its tensors named like a
//! PyTorch `nn.Sequential`'s state dict. It runs either as one fused op
//! ([`super::fused::net`]) or as the plain composition of candle ops over views of the same
//! storage (the reference path).

use super::fused::net::{net_forward, net_forward_plain, net_forward_rows, NetLayout, NetStep};
use crate::config::Activation;
use candle_core::{Device, Result, Tensor, Var};
use serde_json::{json, Value};
use std::sync::Arc;

pub use super::fused::net::LAYER_NORM_EPS_F64;

/// How one linear layer's initial values are drawn.
pub type InitFn<'a> = dyn FnMut(usize, usize, bool) -> (Vec<f32>, Vec<f32>) + 'a;

/// The shape of an MLP: input width, hidden sizes, optional output width, activation, LayerNorm.
#[derive(Debug, Clone, Copy)]
pub struct MlpSpec<'a> {
    /// Input width.
    pub in_dim: usize,
    /// Hidden layer sizes.
    pub hidden: &'a [usize],
    /// Output width; `None` ends after the last hidden activation (a trunk).
    pub out: Option<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// LayerNorm after each hidden linear layer.
    pub layer_norm: bool,
    /// tanh after the output layer (the squashed actor of SAC and TD3, whose actions lie in
    /// [−1, 1]).
    pub squash: bool,
}

/// One named tensor inside the flat parameter vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Slot {
    /// State-dict name (`policy.0.weight`).
    pub name: String,
    /// Offset in the flat vector.
    pub offset: usize,
    /// Shape.
    pub shape: Vec<usize>,
}

impl Slot {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the tensor is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A sequence of layers over one flat parameter variable.
#[derive(Debug, Clone)]
pub struct Mlp {
    layout: Arc<NetLayout>,
    params: Var,
    slots: Vec<Slot>,
    /// (module index, step) for the metadata description.
    modules: Vec<(usize, NetStep)>,
}

impl Mlp {
    /// Builds `in → hidden… → out` under `prefix` (`policy.0.weight`, …). Hidden linear layers are
    /// followed by an optional LayerNorm and the activation; with `out = None` the sequence ends
    /// after the last hidden activation (a trunk). `init(out, in, is_last)` returns the weight
    /// (row-major `[out, in]`) and the bias, drawn layer by layer in order.
    pub fn build(prefix: &str, spec: &MlpSpec<'_>, init: &mut InitFn<'_>) -> Result<Mlp> {
        let MlpSpec {
            in_dim,
            hidden,
            out,
            activation,
            layer_norm,
            squash,
        } = *spec;
        let act = match activation {
            Activation::Tanh => NetStep::Tanh,
            Activation::Relu => NetStep::Relu,
        };
        let mut flat: Vec<f32> = Vec::new();
        let mut steps = Vec::new();
        let mut slots = Vec::new();
        let mut modules = Vec::new();
        let mut index = 0;
        let mut width = in_dim;
        let mut sizes: Vec<(usize, bool)> = hidden.iter().map(|&h| (h, false)).collect();
        if let Some(o) = out {
            sizes.push((o, true));
        }
        let mut push = |name: String, data: Vec<f32>, shape: Vec<usize>, flat: &mut Vec<f32>| {
            let offset = flat.len();
            flat.extend(data);
            slots.push(Slot {
                name,
                offset,
                shape,
            });
            offset
        };
        for (size, is_last) in sizes {
            let (w, b) = init(size, width, is_last);
            let wo = push(
                format!("{prefix}.{index}.weight"),
                w,
                vec![size, width],
                &mut flat,
            );
            let bo = push(format!("{prefix}.{index}.bias"), b, vec![size], &mut flat);
            let step = NetStep::Linear {
                w: wo,
                b: bo,
                inp: width,
                out: size,
            };
            steps.push(step);
            modules.push((index, step));
            index += 1;
            width = size;
            if is_last {
                if squash {
                    steps.push(NetStep::Tanh);
                    modules.push((index, NetStep::Tanh));
                }
                break;
            }
            if layer_norm {
                let wo = push(
                    format!("{prefix}.{index}.weight"),
                    vec![1.0; size],
                    vec![size],
                    &mut flat,
                );
                let bo = push(
                    format!("{prefix}.{index}.bias"),
                    vec![0.0; size],
                    vec![size],
                    &mut flat,
                );
                let step = NetStep::LayerNorm { w: wo, b: bo, size };
                steps.push(step);
                modules.push((index, step));
                index += 1;
            }
            steps.push(act);
            modules.push((index, act));
            index += 1;
        }
        let layout = NetLayout {
            steps,
            in_dim,
            out_dim: width,
            n_params: flat.len(),
        };
        layout.validate().map_err(candle_core::Error::Msg)?;
        let n = flat.len();
        Ok(Mlp {
            layout: Arc::new(layout),
            params: Var::from_tensor(&Tensor::from_vec(flat, n, &Device::Cpu)?)?,
            slots,
            modules,
        })
    }

    /// The network's shape over its flat parameters.
    pub fn layout(&self) -> &Arc<NetLayout> {
        &self.layout
    }

    /// The flat parameter variable (what the optimiser steps).
    pub fn var(&self) -> &Var {
        &self.params
    }

    /// The named tensors inside the flat vector, in layer order.
    pub fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// Output width.
    pub fn out_dim(&self) -> usize {
        self.layout.out_dim
    }

    /// Forward pass on a `[batch, in]` tensor in the autograd graph: one fused op, or the plain
    /// composition of candle ops when `fused` is off.
    pub fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor> {
        if fused {
            net_forward(&self.layout, x, self.params.as_tensor())
        } else {
            net_forward_plain(&self.layout, x, self.params.as_tensor())
        }
    }

    /// Forward pass on raw rows outside the graph (rollouts and evaluation); `fused` off runs the
    /// plain composition on a detached view.
    pub fn forward_rows(&self, x: &[f32], fused: bool) -> Result<Vec<f32>> {
        if fused {
            net_forward_rows(&self.layout, self.params.as_tensor(), x)
        } else {
            let batch = x.len() / self.layout.in_dim.max(1);
            let xt = Tensor::from_slice(x, (batch, self.layout.in_dim), &Device::Cpu)?;
            net_forward_plain(&self.layout, &xt, &self.params.as_tensor().detach())?
                .flatten_all()?
                .to_vec1()
        }
    }

    /// The flat parameters, copied out.
    pub fn params(&self) -> Result<Vec<f32>> {
        self.params.as_tensor().to_vec1()
    }

    /// Overwrites every parameter with `flat` (the layout's length).
    pub fn set_params(&self, flat: &[f32]) -> Result<()> {
        if flat.len() != self.layout.n_params {
            candle_core::bail!(
                "{} parameters for a network of {}",
                flat.len(),
                self.layout.n_params
            );
        }
        self.params
            .set(&Tensor::from_slice(flat, flat.len(), &Device::Cpu)?)
    }

    /// Tensor `slot` of `flat` (the parameters or their gradient), shaped, outside the graph.
    pub fn slice(flat: &Tensor, slot: &Slot) -> Result<Tensor> {
        flat.detach()
            .narrow(0, slot.offset, slot.len())?
            .reshape(slot.shape.as_slice())
    }

    /// Overwrites the tensor named `name` with `data` (its length already checked); false when
    /// this network has no such tensor.
    pub fn set(&self, name: &str, data: &[f32]) -> Result<bool> {
        let Some(slot) = self.slots.iter().find(|s| s.name == name) else {
            return Ok(false);
        };
        let mut all: Vec<f32> = self.params.as_tensor().to_vec1()?;
        all[slot.offset..slot.offset + slot.len()].copy_from_slice(data);
        let n = all.len();
        self.params.set(&Tensor::from_vec(all, n, &Device::Cpu)?)?;
        Ok(true)
    }

    /// The layers in order, for checkpoint metadata (enough to rebuild the forward pass).
    pub fn describe(&self) -> Value {
        let name = |off: usize| {
            self.slots
                .iter()
                .find(|s| s.offset == off)
                .map(|s| s.name.clone())
                .unwrap_or_default()
        };
        let items: Vec<Value> = self
            .modules
            .iter()
            .map(|&(index, step)| match step {
                NetStep::Linear { w, b, inp, out } => {
                    json!({"index": index, "type": "linear", "in": inp, "out": out,
                           "weight": name(w), "bias": name(b)})
                }
                NetStep::LayerNorm { w, b, size } => {
                    json!({"index": index, "type": "layer_norm", "size": size,
                           "eps": LAYER_NORM_EPS_F64, "weight": name(w), "bias": name(b)})
                }
                NetStep::Tanh => {
                    json!({"index": index, "type": "activation", "activation": "tanh"})
                }
                NetStep::Relu => {
                    json!({"index": index, "type": "activation", "activation": "relu"})
                }
            })
            .collect();
        Value::Array(items)
    }
}
