//! The actor-critic: a policy network with its distribution head, a value head, and the
//! observation normaliser. Owns its variables; their checkpoint names (like a PyTorch state
//! dict) and the description of the architecture are in [`super::state_dict`].

use super::distributions::{std_of, Distribution};
use super::fused::kernels::with_f32;
use super::fused::pair::pair_forward;
use super::fused::{policy_loss, LossData, LossSpec, LossStats};
use super::init::{orthogonal, uniform};
use super::loss::plain_policy_loss;
use super::mlp::{Mlp, MlpSpec};
use super::obs_norm::ObsNorm;
use crate::config::{AlgoName, Init, PolicySection};
use crate::spaces::ActionSpace;
use candle_core::{Device, Result, Tensor, Var};
use rand::Rng;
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

/// A policy with a value head and an optional observation normaliser.
pub struct ActorCritic {
    /// Values per observation.
    pub obs_dim: usize,
    /// The world's action space.
    pub action_space: ActionSpace,
    /// The action distribution.
    pub kind: Distribution,
    /// Running observation statistics, when enabled.
    pub obs_norm: Option<ObsNorm>,
    /// Run the networks and the loss as fused ops (the default); off, as the plain composition
    /// of candle ops, the reference the fused path is tested against.
    pub fused: bool,
    /// Layers shared by the policy and value networks, when `policy.shared_trunk`.
    pub(super) trunk: Option<Mlp>,
    /// The policy network: its output is the distribution's parameters per observation.
    pub(super) actor: Mlp,
    /// The value network: V(s).
    pub(super) critic: Mlp,
    /// The Gaussian log-std (one per action component, shared by all observations).
    pub(super) log_std: Option<Var>,
}

/// How a network's layers are initialised: `(weights, biases)` of one `out × in` layer, given
/// whether it is the network's last layer, drawn from the generator passed in.
type LayerInit = dyn Fn(usize, usize, bool, &mut dyn rand::RngCore) -> (Vec<f32>, Vec<f32>);

/// The initialiser of `init` for a network whose last layer has gain `last_gain` (orthogonal
/// init; the hidden layers have gain √2), or PyTorch's default uniform init.
fn layer_init(init: Init, last_gain: f32) -> Box<LayerInit> {
    Box::new(
        move |out: usize, inp: usize, is_last: bool, mut rng: &mut dyn rand::RngCore| match init {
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
        },
    )
}

/// Gain of the policy network's last layer (small: the first actions are near uniform).
const ACTOR_LAST_GAIN: f32 = 0.01;
/// Gain of the value network's last layer.
const CRITIC_LAST_GAIN: f32 = 1.0;

/// Builds the network `name` of `spec`, initialised by `init` with weights drawn from `rng`.
fn build_net(name: &str, spec: &MlpSpec, init: &LayerInit, rng: &mut impl Rng) -> Result<Mlp> {
    Mlp::build(name, spec, &mut |o, i, l| init(o, i, l, rng))
}

/// The three networks of an actor-critic: an optional shared trunk, the policy and the value.
type Nets = (Option<Mlp>, Mlp, Mlp);

/// A shared trunk (`cfg.hidden`) with a linear policy head of width `head` and a linear value
/// head on top, drawn in that order.
fn shared_trunk_nets(
    cfg: &PolicySection,
    obs_dim: usize,
    head: usize,
    rng: &mut impl Rng,
) -> Result<Nets> {
    let trunk_spec = MlpSpec {
        in_dim: obs_dim,
        hidden: &cfg.hidden,
        out: None,
        activation: cfg.activation,
        layer_norm: cfg.layer_norm,
        squash: false,
    };
    let trunk = build_net(
        "trunk",
        &trunk_spec,
        &layer_init(cfg.init, 2f32.sqrt()),
        rng,
    )?;
    let width = *cfg
        .hidden
        .last()
        .expect("validated: at least one hidden layer");
    let linear_head = |out: usize| MlpSpec {
        in_dim: width,
        hidden: &[],
        out: Some(out),
        activation: cfg.activation,
        layer_norm: false,
        squash: false,
    };
    let actor = build_net(
        "policy",
        &linear_head(head),
        &layer_init(cfg.init, ACTOR_LAST_GAIN),
        rng,
    )?;
    let critic = build_net(
        "value",
        &linear_head(1),
        &layer_init(cfg.init, CRITIC_LAST_GAIN),
        rng,
    )?;
    Ok((Some(trunk), actor, critic))
}

/// A separate policy network (`cfg.hidden`, out `head`, ending in tanh when `squash`) and value
/// network
/// (`cfg.critic_hidden`, or `cfg.hidden` when that is empty), drawn in that order.
fn separate_nets(
    cfg: &PolicySection,
    obs_dim: usize,
    head: usize,
    squash: bool,
    rng: &mut impl Rng,
) -> Result<Nets> {
    let critic_hidden = if cfg.critic_hidden.is_empty() {
        &cfg.hidden
    } else {
        &cfg.critic_hidden
    };
    let net = |hidden, out| MlpSpec {
        in_dim: obs_dim,
        hidden,
        out: Some(out),
        activation: cfg.activation,
        layer_norm: cfg.layer_norm,
        squash: false,
    };
    let actor = build_net(
        "policy",
        &MlpSpec {
            squash,
            ..net(&cfg.hidden, head)
        },
        &layer_init(cfg.init, ACTOR_LAST_GAIN),
        rng,
    )?;
    let critic = build_net(
        "value",
        &net(critic_hidden, 1),
        &layer_init(cfg.init, CRITIC_LAST_GAIN),
        rng,
    )?;
    Ok((None, actor, critic))
}

/// A Q network of SAC and TD3, named `name`: (observation, action) rows of width `in_dim` → Q,
/// with `cfg.critic_hidden` (or `cfg.hidden`) layers, initialised as the value network is.
pub fn q_network(
    name: &str,
    cfg: &PolicySection,
    in_dim: usize,
    rng: &mut impl Rng,
) -> Result<Mlp> {
    let hidden = if cfg.critic_hidden.is_empty() {
        &cfg.hidden
    } else {
        &cfg.critic_hidden
    };
    let spec = MlpSpec {
        in_dim,
        hidden,
        out: Some(1),
        activation: cfg.activation,
        layer_norm: cfg.layer_norm,
        squash: false,
    };
    build_net(name, &spec, &layer_init(cfg.init, CRITIC_LAST_GAIN), rng)
}

/// SAC's actor: `cfg.hidden` layers → `2 × width` outputs per observation (the means before the
/// squashing tanh, then the raw log-stds), initialised as the policy network is.
pub fn gaussian_actor_network(
    cfg: &PolicySection,
    obs_dim: usize,
    width: usize,
    rng: &mut impl Rng,
) -> Result<Mlp> {
    let spec = MlpSpec {
        in_dim: obs_dim,
        hidden: &cfg.hidden,
        out: Some(2 * width),
        activation: cfg.activation,
        layer_norm: cfg.layer_norm,
        squash: false,
    };
    build_net(
        "sac_actor",
        &spec,
        &layer_init(cfg.init, ACTOR_LAST_GAIN),
        rng,
    )
}

impl ActorCritic {
    /// Builds a freshly initialised policy for `action_space`, drawing weights from `rng`.
    pub fn new(
        cfg: &PolicySection,
        obs_dim: usize,
        action_space: &ActionSpace,
        rng: &mut impl Rng,
    ) -> Result<ActorCritic> {
        ActorCritic::build(cfg, obs_dim, action_space, false, rng)
    }

    /// The policy `algo` trains: for SAC and TD3 the policy network ends in tanh, so that its
    /// output, the Gaussian's mean, is the squashed deterministic action in [−1, 1].
    pub fn for_algo(
        cfg: &PolicySection,
        algo: AlgoName,
        obs_dim: usize,
        action_space: &ActionSpace,
        rng: &mut impl Rng,
    ) -> Result<ActorCritic> {
        ActorCritic::build(cfg, obs_dim, action_space, algo.is_off_policy(), rng)
    }

    fn build(
        cfg: &PolicySection,
        obs_dim: usize,
        action_space: &ActionSpace,
        squash: bool,
        rng: &mut impl Rng,
    ) -> Result<ActorCritic> {
        let (kind, head) = Distribution::for_action_space(action_space);
        let (trunk, actor, critic) = if cfg.shared_trunk {
            shared_trunk_nets(cfg, obs_dim, head, rng)?
        } else {
            separate_nets(cfg, obs_dim, head, squash, rng)?
        };
        let log_std = match kind {
            Distribution::Gaussian => Some(Var::from_tensor(&Tensor::from_vec(
                vec![cfg.log_std_init; head],
                head,
                &Device::Cpu,
            )?)?),
            _ => None,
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
            // One op for both networks: their passes run side by side on two of the run's
            // helper threads (lanes, `crate::parallel`) when it has them.
            return pair_forward(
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
        self.kind
            .log_prob_entropy(head, self.log_std.as_ref().map(Var::as_tensor), actions)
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
                let logp = self
                    .kind
                    .sample_row(row, log_std, deterministic, rng, action);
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
    /// policies, the means followed by the standard deviations
    /// ([`Distribution::params_row`]); and V(s).
    pub fn distribution(&self, obs: &[f32]) -> Result<(Vec<Vec<f32>>, Vec<f32>)> {
        let (head, values) = self.forward_rows(obs)?;
        let k = self.actor.out_dim();
        let std: Vec<f32> = match &self.log_std {
            Some(t) => std_of(&t.as_tensor().to_vec1::<f32>()?),
            None => Vec::new(),
        };
        let rows = head
            .chunks(k)
            .map(|row| self.kind.params_row(row, &std))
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

    /// The policy network (for learners that keep their own copy of its parameters).
    pub fn actor_net(&self) -> &Mlp {
        &self.actor
    }

    /// The value network.
    pub fn value_net(&self) -> &Mlp {
        &self.critic
    }

    /// Overwrites the Gaussian log-std (SAC and TD3 set it: the exploration noise, or the
    /// actor's typical spread).
    pub fn set_log_std(&self, values: &[f32]) -> Result<()> {
        match &self.log_std {
            Some(ls) => ls.set(&Tensor::from_slice(values, values.len(), &Device::Cpu)?),
            None => candle_core::bail!("this policy has no log-std"),
        }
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
}
