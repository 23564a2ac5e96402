//! The PPO settings of a design run (`[ppo]`) and the trainer presets for the design task.

use serde::{Deserialize, Serialize};

use crate::rl::TrainerConfig;
use crate::{Error, Result};

/// Names accepted by [`trainer_preset`].
pub const PPO_PRESETS: [&str; 3] = ["paper", "tuned", "lattice"];

/// Most parallel design environments of one trainer.
pub const MAX_ENVS: usize = 256;

/// Checks a count of parallel design environments (1..=[`MAX_ENVS`]).
pub fn check_envs(envs: usize) -> Result<()> {
    if envs == 0 || envs > MAX_ENVS {
        return Err(Error::invalid(format!(
            "envs must be within 1..{MAX_ENVS}, got {envs}"
        )));
    }
    Ok(())
}

/// PPO settings of a design run (`[ppo]` in the TOML config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoSettings {
    /// Trainer preset: `paper` (Table I) or `tuned`. Default `tuned`.
    pub preset: String,
    /// Parallel environments (each step of each is one tunnel evaluation). Default 8.
    pub envs: usize,
    /// Full trainer configuration; replaces the preset when given (`[ppo.trainer]`).
    pub trainer: Option<TrainerConfig>,
}

impl Default for PpoSettings {
    fn default() -> Self {
        PpoSettings {
            preset: "tuned".to_string(),
            envs: 8,
            trainer: None,
        }
    }
}

impl PpoSettings {
    /// Checks the preset name, the environment count and an explicit trainer configuration.
    pub fn validate(&self) -> Result<()> {
        self.trainer_config(1, 64).map(|_| ())
    }

    /// The trainer configuration for a run of `steps` environment steps with episodes of
    /// `time_horizon` steps.
    pub fn trainer_config(&self, steps: u64, time_horizon: usize) -> Result<TrainerConfig> {
        check_envs(self.envs).map_err(|e| Error::invalid(format!("ppo.{e}")))?;
        let config = match &self.trainer {
            Some(c) => c.clone(),
            None => trainer_preset(&self.preset, steps, time_horizon)?,
        };
        config.validate()?;
        Ok(config)
    }
}

/// A trainer preset for the design task. Both set the trajectory horizon to the episode
/// length and let the linear schedules span the whole run (`max_steps = steps`).
/// - `paper`: the paper's Table I (batch 1024, buffer 10240, lr 3e-4, beta 9e-3, epsilon 0.2,
///   λ 0.95, 5 epochs, 2 × 128 units, γ 0.99, memory 256 with sequences of 64 steps).
/// - `tuned`: greedy credit and many small updates (measured in BENCHMARKS.md): γ = 0 and
///   λ = 0, because an edit persists and its reward `Φ(s_t) − Φ(s_{t−1})` is already its whole
///   marginal effect, so discounted returns only add the noise of later edits; buffer 512,
///   batch 128, 8 epochs, lr 1e-3, constant ε = 0.5 (with 128 action dimensions the joint
///   probability ratio leaves ε = 0.2 on most samples and slows learning), beta 1e-3,
///   2 × 64 tanh units, initial log-std −0.5, rewards × 10, no memory.
/// - `lattice`: `tuned` for budgets of a few hundred evaluations: buffers of about 64 steps
///   (sized to divide the run), batches of half a buffer, so every ~64 evaluations make an
///   update.
pub fn trainer_preset(name: &str, steps: u64, time_horizon: usize) -> Result<TrainerConfig> {
    let paper = TrainerConfig {
        time_horizon,
        max_steps: steps.max(1),
        ..TrainerConfig::preset("paper")?
    };
    let key = name.trim().to_ascii_lowercase();
    if key == "lattice" {
        // Buffers of about 64 steps that divide the run evenly, so that the last update does
        // not overshoot the evaluation budget by most of a buffer.
        let steps = steps.max(1) as usize;
        let buffer = steps.div_ceil(steps.div_ceil(64));
        return Ok(TrainerConfig {
            batch_size: buffer.div_ceil(2),
            buffer_size: buffer,
            ..trainer_preset("tuned", steps as u64, time_horizon)?
        });
    }
    match key.as_str() {
        "paper" => Ok(paper),
        "tuned" => Ok(TrainerConfig {
            batch_size: 128,
            buffer_size: 512,
            learning_rate: 1e-3,
            epsilon: 0.5,
            epsilon_schedule: crate::rl::Schedule::Constant,
            gamma: 0.0,
            gae_lambda: 0.0,
            beta: 1e-3,
            num_epoch: 8,
            hidden_units: 64,
            activation: crate::rl::Activation::Tanh,
            initial_log_std: -0.5,
            reward_scale: 10.0,
            memory_size: 0,
            sequence_length: 0,
            ..paper
        }),
        other => Err(Error::invalid(format!(
            "unknown PPO preset {other:?}; expected one of {}",
            PPO_PRESETS.join(", ")
        ))),
    }
}
