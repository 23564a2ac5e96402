//! The PPO loss of one minibatch chunk: clipped surrogate, entropy bonus and (optionally
//! clipped) value loss, with their gradients by backpropagation through the actor and critic
//! (and their LSTMs with memory).

use super::distribution::{log_prob_and_entropy, output_gradient};
use super::env::ActionSpace;
use super::mlp::{MlpCache, MlpGrad};
use super::networks::Networks;
use super::policy::actor_outputs;
use super::recurrent::{self, Recurrent, RecurrentCache, RecurrentWeightsT};

/// Forward/backward buffers and partial gradients for one chunk of a minibatch.
pub(super) struct ChunkWork {
    pub d_actor: Vec<f32>,
    pub d_critic: Vec<f32>,
    pub log_softmax: Vec<f32>,
    pub actor_cache: MlpCache,
    pub critic_cache: MlpCache,
    pub actor_grad: MlpGrad,
    pub critic_grad: MlpGrad,
    pub log_std_grad: Vec<f32>,
    pub actor_recurrent: Option<RecurrentCache>,
    pub critic_recurrent: Option<RecurrentCache>,
    pub actor_memory_grad: Option<Recurrent>,
    pub critic_memory_grad: Option<Recurrent>,
}

/// One chunk's slice of the minibatch.
pub(super) struct ChunkData<'a> {
    pub obs: &'a [f32],
    pub actions: &'a [f32],
    pub old_log_probs: &'a [f32],
    pub advantages: &'a [f32],
    pub returns: &'a [f32],
    pub old_values: &'a [f32],
    /// With memory (else empty): padding mask, resets, initial memories, steps per sequence.
    pub mask: &'a [f32],
    pub resets: &'a [bool],
    pub actor_init: &'a [f32],
    pub critic_init: &'a [f32],
    pub sequence_length: usize,
}

/// Loss settings of one update.
pub(super) struct LossParams<'a> {
    pub nets: &'a Networks,
    pub actor_wt: &'a [Vec<f32>],
    pub critic_wt: &'a [Vec<f32>],
    /// With memory: the recurrent networks' transposed weights (else `None`).
    pub actor_memory_wt: Option<&'a RecurrentWeightsT>,
    pub critic_memory_wt: Option<&'a RecurrentWeightsT>,
    pub space: &'a ActionSpace,
    pub epsilon: f32,
    pub beta: f32,
    pub value_coef: f32,
    pub clip_value_loss: bool,
    /// `1 / batch_size`.
    pub inv_batch: f32,
}

/// Sums (per chunk) or means (per minibatch) of the loss terms.
#[derive(Default)]
pub(super) struct LossSums {
    pub minibatches: u64,
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
}

impl LossSums {
    pub fn add(&mut self, o: &LossSums) {
        self.minibatches += o.minibatches;
        self.policy_loss += o.policy_loss;
        self.value_loss += o.value_loss;
        self.entropy += o.entropy;
        self.approx_kl += o.approx_kl;
        self.clip_fraction += o.clip_fraction;
    }
}

/// `total += part`, layer by layer.
pub(super) fn add_grad(total: &mut MlpGrad, part: &MlpGrad) {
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
    pub(super) fn gradients(&mut self, p: &LossParams, data: &ChunkData, rows: usize) -> LossSums {
        let nets = p.nets;
        let (epsilon, beta) = (p.epsilon, p.beta);
        let seq = data.sequence_length;
        let recurrent = seq > 0;
        let seqs = if recurrent { rows / seq } else { 0 };
        if let (Some(ra), Some(rc), Some(wa), Some(ca), Some(cc), Some(wc)) = (
            &nets.actor_memory,
            &mut self.actor_recurrent,
            p.actor_memory_wt,
            &nets.critic_memory,
            &mut self.critic_recurrent,
            p.critic_memory_wt,
        ) {
            recurrent::forward_sequences(
                &nets.actor,
                wa,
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
                wc,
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
            let (logp, entropy) =
                log_prob_and_entropy(p.space, out, action, &nets.log_std, &mut self.log_softmax);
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
            output_gradient(
                p.space,
                out,
                action,
                &inv_std,
                g,
                beta * inv_rows,
                d,
                &mut self.log_std_grad,
                &mut self.log_softmax,
            );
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
    use crate::rl::networks::tensors_of;
    use crate::rl::{CartPole, Env, Pendulum, Trainer, TrainerConfig};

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
