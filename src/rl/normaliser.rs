//! Running observation normaliser (mean and variance over everything seen so far).

/// Lower bound on the variance before taking the square root.
pub const VAR_FLOOR: f32 = 1e-8;
/// Normalised values are clamped to `[-CLIP, CLIP]`.
pub const CLIP: f32 = 5.0;

/// Per-component running mean and (population) variance of observations.
///
/// `normalise(x)[k] = clamp((x[k] - mean[k]) / std[k], -5, 5)` with
/// `std[k] = sqrt(max(var[k], 1e-8))` computed in f32 — the same formula the exported ONNX
/// graph uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Normaliser {
    /// Running mean, in observation units.
    pub mean: Vec<f32>,
    /// Running variance, in squared observation units.
    pub var: Vec<f32>,
    /// Number of observations folded in so far.
    pub count: f64,
}

impl Normaliser {
    /// Identity-like start for `size` components: mean 0, variance 1, count 0.
    pub fn new(size: usize) -> Self {
        Normaliser {
            mean: vec![0.0; size],
            var: vec![1.0; size],
            count: 0.0,
        }
    }

    /// Number of components.
    pub fn size(&self) -> usize {
        self.mean.len()
    }

    /// `sqrt(max(var, 1e-8))` per component, in f32.
    pub fn std(&self) -> Vec<f32> {
        self.var.iter().map(|&v| v.max(VAR_FLOOR).sqrt()).collect()
    }

    /// Normalise one observation into `out` (same length as `obs`).
    pub fn normalise(&self, obs: &[f32], out: &mut [f32]) {
        for (((o, &x), &m), &v) in out.iter_mut().zip(obs).zip(&self.mean).zip(&self.var) {
            let std = v.max(VAR_FLOOR).sqrt();
            *o = ((x - m) / std).clamp(-CLIP, CLIP);
        }
    }

    /// Fold in `rows` observations stored row-major in `batch` (`[rows][size]`). Uses the
    /// parallel-variance merge in f64, in a fixed order.
    pub fn update(&mut self, batch: &[f32], rows: usize) {
        let n = self.size();
        if rows == 0 || n == 0 {
            return;
        }
        let batch = &batch[..rows * n];
        let mut sum = vec![0.0f64; n];
        for row in batch.chunks_exact(n) {
            for (s, &x) in sum.iter_mut().zip(row) {
                *s += x as f64;
            }
        }
        let rows_f = rows as f64;
        let batch_mean: Vec<f64> = sum.iter().map(|s| s / rows_f).collect();
        let mut sq = vec![0.0f64; n];
        for row in batch.chunks_exact(n) {
            for ((s, &x), &m) in sq.iter_mut().zip(row).zip(&batch_mean) {
                let d = x as f64 - m;
                *s += d * d;
            }
        }
        let total = self.count + rows_f;
        for k in 0..n {
            let mean = self.mean[k] as f64;
            let var = self.var[k] as f64;
            let delta = batch_mean[k] - mean;
            let new_mean = mean + delta * rows_f / total;
            let m2 = var * self.count + sq[k] + delta * delta * self.count * rows_f / total;
            self.mean[k] = new_mean as f32;
            self.var[k] = (m2 / total) as f32;
        }
        self.count = total;
    }

    /// Check lengths and values.
    pub fn validate(&self, size: usize) -> crate::Result<()> {
        if self.mean.len() != size || self.var.len() != size {
            return Err(crate::Error::invalid(format!(
                "normaliser has {} means and {} variances for {size} observations",
                self.mean.len(),
                self.var.len()
            )));
        }
        let valid = self.mean.iter().all(|v| v.is_finite())
            && self.var.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.count.is_finite()
            && self.count >= 0.0;
        if !valid {
            return Err(crate::Error::invalid(
                "normaliser holds a non-finite or negative value",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_merge_like_one_pass() {
        let data: Vec<f32> = (0..60)
            .map(|k| ((k * 37 % 17) as f32) * 0.5 - 3.0)
            .collect();
        let mut one = Normaliser::new(3);
        one.update(&data, 20);
        let mut two = Normaliser::new(3);
        two.update(&data[..21], 7);
        two.update(&data[21..], 13);
        for k in 0..3 {
            let col: Vec<f64> = data.iter().skip(k).step_by(3).map(|&x| x as f64).collect();
            let m = col.iter().sum::<f64>() / 20.0;
            let v = col.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / 20.0;
            assert!((one.mean[k] as f64 - m).abs() < 1e-5);
            assert!((one.var[k] as f64 - v).abs() < 1e-4);
            assert!((two.mean[k] - one.mean[k]).abs() < 1e-5);
            assert!((two.var[k] - one.var[k]).abs() < 1e-4);
        }
        assert_eq!(two.count, 20.0);
    }

    #[test]
    fn normalise_clamps_and_floors_variance() {
        let n = Normaliser {
            mean: vec![1.0, 0.0],
            var: vec![4.0, 0.0],
            count: 3.0,
        };
        let mut out = [0.0; 2];
        n.normalise(&[3.0, 1.0], &mut out);
        assert_eq!(out, [1.0, 5.0]);
        assert_eq!(n.std()[1], 1e-4);
    }
}
