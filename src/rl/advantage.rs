//! Advantages: generalised advantage estimation GAE(γ, λ) per rollout segment, with episodes
//! and time-horizon cuts as boundaries, and the value function's explained variance.

use super::rollout::Segment;

/// Advantages and returns (`advantages + values`) of the first `steps` steps of `s`. A
/// trajectory stops at an episode end, at every `horizon` steps and at the segment's end;
/// the bootstrap values at cuts are already in `s.next_values`.
pub(super) fn gae(s: &mut Segment, steps: usize, gamma: f32, gae_lambda: f32, horizon: usize) {
    let mut last = 0.0f32;
    for t in (0..steps).rev() {
        let delta = s.rewards[t] + gamma * s.next_values[t] - s.values[t];
        let continues = s.ends[t] == 0 && (t + 1) % horizon != 0 && t + 1 < steps;
        last = delta
            + if continues {
                gamma * gae_lambda * last
            } else {
                0.0
            };
        s.advantages[t] = last;
        s.returns[t] = last + s.values[t];
    }
}

/// `1 − Var(R − V) / Var(R)` over every step of `segments` (NaN when the returns do not vary).
pub(super) fn explained_variance<'a>(segments: impl Iterator<Item = &'a Segment>) -> f64 {
    let (mut n, mut sr, mut sr2, mut se, mut se2) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for s in segments {
        for (&r, &v) in s.returns.iter().zip(&s.values) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_with_lambda_one_is_the_discounted_return_to_the_cut() {
        let mut s = Segment::new(4, 1, 1, (0, 0));
        s.rewards.copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        s.values.copy_from_slice(&[0.5, 0.5, 0.5, 0.5]);
        s.next_values.copy_from_slice(&[0.5, 0.5, 0.5, 10.0]);
        // An episode ends after step 1; steps 2..4 bootstrap from 10 at the segment's end.
        s.ends[1] = 1;
        s.next_values[1] = 0.0;
        gae(&mut s, 4, 0.5, 1.0, 64);
        let want = [
            1.0 + 0.5 * 2.0,
            2.0,
            3.0 + 0.5 * (4.0 + 0.5 * 10.0),
            4.0 + 0.5 * 10.0,
        ];
        for (r, w) in s.returns.iter().zip(want) {
            assert!((r - w).abs() < 1e-6, "{:?} vs {want:?}", s.returns);
        }
        assert_eq!(s.advantages[3], s.returns[3] - 0.5);
        assert!(explained_variance(std::iter::once(&s)) < 1.0);
    }
}
