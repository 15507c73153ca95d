//! The actor-critic: a policy network with its distribution head, a value head, and the
//! observation normaliser. Owns its variables, named like a PyTorch state dict.

use super::distributions::{log_prob_entropy, sample_row, DistKind};
use super::init::{orthogonal, uniform};
use super::mlp::{Mlp, MlpSpec, Params};
use super::obs_norm::ObsNorm;
use crate::config::{Init, PolicySection};
use crate::spaces::ActionSpace;
use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;
use serde_json::{json, Value};

/// The actor and critic networks (trainable or detached views of the same storage).
#[derive(Debug, Clone)]
struct Nets {
    trunk: Option<Mlp>,
    actor: Mlp,
    critic: Mlp,
    log_std: Option<Tensor>,
}

impl Nets {
    fn forward(&self, obs: &Tensor) -> Result<(Tensor, Tensor)> {
        let h = match &self.trunk {
            Some(t) => t.forward(obs)?,
            None => obs.clone(),
        };
        let head = self.actor.forward(&h)?;
        let value = self.critic.forward(&h)?.squeeze(1)?;
        Ok((head, value))
    }

    fn detached(&self) -> Nets {
        Nets {
            trunk: self.trunk.as_ref().map(Mlp::detached),
            actor: self.actor.detached(),
            critic: self.critic.detached(),
            log_std: self.log_std.as_ref().map(Tensor::detach),
        }
    }
}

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

/// A policy with a value head and an optional observation normaliser.
pub struct ActorCritic {
    /// Values per observation.
    pub obs_dim: usize,
    /// The world's action space.
    pub action_space: ActionSpace,
    /// The action distribution.
    pub kind: DistKind,
    /// Every trainable variable by name.
    pub params: Params,
    /// Running observation statistics, when enabled.
    pub obs_norm: Option<ObsNorm>,
    train: Nets,
    infer: Nets,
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
        let mut params = Params::new();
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
                &mut params,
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
                &mut params,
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
                &mut params,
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
                &mut params,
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
                &mut params,
                &mut |o, i, l| critic_init(o, i, l, rng),
            )?;
            (None, actor, critic)
        };
        let log_std = if kind == DistKind::Gaussian {
            let var = Var::from_tensor(&Tensor::from_vec(
                vec![cfg.log_std_init; head],
                head,
                &Device::Cpu,
            )?)?;
            let t = var.as_tensor().clone();
            params.insert("policy.log_std".to_string(), var);
            Some(t)
        } else {
            None
        };
        let train = Nets {
            trunk,
            actor,
            critic,
            log_std,
        };
        let infer = train.detached();
        Ok(ActorCritic {
            obs_dim,
            action_space: action_space.clone(),
            kind,
            params,
            obs_norm: cfg.obs_norm.then(|| ObsNorm::new(obs_dim)),
            train,
            infer,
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

    /// Head output and V(s) for a `[batch, obs_dim]` tensor of normalised observations, in the
    /// autograd graph (for the loss).
    pub fn forward(&self, obs: &Tensor) -> Result<(Tensor, Tensor)> {
        self.train.forward(obs)
    }

    /// Log-probabilities and entropies `[batch]` of `actions` under head output `head`.
    pub fn log_prob_entropy(&self, head: &Tensor, actions: &Tensor) -> Result<(Tensor, Tensor)> {
        log_prob_entropy(self.kind, head, self.train.log_std.as_ref(), actions)
    }

    /// Samples actions (or the deterministic ones) for `obs` (normalised, `batch × obs_dim`),
    /// outside the autograd graph.
    pub fn act(&self, obs: &[f32], deterministic: bool, rng: &mut impl Rng) -> Result<ActOut> {
        let batch = obs.len() / self.obs_dim;
        let x = Tensor::from_slice(obs, (batch, self.obs_dim), &Device::Cpu)?;
        let (head, value) = self.infer.forward(&x)?;
        let head: Vec<f32> = head.flatten_all()?.to_vec1()?;
        let values: Vec<f32> = value.to_vec1()?;
        let log_std: Vec<f32> = match &self.infer.log_std {
            Some(t) => t.to_vec1()?,
            None => Vec::new(),
        };
        let width = self.action_width();
        let head_size = head.len() / batch;
        let mut out = ActOut {
            actions: vec![0.0; batch * width],
            logp: Vec::with_capacity(batch),
            values,
        };
        for (row, action) in head.chunks(head_size).zip(out.actions.chunks_mut(width)) {
            out.logp.push(sample_row(
                self.kind,
                row,
                &log_std,
                deterministic,
                rng,
                action,
            ));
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
        let batch = obs.len() / self.obs_dim;
        let x = Tensor::from_slice(obs, (batch, self.obs_dim), &Device::Cpu)?;
        let (head, value) = self.infer.forward(&x)?;
        let params = match self.kind {
            DistKind::Bernoulli => candle_nn::ops::sigmoid(&head)?,
            DistKind::Categorical => candle_nn::ops::softmax_last_dim(&head)?,
            DistKind::Gaussian => {
                let std = self
                    .infer
                    .log_std
                    .as_ref()
                    .expect("a Gaussian head has a log-std")
                    .clamp(
                        super::distributions::LOG_STD_RANGE.0,
                        super::distributions::LOG_STD_RANGE.1,
                    )?
                    .exp()?
                    .unsqueeze(0)?
                    .broadcast_as(head.shape())?;
                Tensor::cat(&[&head, &std], 1)?
            }
        };
        Ok((params.to_vec2()?, value.to_vec1()?))
    }

    /// V(s) for normalised observations, outside the graph.
    pub fn values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        let batch = obs.len() / self.obs_dim;
        let x = Tensor::from_slice(obs, (batch, self.obs_dim), &Device::Cpu)?;
        self.infer.forward(&x)?.1.to_vec1()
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

    /// Every trainable variable, in name order.
    pub fn vars(&self) -> Vec<Var> {
        self.params.values().cloned().collect()
    }

    /// The variables of the policy alone (for optimisers that must not touch the critic).
    pub fn actor_vars(&self) -> Vec<Var> {
        self.params
            .iter()
            .filter(|(name, _)| !name.starts_with("value."))
            .map(|(_, v)| v.clone())
            .collect()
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
            "trunk": self.train.trunk.as_ref().map(Mlp::describe),
            "policy": self.train.actor.describe(),
            "value": self.train.critic.describe(),
            "log_std": self.train.log_std.as_ref().map(|_| "policy.log_std"),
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

    /// Every tensor a checkpoint stores: the variables and the normaliser's statistics.
    pub fn named_tensors(&self) -> Result<Vec<(String, Tensor)>> {
        let mut out: Vec<(String, Tensor)> = self
            .params
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().detach()))
            .collect();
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
            .params
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().dims().to_vec()))
            .collect();
        if self.obs_norm.is_some() {
            out.push(("obs_norm.mean".into(), vec![self.obs_dim]));
            out.push(("obs_norm.var".into(), vec![self.obs_dim]));
            out.push(("obs_norm.count".into(), vec![1]));
        }
        out
    }

    /// Overwrites a variable or normaliser statistic from `data` (shape already checked).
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
            _ => {
                let var = &self.params[name];
                let t = Tensor::from_slice(data, var.as_tensor().dims(), &Device::Cpu)?;
                var.set(&t)
            }
        }
    }
}
