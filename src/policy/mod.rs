//! Policies: MLPs, action distributions, the actor-critic and the observation normaliser.

pub mod actor_critic;
pub mod distributions;
pub mod fast_tanh;
pub mod init;
pub mod mlp;
pub mod obs_norm;

pub use actor_critic::{ActOut, ActorCritic};
pub use distributions::DistKind;
pub use obs_norm::ObsNorm;
pub mod fused;
