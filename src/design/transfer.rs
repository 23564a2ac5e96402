//! Applying a trained policy to a car without training: one deterministic episode.

use super::config::DesignConfig;
use super::env::DesignEnv;
use super::measure::heldout_seed;
use crate::model::VoxelModel;
use crate::onnx::InferencePolicy;
use crate::rl::Env;
use crate::{Error, Result};

/// Runs `policy` (native or ONNX) deterministically for one episode (`config.env.time_horizon` steps) on
/// `model` under a held-out tunnel seed and returns the final column heights (m, `[ny][nx]`).
/// Errors when the policy's observation or action size does not fit the environment (the
/// control grid must match the one it was trained with).
pub fn apply_policy(
    model: &VoxelModel,
    config: &DesignConfig,
    policy: &mut InferencePolicy,
) -> Result<Vec<f32>> {
    let mut env = DesignEnv::new(model, config, 0)?;
    if policy.observation_size() != env.observation_size()
        || policy.action_space() != env.action_space()
    {
        return Err(Error::invalid(format!(
            "policy expects {} observations and {:?}, the design environment of {} has {} and {:?} \
             (use the control grid the policy was trained with)",
            policy.observation_size(),
            policy.action_space(),
            model.name(),
            env.observation_size(),
            env.action_space()
        )));
    }
    let mut obs = vec![0.0; env.observation_size()];
    let mut action = vec![0.0; env.action_space().len()];
    // The episode seed is mapped into the training domain by the env; any fixed value works
    // since only the final design is kept and it is re-measured on held-out seeds.
    env.reset(heldout_seed(1_000_003), &mut obs)?;
    for _ in 0..config.env.time_horizon {
        policy.act(&obs, &mut action)?;
        env.step(&action, &mut obs)?;
    }
    Ok(env.heights().to_vec())
}
