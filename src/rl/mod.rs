//! Reinforcement learning: MLPs, Adam, PPO, reference environments (DESIGN.md §7).

mod env;
mod kernels;
mod mlp;
mod normaliser;
mod policy;
mod rng;
mod tensor_file;

pub use env::{ActionSpace, Env, Transition};
pub use kernels::{dot, linear_backward_input, linear_backward_params, linear_forward};
pub use mlp::{Activation, Dense, Mlp, MlpCache, MlpGrad};
pub use normaliser::Normaliser;
pub use policy::{actor_outputs, Policy, ACTION_CLIP, POLICY_FORMAT, POLICY_FORMAT_VERSION};
pub use rng::Rng;
