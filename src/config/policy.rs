//! `[policy]`: the network's shape. Defaults are named here.

use super::Checker;
use serde::{Deserialize, Serialize};

/// Hidden-layer activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// max(0, x)
    Relu,
    /// tanh(x), computed as 2·sigmoid(2x) − 1 (faster in candle's CPU backend).
    Tanh,
}

impl Activation {
    /// Name as written in configs and checkpoint metadata.
    pub fn as_str(self) -> &'static str {
        match self {
            Activation::Relu => "relu",
            Activation::Tanh => "tanh",
        }
    }
}

/// Weight initialisation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// Orthogonal weights (gain √2 hidden, 0.01 policy head, 1 value head), zero biases.
    Orthogonal,
    /// PyTorch's `nn.Linear` default: uniform ±1/√fan_in for weights and biases.
    Torch,
}

/// `[policy]`: network shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicySection {
    /// Hidden layer sizes of the actor (and of the critic unless `critic_hidden` is set).
    pub hidden: Vec<usize>,
    /// Hidden layer sizes of the critic; empty = same as `hidden`.
    pub critic_hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// LayerNorm after each hidden linear layer (before the activation).
    pub layer_norm: bool,
    /// Actor and critic share the hidden trunk (separate critic by default).
    pub shared_trunk: bool,
    /// Initialisation scheme.
    pub init: Init,
    /// Initial log standard deviation of Gaussian policies.
    pub log_std_init: f32,
    /// Normalise observations with running mean and variance (clipped at ±10).
    pub obs_norm: bool,
}

impl Default for PolicySection {
    fn default() -> Self {
        PolicySection {
            hidden: vec![64, 64],
            critic_hidden: Vec::new(),
            activation: Activation::Tanh,
            layer_norm: false,
            shared_trunk: false,
            init: Init::Orthogonal,
            log_std_init: 0.0,
            obs_norm: true,
        }
    }
}

impl PolicySection {
    /// Checks `[policy]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.check(!self.hidden.is_empty(), "policy.hidden", || {
            "expected at least one hidden layer size".into()
        });
        for (i, &h) in self.hidden.iter().chain(&self.critic_hidden).enumerate() {
            c.check(h >= 1, "policy.hidden", || {
                format!("expected layer sizes >= 1, got {h} at position {i}")
            });
        }
        c.check(
            (-20.0..=2.0).contains(&self.log_std_init),
            "policy.log_std_init",
            || format!("expected a number in [-20, 2], got {}", self.log_std_init),
        );
    }
}
