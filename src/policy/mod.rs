//! Policies: MLPs over flat parameter vectors, action distributions, the actor-critic, its
//! loss (fused and plain) and the observation normaliser.

pub mod actor_critic;
pub mod distributions;
pub mod fast_tanh;
pub mod fused;
pub mod init;
pub mod loss;
pub mod mlp;
pub mod obs_norm;
mod state;

pub use actor_critic::{ActOut, ActorCritic};
pub use distributions::DistKind;
pub use fused::{LossData, LossSpec, LossStats, Surrogate, ValueTerm};
pub use obs_norm::ObsNorm;
