//! The ONNX export: one model, opset 13, input `obs` `[batch, obs_dim]` (raw observations; the
//! normaliser is inside), outputs `action` (deterministic), the distribution parameters and
//! `value` `[batch]`. The messages are the ONNX protobuf types of the `onnx-protobuf` crate.
//!
//! Outputs by head: Bernoulli and categorical `logits`, `probs`; Gaussian `mean`, `log_std`,
//! `std` (each `[batch, action_dim]`). A categorical `action` is the chosen index as a float,
//! `[batch, 1]`, as the world takes it.

use super::{Head, Op, PolicyGraph, ONNX_OPSET};
use anyhow::{anyhow, Result};
use onnx_protobuf::attribute_proto::AttributeType;
use onnx_protobuf::tensor_proto::DataType;
use onnx_protobuf::tensor_shape_proto::{dimension, Dimension};
use onnx_protobuf::{
    type_proto, AttributeProto, GraphProto, Message, ModelProto, NodeProto, OperatorSetIdProto,
    StringStringEntryProto, TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
};
use std::collections::BTreeMap;

/// IR version 7 is the one that goes with opset 13 (ONNX 1.8).
const IR_VERSION: i64 = 7;

/// Builds the graph node by node, naming intermediate values uniquely.
struct Builder {
    graph: GraphProto,
    counter: usize,
}

fn attr_int(name: &str, v: i64) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        type_: AttributeType::INT.into(),
        i: v,
        ..Default::default()
    }
}

fn attr_ints(name: &str, v: &[i64]) -> AttributeProto {
    AttributeProto {
        name: name.into(),
        type_: AttributeType::INTS.into(),
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn value_info(name: &str, dims: &[Option<usize>], elem: DataType) -> ValueInfoProto {
    let dim = dims
        .iter()
        .map(|d| Dimension {
            value: Some(match d {
                Some(n) => dimension::Value::DimValue(*n as i64),
                None => dimension::Value::DimParam("batch".into()),
            }),
            ..Default::default()
        })
        .collect();
    let tensor = type_proto::Tensor {
        elem_type: elem as i32,
        shape: Some(TensorShapeProto {
            dim,
            ..Default::default()
        })
        .into(),
        ..Default::default()
    };
    ValueInfoProto {
        name: name.into(),
        type_: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(tensor)),
            ..Default::default()
        })
        .into(),
        ..Default::default()
    }
}

impl Builder {
    fn fresh(&mut self, hint: &str) -> String {
        self.counter += 1;
        format!("{hint}_{}", self.counter)
    }

    /// A float initializer of `dims` named `name`.
    fn constant(&mut self, name: &str, dims: &[usize], values: &[f32]) -> String {
        self.graph.initializer.push(TensorProto {
            name: name.into(),
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: DataType::FLOAT as i32,
            float_data: values.to_vec(),
            ..Default::default()
        });
        name.into()
    }

    /// An int64 initializer (shapes, axes).
    fn constant_i64(&mut self, name: &str, values: &[i64]) -> String {
        self.graph.initializer.push(TensorProto {
            name: name.into(),
            dims: vec![values.len() as i64],
            data_type: DataType::INT64 as i32,
            int64_data: values.to_vec(),
            ..Default::default()
        });
        name.into()
    }

    /// Appends node `op` on `inputs`, writing `output` (a fresh name when `None`).
    fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        output: Option<&str>,
        attribute: Vec<AttributeProto>,
    ) -> String {
        let out = output.map_or_else(|| self.fresh(&op.to_lowercase()), str::to_string);
        let name = format!("{op}_{}", self.graph.node.len());
        self.graph.node.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![out.clone()],
            name,
            op_type: op.into(),
            attribute,
            ..Default::default()
        });
        out
    }

    /// The layers `ops` applied to `x`; the last one writes `output` when given.
    fn layers(&mut self, ops: &[Op], x: &str, output: Option<&str>) -> String {
        let mut x = x.to_string();
        for (i, op) in ops.iter().enumerate() {
            let out = if i + 1 == ops.len() { output } else { None };
            x = match op {
                Op::Linear {
                    names,
                    w,
                    b,
                    inp,
                    out: o,
                } => {
                    let w = self.constant(&names[0], &[*o, *inp], w);
                    let b = self.constant(&names[1], &[*o], b);
                    self.node("Gemm", &[&x, &w, &b], out, vec![attr_int("transB", 1)])
                }
                Op::LayerNorm { names, w, b, eps } => {
                    let w = self.constant(&names[0], &[w.len()], w);
                    let b = self.constant(&names[1], &[b.len()], b);
                    let eps_name = self.fresh("layer_norm_eps");
                    let eps = self.constant(&eps_name, &[], &[*eps]);
                    let axes = || vec![attr_ints("axes", &[-1]), attr_int("keepdims", 1)];
                    let mean = self.node("ReduceMean", &[&x], None, axes());
                    let centred = self.node("Sub", &[&x, &mean], None, vec![]);
                    let sq = self.node("Mul", &[&centred, &centred], None, vec![]);
                    let var = self.node("ReduceMean", &[&sq], None, axes());
                    let var_eps = self.node("Add", &[&var, &eps], None, vec![]);
                    let sd = self.node("Sqrt", &[&var_eps], None, vec![]);
                    let normed = self.node("Div", &[&centred, &sd], None, vec![]);
                    let scaled = self.node("Mul", &[&normed, &w], None, vec![]);
                    self.node("Add", &[&scaled, &b], out, vec![])
                }
                Op::Relu => self.node("Relu", &[&x], out, vec![]),
                Op::Tanh => self.node("Tanh", &[&x], out, vec![]),
            };
        }
        match (output, ops.is_empty()) {
            (Some(o), true) => self.node("Identity", &[&x], Some(o), vec![]),
            _ => x,
        }
    }
}

/// The ONNX model for `graph` (from the checkpoint named `source`, whose `metadata` supplies the
/// model's metadata properties), serialised.
pub fn to_bytes(
    graph: &PolicyGraph,
    source: &str,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>> {
    let model = model(graph, source, metadata);
    model
        .write_to_bytes()
        .map_err(|e| anyhow!("cannot encode the ONNX model: {e}"))
}

/// The ONNX model for `graph` as protobuf messages.
pub fn model(graph: &PolicyGraph, source: &str, metadata: &BTreeMap<String, String>) -> ModelProto {
    let mut b = Builder {
        graph: GraphProto {
            name: format!("flightschool_{}_policy", graph.env),
            ..Default::default()
        },
        counter: 0,
    };
    let a = graph.head.logits_dim();
    let batch = |n: usize| [None, Some(n)];
    b.graph
        .input
        .push(value_info("obs", &batch(graph.obs_dim), DataType::FLOAT));

    let mut x = "obs".to_string();
    if let Some(n) = &graph.obs_norm {
        let mean = b.constant("obs_norm.mean", &[graph.obs_dim], &n.mean);
        let scale = b.constant("obs_norm.inv_std", &[graph.obs_dim], &n.inv_std);
        let lo = b.constant("obs_norm.clip_low", &[], &[-n.clip]);
        let hi = b.constant("obs_norm.clip_high", &[], &[n.clip]);
        let centred = b.node("Sub", &["obs", &mean], None, vec![]);
        let scaled = b.node("Mul", &[&centred, &scale], None, vec![]);
        x = b.node("Clip", &[&scaled, &lo, &hi], Some("obs_normalised"), vec![]);
    }
    let h = b.layers(&graph.trunk, &x, None);
    let value_col = b.layers(&graph.value, &h, None);
    let axes = b.constant_i64("value_axes", &[1]);
    b.node("Squeeze", &[&value_col, &axes], Some("value"), vec![]);

    let mut outputs: Vec<(&str, Vec<Option<usize>>)> = Vec::new();
    match &graph.head {
        Head::Bernoulli(_) | Head::Categorical(_) => {
            let logits = b.layers(&graph.policy, &h, Some("logits"));
            if let Head::Bernoulli(_) = graph.head {
                let probs = b.node("Sigmoid", &[&logits], Some("probs"), vec![]);
                let half = b.constant("half", &[], &[0.5]);
                let on = b.node("Greater", &[&probs, &half], None, vec![]);
                let to = vec![attr_int("to", DataType::FLOAT as i64)];
                b.node("Cast", &[&on], Some("action"), to);
                outputs.push(("action", batch(a).to_vec()));
            } else {
                b.node(
                    "Softmax",
                    &[&logits],
                    Some("probs"),
                    vec![attr_int("axis", -1)],
                );
                let arg = vec![attr_int("axis", 1), attr_int("keepdims", 1)];
                let index = b.node("ArgMax", &[&logits], None, arg);
                let to = vec![attr_int("to", DataType::FLOAT as i64)];
                b.node("Cast", &[&index], Some("action"), to);
                outputs.push(("action", batch(1).to_vec()));
            }
            outputs.push(("logits", batch(a).to_vec()));
            outputs.push(("probs", batch(a).to_vec()));
        }
        Head::Gaussian { log_std, low, high } => {
            let mean = b.layers(&graph.policy, &h, Some("mean"));
            let ls = b.constant("policy.log_std_clamped", &[a], log_std);
            let shape = b.node("Shape", &[&mean], None, vec![]);
            let ls = b.node("Expand", &[&ls, &shape], Some("log_std"), vec![]);
            b.node("Exp", &[&ls], Some("std"), vec![]);
            let lo = b.constant("action.low", &[a], low);
            let hi = b.constant("action.high", &[a], high);
            let above = b.node("Max", &[&mean, &lo], None, vec![]);
            b.node("Min", &[&above, &hi], Some("action"), vec![]);
            for name in ["action", "mean", "log_std", "std"] {
                outputs.push((name, batch(a).to_vec()));
            }
        }
    }
    outputs.push(("value", vec![None]));
    for (name, dims) in outputs {
        b.graph
            .output
            .push(value_info(name, &dims, DataType::FLOAT));
    }

    let mut props: Vec<StringStringEntryProto> = [
        "env",
        "algo",
        "env_steps",
        "seed",
        "action",
        "observation",
        "action_map",
        "config",
    ]
    .iter()
    .filter_map(|k| metadata.get(*k).map(|v| (k.to_string(), v.clone())))
    .chain([("source".to_string(), source.to_string())])
    .map(|(key, value)| StringStringEntryProto {
        key,
        value,
        ..Default::default()
    })
    .collect();
    props.sort_by(|x, y| x.key.cmp(&y.key));
    ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: ONNX_OPSET,
            ..Default::default()
        }],
        producer_name: "flightschool".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!(
            "flightschool {} policy for {}: raw observation `obs` [batch, {}] in (normaliser \
             inside), deterministic `action`, distribution parameters and `value` out.",
            graph.head.kind(),
            graph.env,
            graph.obs_dim
        ),
        graph: Some(b.graph).into(),
        metadata_props: props,
        ..Default::default()
    }
}
