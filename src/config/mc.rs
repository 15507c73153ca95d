//! `[mc]`: tabular Monte Carlo control. Defaults are named here.

use super::Checker;
use serde::{Deserialize, Serialize};

/// `[mc]`: tabular on-policy first-visit Monte Carlo control with ε-greedy exploration, with the
/// constants of “Using Monte-Carlo Reinforcement Learning to Train a Drone Simulation within a 2D PyGame Environment”: ε ← max(ε_min, ε·(1 − ε_decay)) after every episode, starting at 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct McConfig {
    /// Training episodes (`mc` ignores `train.total_steps`).
    pub episodes: u64,
    /// Discount factor γ of the returns.
    pub gamma: f32,
    /// Step size α of Q(s, a) ← Q(s, a) + α (G − Q(s, a)).
    pub alpha: f32,
    /// Exploration rate of the first episode.
    pub epsilon_start: f32,
    /// Exploration never falls below this.
    pub epsilon_min: f32,
    /// Relative decay of ε per episode.
    pub epsilon_decay: f32,
    /// Initial value of every Q(s, a).
    pub q_init: f32,
    /// The state (dx, dy) is truncated to whole metres and clamped to ± this.
    pub state_clamp: u32,
}

impl Default for McConfig {
    fn default() -> Self {
        McConfig {
            episodes: 10_000,
            gamma: 0.9,
            alpha: 0.05,
            epsilon_start: 1.0,
            epsilon_min: 0.1,
            epsilon_decay: 0.001,
            q_init: 0.1,
            state_clamp: 9,
        }
    }
}

impl McConfig {
    /// Checks `[mc]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        let m = self;
        c.at_least("mc.episodes", m.episodes as usize, 1);
        c.unit("mc.gamma", m.gamma as f64);
        c.check(m.alpha > 0.0 && m.alpha <= 1.0, "mc.alpha", || {
            format!("expected a number in (0, 1], got {}", m.alpha)
        });
        c.unit("mc.epsilon_start", m.epsilon_start as f64);
        c.unit("mc.epsilon_min", m.epsilon_min as f64);
        c.unit("mc.epsilon_decay", m.epsilon_decay as f64);
        c.check(m.q_init.is_finite(), "mc.q_init", || {
            format!("expected a finite number, got {}", m.q_init)
        });
        c.at_least("mc.state_clamp", m.state_clamp as usize, 1);
    }
}
