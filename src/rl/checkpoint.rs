//! Trainer checkpoints: networks, Adam moments, normaliser, RNG states, counters and
//! environment states in one safetensors file, written atomically.

use std::path::Path;

use super::adam::Adam;
use super::env::{ActionSpace, Env};
use super::networks::Networks;
use super::normaliser::Normaliser;
use super::policy::{actor_outputs, read_mlp, read_recurrent, write_mlp, write_recurrent};
use super::rollout::Worker;
use super::tensor_file::{TensorReader, TensorWriter};
use super::trainer::{hidden_sizes, Trainer, RETURN_WINDOW};
use super::TrainerConfig;
use crate::rng::Rng;

/// Value of the `format` metadata entry of a checkpoint file.
pub const CHECKPOINT_FORMAT: &str = "aero.checkpoint";
const CHECKPOINT_VERSION: u32 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
struct WorkerMeta {
    rng: [u64; 4],
    /// `f64::to_bits` of the running episode return (exact).
    episode_return_bits: u64,
    episode_length: u64,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Counters {
    seed: u64,
    env_steps: u64,
    updates: u64,
    episodes: u64,
    adam_step: u64,
    rng: [u64; 4],
    normaliser_count_bits: u64,
    recent_returns_bits: Vec<u64>,
}

fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("checkpoint metadata serialises")
}

impl<E: Env> Trainer<E> {
    /// Write everything needed to resume exactly: weights, Adam moments, normaliser, RNG
    /// states, step counters and (when the environments support [`Env::save_state`]) their
    /// states. Written to a temporary file and renamed, so a crash never leaves half a file.
    pub fn save_checkpoint(&self, path: &Path) -> crate::Result<()> {
        crate::safe_file::write(path, &self.checkpoint_bytes()?)
    }

    /// The checkpoint file [`Self::save_checkpoint`] writes, as bytes.
    pub fn checkpoint_bytes(&self) -> crate::Result<Vec<u8>> {
        let mut w = TensorWriter::new();
        w.meta("format", CHECKPOINT_FORMAT);
        w.meta("format_version", CHECKPOINT_VERSION.to_string());
        w.meta("config", self.config.to_json());
        w.meta("observation_size", self.observation_size.to_string());
        w.meta("action_space", json(&self.action_space));
        w.meta("envs", self.envs.len().to_string());
        w.meta(
            "counters",
            json(&Counters {
                seed: self.seed,
                env_steps: self.env_steps,
                updates: self.updates,
                episodes: self.episodes,
                adam_step: self.adam.step,
                rng: self.rng.state(),
                normaliser_count_bits: self.normaliser.count.to_bits(),
                recent_returns_bits: self.recent_returns.iter().map(|r| r.to_bits()).collect(),
            }),
        );
        let workers: Vec<WorkerMeta> = self
            .workers
            .iter()
            .map(|k| WorkerMeta {
                rng: k.rng.state(),
                episode_return_bits: k.episode_return.to_bits(),
                episode_length: k.episode_length,
            })
            .collect();
        w.meta("workers", json(&workers));
        write_mlp(&mut w, "actor", &self.nets.actor);
        write_mlp(&mut w, "critic", &self.nets.critic);
        if let (Some(a), Some(c)) = (&self.nets.actor_memory, &self.nets.critic_memory) {
            write_recurrent(&mut w, "actor_memory", a);
            write_recurrent(&mut w, "critic_memory", c);
        }
        if !self.nets.log_std.is_empty() {
            w.f32("log_std", &[self.nets.log_std.len()], &self.nets.log_std);
        }
        let n = self.observation_size;
        w.f32("normaliser.mean", &[n], &self.normaliser.mean);
        w.f32("normaliser.var", &[n], &self.normaliser.var);
        for (k, (m, v)) in self.adam.m.iter().zip(&self.adam.v).enumerate() {
            w.f32(format!("adam.m.{k}"), &[m.len()], m);
            w.f32(format!("adam.v.{k}"), &[v.len()], v);
        }
        for (k, (worker, env)) in self.workers.iter().zip(&self.envs).enumerate() {
            w.f32(format!("env.{k}.observation"), &[n], &worker.obs);
            if !worker.actor_memory.is_empty() {
                let (ma, mc) = (worker.actor_memory.len(), worker.critic_memory.len());
                w.f32(format!("env.{k}.actor_memory"), &[ma], &worker.actor_memory);
                w.f32(
                    format!("env.{k}.critic_memory"),
                    &[mc],
                    &worker.critic_memory,
                );
            }
            if let Some(state) = env.save_state() {
                w.bytes(format!("env.{k}.state"), &state);
            }
        }
        w.to_bytes()
    }

    /// Restore a checkpoint written by [`Trainer::save_checkpoint`] for the same kind and
    /// number of environments. The checkpoint's configuration replaces this trainer's.
    /// Environments whose state was saved are restored (the run then continues exactly as if
    /// it had not stopped); the others start fresh episodes. On error the trainer is
    /// unchanged, except when an environment rejects its saved state.
    pub fn load_checkpoint(&mut self, path: &Path) -> crate::Result<()> {
        let bytes = crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "checkpoint")?;
        self.load_checkpoint_bytes(path, bytes)
    }

    /// [`Self::load_checkpoint`] from the bytes of a checkpoint file read from `path` (named
    /// in errors).
    pub fn load_checkpoint_bytes(&mut self, path: &Path, bytes: Vec<u8>) -> crate::Result<()> {
        let r = TensorReader::from_bytes(path, bytes)?;
        let fmt = |m: String| crate::Error::format(path, m);
        let format = r.meta("format")?;
        if format != CHECKPOINT_FORMAT {
            return Err(fmt(format!(
                "format is {format:?}, expected {CHECKPOINT_FORMAT:?}"
            )));
        }
        let version: u32 = r.meta_parse("format_version")?;
        if version != CHECKPOINT_VERSION {
            return Err(fmt(format!(
                "checkpoint version {version} is not supported"
            )));
        }
        let config: TrainerConfig = r.meta_json("config")?;
        config
            .validate()
            .map_err(|e| fmt(format!("configuration: {e}")))?;
        let observation_size: usize = r.meta_parse("observation_size")?;
        let action_space: ActionSpace = r.meta_json("action_space")?;
        if observation_size != self.observation_size || action_space != self.action_space {
            return Err(crate::Error::invalid(format!(
                "{}: checkpoint is for {observation_size} observations and {action_space:?}, \
                 the trainer has {} and {:?}",
                path.display(),
                self.observation_size,
                self.action_space
            )));
        }
        let n_envs: usize = r.meta_parse("envs")?;
        if n_envs != self.envs.len() {
            return Err(crate::Error::invalid(format!(
                "{}: checkpoint has {n_envs} environments, the trainer has {}",
                path.display(),
                self.envs.len()
            )));
        }
        let counters: Counters = r.meta_json("counters")?;
        let worker_meta: Vec<WorkerMeta> = r.meta_json("workers")?;
        if worker_meta.len() != n_envs || counters.recent_returns_bits.len() > RETURN_WINDOW {
            return Err(fmt("worker or episode records do not match".into()));
        }
        let outputs = actor_outputs(&action_space);
        let actor = read_mlp(
            &r,
            "actor",
            &hidden_sizes(&config, observation_size, outputs),
            config.activation,
        )?;
        let critic = read_mlp(
            &r,
            "critic",
            &hidden_sizes(&config, observation_size, 1),
            config.activation,
        )?;
        let log_std = match action_space {
            ActionSpace::Continuous(n) => r.f32("log_std", &[n])?,
            ActionSpace::Discrete(_) => Vec::new(),
        };
        let (actor_memory, critic_memory) = if config.memory_size > 0 {
            let (f, m) = (config.hidden_units, config.memory_size);
            (
                Some(read_recurrent(&r, "actor_memory", f, m, outputs)?),
                Some(read_recurrent(&r, "critic_memory", f, m, 1)?),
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
        if !nets.is_finite() {
            return Err(fmt("network parameters are not finite".into()));
        }
        let normaliser = Normaliser {
            mean: r.f32("normaliser.mean", &[observation_size])?,
            var: r.f32("normaliser.var", &[observation_size])?,
            count: f64::from_bits(counters.normaliser_count_bits),
        };
        normaliser
            .validate(observation_size)
            .map_err(|e| fmt(e.to_string()))?;
        let lengths = nets.tensor_lengths();
        let mut adam = Adam::new(&lengths);
        for (k, &len) in lengths.iter().enumerate() {
            adam.m[k] = r.f32(&format!("adam.m.{k}"), &[len])?;
            adam.v[k] = r.f32(&format!("adam.v.{k}"), &[len])?;
        }
        adam.step = counters.adam_step;
        let rng = Rng::from_state(counters.rng).map_err(|e| fmt(e.to_string()))?;
        let mut workers = Vec::with_capacity(n_envs);
        let mut states = Vec::with_capacity(n_envs);
        for (k, m) in worker_meta.iter().enumerate() {
            let wrng = Rng::from_state(m.rng).map_err(|e| fmt(e.to_string()))?;
            let mut worker = Worker::new(wrng, &nets, observation_size, &action_space, 1);
            worker.obs = r.f32(&format!("env.{k}.observation"), &[observation_size])?;
            worker.episode_return = f64::from_bits(m.episode_return_bits);
            worker.episode_length = m.episode_length;
            if config.memory_size > 0 {
                let mem = config.memory_size;
                worker.actor_memory = r.f32(&format!("env.{k}.actor_memory"), &[mem])?;
                worker.critic_memory = r.f32(&format!("env.{k}.critic_memory"), &[mem])?;
            }
            workers.push(worker);
            let name = format!("env.{k}.state");
            states.push(if r.has(&name) {
                Some(r.bytes(&name)?)
            } else {
                None
            });
        }
        // Everything parsed: commit.
        self.config = config;
        self.nets = nets;
        self.adam = adam;
        self.normaliser = normaliser;
        self.rng = rng;
        self.seed = counters.seed;
        self.env_steps = counters.env_steps;
        self.updates = counters.updates;
        self.episodes = counters.episodes;
        self.recent_returns = counters
            .recent_returns_bits
            .iter()
            .map(|&b| f64::from_bits(b))
            .collect();
        self.workers = workers;
        self.rebuild_scratch();
        for ((env, worker), state) in self.envs.iter_mut().zip(&mut self.workers).zip(states) {
            match state {
                Some(bytes) => env.load_state(&bytes)?,
                None => worker.reset_episode(env)?,
            }
        }
        Ok(())
    }
}
