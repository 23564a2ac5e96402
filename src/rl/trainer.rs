//! PPO trainer: parallel rollouts over N environments, GAE, clipped-surrogate updates with
//! Adam, running observation normalisation and per-update statistics.

use std::collections::VecDeque;
use std::time::Instant;

use rayon::prelude::*;

use super::adam::{clip_global_norm, Adam};
use super::config::TrainerConfig;
use super::distribution::{gaussian_entropy, gaussian_log_prob, log_softmax, sample_categorical};
use super::env::{ActionSpace, Env};
use super::mlp::{Mlp, MlpCache, MlpGrad};
use super::normaliser::Normaliser;
use super::policy::{actor_outputs, Policy, ACTION_CLIP};
use super::recurrent::{self, Recurrent, RecurrentCache, RecurrentWeightsT, StepScratch};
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

/// Actor, critic and log-std. With memory, `actor` and `critic` are the observation
/// encoders and `actor_memory` / `critic_memory` their LSTM and head.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Networks {
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Vec<f32>,
    pub actor_memory: Option<Recurrent>,
    pub critic_memory: Option<Recurrent>,
}

/// Every parameter tensor of a network set (or of its gradient), in the fixed order Adam,
/// gradient clipping and checkpoints use: actor layers, critic layers, log-std (continuous
/// only), actor memory, critic memory.
fn tensors_of<'a>(
    actor: &'a [super::mlp::Dense],
    critic: &'a [super::mlp::Dense],
    log_std: &'a [f32],
    actor_memory: Option<&'a Recurrent>,
    critic_memory: Option<&'a Recurrent>,
) -> Vec<&'a [f32]> {
    let mut v: Vec<&[f32]> = Vec::new();
    for l in actor.iter().chain(critic) {
        v.push(&l.weight);
        v.push(&l.bias);
    }
    if !log_std.is_empty() {
        v.push(log_std);
    }
    for m in actor_memory.into_iter().chain(critic_memory) {
        v.extend(m.tensors());
    }
    v
}

/// [`tensors_of`], mutably.
fn tensors_of_mut<'a>(
    actor: &'a mut [super::mlp::Dense],
    critic: &'a mut [super::mlp::Dense],
    log_std: &'a mut [f32],
    actor_memory: Option<&'a mut Recurrent>,
    critic_memory: Option<&'a mut Recurrent>,
) -> Vec<&'a mut [f32]> {
    let mut v: Vec<&mut [f32]> = Vec::new();
    for l in actor.iter_mut().chain(critic.iter_mut()) {
        v.push(&mut l.weight);
        v.push(&mut l.bias);
    }
    if !log_std.is_empty() {
        v.push(log_std);
    }
    for m in actor_memory.into_iter().chain(critic_memory) {
        v.extend(m.tensors_mut());
    }
    v
}

impl Networks {
    pub fn tensors(&self) -> Vec<&[f32]> {
        tensors_of(
            &self.actor.layers,
            &self.critic.layers,
            &self.log_std,
            self.actor_memory.as_ref(),
            self.critic_memory.as_ref(),
        )
    }

    pub fn tensors_mut(&mut self) -> Vec<&mut [f32]> {
        tensors_of_mut(
            &mut self.actor.layers,
            &mut self.critic.layers,
            &mut self.log_std,
            self.actor_memory.as_mut(),
            self.critic_memory.as_mut(),
        )
    }

    pub fn tensor_lengths(&self) -> Vec<usize> {
        self.tensors().iter().map(|t| t.len()).collect()
    }

    pub fn is_finite(&self) -> bool {
        self.tensors()
            .iter()
            .all(|t| t.iter().all(|v| v.is_finite()))
    }

    /// Memory values per agent of the actor and of the critic (0 without memory).
    pub fn memory_sizes(&self) -> (usize, usize) {
        let size = |m: &Option<Recurrent>| m.as_ref().map_or(0, Recurrent::memory_size);
        (size(&self.actor_memory), size(&self.critic_memory))
    }
}

/// One environment's rollout segment (`steps` consecutive steps).
#[derive(Debug, Clone)]
struct Segment {
    obs_raw: Vec<f32>,
    obs: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    /// 0 running, 1 terminated, 2 truncated.
    ends: Vec<u8>,
    next_values: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    /// True where the memory was zeroed before the step (an episode started there).
    resets: Vec<bool>,
    /// Actor and critic memory entering each step, `[step][memory]` (empty without memory).
    actor_memory: Vec<f32>,
    critic_memory: Vec<f32>,
    completed: Vec<f64>,
    reward_sum: f64,
}

impl Segment {
    fn new(steps: usize, obs: usize, act: usize, memory: (usize, usize)) -> Self {
        Segment {
            obs_raw: vec![0.0; steps * obs],
            obs: vec![0.0; steps * obs],
            actions: vec![0.0; steps * act],
            log_probs: vec![0.0; steps],
            values: vec![0.0; steps],
            rewards: vec![0.0; steps],
            ends: vec![0; steps],
            next_values: vec![0.0; steps],
            advantages: vec![0.0; steps],
            returns: vec![0.0; steps],
            resets: vec![false; steps],
            actor_memory: vec![0.0; steps * memory.0],
            critic_memory: vec![0.0; steps * memory.1],
            completed: Vec::new(),
            reward_sum: 0.0,
        }
    }
}

/// Per-environment state that lives across updates (checkpointed) plus scratch buffers.
#[derive(Debug, Clone)]
pub(super) struct Worker {
    pub rng: Rng,
    /// Current raw observation.
    pub obs: Vec<f32>,
    pub episode_return: f64,
    pub episode_length: u64,
    /// Memory of the actor and of the critic (`[h, c]`; empty without memory).
    pub actor_memory: Vec<f32>,
    pub critic_memory: Vec<f32>,
    segment: Segment,
    norm: Vec<f32>,
    out: Vec<f32>,
    scratch_a: Vec<f32>,
    scratch_b: Vec<f32>,
    env_action: Vec<f32>,
    log_probs: Vec<f32>,
    step_scratch: StepScratch,
    peek: PeekScratch,
}

/// Minibatch buffers, per-chunk work areas and the summed gradients.
struct UpdateWorkspace {
    obs: Vec<f32>,
    actions: Vec<f32>,
    old_log_probs: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    old_values: Vec<f32>,
    /// With memory: 1 on real steps, 0 on the padding after a segment's end.
    mask: Vec<f32>,
    /// With memory: memory zeroed before the row (time-major within each chunk).
    resets: Vec<bool>,
    /// With memory: the memory each sequence starts from, `[sequence][memory]`.
    actor_init: Vec<f32>,
    critic_init: Vec<f32>,
    /// Steps per sequence (0 without memory: rows are independent samples).
    sequence_length: usize,
    /// Rows per chunk (the last chunk may be shorter); fixed by the batch size alone, so
    /// gradients are identical whatever the thread count. With memory a chunk holds whole
    /// sequences, time-major: row `t · n + j` is step `t` of the chunk's sequence `j`.
    chunk_rows: usize,
    chunks: Vec<ChunkWork>,
    actor_grad: MlpGrad,
    critic_grad: MlpGrad,
    log_std_grad: Vec<f32>,
    actor_memory_grad: Option<Recurrent>,
    critic_memory_grad: Option<Recurrent>,
    /// A permutation of the samples (without memory) or of the sequences (with memory).
    indices: Vec<u32>,
    /// Weights transposed once per minibatch, shared by the chunks.
    actor_wt: Vec<Vec<f32>>,
    critic_wt: Vec<Vec<f32>>,
}

/// Forward/backward buffers and partial gradients for one chunk of a minibatch.
struct ChunkWork {
    d_actor: Vec<f32>,
    d_critic: Vec<f32>,
    log_softmax: Vec<f32>,
    actor_cache: MlpCache,
    critic_cache: MlpCache,
    actor_grad: MlpGrad,
    critic_grad: MlpGrad,
    log_std_grad: Vec<f32>,
    actor_recurrent: Option<RecurrentCache>,
    critic_recurrent: Option<RecurrentCache>,
    actor_memory_grad: Option<Recurrent>,
    critic_memory_grad: Option<Recurrent>,
}

/// One chunk's slice of the minibatch.
struct ChunkData<'a> {
    obs: &'a [f32],
    actions: &'a [f32],
    old_log_probs: &'a [f32],
    advantages: &'a [f32],
    returns: &'a [f32],
    old_values: &'a [f32],
    /// With memory (else empty): padding mask, resets, initial memories, steps per sequence.
    mask: &'a [f32],
    resets: &'a [bool],
    actor_init: &'a [f32],
    critic_init: &'a [f32],
    sequence_length: usize,
}

/// Loss settings of one update.
struct LossParams<'a> {
    nets: &'a Networks,
    actor_wt: &'a [Vec<f32>],
    critic_wt: &'a [Vec<f32>],
    space: &'a ActionSpace,
    epsilon: f32,
    beta: f32,
    value_coef: f32,
    clip_value_loss: bool,
    /// `1 / batch_size`.
    inv_batch: f32,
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
    steps_per_env: usize,
    workspace: UpdateWorkspace,
}

/// Everything the rollout of one environment reads.
struct RolloutModel<'a> {
    nets: &'a Networks,
    actor_wt: Vec<Vec<f32>>,
    critic_wt: Vec<Vec<f32>>,
    actor_memory_wt: Option<RecurrentWeightsT>,
    critic_memory_wt: Option<RecurrentWeightsT>,
    normaliser: &'a Normaliser,
    normalize: bool,
    action_space: &'a ActionSpace,
    reward_scale: f32,
}

impl RolloutModel<'_> {
    fn normalise(&self, raw: &[f32], out: &mut [f32]) {
        if self.normalize {
            self.normaliser.normalise(raw, out);
        } else {
            out.copy_from_slice(raw);
        }
    }

    fn value(&self, norm_obs: &[f32], a: &mut [f32], b: &mut [f32]) -> f32 {
        let mut v = [0.0f32];
        self.nets
            .critic
            .forward_one_t(&self.critic_wt, norm_obs, &mut v, a, b);
        v[0]
    }

    /// The critic's value of `norm_obs` after `memory` (which is advanced).
    fn value_with_memory(&self, norm_obs: &[f32], memory: &mut [f32], s: &mut StepScratch) -> f32 {
        let mut v = [0.0f32];
        let rec = self.nets.critic_memory.as_ref().expect("recurrent critic");
        let wt = self.critic_memory_wt.as_ref().expect("recurrent critic");
        recurrent::step(&self.nets.critic, rec, wt, norm_obs, memory, &mut v, s);
        v[0]
    }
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
        let model = RolloutModel {
            nets: &self.nets,
            actor_wt: self.nets.actor.transposed_weights(),
            critic_wt: self.nets.critic.transposed_weights(),
            actor_memory_wt: (self.nets.actor_memory.as_ref())
                .map(|m| recurrent::transposed(&self.nets.actor, m)),
            critic_memory_wt: (self.nets.critic_memory.as_ref())
                .map(|m| recurrent::transposed(&self.nets.critic, m)),
            normaliser: &self.normaliser,
            normalize: self.config.normalize,
            action_space: &self.action_space,
            reward_scale: self.config.reward_scale as f32,
        };
        let steps = self.steps_per_env;
        let results: Vec<crate::Result<()>> = self
            .envs
            .par_iter_mut()
            .zip(self.workers.par_iter_mut())
            .enumerate()
            .map(|(k, (env, w))| {
                w.rollout(env, &model, steps).map_err(|e| match e {
                    crate::Error::Numerical(m) => {
                        crate::Error::Numerical(format!("environment {k}: {m}"))
                    }
                    other => other,
                })
            })
            .collect();
        for r in results {
            r?;
        }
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
        let lambda = self.config.lambd as f32;
        let horizon = self.config.time_horizon;
        let steps = self.steps_per_env;
        for w in &mut self.workers {
            let s = &mut w.segment;
            let mut last = 0.0f32;
            for t in (0..steps).rev() {
                let delta = s.rewards[t] + gamma * s.next_values[t] - s.values[t];
                let continues = s.ends[t] == 0 && (t + 1) % horizon != 0 && t + 1 < steps;
                last = delta
                    + if continues {
                        gamma * lambda * last
                    } else {
                        0.0
                    };
                s.advantages[t] = last;
                s.returns[t] = last + s.values[t];
            }
        }
        let (mut n, mut sr, mut sr2, mut se, mut se2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        for w in &self.workers {
            for (&r, &v) in w.segment.returns.iter().zip(&w.segment.values) {
                let (r, e) = (r as f64, (r - v) as f64);
                n += 1.0;
                sr += r;
                sr2 += r * r;
                se += e;
                se2 += e * e;
            }
        }
        let var_r = sr2 / n - (sr / n).powi(2);
        let var_e = se2 / n - (se / n).powi(2);
        if var_r <= 0.0 {
            f64::NAN
        } else {
            1.0 - var_e / var_r
        }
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

#[derive(Default)]
struct LossSums {
    minibatches: u64,
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
    approx_kl: f64,
    clip_fraction: f64,
}

impl LossSums {
    fn add(&mut self, o: &LossSums) {
        self.minibatches += o.minibatches;
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_fraction += o.clip_fraction;
    }
}

impl Worker {
    pub(super) fn new(
        rng: Rng,
        nets: &Networks,
        obs: usize,
        space: &ActionSpace,
        steps: usize,
    ) -> Self {
        let mut w = Worker {
            rng,
            obs: vec![0.0; obs],
            episode_return: 0.0,
            episode_length: 0,
            actor_memory: Vec::new(),
            critic_memory: Vec::new(),
            segment: Segment::new(0, 0, 0, (0, 0)),
            norm: Vec::new(),
            out: Vec::new(),
            scratch_a: Vec::new(),
            scratch_b: Vec::new(),
            env_action: Vec::new(),
            log_probs: Vec::new(),
            step_scratch: StepScratch::default(),
            peek: PeekScratch::default(),
        };
        w.resize(nets, obs, space, steps);
        let (ma, mc) = nets.memory_sizes();
        w.actor_memory = vec![0.0; ma];
        w.critic_memory = vec![0.0; mc];
        w
    }

    fn resize(&mut self, nets: &Networks, obs: usize, space: &ActionSpace, steps: usize) {
        let width = nets.actor.max_width().max(nets.critic.max_width());
        let outputs = actor_outputs(space);
        self.segment = Segment::new(steps, obs, space.len(), nets.memory_sizes());
        self.peek = PeekScratch {
            norm: vec![0.0; obs],
            a: vec![0.0; width],
            b: vec![0.0; width],
            memory: vec![0.0; nets.memory_sizes().1],
            step: StepScratch::default(),
        };
        self.norm = vec![0.0; obs];
        self.out = vec![0.0; outputs];
        self.scratch_a = vec![0.0; width];
        self.scratch_b = vec![0.0; width];
        self.env_action = vec![0.0; space.len()];
        self.log_probs = vec![0.0; outputs];
    }

    /// Start a new episode with a seed from this worker's stream.
    pub(super) fn reset_episode<E: Env>(&mut self, env: &mut E) -> crate::Result<()> {
        let seed = self.rng.next_u64();
        env.reset(seed, &mut self.obs)?;
        check_finite(&self.obs, "reset observation")?;
        self.episode_return = 0.0;
        self.episode_length = 0;
        self.actor_memory.fill(0.0);
        self.critic_memory.fill(0.0);
        Ok(())
    }

    fn rollout<E: Env>(
        &mut self,
        env: &mut E,
        model: &RolloutModel,
        steps: usize,
    ) -> crate::Result<()> {
        let obs_size = self.obs.len();
        let act_len = self.env_action.len();
        self.segment.completed.clear();
        self.segment.reward_sum = 0.0;
        for t in 0..steps {
            let s = &mut self.segment;
            s.obs_raw[t * obs_size..(t + 1) * obs_size].copy_from_slice(&self.obs);
            model.normalise(&self.obs, &mut self.norm);
            s.obs[t * obs_size..(t + 1) * obs_size].copy_from_slice(&self.norm);
            s.resets[t] = self.episode_length == 0;
            if let (Some(rec), Some(wt)) = (&model.nets.actor_memory, &model.actor_memory_wt) {
                let (ma, mc) = (self.actor_memory.len(), self.critic_memory.len());
                s.actor_memory[t * ma..(t + 1) * ma].copy_from_slice(&self.actor_memory);
                s.critic_memory[t * mc..(t + 1) * mc].copy_from_slice(&self.critic_memory);
                recurrent::step(
                    &model.nets.actor,
                    rec,
                    wt,
                    &self.norm,
                    &mut self.actor_memory,
                    &mut self.out,
                    &mut self.step_scratch,
                );
                s.values[t] = model.value_with_memory(
                    &self.norm,
                    &mut self.critic_memory,
                    &mut self.step_scratch,
                );
            } else {
                model.nets.actor.forward_one_t(
                    &model.actor_wt,
                    &self.norm,
                    &mut self.out,
                    &mut self.scratch_a,
                    &mut self.scratch_b,
                );
                s.values[t] = model.value(&self.norm, &mut self.scratch_a, &mut self.scratch_b);
            }
            let action = &mut s.actions[t * act_len..(t + 1) * act_len];
            match model.action_space {
                ActionSpace::Continuous(_) => {
                    for (k, a) in action.iter_mut().enumerate() {
                        let std = model.nets.log_std[k].exp();
                        *a = self.out[k] + std * self.rng.normal() as f32;
                        self.env_action[k] = a.clamp(-ACTION_CLIP, ACTION_CLIP) / ACTION_CLIP;
                    }
                    s.log_probs[t] = gaussian_log_prob(action, &self.out, &model.nets.log_std);
                }
                ActionSpace::Discrete(branches) => {
                    let mut start = 0;
                    let mut lp = 0.0f32;
                    for (k, &n) in branches.iter().enumerate() {
                        let logp = &mut self.log_probs[start..start + n];
                        log_softmax(&self.out[start..start + n], logp);
                        let choice = sample_categorical(logp, self.rng.uniform());
                        lp += logp[choice];
                        action[k] = choice as f32;
                        self.env_action[k] = choice as f32;
                        start += n;
                    }
                    s.log_probs[t] = lp;
                }
            }
            if !s.log_probs[t].is_finite() || !s.values[t].is_finite() {
                return Err(crate::Error::Numerical(
                    "policy or value output is not finite".into(),
                ));
            }
            let tr = env.step(&self.env_action, &mut self.obs)?;
            if !tr.reward.is_finite() {
                return Err(crate::Error::Numerical(format!(
                    "reward {} is not finite",
                    tr.reward
                )));
            }
            check_finite(&self.obs, "observation")?;
            s.rewards[t] = tr.reward * model.reward_scale;
            s.reward_sum += tr.reward as f64;
            self.episode_return += tr.reward as f64;
            self.episode_length += 1;
            if tr.terminated {
                s.ends[t] = 1;
                s.next_values[t] = 0.0;
            } else if tr.truncated {
                s.ends[t] = 2;
                s.next_values[t] =
                    peek_value(model, &self.obs, &self.critic_memory, &mut self.peek);
            } else {
                s.ends[t] = 0;
            }
            if t > 0 && s.ends[t - 1] == 0 {
                s.next_values[t - 1] = s.values[t];
            }
            if tr.terminated || tr.truncated {
                s.completed.push(self.episode_return);
                self.reset_episode(env)?;
            }
        }
        if steps > 0 && self.segment.ends[steps - 1] == 0 {
            self.segment.next_values[steps - 1] =
                peek_value(model, &self.obs, &self.critic_memory, &mut self.peek);
        }
        Ok(())
    }
}

/// Buffers of [`peek_value`].
#[derive(Debug, Clone, Default)]
struct PeekScratch {
    norm: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
    memory: Vec<f32>,
    step: StepScratch,
}

/// The critic's value of `obs` after the critic memory `memory` (left unchanged).
fn peek_value(model: &RolloutModel, obs: &[f32], memory: &[f32], p: &mut PeekScratch) -> f32 {
    model.normalise(obs, &mut p.norm);
    if model.nets.critic_memory.is_some() {
        p.memory.copy_from_slice(memory);
        model.value_with_memory(&p.norm, &mut p.memory, &mut p.step)
    } else {
        model.value(&p.norm, &mut p.a, &mut p.b)
    }
}

fn check_finite(values: &[f32], what: &str) -> crate::Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(crate::Error::Numerical(format!(
            "{what}[{k}] = {} is not finite",
            values[k]
        ))),
        None => Ok(()),
    }
}

impl UpdateWorkspace {
    fn new(
        cfg: &TrainerConfig,
        nets: &Networks,
        obs: usize,
        space: &ActionSpace,
        steps_per_env: usize,
        n_envs: usize,
    ) -> Self {
        let b = cfg.batch_size;
        let seq = if cfg.memory_size > 0 {
            cfg.sequence_length
        } else {
            0
        };
        let (chunk_rows, units) = if let Some(per_batch) = b.checked_div(seq) {
            // Whole sequences per chunk, about half the minibatch each (the recurrent products
            // run one step at a time over the chunk's sequences, so wider is faster).
            let chunk_seqs = per_batch
                .div_ceil(2)
                .max(32usize.div_ceil(seq))
                .min(per_batch);
            (chunk_seqs * seq, steps_per_env.div_ceil(seq) * n_envs)
        } else {
            (b.div_ceil(4).max(32).min(b), steps_per_env * n_envs)
        };
        let n_chunks = b.div_ceil(chunk_rows);
        let outputs = actor_outputs(space);
        let (ma, mc) = nets.memory_sizes();
        let per_batch = b.checked_div(seq).unwrap_or(0);
        let zeros_like = |m: &Option<Recurrent>| m.as_ref().map(Recurrent::zeros_like);
        let chunks = (0..n_chunks)
            .map(|_| ChunkWork {
                actor_recurrent: (nets.actor_memory.as_ref())
                    .map(|_| RecurrentCache::new(&nets.actor, chunk_rows)),
                critic_recurrent: (nets.critic_memory.as_ref())
                    .map(|_| RecurrentCache::new(&nets.critic, chunk_rows)),
                actor_memory_grad: zeros_like(&nets.actor_memory),
                critic_memory_grad: zeros_like(&nets.critic_memory),
                d_actor: vec![0.0; chunk_rows * outputs],
                d_critic: vec![0.0; chunk_rows],
                log_softmax: vec![0.0; outputs],
                actor_cache: nets.actor.cache(chunk_rows),
                critic_cache: nets.critic.cache(chunk_rows),
                actor_grad: nets.actor.zero_grad(),
                critic_grad: nets.critic.zero_grad(),
                log_std_grad: vec![0.0; nets.log_std.len()],
            })
            .collect();
        UpdateWorkspace {
            obs: vec![0.0; b * obs],
            actions: vec![0.0; b * space.len()],
            old_log_probs: vec![0.0; b],
            advantages: vec![0.0; b],
            returns: vec![0.0; b],
            old_values: vec![0.0; b],
            mask: vec![1.0; if seq > 0 { b } else { 0 }],
            resets: vec![false; if seq > 0 { b } else { 0 }],
            actor_init: vec![0.0; per_batch * ma],
            critic_init: vec![0.0; per_batch * mc],
            sequence_length: seq,
            chunk_rows,
            chunks,
            actor_grad: nets.actor.zero_grad(),
            critic_grad: nets.critic.zero_grad(),
            log_std_grad: vec![0.0; nets.log_std.len()],
            actor_memory_grad: zeros_like(&nets.actor_memory),
            critic_memory_grad: zeros_like(&nets.critic_memory),
            indices: (0..units as u32).collect(),
            actor_wt: nets.actor.transposed_weights(),
            critic_wt: nets.critic.transposed_weights(),
        }
    }

    fn gather(
        &mut self,
        range: std::ops::Range<usize>,
        workers: &[Worker],
        steps: usize,
        obs: usize,
        act: usize,
    ) {
        for row in 0..range.len() {
            let i = self.indices[range.start + row];
            let (e, t) = (i as usize / steps, i as usize % steps);
            let s = &workers[e].segment;
            self.obs[row * obs..(row + 1) * obs].copy_from_slice(&s.obs[t * obs..(t + 1) * obs]);
            self.actions[row * act..(row + 1) * act]
                .copy_from_slice(&s.actions[t * act..(t + 1) * act]);
            self.old_log_probs[row] = s.log_probs[t];
            self.advantages[row] = s.advantages[t];
            self.returns[row] = s.returns[t];
            self.old_values[row] = s.values[t];
        }
    }

    /// Gather the sequences `indices[range]` (sequence `q` = steps `k·L..(k+1)·L` of
    /// environment `q / per_env`, `k = q % per_env`), time-major within each chunk, padding
    /// the steps past a segment's end (mask 0), with each sequence's initial memories.
    fn gather_sequences(
        &mut self,
        range: std::ops::Range<usize>,
        workers: &[Worker],
        steps: usize,
        obs: usize,
        act: usize,
    ) {
        let l = self.sequence_length;
        let per_env = steps.div_ceil(l);
        let count = range.len();
        let chunk_seqs = self.chunk_rows / l;
        let (ma, mc) = (
            self.actor_init.len() / count.max(1),
            self.critic_init.len() / count.max(1),
        );
        for q in 0..count {
            let id = self.indices[range.start + q] as usize;
            let (e, k) = (id / per_env, id % per_env);
            let s = &workers[e].segment;
            let (c, j) = (q / chunk_seqs, q % chunk_seqs);
            let n_c = chunk_seqs.min(count - c * chunk_seqs);
            let base = c * chunk_seqs * l;
            let first = k * l;
            self.actor_init[q * ma..(q + 1) * ma]
                .copy_from_slice(&s.actor_memory[first * ma..(first + 1) * ma]);
            self.critic_init[q * mc..(q + 1) * mc]
                .copy_from_slice(&s.critic_memory[first * mc..(first + 1) * mc]);
            for t in 0..l {
                let row = base + t * n_c + j;
                let st = first + t;
                let (o, a) = (
                    &mut self.obs[row * obs..(row + 1) * obs],
                    &mut self.actions[row * act..(row + 1) * act],
                );
                if st < steps {
                    o.copy_from_slice(&s.obs[st * obs..(st + 1) * obs]);
                    a.copy_from_slice(&s.actions[st * act..(st + 1) * act]);
                    self.old_log_probs[row] = s.log_probs[st];
                    self.advantages[row] = s.advantages[st];
                    self.returns[row] = s.returns[st];
                    self.old_values[row] = s.values[st];
                    self.resets[row] = s.resets[st];
                    self.mask[row] = 1.0;
                } else {
                    o.fill(0.0);
                    a.fill(0.0);
                    self.old_log_probs[row] = 0.0;
                    self.advantages[row] = 0.0;
                    self.returns[row] = 0.0;
                    self.old_values[row] = 0.0;
                    self.resets[row] = false;
                    self.mask[row] = 0.0;
                }
            }
        }
    }

    /// Loss gradients of the gathered minibatch into `actor_grad`, `critic_grad` and
    /// `log_std_grad`: chunks run in parallel, their gradients are summed in chunk order.
    fn gradients(
        &mut self,
        nets: &Networks,
        space: &ActionSpace,
        cfg: &TrainerConfig,
        epsilon: f32,
        beta: f32,
        rows: usize,
    ) -> LossSums {
        // Per-minibatch advantage normalisation over the real (unpadded) samples.
        let mask = &self.mask;
        let valid = |k: usize| mask.is_empty() || mask[k] > 0.0;
        let n = (0..rows).filter(|&k| valid(k)).count().max(1) as f64;
        let mean = (0..rows)
            .filter(|&k| valid(k))
            .map(|k| self.advantages[k] as f64)
            .sum::<f64>()
            / n;
        let var = (0..rows)
            .filter(|&k| valid(k))
            .map(|k| (self.advantages[k] as f64 - mean).powi(2))
            .sum::<f64>()
            / (n - 1.0).max(1.0);
        let std = var.sqrt() + 1e-8;
        for k in 0..rows {
            self.advantages[k] = if valid(k) {
                ((self.advantages[k] as f64 - mean) / std) as f32
            } else {
                0.0
            };
        }
        nets.actor.transpose_into(&mut self.actor_wt);
        nets.critic.transpose_into(&mut self.critic_wt);
        let params = LossParams {
            nets,
            actor_wt: &self.actor_wt,
            critic_wt: &self.critic_wt,
            space,
            epsilon,
            beta,
            value_coef: cfg.value_coef as f32,
            clip_value_loss: cfg.clip_value_loss,
            inv_batch: (1.0 / n) as f32,
        };
        let obs_size = nets.actor.input_size();
        let act = space.len();
        let cr = self.chunk_rows;
        let (obs, actions) = (&self.obs, &self.actions);
        let (olp, adv, ret, ov) = (
            &self.old_log_probs,
            &self.advantages,
            &self.returns,
            &self.old_values,
        );
        let (mask, resets, seq) = (&self.mask, &self.resets, self.sequence_length);
        let (ai, ci) = (&self.actor_init, &self.critic_init);
        let seqs = rows.checked_div(seq).unwrap_or(1);
        let (ma, mc) = (ai.len() / seqs, ci.len() / seqs);
        let parts: Vec<LossSums> = self
            .chunks
            .par_iter_mut()
            .enumerate()
            .map(|(c, work)| {
                let (a, b) = (c * cr, ((c + 1) * cr).min(rows));
                let data = ChunkData {
                    obs: &obs[a * obs_size..b * obs_size],
                    actions: &actions[a * act..b * act],
                    old_log_probs: &olp[a..b],
                    advantages: &adv[a..b],
                    returns: &ret[a..b],
                    old_values: &ov[a..b],
                    mask: if seq > 0 { &mask[a..b] } else { &[] },
                    resets: if seq > 0 { &resets[a..b] } else { &[] },
                    // Empty without memory (ma = mc = 0).
                    actor_init: &ai[a / seq.max(1) * ma..b / seq.max(1) * ma],
                    critic_init: &ci[a / seq.max(1) * mc..b / seq.max(1) * mc],
                    sequence_length: seq,
                };
                work.gradients(&params, &data, b - a)
            })
            .collect();
        self.actor_grad.zero();
        self.critic_grad.zero();
        self.log_std_grad.fill(0.0);
        for m in self
            .actor_memory_grad
            .iter_mut()
            .chain(&mut self.critic_memory_grad)
        {
            m.zero();
        }
        let mut sums = LossSums {
            minibatches: 1,
            ..LossSums::default()
        };
        for (work, part) in self.chunks.iter().zip(&parts) {
            add_grad(&mut self.actor_grad, &work.actor_grad);
            add_grad(&mut self.critic_grad, &work.critic_grad);
            if let (Some(t), Some(p)) = (&mut self.actor_memory_grad, &work.actor_memory_grad) {
                t.add(p);
            }
            if let (Some(t), Some(p)) = (&mut self.critic_memory_grad, &work.critic_memory_grad) {
                t.add(p);
            }
            for (t, g) in self.log_std_grad.iter_mut().zip(&work.log_std_grad) {
                *t += g;
            }
            sums.policy_loss += part.policy_loss;
            sums.value_loss += part.value_loss;
            sums.entropy += part.entropy;
            sums.approx_kl += part.approx_kl;
            sums.clip_fraction += part.clip_fraction;
        }
        if let ActionSpace::Continuous(_) = space {
            // Entropy of the Gaussian depends on log-std only: d(−β·H)/d log σ = −β.
            for g in &mut self.log_std_grad {
                *g -= beta;
            }
        }
        sums.policy_loss /= n;
        sums.value_loss /= n;
        sums.entropy /= n;
        sums.approx_kl /= n;
        sums.clip_fraction /= n;
        sums
    }
}

fn add_grad(total: &mut MlpGrad, part: &MlpGrad) {
    for (t, p) in total.layers.iter_mut().zip(&part.layers) {
        for (a, b) in t.weight.iter_mut().zip(&p.weight) {
            *a += b;
        }
        for (a, b) in t.bias.iter_mut().zip(&p.bias) {
            *a += b;
        }
    }
}

impl ChunkWork {
    /// Forward, loss and backward for `rows` rows; returns sums (not means) of the losses.
    fn gradients(&mut self, p: &LossParams, data: &ChunkData, rows: usize) -> LossSums {
        let nets = p.nets;
        let (epsilon, beta) = (p.epsilon, p.beta);
        let seq = data.sequence_length;
        let recurrent = seq > 0;
        let seqs = if recurrent { rows / seq } else { 0 };
        if let (Some(ra), Some(rc), Some(ca), Some(cc)) = (
            &nets.actor_memory,
            &mut self.actor_recurrent,
            &nets.critic_memory,
            &mut self.critic_recurrent,
        ) {
            recurrent::forward_sequences(
                &nets.actor,
                p.actor_wt,
                ra,
                data.obs,
                seq,
                seqs,
                data.actor_init,
                data.resets,
                rc,
            );
            recurrent::forward_sequences(
                &nets.critic,
                p.critic_wt,
                ca,
                data.obs,
                seq,
                seqs,
                data.critic_init,
                data.resets,
                cc,
            );
        } else {
            nets.actor
                .forward_transposed(p.actor_wt, data.obs, rows, &mut self.actor_cache);
            nets.critic
                .forward_transposed(p.critic_wt, data.obs, rows, &mut self.critic_cache);
        }
        let outputs = actor_outputs(p.space);
        let act = p.space.len();
        let inv_rows = p.inv_batch;
        self.log_std_grad.fill(0.0);
        let (mut pl, mut vl, mut ent, mut kl, mut cf) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (out_all, values) = match (&self.actor_recurrent, &self.critic_recurrent) {
            (Some(a), Some(c)) if recurrent => (a.output(), c.output()),
            _ => (self.actor_cache.output(), self.critic_cache.output()),
        };
        let inv_std: Vec<f32> = nets.log_std.iter().map(|ls| (-ls).exp()).collect();
        for i in 0..rows {
            let out = &out_all[i * outputs..(i + 1) * outputs];
            let action = &data.actions[i * act..(i + 1) * act];
            let d = &mut self.d_actor[i * outputs..(i + 1) * outputs];
            if !data.mask.is_empty() && data.mask[i] == 0.0 {
                // Padding after a segment's end: no loss, no gradient.
                d.fill(0.0);
                self.d_critic[i] = 0.0;
                continue;
            }
            let adv = data.advantages[i];
            let (logp, entropy) = match p.space {
                ActionSpace::Continuous(_) => (
                    gaussian_log_prob(action, out, &nets.log_std),
                    gaussian_entropy(&nets.log_std),
                ),
                ActionSpace::Discrete(branches) => {
                    let mut start = 0;
                    let (mut lp, mut h) = (0.0f32, 0.0f32);
                    for (k, &nb) in branches.iter().enumerate() {
                        let lsm = &mut self.log_softmax[start..start + nb];
                        log_softmax(&out[start..start + nb], lsm);
                        lp += lsm[action[k] as usize];
                        h -= lsm.iter().map(|&l| l.exp() * l).sum::<f32>();
                        start += nb;
                    }
                    (lp, h)
                }
            };
            let log_ratio = logp - data.old_log_probs[i];
            let ratio = log_ratio.exp();
            let clipped = ratio.clamp(1.0 - epsilon, 1.0 + epsilon);
            let surrogate = (ratio * adv).min(clipped * adv);
            pl -= surrogate as f64;
            ent += entropy as f64;
            kl += ((ratio - 1.0) - log_ratio) as f64;
            if (ratio - 1.0).abs() > epsilon {
                cf += 1.0;
            }
            // The clipped branch is selected and flat: no gradient through the ratio.
            let flat = (adv > 0.0 && ratio > 1.0 + epsilon) || (adv < 0.0 && ratio < 1.0 - epsilon);
            // dL/d log π for this sample.
            let g = if flat { 0.0 } else { -adv * ratio * inv_rows };
            match p.space {
                ActionSpace::Continuous(_) => {
                    for k in 0..act {
                        let z = (action[k] - out[k]) * inv_std[k];
                        d[k] = g * z * inv_std[k];
                        self.log_std_grad[k] += g * (z * z - 1.0);
                    }
                }
                ActionSpace::Discrete(branches) => {
                    let mut start = 0;
                    let bscale = beta * inv_rows;
                    for (k, &nb) in branches.iter().enumerate() {
                        let lsm = &mut self.log_softmax[start..start + nb];
                        log_softmax(&out[start..start + nb], lsm);
                        let h_b = -lsm.iter().map(|&l| l.exp() * l).sum::<f32>();
                        let chosen = action[k] as usize;
                        for j in 0..nb {
                            let prob = lsm[j].exp();
                            let indicator = if j == chosen { 1.0 } else { 0.0 };
                            // Surrogate term plus the entropy bonus −β·H.
                            d[start + j] = g * (indicator - prob) + bscale * prob * (lsm[j] + h_b);
                        }
                        start += nb;
                    }
                }
            }
            // Value loss ½ max((v − R)², (v_clip − R)²), weighted by value_coef.
            let v = values[i];
            let r = data.returns[i];
            let (loss, dv) = if p.clip_value_loss {
                let vo = data.old_values[i];
                let delta = v - vo;
                let vc = vo + delta.clamp(-epsilon, epsilon);
                let (l1, l2) = ((v - r) * (v - r), (vc - r) * (vc - r));
                if l1 >= l2 {
                    (l1, 2.0 * (v - r))
                } else if delta.abs() < epsilon {
                    (l2, 2.0 * (vc - r))
                } else {
                    (l2, 0.0)
                }
            } else {
                ((v - r) * (v - r), 2.0 * (v - r))
            };
            vl += 0.5 * loss as f64;
            self.d_critic[i] = p.value_coef * 0.5 * dv * inv_rows;
        }
        self.actor_grad.zero();
        self.critic_grad.zero();
        if let (Some(ra), Some(rc), Some(ga), Some(ca), Some(cc), Some(gc)) = (
            &nets.actor_memory,
            &mut self.actor_recurrent,
            &mut self.actor_memory_grad,
            &nets.critic_memory,
            &mut self.critic_recurrent,
            &mut self.critic_memory_grad,
        ) {
            ga.zero();
            gc.zero();
            recurrent::backward_sequences(
                &nets.actor,
                ra,
                data.obs,
                data.resets,
                &self.d_actor[..rows * outputs],
                rc,
                &mut self.actor_grad,
                ga,
            );
            recurrent::backward_sequences(
                &nets.critic,
                ca,
                data.obs,
                data.resets,
                &self.d_critic[..rows],
                cc,
                &mut self.critic_grad,
                gc,
            );
        } else {
            nets.actor.backward(
                data.obs,
                &self.d_actor,
                &mut self.actor_cache,
                &mut self.actor_grad,
            );
            nets.critic.backward(
                data.obs,
                &self.d_critic,
                &mut self.critic_cache,
                &mut self.critic_grad,
            );
        }
        LossSums {
            minibatches: 1,
            policy_loss: pl,
            value_loss: vl,
            entropy: ent,
            approx_kl: kl,
            clip_fraction: cf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::{CartPole, Pendulum};

    /// Total loss `policy + value_coef · value − beta · entropy` of the gathered minibatch and
    /// the analytic gradients (actor, critic, log-std) flattened in tensor order.
    fn loss_and_grad<E: Env>(t: &mut Trainer<E>, rows: usize) -> (f64, Vec<f32>) {
        let (steps, obs, act) = (t.steps_per_env, t.observation_size, t.action_space.len());
        let cfg = t.config.clone();
        let ws = &mut t.workspace;
        if cfg.memory_size > 0 {
            let seqs = rows / cfg.sequence_length;
            ws.gather_sequences(0..seqs, &t.workers, steps, obs, act);
        } else {
            ws.gather(0..rows, &t.workers, steps, obs, act);
        }
        let sums = ws.gradients(
            &t.nets,
            &t.action_space,
            &cfg,
            cfg.epsilon as f32,
            cfg.beta as f32,
            rows,
        );
        let loss = sums.policy_loss + cfg.value_coef * sums.value_loss - cfg.beta * sums.entropy;
        let g = tensors_of(
            &ws.actor_grad.layers,
            &ws.critic_grad.layers,
            &ws.log_std_grad,
            ws.actor_memory_grad.as_ref(),
            ws.critic_memory_grad.as_ref(),
        )
        .concat();
        (loss, g)
    }

    fn param(t: &mut Trainer<impl Env>, k: usize) -> &mut f32 {
        let mut all: Vec<&mut f32> = t.nets.tensors_mut().into_iter().flatten().collect();
        all.swap_remove(k)
    }

    fn check<E: Env>(mut t: Trainer<E>) {
        t.update_once().unwrap();
        // Sharpen the policy so the entropy term has a gradient (it vanishes at uniform).
        let head = match &mut t.nets.actor_memory {
            Some(m) => &mut m.head,
            None => t.nets.actor.layers.last_mut().unwrap(),
        };
        for w in head.weight.iter_mut().chain(head.bias.iter_mut()) {
            *w = *w * 30.0 + 0.3;
        }
        let rows = t.config.batch_size;
        let (_, grad) = loss_and_grad(&mut t, rows);
        let n = grad.len();
        let mut checked = 0;
        for k in (0..n).step_by(n / 23).chain([n - 1]) {
            let h = 2e-3f32;
            let orig = *param(&mut t, k);
            *param(&mut t, k) = orig + h;
            let (lp, _) = loss_and_grad(&mut t, rows);
            *param(&mut t, k) = orig - h;
            let (lm, _) = loss_and_grad(&mut t, rows);
            *param(&mut t, k) = orig;
            let fd = (lp - lm) / (2.0 * h as f64);
            let an = grad[k] as f64;
            assert!(
                (fd - an).abs() <= 1e-4 + 0.03 * an.abs().max(fd.abs()),
                "parameter {k}: finite difference {fd}, analytic {an}"
            );
            checked += 1;
        }
        assert!(checked > 20);
    }

    fn test_config() -> TrainerConfig {
        TrainerConfig {
            batch_size: 64,
            buffer_size: 128,
            num_epoch: 1,
            hidden_units: 8,
            epsilon: 0.9,
            epsilon_schedule: crate::rl::Schedule::Constant,
            beta: 0.5,
            clip_value_loss: false,
            time_horizon: 16,
            ..TrainerConfig::default()
        }
    }

    #[test]
    fn loss_gradient_matches_finite_differences_discrete() {
        let envs = (0..2).map(|_| CartPole::new()).collect();
        check(Trainer::new(test_config(), envs, 4).unwrap());
    }

    #[test]
    fn loss_gradient_matches_finite_differences_continuous() {
        let mut c = test_config();
        c.activation = crate::rl::Activation::Tanh;
        let envs = (0..2).map(|_| Pendulum::new()).collect();
        check(Trainer::new(c, envs, 4).unwrap());
    }

    fn recurrent_config() -> TrainerConfig {
        TrainerConfig {
            memory_size: 6,
            sequence_length: 8,
            // 2 envs × 100 steps: the last sequence of each segment is half padding.
            buffer_size: 200,
            batch_size: 64,
            time_horizon: 30,
            ..test_config()
        }
    }

    #[test]
    fn recurrent_loss_gradient_matches_finite_differences_discrete() {
        let envs = (0..2).map(|_| crate::rl::CartPoleNoVel::new()).collect();
        check(Trainer::new(recurrent_config(), envs, 4).unwrap());
    }

    #[test]
    fn recurrent_loss_gradient_matches_finite_differences_continuous() {
        let mut c = recurrent_config();
        c.activation = crate::rl::Activation::Tanh;
        let envs = (0..2).map(|_| Pendulum::new()).collect();
        check(Trainer::new(c, envs, 4).unwrap());
    }
}
