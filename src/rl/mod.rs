//! Reinforcement learning: MLPs, Adam, PPO, reference environments (DESIGN.md §7).

mod env;

pub use env::{ActionSpace, Env, Transition};
