//! Rollouts: each environment's worker steps it with the current policy (sampling actions,
//! carrying memory, bootstrapping values at cuts) and records a segment for the update.

use rayon::prelude::*;

use super::config::TrainerConfig;
use super::distribution::sample_action;
use super::env::{ActionSpace, Env};
use super::networks::Networks;
use super::normaliser::Normaliser;
use super::policy::actor_outputs;
use super::recurrent::{self, RecurrentWeightsT, StepScratch};
use crate::rng::Rng;

/// One environment's rollout segment (`steps` consecutive steps).
#[derive(Debug, Clone)]
pub(super) struct Segment {
    pub obs_raw: Vec<f32>,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub log_probs: Vec<f32>,
    pub values: Vec<f32>,
    pub rewards: Vec<f32>,
    /// 0 running, 1 terminated, 2 truncated.
    pub ends: Vec<u8>,
    pub next_values: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    /// True where the memory was zeroed before the step (an episode started there).
    pub resets: Vec<bool>,
    /// Actor and critic memory entering each step, `[step][memory]` (empty without memory).
    pub actor_memory: Vec<f32>,
    pub critic_memory: Vec<f32>,
    pub completed: Vec<f64>,
    pub reward_sum: f64,
}

impl Segment {
    pub(super) fn new(steps: usize, obs: usize, act: usize, memory: (usize, usize)) -> Self {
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
    pub segment: Segment,
    norm: Vec<f32>,
    out: Vec<f32>,
    scratch_a: Vec<f32>,
    scratch_b: Vec<f32>,
    env_action: Vec<f32>,
    log_probs: Vec<f32>,
    step_scratch: StepScratch,
    peek: PeekScratch,
}

/// Everything the rollout of one environment reads.
pub(super) struct RolloutModel<'a> {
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

impl<'a> RolloutModel<'a> {
    /// The rollout view of `nets` (weights transposed once per rollout).
    pub fn new(
        nets: &'a Networks,
        normaliser: &'a Normaliser,
        config: &TrainerConfig,
        action_space: &'a ActionSpace,
    ) -> Self {
        RolloutModel {
            nets,
            actor_wt: nets.actor.transposed_weights(),
            critic_wt: nets.critic.transposed_weights(),
            actor_memory_wt: (nets.actor_memory.as_ref())
                .map(|m| recurrent::transposed(&nets.actor, m)),
            critic_memory_wt: (nets.critic_memory.as_ref())
                .map(|m| recurrent::transposed(&nets.critic, m)),
            normaliser,
            normalize: config.normalize,
            action_space,
            reward_scale: config.reward_scale as f32,
        }
    }
}

/// `steps` steps of every environment with its worker, in parallel (one task per
/// environment; each draws from its own worker's stream, so the result does not depend on
/// the thread count). The first error, by environment index, is returned.
pub(super) fn collect<E: Env>(
    envs: &mut [E],
    workers: &mut [Worker],
    model: &RolloutModel,
    steps: usize,
) -> crate::Result<()> {
    let results: Vec<crate::Result<()>> = envs
        .par_iter_mut()
        .zip(workers.par_iter_mut())
        .enumerate()
        .map(|(k, (env, w))| {
            w.rollout(env, model, steps).map_err(|e| match e {
                crate::Error::Numerical(m) => {
                    crate::Error::Numerical(format!("environment {k}: {m}"))
                }
                other => other,
            })
        })
        .collect();
    results.into_iter().collect()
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

    pub(super) fn resize(
        &mut self,
        nets: &Networks,
        obs: usize,
        space: &ActionSpace,
        steps: usize,
    ) {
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
            s.log_probs[t] = sample_action(
                model.action_space,
                &self.out,
                &model.nets.log_std,
                &mut self.rng,
                action,
                &mut self.env_action,
                &mut self.log_probs,
            );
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
