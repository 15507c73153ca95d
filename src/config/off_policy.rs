//! `[td3]` and `[sac]`: the off-policy learners. Defaults are named here.
//!
//! Both sections keep their own flat keys (as `[a2c]` and `[ppo]` do, so that an unknown key is
//! refused with the one line that names it); the keys they share are copied out into
//! [`OffPolicyKeys`] by one macro and checked once.

use super::Checker;
use serde::{Deserialize, Serialize};

/// The shared keys of `[td3]` or `[sac]`, copied out.
macro_rules! off_policy_keys_of {
    ($section:expr) => {
        $crate::config::OffPolicyKeys {
            buffer_size: $section.buffer_size,
            batch_size: $section.batch_size,
            learning_starts: $section.learning_starts,
            actor_starts: $section.actor_starts,
            updates_per_step: $section.updates_per_step,
            policy_delay: $section.policy_delay,
            n_steps: $section.n_steps,
            gamma: $section.gamma,
            tau: $section.tau,
            actor_lr: $section.actor_lr,
            critic_lr: $section.critic_lr,
            adam_eps: $section.adam_eps,
        }
    };
}

/// What TD3 and SAC share: the replay buffer, the update schedule, the discount, the target
/// networks' averaging and the learning rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffPolicyKeys {
    /// Transitions the replay buffer keeps (the oldest is overwritten once full).
    pub buffer_size: usize,
    /// Transitions per gradient update, drawn uniformly from the buffer.
    pub batch_size: usize,
    /// Env steps (summed over worlds) of uniformly random actions before the first update.
    pub learning_starts: u64,
    /// Env steps before the first actor update (0 = from `learning_starts`, as the critic).
    pub actor_starts: u64,
    /// Critic updates per env step: 1.0 is Stable-Baselines3's and CleanRL's schedule, 0.1 one
    /// critic update every 10 env steps ("Learning to Fly in Seconds").
    pub updates_per_step: f64,
    /// Critic updates per actor update (TD3's delayed policy update; SAC's policy frequency).
    pub policy_delay: usize,
    /// Steps per world between metrics rows (the granularity of one logged update).
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak factor of the target networks: θ' ← τ·θ + (1 − τ)·θ'.
    pub tau: f32,
    /// Adam learning rate of the actor (and of the value head it distils).
    pub actor_lr: f64,
    /// Adam learning rate of the twin critics.
    pub critic_lr: f64,
    /// Adam ε.
    pub adam_eps: f64,
}

impl OffPolicyKeys {
    /// Checks the shared keys of `[section]` into `c`.
    fn check(&self, section: &str, c: &mut Checker) {
        let key = |k: &str| format!("{section}.{k}");
        c.at_least(&key("buffer_size"), self.buffer_size, 1);
        c.at_least(&key("batch_size"), self.batch_size, 1);
        c.check(
            self.batch_size <= self.buffer_size,
            &key("batch_size"),
            || {
                format!(
                    "expected at most {section}.buffer_size ({}) transitions per batch, got {}",
                    self.buffer_size, self.batch_size
                )
            },
        );
        c.check(
            self.updates_per_step > 0.0 && self.updates_per_step.is_finite(),
            &key("updates_per_step"),
            || {
                format!(
                    "expected a number > 0 of critic updates per env step (1 = one per step, \
                     0.1 = one every 10 steps), got {}",
                    self.updates_per_step
                )
            },
        );
        c.check(
            self.updates_per_step <= 64.0,
            &key("updates_per_step"),
            || {
                format!(
                    "expected at most 64 updates per env step, got {}",
                    self.updates_per_step
                )
            },
        );
        c.at_least(&key("policy_delay"), self.policy_delay, 1);
        c.at_least(&key("n_steps"), self.n_steps, 1);
        c.unit(&key("gamma"), self.gamma as f64);
        c.check(self.tau > 0.0 && self.tau <= 1.0, &key("tau"), || {
            format!("expected a number in (0, 1], got {}", self.tau)
        });
        c.positive(&key("actor_lr"), self.actor_lr);
        c.positive(&key("critic_lr"), self.critic_lr);
        c.positive(&key("adam_eps"), self.adam_eps);
    }
}

/// `[td3]`: Twin Delayed DDPG (Fujimoto, van Hoof, Meger 2018, "Addressing Function
/// Approximation Error in Actor-Critic Methods"), with CleanRL's `td3_continuous_action.py`
/// defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3Config {
    /// Transitions the replay buffer keeps.
    pub buffer_size: usize,
    /// Transitions per gradient update.
    pub batch_size: usize,
    /// Env steps of uniformly random actions before the first update.
    pub learning_starts: u64,
    /// Env steps before the first actor update (0 = from `learning_starts`).
    pub actor_starts: u64,
    /// Critic updates per env step.
    pub updates_per_step: f64,
    /// Critic updates per actor (and target) update.
    pub policy_delay: usize,
    /// Steps per world between metrics rows.
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak factor of the target networks.
    pub tau: f32,
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the critics.
    pub critic_lr: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Standard deviation of the Gaussian exploration noise added to the actor's action.
    pub exploration_noise: f32,
    /// Standard deviation of the target-policy smoothing noise.
    pub policy_noise: f32,
    /// The smoothing noise is clipped to ±this.
    pub noise_clip: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            buffer_size: 1_000_000,
            batch_size: 256,
            learning_starts: 25_000,
            actor_starts: 0,
            updates_per_step: 1.0,
            policy_delay: 2,
            n_steps: 64,
            gamma: 0.99,
            tau: 0.005,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            adam_eps: 1e-8,
            exploration_noise: 0.1,
            policy_noise: 0.2,
            noise_clip: 0.5,
        }
    }
}

impl Td3Config {
    /// The keys `[td3]` shares with `[sac]`.
    pub fn off_policy(&self) -> OffPolicyKeys {
        off_policy_keys_of!(self)
    }

    /// Checks `[td3]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        self.off_policy().check("td3", c);
        c.positive("td3.exploration_noise", self.exploration_noise as f64);
        c.non_negative("td3.policy_noise", self.policy_noise as f64);
        c.non_negative("td3.noise_clip", self.noise_clip as f64);
    }
}

/// `[sac]`: Soft Actor-Critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
/// Applications": twin critics, no value network, an automatically tuned temperature), with
/// CleanRL's `sac_continuous_action.py` defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// Transitions the replay buffer keeps.
    pub buffer_size: usize,
    /// Transitions per gradient update.
    pub batch_size: usize,
    /// Env steps of uniformly random actions before the first update.
    pub learning_starts: u64,
    /// Env steps before the first actor update (0 = from `learning_starts`).
    pub actor_starts: u64,
    /// Critic updates per env step.
    pub updates_per_step: f64,
    /// Critic updates per round of actor updates; each round makes `policy_delay` actor updates
    /// (CleanRL's compensation), so actor and critic update equally often.
    pub policy_delay: usize,
    /// Steps per world between metrics rows.
    pub n_steps: usize,
    /// Discount γ.
    pub gamma: f32,
    /// Polyak factor of the target critics (averaged after every critic update).
    pub tau: f32,
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the critics and of the temperature.
    pub critic_lr: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// The entropy temperature α: its start value when `autotune`, else fixed.
    pub alpha: f32,
    /// Tune α so that the policy's entropy tracks `target_entropy`.
    pub autotune: bool,
    /// The entropy target per action, as a multiple of the action width: −1 gives CleanRL's
    /// −dim(A).
    pub target_entropy_scale: f32,
    /// Make `policy_delay` actor updates per round (CleanRL's compensation, so the actor updates
    /// as often as the critics); false makes one, as TD3 delays its actor.
    pub compensate_delay: bool,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            buffer_size: 1_000_000,
            batch_size: 256,
            learning_starts: 5_000,
            actor_starts: 0,
            updates_per_step: 1.0,
            policy_delay: 2,
            n_steps: 64,
            gamma: 0.99,
            tau: 0.005,
            actor_lr: 3e-4,
            critic_lr: 1e-3,
            adam_eps: 1e-8,
            alpha: 0.2,
            autotune: true,
            target_entropy_scale: -1.0,
            compensate_delay: true,
        }
    }
}

impl SacConfig {
    /// The keys `[sac]` shares with `[td3]`.
    pub fn off_policy(&self) -> OffPolicyKeys {
        off_policy_keys_of!(self)
    }

    /// Checks `[sac]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        self.off_policy().check("sac", c);
        c.positive("sac.alpha", self.alpha as f64);
        c.check(
            self.target_entropy_scale.is_finite(),
            "sac.target_entropy_scale",
            || {
                format!(
                    "expected a finite number, got {}",
                    self.target_entropy_scale
                )
            },
        );
    }
}
