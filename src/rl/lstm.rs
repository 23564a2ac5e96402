//! LSTM layer without peepholes, gates in ONNX order (input, output, forget, cell): one step
//! for acting and batched passes over sequences for truncated backpropagation through time.
//!
//! The memory of one row is `[h, c]` concatenated (ML-Agents' layout), so a layer of
//! `hidden` units carries `2 · hidden` memory values.

use super::kernels::{linear_backward_input, linear_backward_params, linear_forward_t, transpose};
use super::lstm_cell;
use super::mlp::Dense;
use crate::rng::Rng;

/// An LSTM layer: `z = W x + R h + b` split into gates `i, o, f, g`;
/// `c' = σ(f)·c + σ(i)·tanh(g)`, `h' = σ(o)·tanh(c')`.
#[derive(Debug, Clone, PartialEq)]
pub struct Lstm {
    /// Input width.
    pub inputs: usize,
    /// Hidden units (memory holds `2 · hidden` values).
    pub hidden: usize,
    /// `W`, `[4·hidden][inputs]`, gate blocks i, o, f, g.
    pub w_input: Vec<f32>,
    /// `R`, `[4·hidden][hidden]`.
    pub w_hidden: Vec<f32>,
    /// `b`, `[4·hidden]`.
    pub bias: Vec<f32>,
}

/// Activations of a batched pass over `steps × rows` (time-major `[t][row]`) kept for the
/// backward pass.
#[derive(Debug, Clone, Default)]
pub struct LstmCache {
    steps: usize,
    rows: usize,
    /// Gate outputs after their nonlinearity, `[t][row][4·hidden]`.
    gates: Vec<f32>,
    /// Cell state and hidden state entering each step (after episode resets).
    c_prev: Vec<f32>,
    h_prev: Vec<f32>,
    /// Cell state `c'` leaving each step.
    c: Vec<f32>,
    /// `tanh(c')` per step.
    tanh_c: Vec<f32>,
    /// Output `h'` per step, `[t][row][hidden]`.
    h: Vec<f32>,
    /// Gate pre-activation gradients, `[t][row][4·hidden]`.
    dz: Vec<f32>,
    dh: Vec<f32>,
    dc: Vec<f32>,
    scratch: Vec<f32>,
    zero_bias: Vec<f32>,
    /// Transposed weights of [`Lstm::forward_sequences`].
    wt: LstmWeightsT,
}

impl LstmCache {
    /// Hidden outputs of the last forward pass, `[t][row][hidden]`.
    pub fn output(&self) -> &[f32] {
        &self.h
    }
}

/// Transposed weights for acting one row at a time ([`Lstm::step`]) and for the batched
/// pass ([`Lstm::forward_sequences_transposed`]).
#[derive(Debug, Clone, Default)]
pub struct LstmWeightsT {
    w_input: Vec<f32>,
    w_hidden: Vec<f32>,
    zero_bias: Vec<f32>,
}

impl Lstm {
    /// A layer of zeros.
    pub fn zeros(inputs: usize, hidden: usize) -> Self {
        Lstm {
            inputs,
            hidden,
            w_input: vec![0.0; 4 * hidden * inputs],
            w_hidden: vec![0.0; 4 * hidden * hidden],
            bias: vec![0.0; 4 * hidden],
        }
    }

    /// Orthogonal input and recurrent weights per gate block (gain 1), zero bias except the
    /// forget gate's, which starts at 1 so that memory is kept early in training.
    pub fn init(inputs: usize, hidden: usize, rng: &mut Rng) -> Self {
        let mut l = Lstm::zeros(inputs, hidden);
        for g in 0..4 {
            let wi = Dense::orthogonal(inputs, hidden, 1.0, rng);
            l.w_input[g * hidden * inputs..(g + 1) * hidden * inputs].copy_from_slice(&wi.weight);
            let wh = Dense::orthogonal(hidden, hidden, 1.0, rng);
            l.w_hidden[g * hidden * hidden..(g + 1) * hidden * hidden].copy_from_slice(&wh.weight);
        }
        l.bias[2 * hidden..3 * hidden].fill(1.0);
        l
    }

    /// Memory values per row (`2 · hidden`).
    pub fn memory_size(&self) -> usize {
        2 * self.hidden
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.w_input.len() + self.w_hidden.len() + self.bias.len()
    }

    /// True when every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.tensors()
            .iter()
            .all(|t| t.iter().all(|v| v.is_finite()))
    }

    /// The parameter tensors in a fixed order (input weight, recurrent weight, bias).
    pub fn tensors(&self) -> [&[f32]; 3] {
        [&self.w_input, &self.w_hidden, &self.bias]
    }

    /// The parameter tensors, mutably, in [`Lstm::tensors`] order.
    pub fn tensors_mut(&mut self) -> [&mut [f32]; 3] {
        [&mut self.w_input, &mut self.w_hidden, &mut self.bias]
    }

    /// Check widths and buffer lengths.
    pub fn check(&self) -> crate::Result<()> {
        let (i, h) = (self.inputs, self.hidden);
        if i == 0 || h == 0 {
            return Err(crate::Error::invalid("LSTM layer with zero width"));
        }
        if self.w_input.len() != 4 * h * i
            || self.w_hidden.len() != 4 * h * h
            || self.bias.len() != 4 * h
        {
            return Err(crate::Error::invalid(format!(
                "LSTM layer {i}→{h} has tensors of {}, {} and {} values",
                self.w_input.len(),
                self.w_hidden.len(),
                self.bias.len()
            )));
        }
        Ok(())
    }

    /// Set every parameter to zero (for gradient accumulators).
    pub fn zero(&mut self) {
        for t in self.tensors_mut() {
            t.fill(0.0);
        }
    }

    /// Weights transposed for [`Lstm::step`] and [`Lstm::forward_sequences_transposed`].
    pub fn transposed(&self) -> LstmWeightsT {
        let mut wt = LstmWeightsT::default();
        self.transpose_into(&mut wt);
        wt
    }

    /// Write the transposed weights into `wt` (resized as needed), so that one
    /// transposition serves every chunk of a minibatch.
    pub fn transpose_into(&self, wt: &mut LstmWeightsT) {
        let (i, h) = (self.inputs, self.hidden);
        wt.w_input.resize(self.w_input.len(), 0.0);
        transpose(&self.w_input, 4 * h, i, &mut wt.w_input);
        wt.w_hidden.resize(self.w_hidden.len(), 0.0);
        transpose(&self.w_hidden, 4 * h, h, &mut wt.w_hidden);
        wt.zero_bias.clear();
        wt.zero_bias.resize(4 * h, 0.0);
    }

    /// One step of one row: `memory` (`[h, c]`, 2·hidden values) is replaced by the new
    /// memory, whose first half is the output. `z` is scratch of `9 · hidden` values. Gives
    /// the same bits as the row inside [`Lstm::forward_sequences`].
    pub fn step(&self, wt: &LstmWeightsT, x: &[f32], memory: &mut [f32], z: &mut [f32]) {
        let h = self.hidden;
        let (gates, rest) = z.split_at_mut(4 * h);
        let (tmp, tanh_c) = rest.split_at_mut(4 * h);
        linear_forward_t(x, 1, self.inputs, &wt.w_input, &self.bias, 4 * h, gates);
        linear_forward_t(&memory[..h], 1, h, &wt.w_hidden, &wt.zero_bias, 4 * h, tmp);
        let (hm, cm) = memory.split_at_mut(h);
        lstm_cell::forward(gates, tmp, cm, &mut tanh_c[..h], hm, h);
    }

    /// Forward `steps` steps of `rows` sequences. `x` is `[t][row][inputs]`, `initial`
    /// `[row][h, c]` the memory each sequence starts from, `resets[t·rows + row]` true where
    /// the memory is zeroed before step `t` (an episode starts there). Outputs are
    /// [`LstmCache::output`].
    pub fn forward_sequences(
        &self,
        x: &[f32],
        steps: usize,
        rows: usize,
        initial: &[f32],
        resets: &[bool],
        cache: &mut LstmCache,
    ) {
        let mut wt = std::mem::take(&mut cache.wt);
        self.transpose_into(&mut wt);
        self.forward_sequences_transposed(&wt, x, steps, rows, initial, resets, cache);
        cache.wt = wt;
    }

    /// [`Lstm::forward_sequences`] with the weights already transposed by
    /// [`Lstm::transpose_into`] (several caches can share one transposition).
    pub fn forward_sequences_transposed(
        &self,
        wt: &LstmWeightsT,
        x: &[f32],
        steps: usize,
        rows: usize,
        initial: &[f32],
        resets: &[bool],
        cache: &mut LstmCache,
    ) {
        let (h, i) = (self.hidden, self.inputs);
        let n = steps * rows;
        cache.steps = steps;
        cache.rows = rows;
        for (buf, width) in [
            (&mut cache.gates, 4 * h),
            (&mut cache.dz, 4 * h),
            (&mut cache.c_prev, h),
            (&mut cache.h_prev, h),
            (&mut cache.c, h),
            (&mut cache.tanh_c, h),
            (&mut cache.h, h),
        ] {
            buf.resize(n * width, 0.0);
        }
        cache.dh.resize(rows * h, 0.0);
        cache.dc.resize(rows * h, 0.0);
        cache.scratch.resize(rows * 4 * h, 0.0);
        cache.zero_bias.resize(4 * h, 0.0);
        linear_forward_t(
            &x[..n * i],
            n,
            i,
            &wt.w_input,
            &self.bias,
            4 * h,
            &mut cache.gates,
        );
        for t in 0..steps {
            let rr = t * rows..(t + 1) * rows;
            for r in 0..rows {
                let at = (t * rows + r) * h;
                let (hp, cp) = (&mut cache.h_prev[at..at + h], &mut cache.c_prev[at..at + h]);
                if resets[t * rows + r] {
                    hp.fill(0.0);
                    cp.fill(0.0);
                } else if t == 0 {
                    hp.copy_from_slice(&initial[r * 2 * h..r * 2 * h + h]);
                    cp.copy_from_slice(&initial[r * 2 * h + h..(r + 1) * 2 * h]);
                } else {
                    let before = at - rows * h;
                    hp.copy_from_slice(&cache.h[before..before + h]);
                    cp.copy_from_slice(&cache.c[before..before + h]);
                }
            }
            let hp = &cache.h_prev[rr.start * h..rr.end * h];
            linear_forward_t(
                hp,
                rows,
                h,
                &wt.w_hidden,
                &wt.zero_bias,
                4 * h,
                &mut cache.scratch,
            );
            let span = rr.start * h..rr.end * h;
            cache.c[span.clone()].copy_from_slice(&cache.c_prev[span.clone()]);
            lstm_cell::forward(
                &mut cache.gates[rr.start * 4 * h..rr.end * 4 * h],
                &cache.scratch,
                &mut cache.c[span.clone()],
                &mut cache.tanh_c[span.clone()],
                &mut cache.h[span],
                h,
            );
        }
    }

    /// Backward pass after [`Lstm::forward_sequences`] on the same `x` and `resets`:
    /// `d_out` is the loss gradient with respect to every output `h'` (`[t][row][hidden]`);
    /// parameter gradients are added to `grad` and the input gradient is written to `d_x`.
    /// The gradient stops at each sequence's initial memory (truncated BPTT).
    pub fn backward_sequences(
        &self,
        x: &[f32],
        resets: &[bool],
        d_out: &[f32],
        cache: &mut LstmCache,
        grad: &mut Lstm,
        d_x: &mut [f32],
    ) {
        let (h, i) = (self.hidden, self.inputs);
        let (steps, rows) = (cache.steps, cache.rows);
        let n = steps * rows;
        cache.dh.fill(0.0);
        cache.dc.fill(0.0);
        for t in (0..steps).rev() {
            let (span, gate_span) = (
                t * rows * h..(t + 1) * rows * h,
                t * rows * 4 * h..(t + 1) * rows * 4 * h,
            );
            lstm_cell::backward(
                &lstm_cell::StepCache {
                    gates: &cache.gates[gate_span.clone()],
                    tanh_c: &cache.tanh_c[span.clone()],
                    c_prev: &cache.c_prev[span.clone()],
                    hidden: h,
                },
                &d_out[span],
                &cache.dh,
                &mut cache.dc,
                &mut cache.dz[gate_span],
            );
            let dz_t = &cache.dz[t * rows * 4 * h..(t + 1) * rows * 4 * h];
            linear_backward_input(dz_t, rows, 4 * h, &self.w_hidden, h, &mut cache.dh);
            for r in 0..rows {
                if resets[t * rows + r] {
                    // The memory entering this step was a constant zero.
                    cache.dh[r * h..(r + 1) * h].fill(0.0);
                    cache.dc[r * h..(r + 1) * h].fill(0.0);
                }
            }
        }
        linear_backward_params(
            &cache.dz[..n * 4 * h],
            &x[..n * i],
            n,
            i,
            4 * h,
            &mut grad.w_input,
            &mut grad.bias,
        );
        linear_backward_params(
            &cache.dz[..n * 4 * h],
            &cache.h_prev[..n * h],
            n,
            h,
            4 * h,
            &mut grad.w_hidden,
            &mut cache.zero_bias,
        );
        cache.zero_bias.fill(0.0);
        linear_backward_input(&cache.dz[..n * 4 * h], n, 4 * h, &self.w_input, i, d_x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Lstm, Vec<f32>, Vec<f32>, Vec<bool>, usize, usize) {
        let mut rng = Rng::new(3);
        let mut l = Lstm::init(3, 4, &mut rng);
        for (k, b) in l.bias.iter_mut().enumerate() {
            *b += (k as f32 * 0.7).sin() * 0.3;
        }
        let (steps, rows) = (5, 3);
        let x: Vec<f32> = (0..steps * rows * 3)
            .map(|k| (k as f32 * 0.61).sin())
            .collect();
        let initial: Vec<f32> = (0..rows * 8)
            .map(|k| (k as f32 * 0.43).cos() * 0.5)
            .collect();
        let mut resets = vec![false; steps * rows];
        resets[2 * rows + 1] = true;
        resets[rows * 4] = true;
        (l, x, initial, resets, steps, rows)
    }

    fn weights(t: usize, row: usize, j: usize) -> f64 {
        ((t * 31 + row * 7 + j) as f64 * 0.37).sin()
    }

    fn loss(l: &Lstm, x: &[f32], init: &[f32], resets: &[bool], steps: usize, rows: usize) -> f64 {
        let mut c = LstmCache::default();
        l.forward_sequences(x, steps, rows, init, resets, &mut c);
        let h = l.hidden;
        let mut s = 0.0;
        for t in 0..steps {
            for r in 0..rows {
                for j in 0..h {
                    s += weights(t, r, j) * c.output()[(t * rows + r) * h + j] as f64;
                }
            }
        }
        s
    }

    #[test]
    fn gradients_match_finite_differences() {
        let (mut l, mut x, init, resets, steps, rows) = setup();
        let h = l.hidden;
        let mut c = LstmCache::default();
        l.forward_sequences(&x, steps, rows, &init, &resets, &mut c);
        let mut d_out = vec![0.0f32; steps * rows * h];
        for t in 0..steps {
            for r in 0..rows {
                for j in 0..h {
                    d_out[(t * rows + r) * h + j] = weights(t, r, j) as f32;
                }
            }
        }
        let mut g = Lstm::zeros(l.inputs, h);
        let mut dx = vec![0.0; x.len()];
        l.backward_sequences(&x, &resets, &d_out, &mut c, &mut g, &mut dx);
        let eps = 1e-2f32;
        let close = |fd: f64, an: f64, what: &str| {
            assert!(
                (fd - an).abs() <= 2e-3 + 1e-2 * an.abs(),
                "{what}: finite difference {fd}, analytic {an}"
            );
        };
        for tensor in 0..3 {
            let len = l.tensors()[tensor].len();
            for k in (0..len).step_by(5) {
                let orig = l.tensors()[tensor][k];
                l.tensors_mut()[tensor][k] = orig + eps;
                let lp = loss(&l, &x, &init, &resets, steps, rows);
                l.tensors_mut()[tensor][k] = orig - eps;
                let lm = loss(&l, &x, &init, &resets, steps, rows);
                l.tensors_mut()[tensor][k] = orig;
                let fd = (lp - lm) / (2.0 * eps as f64);
                close(
                    fd,
                    g.tensors()[tensor][k] as f64,
                    &format!("tensor {tensor}[{k}]"),
                );
            }
        }
        for k in 0..x.len() {
            let orig = x[k];
            x[k] = orig + eps;
            let lp = loss(&l, &x, &init, &resets, steps, rows);
            x[k] = orig - eps;
            let lm = loss(&l, &x, &init, &resets, steps, rows);
            x[k] = orig;
            close(
                (lp - lm) / (2.0 * eps as f64),
                dx[k] as f64,
                &format!("x[{k}]"),
            );
        }
    }

    #[test]
    fn step_matches_the_batched_pass_bit_for_bit() {
        let (l, x, init, resets, steps, rows) = setup();
        let h = l.hidden;
        let mut c = LstmCache::default();
        l.forward_sequences(&x, steps, rows, &init, &resets, &mut c);
        let wt = l.transposed();
        let mut z = vec![0.0; 9 * h];
        for r in 0..rows {
            let mut memory = init[r * 2 * h..(r + 1) * 2 * h].to_vec();
            for t in 0..steps {
                if resets[t * rows + r] {
                    memory.fill(0.0);
                }
                let xi = &x[(t * rows + r) * 3..(t * rows + r + 1) * 3];
                l.step(&wt, xi, &mut memory, &mut z);
                assert_eq!(
                    &memory[..h],
                    &c.output()[(t * rows + r) * h..(t * rows + r + 1) * h]
                );
            }
        }
    }

    #[test]
    fn reset_forgets_the_past() {
        let (l, x, init, mut resets, steps, rows) = setup();
        let h = l.hidden;
        resets.fill(false);
        resets[3 * rows] = true;
        let mut a = LstmCache::default();
        l.forward_sequences(&x, steps, rows, &init, &resets, &mut a);
        let other: Vec<f32> = init.iter().map(|v| -v).collect();
        let mut b = LstmCache::default();
        l.forward_sequences(&x, steps, rows, &other, &resets, &mut b);
        // Row 0 is reset at step 3: from there on the initial memory no longer matters.
        let at = |t: usize| (t * rows) * h..(t * rows + 1) * h;
        assert_ne!(a.output()[at(0)], b.output()[at(0)]);
        assert_eq!(a.output()[at(3)], b.output()[at(3)]);
        assert_eq!(a.output()[at(4)], b.output()[at(4)]);
    }
}
