//! PPO hyperparameters: [`TrainerConfig`] (defaults = the paper's Table I) and named presets.

/// How a hyperparameter changes over training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    /// Stays at its initial value.
    Constant,
    /// Decays linearly from its initial value to a floor at `max_steps` (ML-Agents).
    Linear,
}

/// ML-Agents' floor for a linearly decayed learning rate.
pub const LEARNING_RATE_FLOOR: f64 = 1e-10;
/// ML-Agents' floor for a linearly decayed epsilon.
pub const EPSILON_FLOOR: f64 = 0.1;
/// ML-Agents' floor for a linearly decayed beta.
pub const BETA_FLOOR: f64 = 1e-5;

impl Schedule {
    /// Value after `progress ∈ [0, 1]` of `max_steps`: `floor + (initial − floor)(1 − progress)`
    /// for linear (never below the floor nor above the initial value).
    pub fn value(self, initial: f64, floor: f64, progress: f64) -> f64 {
        match self {
            Schedule::Constant => initial,
            Schedule::Linear => {
                if initial <= floor {
                    return initial;
                }
                let remaining = (1.0 - progress).clamp(0.0, 1.0);
                floor + (initial - floor) * remaining
            }
        }
    }
}

/// PPO training configuration. `Default` is the paper's Table I without its memory (ML-Agents'
/// trainer names; the `paper` preset adds the memory);
/// anything else is an explicit [`TrainerConfig::preset`]. Reads from TOML or JSON with
/// missing fields taken from the default.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainerConfig {
    /// Samples per gradient step (minibatch).
    pub batch_size: usize,
    /// Samples collected (over all envs) before each update.
    pub buffer_size: usize,
    /// Adam learning rate at the start.
    pub learning_rate: f64,
    /// Learning-rate schedule (floor 1e-10).
    pub learning_rate_schedule: Schedule,
    /// Entropy bonus coefficient.
    pub beta: f64,
    /// Beta schedule (floor 1e-5).
    pub beta_schedule: Schedule,
    /// PPO clip range for the ratio and the value change.
    pub epsilon: f64,
    /// Epsilon schedule (floor 0.1).
    pub epsilon_schedule: Schedule,
    /// λ of generalised advantage estimation (0 = one-step TD, 1 = Monte Carlo). Files
    /// and checkpoints that call it `lambd` still load ([`upgrade_deprecated_keys`]).
    #[serde(alias = "lambd")]
    pub gae_lambda: f64,
    /// Discount γ.
    pub gamma: f64,
    /// Passes over the buffer per update.
    pub num_epoch: usize,
    /// Hidden layers of the actor and of the critic.
    pub num_layers: usize,
    /// Units per hidden layer.
    pub hidden_units: usize,
    /// Hidden activation.
    pub activation: super::Activation,
    /// Steps after which a trajectory is cut and bootstrapped from the critic.
    pub time_horizon: usize,
    /// Environment steps over which linear schedules decay.
    pub max_steps: u64,
    /// Running observation normalisation.
    pub normalize: bool,
    /// Weight of the value loss in the total loss.
    pub value_coef: f64,
    /// Clip the value change to ±epsilon (PPO's clipped value loss).
    pub clip_value_loss: bool,
    /// Global gradient-norm clipping threshold (`None`: no clipping).
    pub max_grad_norm: Option<f64>,
    /// Initial log standard deviation of continuous actions.
    pub initial_log_std: f64,
    /// Rewards are multiplied by this before learning (returns are reported unscaled).
    pub reward_scale: f64,
    /// Memory values per agent of the LSTM between the encoder and the heads (`[h, c]`, so
    /// twice its hidden units); 0 = no memory (feed-forward networks).
    pub memory_size: usize,
    /// Steps per sequence of truncated backpropagation through time (with memory only);
    /// `batch_size` must be a multiple of it.
    pub sequence_length: usize,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        TrainerConfig {
            batch_size: 1024,
            buffer_size: 10240,
            learning_rate: 3e-4,
            learning_rate_schedule: Schedule::Linear,
            beta: 9e-3,
            beta_schedule: Schedule::Constant,
            epsilon: 0.2,
            epsilon_schedule: Schedule::Linear,
            gae_lambda: 0.95,
            gamma: 0.99,
            num_epoch: 5,
            num_layers: 2,
            hidden_units: 128,
            activation: super::Activation::Swish,
            time_horizon: 64,
            max_steps: 5000,
            normalize: true,
            value_coef: 0.5,
            clip_value_loss: true,
            max_grad_norm: None,
            initial_log_std: 0.0,
            reward_scale: 1.0,
            memory_size: 0,
            sequence_length: 0,
        }
    }
}

/// What GAE λ was called before it was `gae_lambda`.
const DEPRECATED_GAE_LAMBDA: &str = "lambd";

/// Renames the deprecated keys of a trainer table read from a file (`lambd`, now
/// `gae_lambda`), with a warning on standard error naming the new key; `table_name` says
/// where the table sits in `source` (`[ppo.trainer]`, or empty for the top level). Both the
/// old and the new key at once is an error.
pub fn upgrade_deprecated_keys(
    table: &mut toml::Table,
    source: &std::path::Path,
    table_name: &str,
) -> crate::Result<()> {
    let Some(value) = table.remove(DEPRECATED_GAE_LAMBDA) else {
        return Ok(());
    };
    let at = if table_name.is_empty() {
        String::new()
    } else {
        format!(" in {table_name}")
    };
    if table.contains_key("gae_lambda") {
        return Err(crate::Error::invalid(format!(
            "{}: both gae_lambda and its deprecated name lambd are set{at}; keep gae_lambda",
            source.display()
        ))
        .with_field("gae_lambda"));
    }
    eprintln!(
        "aero: warning: {}: lambd{at} is deprecated: rename it gae_lambda",
        source.display()
    );
    table.insert("gae_lambda".to_string(), value);
    Ok(())
}

/// Names accepted by [`TrainerConfig::preset`].
pub const PRESETS: &[&str] = &["paper", "cartpole", "cartpole-lstm", "pendulum"];

impl TrainerConfig {
    /// A named preset:
    /// - `paper`: Table I of the paper: `Default` with its memory (`use_recurrent`, memory
    ///   256 = an LSTM of 128 units, sequences of 64 steps).
    /// - `cartpole`: CartPole-v1 (after rl-baselines3-zoo's tuned PPO, with GAE's usual λ) —
    ///   buffer 256 (8 envs × 32 steps), minibatch 256, 20 epochs, 2 × 64 tanh, lr 1e-3
    ///   linear, ε 0.2 linear, γ 0.98, λ 0.95, no entropy bonus, no value clipping, no
    ///   observation normalisation, gradient-norm clip 0.5, rewards × 0.1. Unscaled, the
    ///   critic's targets reach 1/(1 − γ) = 50 and its gradients share the one clipped norm
    ///   with the actor's; seed 1 then stalls near 270. The zoo's λ 0.8 with 2 × 32 units
    ///   reached 475 on 16 of seeds 1–20 and 13 of seeds 21–40; this, on 20 and 19
    ///   (BENCHMARKS.md).
    /// - `cartpole-lstm`: CartPole without velocities (`cartpole-novel`) — `cartpole` with
    ///   memory and λ 0.8: a 1 × 64 tanh encoder, an LSTM of 64 units (memory 128), sequences of 32
    ///   steps, observation normalisation, lr 3e-4 linear (1e-3 swings late in training),
    ///   γ 0.99 with rewards × 0.05. Without velocities the cart drifts, and a drift ends the
    ///   episode at the track's edge a few seconds later: γ 0.98 (a horizon of 50 steps, 1 s)
    ///   hardly sees it; × 0.05 keeps the critic's targets at most 5, as in `cartpole`.
    /// - `pendulum`: Pendulum-v1 — buffer 2048 (8 envs × 256 steps), minibatch 256,
    ///   10 epochs, 2 × 64 tanh, lr 1e-3 linear, ε 0.2 constant, γ 0.9, λ 0.95, no entropy
    ///   bonus, no value clipping, observation normalisation, rewards × 0.1, gradient-norm
    ///   clip 0.5.
    pub fn preset(name: &str) -> crate::Result<Self> {
        let base = TrainerConfig::default();
        match name {
            "paper" => Ok(TrainerConfig {
                memory_size: 256,
                sequence_length: 64,
                ..base
            }),
            "cartpole" => Ok(TrainerConfig {
                batch_size: 256,
                buffer_size: 256,
                learning_rate: 1e-3,
                learning_rate_schedule: Schedule::Linear,
                beta: 0.0,
                beta_schedule: Schedule::Constant,
                epsilon: 0.2,
                epsilon_schedule: Schedule::Linear,
                gae_lambda: 0.95,
                gamma: 0.98,
                num_epoch: 20,
                num_layers: 2,
                hidden_units: 64,
                activation: super::Activation::Tanh,
                time_horizon: 32,
                max_steps: 100_000,
                normalize: false,
                clip_value_loss: false,
                max_grad_norm: Some(0.5),
                reward_scale: 0.1,
                ..base
            }),
            "cartpole-lstm" => Ok(TrainerConfig {
                num_layers: 1,
                hidden_units: 64,
                gae_lambda: 0.8,
                normalize: true,
                memory_size: 128,
                sequence_length: 32,
                learning_rate: 3e-4,
                gamma: 0.99,
                reward_scale: 0.05,
                ..Self::preset("cartpole")?
            }),
            "pendulum" => Ok(TrainerConfig {
                batch_size: 256,
                buffer_size: 2048,
                learning_rate: 1e-3,
                learning_rate_schedule: Schedule::Linear,
                beta: 0.0,
                beta_schedule: Schedule::Constant,
                epsilon: 0.2,
                epsilon_schedule: Schedule::Constant,
                gae_lambda: 0.95,
                gamma: 0.9,
                num_epoch: 10,
                num_layers: 2,
                hidden_units: 64,
                activation: super::Activation::Tanh,
                time_horizon: 256,
                max_steps: 500_000,
                normalize: true,
                clip_value_loss: false,
                max_grad_norm: Some(0.5),
                reward_scale: 0.1,
                ..base
            }),
            other => Err(crate::Error::invalid(format!(
                "unknown preset {other:?} (known: {})",
                PRESETS.join(", ")
            ))),
        }
    }

    /// Check every value; errors name the field.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |field: &'static str, why: &str| {
            Err(crate::Error::invalid(format!("{field}: {why}")).with_field(field))
        };
        if self.batch_size == 0 {
            return bad("batch_size", "must be positive");
        }
        if self.buffer_size < self.batch_size {
            return bad("buffer_size", "must be at least batch_size");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad("learning_rate", "must be positive");
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return bad("beta", "must be ≥ 0");
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon < 1.0) {
            return bad("epsilon", "must be in (0, 1)");
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad("gae_lambda", "must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", "must be in [0, 1]");
        }
        if self.num_epoch == 0 {
            return bad("num_epoch", "must be positive");
        }
        if self.hidden_units == 0 || self.hidden_units > 1 << 16 {
            return bad("hidden_units", "must be in 1..=65536");
        }
        if self.num_layers > 64 {
            return bad("num_layers", "at most 64");
        }
        if self.time_horizon == 0 {
            return bad("time_horizon", "must be positive");
        }
        if self.max_steps == 0 {
            return bad("max_steps", "must be positive");
        }
        if !(self.value_coef.is_finite() && self.value_coef >= 0.0) {
            return bad("value_coef", "must be ≥ 0");
        }
        if let Some(n) = self.max_grad_norm {
            if !(n.is_finite() && n > 0.0) {
                return bad("max_grad_norm", "must be positive");
            }
        }
        if !self.initial_log_std.is_finite() || self.initial_log_std.abs() > 20.0 {
            return bad("initial_log_std", "must be finite and within ±20");
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return bad("reward_scale", "must be positive");
        }
        if self.memory_size > 0 {
            if !self.memory_size.is_multiple_of(2) || self.memory_size > 1 << 16 {
                return bad("memory_size", "must be even ([h, c]) and at most 65536");
            }
            if self.sequence_length == 0 {
                return bad("sequence_length", "must be positive when memory_size > 0");
            }
            if !self.batch_size.is_multiple_of(self.sequence_length) {
                return bad(
                    "batch_size",
                    "must be a multiple of sequence_length when memory_size > 0",
                );
            }
            if self.num_layers == 0 {
                return bad("num_layers", "must be at least 1 with memory (the encoder)");
            }
        }
        Ok(())
    }

    /// Learning rate after `env_steps` steps.
    pub fn learning_rate_at(&self, env_steps: u64) -> f64 {
        self.learning_rate_schedule.value(
            self.learning_rate,
            LEARNING_RATE_FLOOR,
            self.progress(env_steps),
        )
    }

    /// Epsilon after `env_steps` steps.
    pub fn epsilon_at(&self, env_steps: u64) -> f64 {
        self.epsilon_schedule
            .value(self.epsilon, EPSILON_FLOOR, self.progress(env_steps))
    }

    /// Beta after `env_steps` steps.
    pub fn beta_at(&self, env_steps: u64) -> f64 {
        self.beta_schedule
            .value(self.beta, BETA_FLOOR, self.progress(env_steps))
    }

    fn progress(&self, env_steps: u64) -> f64 {
        env_steps as f64 / self.max_steps as f64
    }

    /// The configuration as JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("config serialises")
    }

    /// Reads a trainer configuration from the TOML text of file `source` (missing fields take
    /// the defaults; the deprecated `lambd` is read as `gae_lambda`).
    pub fn from_toml_file_text(text: &str, source: &std::path::Path) -> crate::Result<Self> {
        let format = |e: &dyn std::fmt::Display| crate::Error::format(source, e.to_string());
        let mut table: toml::Table = text.parse().map_err(|e| format(&e))?;
        upgrade_deprecated_keys(&mut table, source, "")?;
        table.try_into().map_err(|e| format(&e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_table_one() {
        let c = TrainerConfig::default();
        assert_eq!((c.batch_size, c.buffer_size, c.num_epoch), (1024, 10240, 5));
        assert_eq!((c.learning_rate, c.beta, c.epsilon), (3e-4, 9e-3, 0.2));
        assert_eq!(
            (c.gae_lambda, c.gamma, c.time_horizon, c.max_steps),
            (0.95, 0.99, 64, 5000)
        );
        assert_eq!((c.num_layers, c.hidden_units), (2, 128));
        assert_eq!(c.learning_rate_schedule, Schedule::Linear);
        assert_eq!(c.beta_schedule, Schedule::Constant);
        assert_eq!(c.epsilon_schedule, Schedule::Linear);
        assert_eq!((c.memory_size, c.sequence_length), (0, 0));
        let paper = TrainerConfig::preset("paper").unwrap();
        assert_eq!((paper.memory_size, paper.sequence_length), (256, 64));
        assert_eq!(
            TrainerConfig {
                memory_size: 0,
                sequence_length: 0,
                ..paper
            },
            c
        );
        for p in PRESETS {
            TrainerConfig::preset(p).unwrap().validate().unwrap();
        }
        assert!(TrainerConfig::preset("nope").is_err());
    }

    #[test]
    fn schedules_hit_floors() {
        let c = TrainerConfig::default();
        assert_eq!(c.learning_rate_at(0), 3e-4);
        assert!((c.learning_rate_at(2500) - (1e-10 + (3e-4 - 1e-10) * 0.5)).abs() < 1e-15);
        assert_eq!(c.learning_rate_at(10_000), 1e-10);
        assert_eq!(c.epsilon_at(5000), 0.1);
        assert_eq!(c.beta_at(5000), 9e-3);
    }

    #[test]
    fn toml_round_trip_and_unknown_fields() {
        let c = TrainerConfig::preset("pendulum").unwrap();
        let text = toml::to_string(&c).unwrap();
        assert_eq!(toml::from_str::<TrainerConfig>(&text).unwrap(), c);
        let partial: TrainerConfig = toml::from_str("batch_size = 64\nbuffer_size = 128").unwrap();
        assert_eq!(partial.batch_size, 64);
        assert_eq!(partial.gamma, 0.99);
        assert!(toml::from_str::<TrainerConfig>("batchsize = 3").is_err());
    }

    #[test]
    fn the_old_name_of_gae_lambda_still_loads_but_not_beside_the_new_one() {
        let file = std::path::Path::new("old.toml");
        let old = TrainerConfig::from_toml_file_text("lambd = 0.5", file).unwrap();
        assert_eq!(old.gae_lambda, 0.5);
        let new = TrainerConfig::from_toml_file_text("gae_lambda = 0.5", file).unwrap();
        assert_eq!(new, old);
        let both = TrainerConfig::from_toml_file_text("lambd = 0.5\ngae_lambda = 0.6", file);
        assert!(both
            .unwrap_err()
            .to_string()
            .contains("both gae_lambda and"));
        // Checkpoints written before the rename hold the old name in their JSON.
        let json = TrainerConfig::default()
            .to_json()
            .replace("gae_lambda", "lambd");
        let read: TrainerConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(read, TrainerConfig::default());
    }
}
