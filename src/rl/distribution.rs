//! Action distributions: diagonal Gaussian with state-independent log-std, and categorical
//! per branch. Shared by rollout sampling and the PPO loss so both compute identical values.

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
