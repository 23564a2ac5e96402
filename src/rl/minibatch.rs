//! The PPO update's working memory: minibatches gathered from the rollout segments (samples,
//! or whole sequences with memory), split into fixed chunks whose gradients are computed in
//! parallel and summed in chunk order, so an update does not depend on the thread count.

use rayon::prelude::*;

use super::config::TrainerConfig;
use super::env::ActionSpace;
use super::loss::{add_grad, ChunkData, ChunkWork, LossParams, LossSums};
use super::mlp::MlpGrad;
use super::networks::Networks;
use super::policy::actor_outputs;
use super::recurrent::{transpose_into, transposed, Recurrent, RecurrentCache, RecurrentWeightsT};
use super::rollout::Worker;

/// Minibatch buffers, per-chunk work areas and the summed gradients.
pub(super) struct UpdateWorkspace {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub old_log_probs: Vec<f32>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    pub old_values: Vec<f32>,
    /// With memory: 1 on real steps, 0 on the padding after a segment's end.
    pub mask: Vec<f32>,
    /// With memory: memory zeroed before the row (time-major within each chunk).
    pub resets: Vec<bool>,
    /// With memory: the memory each sequence starts from, `[sequence][memory]`.
    pub actor_init: Vec<f32>,
    pub critic_init: Vec<f32>,
    /// Steps per sequence (0 without memory: rows are independent samples).
    pub sequence_length: usize,
    /// Rows per chunk (the last chunk may be shorter); fixed by the batch size alone, so
    /// gradients are identical whatever the thread count. With memory a chunk holds whole
    /// sequences, time-major: row `t · n + j` is step `t` of the chunk's sequence `j`.
    pub chunk_rows: usize,
    pub chunks: Vec<ChunkWork>,
    pub actor_grad: MlpGrad,
    pub critic_grad: MlpGrad,
    pub log_std_grad: Vec<f32>,
    pub actor_memory_grad: Option<Recurrent>,
    pub critic_memory_grad: Option<Recurrent>,
    /// A permutation of the samples (without memory) or of the sequences (with memory).
    pub indices: Vec<u32>,
    /// Weights transposed once per minibatch, shared by the chunks (with memory, the whole
    /// recurrent networks: encoder, LSTM and head).
    pub actor_wt: Vec<Vec<f32>>,
    pub critic_wt: Vec<Vec<f32>>,
    pub actor_memory_wt: Option<RecurrentWeightsT>,
    pub critic_memory_wt: Option<RecurrentWeightsT>,
}

impl UpdateWorkspace {
    pub(super) fn new(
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
            actor_memory_wt: (nets.actor_memory.as_ref()).map(|m| transposed(&nets.actor, m)),
            critic_memory_wt: (nets.critic_memory.as_ref()).map(|m| transposed(&nets.critic, m)),
        }
    }

    pub(super) fn gather(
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
    pub(super) fn gather_sequences(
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
    pub(super) fn gradients(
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
        match (&nets.actor_memory, &mut self.actor_memory_wt) {
            (Some(m), Some(wt)) => transpose_into(&nets.actor, m, wt),
            _ => nets.actor.transpose_into(&mut self.actor_wt),
        }
        match (&nets.critic_memory, &mut self.critic_memory_wt) {
            (Some(m), Some(wt)) => transpose_into(&nets.critic, m, wt),
            _ => nets.critic.transpose_into(&mut self.critic_wt),
        }
        let params = LossParams {
            nets,
            actor_wt: &self.actor_wt,
            critic_wt: &self.critic_wt,
            actor_memory_wt: self.actor_memory_wt.as_ref(),
            critic_memory_wt: self.critic_memory_wt.as_ref(),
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
