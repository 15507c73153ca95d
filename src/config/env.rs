//! `[env]`: which world, and how many copies step side by side. Defaults are named here.

use super::Checker;
use serde::{Deserialize, Serialize};

/// Which world to train in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvName {
    /// The 2D delivery drone landing on a platform.
    Landing2d,
    /// The two-propeller drone flying a sequence of targets.
    Targets2d,
    /// The quadrotor takes off from the ground and holds (0, 0, 1) m.
    Hover3d,
    /// The quadrotor flies (0, 0, 1) → (1, 1, 2) m past static obstacles.
    Navigate3d,
    /// The quadrotor flies ground → (0, 0, 1) → (1, 1, 2) m past obstacles with one
    /// goal-conditioned policy.
    Mission3d,
    /// Target-to-target flight with the quadrotor or the tailsitter.
    Waypoints3d,
    /// The quadrotor follows a moving reference (a figure-eight by default).
    Track3d,
    /// The quadrotor takes off from a pad, flies past an obstacle layout drawn per episode and
    /// lands on another pad.
    Delivery3d,
}

impl EnvName {
    /// Whether the world flies a 3D vehicle (the quadrotor tasks and `waypoints3d`): the worlds
    /// with an airframe to randomise.
    pub fn is_3d(self) -> bool {
        !matches!(self, EnvName::Landing2d | EnvName::Targets2d)
    }

    /// The name used in configs, checkpoints and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            EnvName::Landing2d => "landing2d",
            EnvName::Targets2d => "targets2d",
            EnvName::Hover3d => "hover3d",
            EnvName::Navigate3d => "navigate3d",
            EnvName::Mission3d => "mission3d",
            EnvName::Waypoints3d => "waypoints3d",
            EnvName::Track3d => "track3d",
            EnvName::Delivery3d => "delivery3d",
        }
    }
}

/// `[env]`: which world and how many copies step side by side.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvSection {
    /// The world.
    pub name: EnvName,
    /// Number of worlds stepped side by side.
    pub num_envs: usize,
}

impl Default for EnvSection {
    fn default() -> Self {
        EnvSection {
            name: EnvName::Landing2d,
            num_envs: 8,
        }
    }
}

impl EnvSection {
    /// Checks `[env]`'s ranges into `c`.
    pub(super) fn validate(&self, c: &mut Checker) {
        c.at_least("env.num_envs", self.num_envs, 1);
    }
}
