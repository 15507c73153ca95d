//! `[train]`: algorithm, seed, budget, evaluation and output. Defaults are named here.

use super::Checker;
use serde::{Deserialize, Serialize};

/// Which learning algorithm to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlgoName {
    /// Monte Carlo policy gradient over complete episodes (as in “Can a Drone Learn to Land Itself? A Deep Reinforcement Learning Walkthrough”).
    Reinforce,
    /// Synchronous advantage actor-critic.
    A2c,
    /// Proximal policy optimisation with a clipped ratio.
    Ppo,
    /// Soft actor-critic: off-policy, a squashed Gaussian actor, twin critics, a tuned entropy
    /// temperature.
    Sac,
    /// Twin delayed DDPG: off-policy, a deterministic actor, twin critics, target smoothing.
    Td3,
    /// Tabular first-visit Monte Carlo control with ε-greedy exploration (after “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”).
    Mc,
}

impl AlgoName {
    /// The name used in configs, checkpoints and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            AlgoName::Reinforce => "reinforce",
            AlgoName::A2c => "a2c",
            AlgoName::Ppo => "ppo",
            AlgoName::Sac => "sac",
            AlgoName::Td3 => "td3",
            AlgoName::Mc => "mc",
        }
    }

    /// Whether the algorithm learns off-policy from a replay buffer (SAC, TD3); its actor then
    /// ends in tanh and acts in a continuous action space of [−1, 1].
    pub fn is_off_policy(self) -> bool {
        matches!(self, AlgoName::Sac | AlgoName::Td3)
    }

    /// Whether the algorithm is tabular (no network): `mc`.
    pub fn is_tabular(self) -> bool {
        self == AlgoName::Mc
    }
}

/// `[train]`: algorithm, seed, budget, evaluation and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainSection {
    /// The learning algorithm.
    pub algo: AlgoName,
    /// Seed of every random draw in the run (weights, actions, shuffles, spawns).
    pub seed: u64,
    /// Stop after this many environment steps (summed over worlds).
    pub total_steps: u64,
    /// Evaluate the deterministic policy every this many env steps (0 = only at the end).
    pub eval_every: u64,
    /// Episodes per periodic evaluation (held-out seeds).
    pub eval_episodes: usize,
    /// Save the run's training state (`state.safetensors`, for `train --resume RUN_DIR`) every
    /// this many env steps, at the end of the first update past each multiple; it is also saved
    /// on Ctrl-C, SIGTERM and at the end (0 = only then).
    pub checkpoint_every: u64,
    /// Parent folder of run directories.
    pub run_root: String,
    /// Threads a run computes on: the worlds step side by side on them, and so do the policy and
    /// value networks (or the slices of each PPO minibatch's gradient, `ppo.gradient_shards`);
    /// sweeps run each run on one. A run is the same on any number of threads, bit for bit.
    pub threads: usize,
    /// Run each network, and the loss, as one fused candle op (fast); false runs the plain
    /// composition of candle ops, the reference the fused path is tested against. Part of a
    /// run's identity: the two agree to float rounding, not bit for bit.
    pub fused: bool,
    /// Write TensorBoard event files (`events.out.tfevents.*`) into the run directory: every
    /// metrics row as scalars under Stable-Baselines3's tag names, for `tensorboard --logdir`.
    pub tensorboard: bool,
    /// When stderr is not a terminal (a Slurm or CI log, a file), print one plain progress line
    /// every this many seconds; a terminal gets a live bar instead.
    pub progress_every_s: f64,
}

impl Default for TrainSection {
    fn default() -> Self {
        TrainSection {
            algo: AlgoName::Ppo,
            seed: 1,
            total_steps: 1_000_000,
            eval_every: 250_000,
            eval_episodes: 100,
            checkpoint_every: 500_000,
            run_root: "checkpoints".to_string(),
            threads: 2,
            fused: true,
            tensorboard: true,
            progress_every_s: 10.0,
        }
    }
}

impl TrainSection {
    /// Checks `[train]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.at_least("train.total_steps", self.total_steps as usize, 1);
        c.at_least("train.eval_episodes", self.eval_episodes, 1);
        c.at_least("train.threads", self.threads, 1);
        c.positive("train.progress_every_s", self.progress_every_s);
    }
}
