//! Action distributions: diagonal Gaussian with state-independent log-std, and categorical
//! per branch. Shared by rollout sampling and the PPO loss so both compute identical values;
//! everything that differs between the two action spaces is here.

use super::env::ActionSpace;
use super::policy::ACTION_CLIP;
use crate::rng::Rng;

/// `ln √(2π)`.
pub const LOG_SQRT_2PI: f32 = 0.918_938_5;

/// Log-density of `action` under `N(mean, exp(log_std)²)` (summed over components).
#[inline]
pub fn gaussian_log_prob(action: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    let mut total = 0.0f32;
    for ((&a, &m), &ls) in action.iter().zip(mean).zip(log_std) {
        let z = (a - m) * (-ls).exp();
        total += -0.5 * z * z - ls - LOG_SQRT_2PI;
    }
    total
}

/// Entropy of the diagonal Gaussian (nats).
pub fn gaussian_entropy(log_std: &[f32]) -> f32 {
    log_std.iter().map(|&ls| 0.5 + LOG_SQRT_2PI + ls).sum()
}

/// `log softmax(logits)` into `out` (max-subtracted, stable).
#[inline]
pub fn log_softmax(logits: &[f32], out: &mut [f32]) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for &l in logits {
        sum += (l - max).exp();
    }
    let log_sum = sum.ln() + max;
    for (o, &l) in out.iter_mut().zip(logits) {
        *o = l - log_sum;
    }
}

/// Sample an index from log-probabilities with a uniform `u ∈ [0, 1)`.
#[inline]
pub fn sample_categorical(log_probs: &[f32], u: f64) -> usize {
    let mut cumulative = 0.0f64;
    for (k, &lp) in log_probs.iter().enumerate() {
        cumulative += (lp as f64).exp();
        if u < cumulative {
            return k;
        }
    }
    log_probs.len() - 1
}

/// Samples an action from the actor output `out` under `space`: `action` receives the
/// sample the loss sees (Gaussian values, or branch indices as floats), `env_action` what the
/// environment gets (continuous samples clipped to ±[`ACTION_CLIP`] and scaled to [-1, 1]).
/// Returns the sample's log-probability. `scratch` holds `out.len()` floats.
pub fn sample_action(
    space: &ActionSpace,
    out: &[f32],
    log_std: &[f32],
    rng: &mut Rng,
    action: &mut [f32],
    env_action: &mut [f32],
    scratch: &mut [f32],
) -> f32 {
    match space {
        ActionSpace::Continuous(_) => {
            for (k, a) in action.iter_mut().enumerate() {
                let std = log_std[k].exp();
                *a = out[k] + std * rng.normal() as f32;
                env_action[k] = a.clamp(-ACTION_CLIP, ACTION_CLIP) / ACTION_CLIP;
            }
            gaussian_log_prob(action, out, log_std)
        }
        ActionSpace::Discrete(branches) => {
            let mut start = 0;
            let mut lp = 0.0f32;
            for (k, &n) in branches.iter().enumerate() {
                let logp = &mut scratch[start..start + n];
                log_softmax(&out[start..start + n], logp);
                let choice = sample_categorical(logp, rng.uniform());
                lp += logp[choice];
                action[k] = choice as f32;
                env_action[k] = choice as f32;
                start += n;
            }
            lp
        }
    }
}

/// Log-probability of `action` under the actor output `out`, and the distribution's entropy
/// (nats). `scratch` holds `out.len()` floats.
pub fn log_prob_and_entropy(
    space: &ActionSpace,
    out: &[f32],
    action: &[f32],
    log_std: &[f32],
    scratch: &mut [f32],
) -> (f32, f32) {
    match space {
        ActionSpace::Continuous(_) => (
            gaussian_log_prob(action, out, log_std),
            gaussian_entropy(log_std),
        ),
        ActionSpace::Discrete(branches) => {
            let mut start = 0;
            let (mut lp, mut h) = (0.0f32, 0.0f32);
            for (k, &nb) in branches.iter().enumerate() {
                let lsm = &mut scratch[start..start + nb];
                log_softmax(&out[start..start + nb], lsm);
                lp += lsm[action[k] as usize];
                h -= lsm.iter().map(|&l| l.exp() * l).sum::<f32>();
                start += nb;
            }
            (lp, h)
        }
    }
}

/// Gradient of one sample's loss with respect to the actor output `out`, into `d`: `g` is
/// dL/d log π(action). Categorical outputs also get the entropy bonus `−β·H`
/// (`entropy_scale` = β / batch); a Gaussian's entropy depends on log σ alone, so there
/// `log_std_grad` accumulates only the log-probability's part (`inv_std` = 1/σ). `scratch`
/// holds `out.len()` floats.
pub fn output_gradient(
    space: &ActionSpace,
    out: &[f32],
    action: &[f32],
    inv_std: &[f32],
    g: f32,
    entropy_scale: f32,
    d: &mut [f32],
    log_std_grad: &mut [f32],
    scratch: &mut [f32],
) {
    match space {
        ActionSpace::Continuous(n) => {
            for k in 0..*n {
                let z = (action[k] - out[k]) * inv_std[k];
                d[k] = g * z * inv_std[k];
                log_std_grad[k] += g * (z * z - 1.0);
            }
        }
        ActionSpace::Discrete(branches) => {
            let mut start = 0;
            for (k, &nb) in branches.iter().enumerate() {
                let lsm = &mut scratch[start..start + nb];
                log_softmax(&out[start..start + nb], lsm);
                let h_b = -lsm.iter().map(|&l| l.exp() * l).sum::<f32>();
                let chosen = action[k] as usize;
                for j in 0..nb {
                    let prob = lsm[j].exp();
                    let indicator = if j == chosen { 1.0 } else { 0.0 };
                    // Surrogate term plus the entropy bonus −β·H.
                    d[start + j] = g * (indicator - prob) + entropy_scale * prob * (lsm[j] + h_b);
                }
                start += nb;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_matches_closed_form() {
        let lp = gaussian_log_prob(&[1.0], &[0.0], &[0.0]);
        assert!((lp - (-0.5 - LOG_SQRT_2PI)).abs() < 1e-6);
        let lp = gaussian_log_prob(&[2.0, 0.0], &[0.0, 0.0], &[2f32.ln(), 0.0]);
        let want = (-0.5 - 2f32.ln() - LOG_SQRT_2PI) + (-LOG_SQRT_2PI);
        assert!((lp - want).abs() < 1e-6);
        assert!((gaussian_entropy(&[0.0]) - 1.418_938_5).abs() < 1e-6);
    }

    #[test]
    fn softmax_and_sampling() {
        let mut lp = [0.0; 3];
        log_softmax(&[1000.0, 1000.0, f32::MIN], &mut lp);
        assert!(
            (lp[0] - 0.5f32.ln()).abs() < 1e-4 && lp[2] < -1e30,
            "{lp:?}"
        );
        assert_eq!(sample_categorical(&lp, 0.2), 0);
        assert_eq!(sample_categorical(&lp, 0.7), 1);
    }
}
