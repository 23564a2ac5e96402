//! Reinforcement learning on the reference environments: PPO, policies, recurrent PPO, the
//! `rl-check` quality gate.

#[path = "../common/mod.rs"]
mod common;

mod check;
mod policy;
mod recurrent;
mod trainer;
