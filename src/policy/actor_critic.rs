//! The actor-critic: a policy network with its distribution head, a value head, and the
//! observation normaliser. Owns its variables, named like a PyTorch state dict.

use super::distributions::{log_prob_entropy, sample_row, DistKind, LOG_STD_RANGE};
use super::fused::kernels::with_f32;
use super::fused::twin::twin_forward;
use super::fused::{policy_loss, LossData, LossSpec, LossStats};
use super::init::{orthogonal, uniform};
use super::loss::plain_policy_loss;
use super::mlp::{Mlp, MlpSpec};
use super::obs_norm::ObsNorm;
use crate::config::{Init, PolicySection};
use crate::spaces::ActionSpace;
use candle_core::backprop::GradStore;
use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;
use serde_json::{json, Value};
use std::sync::Arc;

/// Actions, their log-probabilities and the value estimates for a batch of observations.
#[derive(Debug, Clone, Default)]
pub struct ActOut {
    /// `batch × action width` actions as sampled (Gaussian samples are not yet clipped).
    pub actions: Vec<f32>,
    /// Log-probability of each row's action.
    pub logp: Vec<f32>,
    /// V(s) of each row.
    pub values: Vec<f32>,
}

/// State-dict name of the Gaussian log-std parameter.
pub const LOG_STD_NAME: &str = "policy.log_std";

/// A policy with a value head and an optional observation normaliser.
pub struct ActorCritic {
    /// Values per observation.
    pub obs_dim: usize,
    /// The world's action space.
    pub action_space: ActionSpace,
    /// The action distribution.
    pub kind: DistKind,
    /// Running observation statistics, when enabled.
    pub obs_norm: Option<ObsNorm>,
    /// Run the networks and the loss as fused ops (the default); off, as the plain composition
    /// of candle ops, the reference the fused path is tested against.
    pub fused: bool,
    trunk: Option<Mlp>,
    actor: Mlp,
    critic: Mlp,
    log_std: Option<Var>,
}

impl ActorCritic {
    /// Builds a freshly initialised policy for `action_space`, drawing weights from `rng`.
    pub fn new(
        cfg: &PolicySection,
        obs_dim: usize,
        action_space: &ActionSpace,
        rng: &mut impl Rng,
    ) -> Result<ActorCritic> {
        let (kind, head) = match action_space {
            ActionSpace::MultiBinary(n) => (DistKind::Bernoulli, *n),
            ActionSpace::Box { low, .. } => (DistKind::Gaussian, low.len()),
            ActionSpace::Discrete(n) => (DistKind::Categorical, *n),
        };
        let init_kind = cfg.init;
        let init_for = |last_gain: f32| {
            move |out: usize, inp: usize, is_last: bool, mut rng: &mut dyn rand::RngCore| {
                match init_kind {
                    Init::Orthogonal => {
                        let gain = if is_last { last_gain } else { 2f32.sqrt() };
                        (orthogonal(out, inp, gain, &mut rng), vec![0.0; out])
                    }
                    Init::Torch => {
                        let bound = 1.0 / (inp as f32).sqrt();
                        (
                            uniform(out * inp, bound, &mut rng),
                            uniform(out, bound, &mut rng),
                        )
                    }
                }
            }
        };
        let critic_hidden = if cfg.critic_hidden.is_empty() {
            &cfg.hidden
        } else {
            &cfg.critic_hidden
        };
        let actor_init = init_for(0.01);
        let critic_init = init_for(1.0);
        let hidden_init = init_for(2f32.sqrt());
        let (trunk, actor, critic) = if cfg.shared_trunk {
            let trunk = Mlp::build(
                "trunk",
                &MlpSpec {
                    in_dim: obs_dim,
                    hidden: &cfg.hidden,
                    out: None,
                    activation: cfg.activation,
                    layer_norm: cfg.layer_norm,
                },
                &mut |o, i, l| hidden_init(o, i, l, rng),
            )?;
            let width = *cfg
                .hidden
                .last()
                .expect("validated: at least one hidden layer");
            let actor = Mlp::build(
                "policy",
                &MlpSpec {
                    in_dim: width,
                    hidden: &[],
                    out: Some(head),
                    activation: cfg.activation,
                    layer_norm: false,
                },
                &mut |o, i, l| actor_init(o, i, l, rng),
            )?;
            let critic = Mlp::build(
                "value",
                &MlpSpec {
                    in_dim: width,
                    hidden: &[],
                    out: Some(1),
                    activation: cfg.activation,
                    layer_norm: false,
                },
                &mut |o, i, l| critic_init(o, i, l, rng),
            )?;
            (Some(trunk), actor, critic)
        } else {
            let actor = Mlp::build(
                "policy",
                &MlpSpec {
                    in_dim: obs_dim,
                    hidden: &cfg.hidden,
                    out: Some(head),
                    activation: cfg.activation,
                    layer_norm: cfg.layer_norm,
                },
                &mut |o, i, l| actor_init(o, i, l, rng),
            )?;
            let critic = Mlp::build(
                "value",
                &MlpSpec {
                    in_dim: obs_dim,
                    hidden: critic_hidden,
                    out: Some(1),
                    activation: cfg.activation,
                    layer_norm: cfg.layer_norm,
                },
                &mut |o, i, l| critic_init(o, i, l, rng),
            )?;
            (None, actor, critic)
        };
        let log_std = if kind == DistKind::Gaussian {
            Some(Var::from_tensor(&Tensor::from_vec(
                vec![cfg.log_std_init; head],
                head,
                &Device::Cpu,
            )?)?)
        } else {
            None
        };
        Ok(ActorCritic {
            obs_dim,
            action_space: action_space.clone(),
            kind,
            obs_norm: cfg.obs_norm.then(|| ObsNorm::new(obs_dim)),
            fused: true,
            trunk,
            actor,
            critic,
            log_std,
        })
    }

    /// Width of one action as the world takes it.
    pub fn action_width(&self) -> usize {
        self.action_space.width()
    }

    /// Normalises raw observations into `out` (a copy when normalisation is off), first folding
    /// them into the running statistics when `update` is set (training only).
    pub fn prepare_obs(&mut self, raw: &[f32], update: bool, out: &mut Vec<f32>) {
        out.resize(raw.len(), 0.0);
        match &mut self.obs_norm {
            Some(norm) => {
                if update {
                    norm.update(raw);
                }
                norm.apply(raw, out);
            }
            None => out.copy_from_slice(raw),
        }
    }

    /// Head output `[batch, k]` and V(s) `[batch]` for a `[batch, obs_dim]` tensor of normalised
    /// observations, in the autograd graph.
    pub fn forward(&self, obs: &Tensor) -> Result<(Tensor, Tensor)> {
        let (head, value) = self.forward_graph(obs)?;
        Ok((head, value.squeeze(1)?))
    }

    /// Head output and the value column `[batch, 1]`, in the graph.
    fn forward_graph(&self, obs: &Tensor) -> Result<(Tensor, Tensor)> {
        if self.fused && self.trunk.is_none() {
            // One op for both networks: their passes run side by side where there are lanes.
            return twin_forward(
                self.actor.layout(),
                self.critic.layout(),
                obs,
                self.actor.var().as_tensor(),
                self.critic.var().as_tensor(),
            );
        }
        let h = match &self.trunk {
            Some(t) => t.forward(obs, self.fused)?,
            None => obs.clone(),
        };
        Ok((
            self.actor.forward(&h, self.fused)?,
            self.critic.forward(&h, self.fused)?,
        ))
    }

    /// Head output rows and values for normalised observations, outside the graph.
    fn forward_rows(&self, obs: &[f32]) -> Result<(Vec<f32>, Vec<f32>)> {
        let trunk_out;
        let h = match &self.trunk {
            Some(t) => {
                trunk_out = t.forward_rows(obs, self.fused)?;
                &trunk_out
            }
            None => obs,
        };
        Ok((
            self.actor.forward_rows(h, self.fused)?,
            self.critic.forward_rows(h, self.fused)?,
        ))
    }

    /// Log-probabilities and entropies `[batch]` of `actions` under head output `head` (the
    /// plain composition).
    pub fn log_prob_entropy(&self, head: &Tensor, actions: &Tensor) -> Result<(Tensor, Tensor)> {
        log_prob_entropy(
            self.kind,
            head,
            self.log_std.as_ref().map(Var::as_tensor),
            actions,
        )
    }

    /// The policy-gradient loss of `spec` on the minibatch `data` whose normalised observations
    /// are `obs` (`[batch, obs_dim]`), in the graph, with what it measured. Fused: two or three
    /// network ops and one loss op; otherwise the plain composition.
    pub fn loss(
        &self,
        spec: LossSpec,
        data: LossData,
        obs: &Tensor,
    ) -> Result<(Tensor, LossStats)> {
        let (head, value) = self.forward_graph(obs)?;
        let log_std = self.log_std.as_ref().map(Var::as_tensor);
        if self.fused {
            let (loss, stats) = policy_loss(spec, Arc::new(data), &head, Some(&value), log_std)?;
            let stats = std::mem::take(&mut *stats.lock().expect("loss stats poisoned"));
            Ok((loss, stats))
        } else {
            plain_policy_loss(&spec, &data, &head, &value.squeeze(1)?, log_std)
        }
    }

    /// Samples actions (or the deterministic ones) for `obs` (normalised, `batch × obs_dim`),
    /// outside the autograd graph.
    pub fn act(&self, obs: &[f32], deterministic: bool, rng: &mut impl Rng) -> Result<ActOut> {
        let batch = obs.len() / self.obs_dim;
        let (head, values) = self.forward_rows(obs)?;
        let width = self.action_width();
        let head_size = head.len() / batch;
        let mut out = ActOut {
            actions: vec![0.0; batch * width],
            logp: Vec::with_capacity(batch),
            values,
        };
        let mut sample = |log_std: &[f32]| {
            for (row, action) in head.chunks(head_size).zip(out.actions.chunks_mut(width)) {
                let logp = sample_row(self.kind, row, log_std, deterministic, rng, action);
                out.logp.push(logp);
            }
        };
        match &self.log_std {
            // Read in place: no copy of the parameter per step.
            Some(t) => with_f32(t.as_tensor(), "act", sample)?,
            None => sample(&[]),
        }
        Ok(out)
    }

    /// What every caller that drives worlds does each step: normalises the raw observations
    /// `raw` into `obs` (folding them into the running statistics when `update_norm`, training
    /// only), acts on them, and writes the actions clipped to the action space into
    /// `env_actions`. Returns the [`ActOut`] as sampled (unclipped, what learners store).
    pub fn act_env(
        &mut self,
        raw: &[f32],
        update_norm: bool,
        deterministic: bool,
        rng: &mut impl Rng,
        obs: &mut Vec<f32>,
        env_actions: &mut Vec<f32>,
    ) -> Result<ActOut> {
        self.prepare_obs(raw, update_norm, obs);
        let out = self.act(obs, deterministic, rng)?;
        env_actions.clone_from(&out.actions);
        self.clip_actions(env_actions);
        Ok(out)
    }

    /// Distribution parameters for normalised observations, outside the graph: per row the
    /// probabilities (Bernoulli: sigmoid of each logit; categorical: softmax) or, for Gaussian
    /// policies, the means followed by the standard deviations; and V(s).
    pub fn distribution(&self, obs: &[f32]) -> Result<(Vec<Vec<f32>>, Vec<f32>)> {
        let (head, values) = self.forward_rows(obs)?;
        let k = self.actor.out_dim();
        let std: Vec<f32> = match &self.log_std {
            Some(t) => t
                .as_tensor()
                .to_vec1::<f32>()?
                .iter()
                .map(|l| l.clamp(LOG_STD_RANGE.0, LOG_STD_RANGE.1).exp())
                .collect(),
            None => Vec::new(),
        };
        let rows = head
            .chunks(k)
            .map(|row| match self.kind {
                DistKind::Bernoulli => row.iter().map(|&l| 1.0 / (1.0 + (-l).exp())).collect(),
                DistKind::Categorical => {
                    let max = row.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                    let e: Vec<f32> = row.iter().map(|l| (l - max).exp()).collect();
                    let sum: f32 = e.iter().sum();
                    e.iter().map(|v| v / sum).collect()
                }
                DistKind::Gaussian => row.iter().chain(&std).copied().collect(),
            })
            .collect();
        Ok((rows, values))
    }

    /// V(s) for normalised observations, outside the graph.
    pub fn values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        Ok(self.forward_rows(obs)?.1)
    }

    /// Clips sampled actions to the action space's bounds (Gaussian policies), in place.
    pub fn clip_actions(&self, actions: &mut [f32]) {
        if let ActionSpace::Box { low, high } = &self.action_space {
            for row in actions.chunks_mut(low.len()) {
                for ((a, lo), hi) in row.iter_mut().zip(low).zip(high) {
                    *a = a.clamp(*lo, *hi);
                }
            }
        }
    }

    /// The networks with the name prefix of their tensors, in name order.
    fn nets(&self) -> Vec<&Mlp> {
        let mut nets = vec![&self.actor];
        nets.extend(self.trunk.as_ref());
        nets.push(&self.critic);
        nets
    }

    /// Every trainable variable: one flat vector per network, and the Gaussian log-std.
    pub fn vars(&self) -> Vec<Var> {
        let mut vars = self.actor_vars();
        vars.push(self.critic.var().clone());
        vars
    }

    /// The variables of the policy alone (for optimisers that must not touch the critic).
    pub fn actor_vars(&self) -> Vec<Var> {
        let mut vars = vec![self.actor.var().clone()];
        vars.extend(self.log_std.iter().cloned());
        vars.extend(self.trunk.as_ref().map(|t| t.var().clone()));
        vars
    }

    /// The gradient in `grads` of every named parameter tensor, shaped like it (missing ones are
    /// left out).
    pub fn named_gradients(&self, grads: &GradStore) -> Result<Vec<(String, Tensor)>> {
        let mut out = Vec::new();
        for net in self.nets() {
            if let Some(g) = grads.get(net.var().as_tensor()) {
                for slot in net.slots() {
                    out.push((slot.name.clone(), Mlp::slice(g, slot)?));
                }
            }
        }
        if let Some(ls) = &self.log_std {
            if let Some(g) = grads.get(ls.as_tensor()) {
                out.push((LOG_STD_NAME.to_string(), g.clone()));
            }
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(out)
    }

    /// The forward pass as data: enough for another tool to rebuild it without flightschool.
    pub fn describe(&self) -> Value {
        let obs_norm = self.obs_norm.as_ref().map(|n| {
            json!({"mean": "obs_norm.mean", "var": "obs_norm.var", "count": "obs_norm.count",
                   "eps": super::obs_norm::OBS_NORM_EPS, "clip": n.clip,
                   "formula": "clip((obs - mean) / sqrt(var + eps), -clip, clip)"})
        });
        json!({
            "obs_dim": self.obs_dim,
            "obs_norm": obs_norm,
            "trunk": self.trunk.as_ref().map(Mlp::describe),
            "policy": self.actor.describe(),
            "value": self.critic.describe(),
            "log_std": self.log_std.as_ref().map(|_| LOG_STD_NAME),
            "input": "h = trunk(obs_normalised) if trunk else obs_normalised; \
                      head = policy(h); value = value(h)",
            "head": match self.kind {
                DistKind::Bernoulli => "bernoulli: p = sigmoid(head); deterministic action p > 0.5",
                DistKind::Gaussian => "gaussian: mean = head, std = exp(clamp(log_std, -20, 2)); \
                                       deterministic action = mean clipped to bounds",
                DistKind::Categorical => "categorical: p = softmax(head); deterministic action argmax",
            },
        })
    }

    /// Every tensor a checkpoint stores: the parameters by state-dict name and the normaliser's
    /// statistics, sorted by name.
    pub fn named_tensors(&self) -> Result<Vec<(String, Tensor)>> {
        let mut out: Vec<(String, Tensor)> = Vec::new();
        for net in self.nets() {
            for slot in net.slots() {
                let t = Mlp::slice(net.var().as_tensor(), slot)?.contiguous()?;
                out.push((slot.name.clone(), t));
            }
        }
        if let Some(ls) = &self.log_std {
            out.push((LOG_STD_NAME.to_string(), ls.as_tensor().detach()));
        }
        if let Some(n) = &self.obs_norm {
            let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
            let d = n.mean.len();
            out.push((
                "obs_norm.mean".into(),
                Tensor::from_vec(f(&n.mean), d, &Device::Cpu)?,
            ));
            out.push((
                "obs_norm.var".into(),
                Tensor::from_vec(f(&n.var), d, &Device::Cpu)?,
            ));
            out.push((
                "obs_norm.count".into(),
                Tensor::from_vec(vec![n.count as f32], 1, &Device::Cpu)?,
            ));
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(out)
    }

    /// Shapes of the tensors [`Self::named_tensors`] produces, by name.
    pub fn expected_shapes(&self) -> Vec<(String, Vec<usize>)> {
        let mut out: Vec<(String, Vec<usize>)> = self
            .nets()
            .into_iter()
            .flat_map(|n| n.slots().iter().map(|s| (s.name.clone(), s.shape.clone())))
            .collect();
        if let Some(ls) = &self.log_std {
            out.push((LOG_STD_NAME.to_string(), ls.as_tensor().dims().to_vec()));
        }
        if self.obs_norm.is_some() {
            out.push(("obs_norm.mean".into(), vec![self.obs_dim]));
            out.push(("obs_norm.var".into(), vec![self.obs_dim]));
            out.push(("obs_norm.count".into(), vec![1]));
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// Overwrites a parameter tensor or normaliser statistic from `data` (shape already checked).
    pub fn set_tensor(&mut self, name: &str, data: &[f32]) -> Result<()> {
        match name {
            "obs_norm.mean" | "obs_norm.var" | "obs_norm.count" => {
                if let Some(n) = &mut self.obs_norm {
                    let v: Vec<f64> = data.iter().map(|&x| x as f64).collect();
                    match name {
                        "obs_norm.mean" => n.mean = v,
                        "obs_norm.var" => n.var = v,
                        _ => n.count = v[0],
                    }
                }
                Ok(())
            }
            LOG_STD_NAME => match &self.log_std {
                Some(ls) => ls.set(&Tensor::from_slice(data, data.len(), &Device::Cpu)?),
                None => candle_core::bail!("this policy has no {LOG_STD_NAME}"),
            },
            _ => {
                for net in self.nets() {
                    if net.set(name, data)? {
                        return Ok(());
                    }
                }
                candle_core::bail!("this policy has no tensor named {name}")
            }
        }
    }
}
