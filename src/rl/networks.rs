//! The trained networks (actor, critic, log-std, LSTMs with memory) and the one order of
//! their parameter tensors that Adam, gradient clipping and checkpoints share.

use super::mlp::{Dense, Mlp};
use super::recurrent::Recurrent;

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
pub(super) fn tensors_of<'a>(
    actor: &'a [Dense],
    critic: &'a [Dense],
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
pub(super) fn tensors_of_mut<'a>(
    actor: &'a mut [Dense],
    critic: &'a mut [Dense],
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
