//! The command line's value enums: `--env` and `--algo` take a world and an algorithm by the
//! names configs use, so `--help` lists them and clap refuses any other with the list.

use crate::config::{AlgoName, EnvName};
use clap::builder::PossibleValue;
use clap::ValueEnum;

impl ValueEnum for EnvName {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            EnvName::Landing2d,
            EnvName::Targets2d,
            EnvName::Hover3d,
            EnvName::Navigate3d,
            EnvName::Mission3d,
            EnvName::Waypoints3d,
            EnvName::Track3d,
            EnvName::Delivery3d,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let help = match self {
            EnvName::Landing2d => "2D delivery drone landing on a platform",
            EnvName::Targets2d => "2D two-propeller drone flying through targets",
            EnvName::Hover3d => "quadrotor: take off and hold (0, 0, 1) m",
            EnvName::Navigate3d => "quadrotor: fly past obstacles to (1, 1, 2) m",
            EnvName::Mission3d => "quadrotor: take off, then fly past obstacles",
            EnvName::Waypoints3d => "quadrotor or tailsitter: target-to-target flight",
            EnvName::Track3d => "quadrotor: follow a figure-eight (or another reference)",
            EnvName::Delivery3d => "quadrotor: take off, fly past obstacles, land on a pad",
        };
        Some(PossibleValue::new(self.as_str()).help(help))
    }
}

impl ValueEnum for AlgoName {
    fn value_variants<'a>() -> &'a [Self] {
        &[
            AlgoName::Ppo,
            AlgoName::A2c,
            AlgoName::Reinforce,
            AlgoName::Sac,
            AlgoName::Td3,
            AlgoName::Mc,
        ]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let help = match self {
            AlgoName::Ppo => "proximal policy optimisation",
            AlgoName::A2c => "advantage actor-critic",
            AlgoName::Reinforce => "Monte Carlo policy gradient",
            AlgoName::Sac => "soft actor-critic (off-policy, continuous actions)",
            AlgoName::Td3 => "twin delayed DDPG (off-policy, continuous actions)",
            AlgoName::Mc => "tabular Monte Carlo control (targets2d, discrete actions)",
        };
        Some(PossibleValue::new(self.as_str()).help(help))
    }
}
