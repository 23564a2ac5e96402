//! PPO trainer: the public API and the update loop. Each update collects a rollout buffer
//! ([`super::rollout`]), computes advantages ([`super::advantage`]), optimises the
//! clipped-surrogate loss over shuffled minibatches ([`super::minibatch`], [`super::loss`])
//! with Adam, and updates the running observation normaliser.

use std::collections::VecDeque;
use std::time::Instant;

use super::adam::{clip_global_norm, Adam};
use super::advantage;
use super::config::TrainerConfig;
use super::env::{ActionSpace, Env};
use super::loss::LossSums;
use super::minibatch::UpdateWorkspace;
use super::mlp::Mlp;
use super::networks::{tensors_of_mut, Networks};
use super::normaliser::Normaliser;
use super::policy::{actor_outputs, Policy};
use super::recurrent::Recurrent;
use super::rollout::{self, RolloutModel, Worker};
use crate::rng::Rng;

/// Completed episodes averaged in [`UpdateStats::mean_episode_return`].
pub const RETURN_WINDOW: usize = 100;

/// Statistics of one PPO update (losses averaged over every minibatch of every epoch).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct UpdateStats {
    /// Updates done so far, this one included.
    pub update: u64,
    /// Environment steps taken so far (all envs).
    pub env_steps: u64,
    /// Mean (unscaled) reward per step in this update's buffer.
    pub mean_reward: f64,
    /// Mean undiscounted return of the last 100 completed episodes (NaN if none yet).
    pub mean_episode_return: f64,
    /// Episodes completed so far.
    pub episodes: u64,
    /// Clipped-surrogate loss.
    pub policy_loss: f64,
    /// Value loss `½ mean(max((V − R)², (V_clip − R)²))`.
    pub value_loss: f64,
    /// Mean policy entropy (nats).
    pub entropy: f64,
    /// Mean of `(r − 1) − ln r` over samples (approximate KL to the rollout policy).
    pub approx_kl: f64,
    /// Fraction of samples whose ratio left `[1 − ε, 1 + ε]`.
    pub clip_fraction: f64,
    /// `1 − Var(R − V) / Var(R)` over the buffer, before the update.
    pub explained_variance: f64,
    /// Learning rate used in this update.
    pub learning_rate: f64,
    /// Environment steps of this update divided by its wall time (rollout + update), 1/s.
    pub steps_per_second: f64,
}

/// PPO trainer over a set of environments of one kind. One trainer is used by one thread at a
/// time; it steps its environments in parallel with rayon (one task per environment).
pub struct Trainer<E: Env> {
    pub(super) config: TrainerConfig,
    pub(super) envs: Vec<E>,
    pub(super) seed: u64,
    pub(super) observation_size: usize,
    pub(super) action_space: ActionSpace,
    pub(super) nets: Networks,
    pub(super) adam: Adam,
    pub(super) normaliser: Normaliser,
    pub(super) workers: Vec<Worker>,
    pub(super) rng: Rng,
    pub(super) env_steps: u64,
    pub(super) updates: u64,
    pub(super) episodes: u64,
    pub(super) recent_returns: VecDeque<f64>,
    pub(super) steps_per_env: usize,
    pub(super) workspace: UpdateWorkspace,
}

/// Widths of the actor's (`output` = its outputs) or critic's (`output` = 1) MLP: hidden
/// layers then the output; with memory, only the encoder `[input, hidden..]` (the output
/// belongs to the head after the LSTM).
pub(super) fn hidden_sizes(config: &TrainerConfig, input: usize, output: usize) -> Vec<usize> {
    let mut s = vec![input];
    s.extend(std::iter::repeat_n(config.hidden_units, config.num_layers));
    if config.memory_size == 0 {
        s.push(output);
    }
    s
}

impl<E: Env> Trainer<E> {
    /// A trainer for `envs` (at least one, all with the same observation size and action
    /// space), initialised from `seed`. Resets every environment.
    pub fn new(config: TrainerConfig, mut envs: Vec<E>, seed: u64) -> crate::Result<Self> {
        config.validate()?;
        let first = envs
            .first()
            .ok_or_else(|| crate::Error::invalid("the trainer needs at least one environment"))?;
        let observation_size = first.observation_size();
        let action_space = first.action_space();
        if observation_size == 0 {
            return Err(crate::Error::invalid("environment has empty observations"));
        }
        match &action_space {
            ActionSpace::Continuous(0) => {
                return Err(crate::Error::invalid("environment has no actions"))
            }
            ActionSpace::Discrete(b) if b.is_empty() || b.contains(&0) => {
                return Err(crate::Error::invalid(format!(
                    "discrete branches {b:?} must be non-empty and non-zero"
                )))
            }
            _ => {}
        }
        for (k, e) in envs.iter().enumerate() {
            if e.observation_size() != observation_size || e.action_space() != action_space {
                return Err(crate::Error::invalid(format!(
                    "environment {k} has a different observation size or action space"
                )));
            }
        }
        let outputs = actor_outputs(&action_space);
        let mut init_rng = Rng::stream(seed, u64::MAX);
        let recurrent = config.memory_size > 0;
        // An encoder's last layer is a hidden layer (gain √2); a plain MLP's is the head.
        let gain = |head: f32| {
            if recurrent {
                std::f32::consts::SQRT_2
            } else {
                head
            }
        };
        let actor = Mlp::orthogonal(
            &hidden_sizes(&config, observation_size, outputs),
            config.activation,
            std::f32::consts::SQRT_2,
            gain(0.01),
            &mut init_rng,
        )?;
        let critic = Mlp::orthogonal(
            &hidden_sizes(&config, observation_size, 1),
            config.activation,
            std::f32::consts::SQRT_2,
            gain(1.0),
            &mut init_rng,
        )?;
        let log_std = match action_space {
            ActionSpace::Continuous(n) => vec![config.initial_log_std as f32; n],
            ActionSpace::Discrete(_) => Vec::new(),
        };
        let (actor_memory, critic_memory) = if recurrent {
            let (m, f) = (config.memory_size, config.hidden_units);
            (
                Some(Recurrent::init(f, m, outputs, 0.01, &mut init_rng)),
                Some(Recurrent::init(f, m, 1, 1.0, &mut init_rng)),
            )
        } else {
            (None, None)
        };
        let nets = Networks {
            actor,
            critic,
            log_std,
            actor_memory,
            critic_memory,
        };
        let adam = Adam::new(&nets.tensor_lengths());
        let n_envs = envs.len();
        let steps_per_env = config.buffer_size.div_ceil(n_envs);
        let workers = (0..n_envs)
            .map(|k| {
                Worker::new(
                    Rng::stream(seed, k as u64),
                    &nets,
                    observation_size,
                    &action_space,
                    steps_per_env,
                )
            })
            .collect::<Vec<_>>();
        let workspace = UpdateWorkspace::new(
            &config,
            &nets,
            observation_size,
            &action_space,
            steps_per_env,
            n_envs,
        );
        let mut trainer = Trainer {
            config,
            envs: Vec::new(),
            seed,
            observation_size,
            action_space,
            nets,
            adam,
            normaliser: Normaliser::new(observation_size),
            workers,
            rng: Rng::stream(seed, u64::MAX - 1),
            env_steps: 0,
            updates: 0,
            episodes: 0,
            recent_returns: VecDeque::with_capacity(RETURN_WINDOW),
            steps_per_env,
            workspace,
        };
        for (env, w) in envs.iter_mut().zip(&mut trainer.workers) {
            w.reset_episode(env)?;
        }
        trainer.envs = envs;
        Ok(trainer)
    }

    /// The configuration.
    pub fn config(&self) -> &TrainerConfig {
        &self.config
    }

    /// The environments.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// The environments, mutably (changing their state between updates is the caller's call).
    pub fn envs_mut(&mut self) -> &mut [E] {
        &mut self.envs
    }

    /// Environment steps taken so far (all envs).
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// PPO updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Steps collected per update (`ceil(buffer_size / envs) × envs`).
    pub fn steps_per_update(&self) -> u64 {
        (self.steps_per_env * self.envs.len()) as u64
    }

    /// Mean return of the last 100 completed episodes (NaN if none).
    pub fn mean_episode_return(&self) -> f64 {
        if self.recent_returns.is_empty() {
            f64::NAN
        } else {
            self.recent_returns.iter().sum::<f64>() / self.recent_returns.len() as f64
        }
    }

    /// Episodes completed so far.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// A snapshot of the current policy, for inference or export.
    pub fn policy(&self) -> Policy {
        let mut normaliser = self.normaliser.clone();
        if !self.config.normalize {
            normaliser = Normaliser::new(self.observation_size);
        }
        Policy {
            observation_size: self.observation_size,
            action_space: self.action_space.clone(),
            normaliser,
            actor: self.nets.actor.clone(),
            memory: self.nets.actor_memory.clone(),
            log_std: self.nets.log_std.clone(),
            config_json: self.config.to_json(),
        }
    }

    /// Train until `env_steps` total environment steps have been taken (the last update may
    /// overshoot by less than one buffer). After each PPO update `progress` is called with its
    /// statistics; returning false stops cleanly (→ `Ok`, state consistent). An environment
    /// error or a non-finite value stops training with the error.
    pub fn train(
        &mut self,
        env_steps: u64,
        progress: &mut dyn FnMut(&UpdateStats) -> bool,
    ) -> crate::Result<()> {
        while self.env_steps < env_steps {
            let stats = self.update_once()?;
            if !progress(&stats) {
                break;
            }
        }
        Ok(())
    }

    /// Collect one buffer and run one PPO update.
    pub fn update_once(&mut self) -> crate::Result<UpdateStats> {
        let start = Instant::now();
        self.collect()?;
        let explained_variance = self.compute_advantages();
        let mut stats = self.optimise()?;
        if self.config.normalize {
            for w in &self.workers {
                self.normaliser
                    .update(&w.segment.obs_raw, self.steps_per_env);
            }
        }
        let steps = self.steps_per_update();
        self.updates += 1;
        stats.update = self.updates;
        stats.env_steps = self.env_steps;
        stats.mean_reward = self
            .workers
            .iter()
            .map(|w| w.segment.reward_sum)
            .sum::<f64>()
            / steps as f64;
        stats.mean_episode_return = self.mean_episode_return();
        stats.episodes = self.episodes;
        stats.explained_variance = explained_variance;
        stats.steps_per_second = steps as f64 / start.elapsed().as_secs_f64().max(1e-9);
        Ok(stats)
    }

    /// Run the PPO optimisation again on the buffer collected by the last update (the
    /// advantages are kept; the weights, Adam and the shuffling RNG move on). For benchmarks
    /// and diagnostics: the timing of one update without the rollout. Errors before any
    /// update has run.
    pub fn optimise_last_buffer(&mut self) -> crate::Result<UpdateStats> {
        if self.updates == 0 {
            return Err(crate::Error::invalid(
                "no buffer has been collected yet (train first)",
            ));
        }
        let start = Instant::now();
        let mut stats = self.optimise()?;
        stats.update = self.updates;
        stats.env_steps = self.env_steps;
        stats.mean_episode_return = self.mean_episode_return();
        stats.episodes = self.episodes;
        stats.steps_per_second =
            self.steps_per_update() as f64 / start.elapsed().as_secs_f64().max(1e-9);
        Ok(stats)
    }

    fn collect(&mut self) -> crate::Result<()> {
        let model = RolloutModel::new(
            &self.nets,
            &self.normaliser,
            &self.config,
            &self.action_space,
        );
        rollout::collect(
            &mut self.envs,
            &mut self.workers,
            &model,
            self.steps_per_env,
        )?;
        for w in &mut self.workers {
            for &ret in &w.segment.completed {
                if self.recent_returns.len() == RETURN_WINDOW {
                    self.recent_returns.pop_front();
                }
                self.recent_returns.push_back(ret);
                self.episodes += 1;
            }
        }
        self.env_steps += self.steps_per_update();
        Ok(())
    }

    /// GAE(γ, λ) per segment; returns the explained variance of the values.
    fn compute_advantages(&mut self) -> f64 {
        let gamma = self.config.gamma as f32;
        let gae_lambda = self.config.gae_lambda as f32;
        let horizon = self.config.time_horizon;
        for w in &mut self.workers {
            advantage::gae(
                &mut w.segment,
                self.steps_per_env,
                gamma,
                gae_lambda,
                horizon,
            );
        }
        advantage::explained_variance(self.workers.iter().map(|w| &w.segment))
    }

    fn optimise(&mut self) -> crate::Result<UpdateStats> {
        let cfg = &self.config;
        let lr = cfg.learning_rate_at(self.env_steps);
        let epsilon = cfg.epsilon_at(self.env_steps) as f32;
        let beta = cfg.beta_at(self.env_steps) as f32;
        let batch = cfg.batch_size;
        let seq = cfg.sequence_length;
        let recurrent = cfg.memory_size > 0;
        // Shuffled units: samples, or whole sequences with memory.
        let (units, per_batch) = if recurrent {
            (
                self.steps_per_env.div_ceil(seq) * self.envs.len(),
                batch / seq,
            )
        } else {
            (self.steps_per_env * self.envs.len(), batch)
        };
        let ws = &mut self.workspace;
        let mut sums = LossSums::default();
        for _ in 0..cfg.num_epoch {
            // A fresh permutation of the identity each epoch: no order carried between
            // updates, so a resumed run shuffles exactly like an uninterrupted one.
            for (k, i) in ws.indices.iter_mut().enumerate() {
                *i = k as u32;
            }
            self.rng.shuffle(&mut ws.indices);
            for mb in 0..units / per_batch {
                let range = mb * per_batch..(mb + 1) * per_batch;
                let (steps, obs, act) = (
                    self.steps_per_env,
                    self.observation_size,
                    self.action_space.len(),
                );
                if recurrent {
                    ws.gather_sequences(range, &self.workers, steps, obs, act);
                } else {
                    ws.gather(range, &self.workers, steps, obs, act);
                }
                let mb_sums =
                    ws.gradients(&self.nets, &self.action_space, cfg, epsilon, beta, batch);
                if !(mb_sums.policy_loss.is_finite() && mb_sums.value_loss.is_finite()) {
                    return Err(crate::Error::Numerical(format!(
                        "training diverged at update {}: loss is not finite",
                        self.updates + 1
                    )));
                }
                sums.add(&mb_sums);
                let mut grads = tensors_of_mut(
                    &mut ws.actor_grad.layers,
                    &mut ws.critic_grad.layers,
                    &mut ws.log_std_grad,
                    ws.actor_memory_grad.as_mut(),
                    ws.critic_memory_grad.as_mut(),
                );
                if let Some(max) = cfg.max_grad_norm {
                    clip_global_norm(&mut grads, max);
                }
                let grads: Vec<&[f32]> = grads.into_iter().map(|g| &*g).collect();
                let mut params = self.nets.tensors_mut();
                self.adam.step(&mut params, &grads, lr as f32);
            }
        }
        if !self.nets.is_finite() {
            return Err(crate::Error::Numerical(format!(
                "training diverged at update {}: parameters are not finite",
                self.updates + 1
            )));
        }
        let n = sums.minibatches.max(1) as f64;
        Ok(UpdateStats {
            update: 0,
            env_steps: 0,
            mean_reward: 0.0,
            mean_episode_return: f64::NAN,
            episodes: 0,
            policy_loss: sums.policy_loss / n,
            value_loss: sums.value_loss / n,
            entropy: sums.entropy / n,
            approx_kl: sums.approx_kl / n,
            clip_fraction: sums.clip_fraction / n,
            explained_variance: f64::NAN,
            learning_rate: lr,
            steps_per_second: 0.0,
        })
    }

    pub(super) fn rebuild_scratch(&mut self) {
        let n_envs = self.envs.len();
        self.steps_per_env = self.config.buffer_size.div_ceil(n_envs);
        for w in &mut self.workers {
            w.resize(
                &self.nets,
                self.observation_size,
                &self.action_space,
                self.steps_per_env,
            );
        }
        self.workspace = UpdateWorkspace::new(
            &self.config,
            &self.nets,
            self.observation_size,
            &self.action_space,
            self.steps_per_env,
            n_envs,
        );
    }
}
