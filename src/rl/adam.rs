//! Adam optimiser over a fixed list of parameter tensors, plus global gradient-norm clipping.

/// Adam's `eps` (ML-Agents and the issue use 1e-5).
pub const ADAM_EPSILON: f32 = 1e-5;
const BETA1: f32 = 0.9;
const BETA2: f32 = 0.999;

/// First and second moments for each parameter tensor, in a fixed tensor order.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// First moments, one vector per tensor.
    pub m: Vec<Vec<f32>>,
    /// Second moments, one vector per tensor.
    pub v: Vec<Vec<f32>>,
    /// Steps taken (for bias correction).
    pub step: u64,
}

impl Adam {
    /// Zero moments for tensors of the given lengths.
    pub fn new(lengths: &[usize]) -> Self {
        Adam {
            m: lengths.iter().map(|&n| vec![0.0; n]).collect(),
            v: lengths.iter().map(|&n| vec![0.0; n]).collect(),
            step: 0,
        }
    }

    /// Lengths of the tensors this optimiser was built for.
    pub fn lengths(&self) -> Vec<usize> {
        self.m.iter().map(Vec::len).collect()
    }

    /// One update `p -= lr · m̂ / (√v̂ + eps)` of every tensor (PyTorch's formulation).
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]], learning_rate: f32) {
        debug_assert_eq!(params.len(), self.m.len());
        self.step += 1;
        let t = self.step.min(i32::MAX as u64) as i32;
        let bias1 = 1.0 - BETA1.powi(t);
        let bias2_sqrt = (1.0 - BETA2.powi(t)).sqrt();
        let step_size = learning_rate / bias1;
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            for (((pk, &gk), mk), vk) in p
                .iter_mut()
                .zip(g.iter())
                .zip(m.iter_mut())
                .zip(v.iter_mut())
            {
                *mk = BETA1 * *mk + (1.0 - BETA1) * gk;
                *vk = BETA2 * *vk + (1.0 - BETA2) * gk * gk;
                *pk -= step_size * *mk / (vk.sqrt() / bias2_sqrt + ADAM_EPSILON);
            }
        }
    }
}

/// Global L2 norm of several gradient tensors (summed in f64, in order).
pub fn global_norm(grads: &[&[f32]]) -> f64 {
    grads
        .iter()
        .map(|g| g.iter().map(|&x| x as f64 * x as f64).sum::<f64>())
        .sum::<f64>()
        .sqrt()
}

/// Scale gradients so their global norm is at most `max_norm`; returns the norm before.
pub fn clip_global_norm(grads: &mut [&mut [f32]], max_norm: f64) -> f64 {
    let norm = global_norm(&grads.iter().map(|g| &**g).collect::<Vec<_>>());
    if norm > max_norm && norm > 0.0 {
        let scale = (max_norm / norm) as f32;
        for g in grads.iter_mut() {
            for x in g.iter_mut() {
                *x *= scale;
            }
        }
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimises_a_quadratic() {
        let mut x = vec![3.0f32, -2.0];
        let mut adam = Adam::new(&[2]);
        for _ in 0..2000 {
            let g: Vec<f32> = x.iter().map(|v| 2.0 * (v - 1.0)).collect();
            adam.step(&mut [&mut x[..]], &[&g[..]], 0.01);
        }
        assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-2), "{x:?}");
    }

    #[test]
    fn first_step_moves_by_learning_rate() {
        let mut x = vec![0.0f32];
        let mut adam = Adam::new(&[1]);
        adam.step(&mut [&mut x[..]], &[&[4.0][..]], 0.1);
        assert!((x[0] + 0.1).abs() < 1e-5, "{x:?}");
    }

    #[test]
    fn clipping_scales_to_max_norm() {
        let mut a = [3.0f32];
        let mut b = [4.0f32];
        let n = clip_global_norm(&mut [&mut a[..], &mut b[..]], 1.0);
        assert_eq!(n, 5.0);
        assert!((a[0] - 0.6).abs() < 1e-6 && (b[0] - 0.8).abs() < 1e-6);
    }
}
