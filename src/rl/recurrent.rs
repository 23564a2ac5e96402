//! Recurrent networks in ML-Agents' arrangement: an observation encoder (an [`Mlp`] whose
//! every layer, the last included, is followed by the activation), an [`Lstm`] over the
//! encoded features, and a linear head on the LSTM output.

use super::kernels::{linear_backward_input, linear_backward_params, linear_forward_t, transpose};
use super::lstm::{Lstm, LstmCache, LstmWeightsT};
use super::mlp::{Dense, Mlp, MlpCache, MlpGrad};
use crate::rng::Rng;

/// The part of a recurrent network after the encoder: LSTM, then a linear head.
#[derive(Debug, Clone, PartialEq)]
pub struct Recurrent {
    /// Reads the encoder's features.
    pub lstm: Lstm,
    /// Reads the LSTM output `h`.
    pub head: Dense,
}

impl Recurrent {
    /// An LSTM of `memory_size / 2` units over `features` inputs and a head of `outputs`
    /// (orthogonal, gain `head_gain`).
    pub fn init(
        features: usize,
        memory_size: usize,
        outputs: usize,
        head_gain: f32,
        rng: &mut Rng,
    ) -> Self {
        let hidden = memory_size / 2;
        Recurrent {
            lstm: Lstm::init(features, hidden, rng),
            head: Dense::orthogonal(hidden, outputs, head_gain, rng),
        }
    }

    /// Zeros of the same shape (gradient accumulators).
    pub fn zeros_like(&self) -> Self {
        Recurrent {
            lstm: Lstm::zeros(self.lstm.inputs, self.lstm.hidden),
            head: Dense::zeros(self.head.inputs, self.head.outputs),
        }
    }

    /// Memory values per agent (`[h, c]`).
    pub fn memory_size(&self) -> usize {
        self.lstm.memory_size()
    }

    /// Parameter tensors in a fixed order (LSTM input weight, recurrent weight, bias, head
    /// weight, head bias).
    pub fn tensors(&self) -> [&[f32]; 5] {
        let [a, b, c] = self.lstm.tensors();
        [a, b, c, &self.head.weight, &self.head.bias]
    }

    /// Parameter tensors, mutably, in [`Recurrent::tensors`] order.
    pub fn tensors_mut(&mut self) -> [&mut [f32]; 5] {
        let [a, b, c] = self.lstm.tensors_mut();
        [a, b, c, &mut self.head.weight, &mut self.head.bias]
    }

    /// Set every value to zero.
    pub fn zero(&mut self) {
        for t in self.tensors_mut() {
            t.fill(0.0);
        }
    }

    /// Add `other` (same shape) to every value.
    pub fn add(&mut self, other: &Recurrent) {
        for (t, o) in self.tensors_mut().into_iter().zip(other.tensors()) {
            for (a, b) in t.iter_mut().zip(o) {
                *a += b;
            }
        }
    }

    /// True when every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.tensors()
            .iter()
            .all(|t| t.iter().all(|v| v.is_finite()))
    }

    /// Check shapes, and that the LSTM reads `features` values and the head the LSTM.
    pub fn check(&self, features: usize) -> crate::Result<()> {
        self.lstm.check()?;
        if self.lstm.inputs != features {
            return Err(crate::Error::invalid(format!(
                "LSTM reads {} features, the encoder gives {features}",
                self.lstm.inputs
            )));
        }
        let h = &self.head;
        if h.inputs != self.lstm.hidden
            || h.outputs == 0
            || h.weight.len() != h.inputs * h.outputs
            || h.bias.len() != h.outputs
        {
            return Err(crate::Error::invalid(format!(
                "head {}→{} does not read the LSTM's {} units",
                h.inputs, h.outputs, self.lstm.hidden
            )));
        }
        Ok(())
    }
}

/// Transposed weights of a whole recurrent network, for acting one row at a time and for the
/// batched passes of an update (one transposition per minibatch).
#[derive(Debug, Clone, Default)]
pub struct RecurrentWeightsT {
    encoder: Vec<Vec<f32>>,
    lstm: LstmWeightsT,
    head: Vec<f32>,
}

/// Scratch buffers of [`step`].
#[derive(Debug, Clone, Default)]
pub struct StepScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    features: Vec<f32>,
    z: Vec<f32>,
}

/// Transposed weights of `encoder` and `rec` for [`step`] and [`forward_sequences`].
pub fn transposed(encoder: &Mlp, rec: &Recurrent) -> RecurrentWeightsT {
    let mut wt = RecurrentWeightsT::default();
    transpose_into(encoder, rec, &mut wt);
    wt
}

/// [`transposed`] into existing buffers (resized as needed).
pub fn transpose_into(encoder: &Mlp, rec: &Recurrent, wt: &mut RecurrentWeightsT) {
    encoder.transpose_into(&mut wt.encoder);
    rec.lstm.transpose_into(&mut wt.lstm);
    wt.head.resize(rec.head.weight.len(), 0.0);
    transpose(
        &rec.head.weight,
        rec.head.outputs,
        rec.head.inputs,
        &mut wt.head,
    );
}

/// One step for one agent: `memory` (`[h, c]`) is replaced by the new memory and `out` gets
/// the head's output. Gives the same bits as the row inside [`forward_sequences`].
pub fn step(
    encoder: &Mlp,
    rec: &Recurrent,
    wt: &RecurrentWeightsT,
    obs: &[f32],
    memory: &mut [f32],
    out: &mut [f32],
    s: &mut StepScratch,
) {
    let width = encoder.max_width();
    let f = encoder.output_size();
    s.a.resize(width, 0.0);
    s.b.resize(width, 0.0);
    s.features.resize(f, 0.0);
    s.z.resize(9 * rec.lstm.hidden, 0.0);
    encoder.forward_one_t(&wt.encoder, obs, &mut s.features, &mut s.a, &mut s.b);
    s.a[..f].copy_from_slice(&s.features);
    encoder.activation.apply_slice(&s.a[..f], &mut s.features);
    rec.lstm.step(&wt.lstm, &s.features, memory, &mut s.z);
    let h = rec.lstm.hidden;
    linear_forward_t(
        &memory[..h],
        1,
        h,
        &wt.head,
        &rec.head.bias,
        rec.head.outputs,
        out,
    );
}

/// Activations of a batched pass over sequences, kept for the backward pass.
#[derive(Debug, Clone)]
pub struct RecurrentCache {
    encoder: MlpCache,
    features: Vec<f32>,
    lstm: LstmCache,
    out: Vec<f32>,
    d_h: Vec<f32>,
    d_features: Vec<f32>,
}

impl RecurrentCache {
    /// A cache for up to `capacity` rows (steps × sequences).
    pub fn new(encoder: &Mlp, capacity: usize) -> Self {
        RecurrentCache {
            encoder: encoder.cache(capacity),
            features: Vec::new(),
            lstm: LstmCache::default(),
            out: Vec::new(),
            d_h: Vec::new(),
            d_features: Vec::new(),
        }
    }

    /// Head output of the last forward pass, `[t][row][outputs]`.
    pub fn output(&self) -> &[f32] {
        &self.out
    }
}

/// Forward `steps × rows` observations (time-major `[t][row][obs]`) through the encoder
/// (every weight pre-transposed in `wt` by [`transpose_into`]), the LSTM (from `initial`, `[row][h, c]`, zeroed
/// where `resets` is set) and the head; the result is [`RecurrentCache::output`].
pub fn forward_sequences(
    encoder: &Mlp,
    wt: &RecurrentWeightsT,
    rec: &Recurrent,
    obs: &[f32],
    steps: usize,
    rows: usize,
    initial: &[f32],
    resets: &[bool],
    cache: &mut RecurrentCache,
) {
    let n = steps * rows;
    let f = encoder.output_size();
    encoder.forward_transposed(&wt.encoder, obs, n, &mut cache.encoder);
    cache.features.resize(n * f, 0.0);
    encoder
        .activation
        .apply_slice(cache.encoder.output(), &mut cache.features);
    rec.lstm.forward_sequences_transposed(
        &wt.lstm,
        &cache.features,
        steps,
        rows,
        initial,
        resets,
        &mut cache.lstm,
    );
    let (h, o) = (rec.head.inputs, rec.head.outputs);
    cache.out.resize(n * o, 0.0);
    linear_forward_t(
        cache.lstm.output(),
        n,
        h,
        &wt.head,
        &rec.head.bias,
        o,
        &mut cache.out,
    );
}

/// Backward pass after [`forward_sequences`] on the same inputs: `d_out` is the loss
/// gradient with respect to the head output; gradients are added to `encoder_grad` and
/// `rec_grad`.
pub fn backward_sequences(
    encoder: &Mlp,
    rec: &Recurrent,
    obs: &[f32],
    resets: &[bool],
    d_out: &[f32],
    cache: &mut RecurrentCache,
    encoder_grad: &mut MlpGrad,
    rec_grad: &mut Recurrent,
) {
    let (h, o) = (rec.head.inputs, rec.head.outputs);
    let n = cache.out.len() / o;
    let f = encoder.output_size();
    linear_backward_params(
        &d_out[..n * o],
        cache.lstm.output(),
        n,
        h,
        o,
        &mut rec_grad.head.weight,
        &mut rec_grad.head.bias,
    );
    cache.d_h.resize(n * h, 0.0);
    linear_backward_input(&d_out[..n * o], n, o, &rec.head.weight, h, &mut cache.d_h);
    cache.d_features.resize(n * f, 0.0);
    rec.lstm.backward_sequences(
        &cache.features,
        resets,
        &cache.d_h,
        &mut cache.lstm,
        &mut rec_grad.lstm,
        &mut cache.d_features,
    );
    encoder.activation.backprop_slice(
        cache.encoder.output(),
        &cache.features,
        &mut cache.d_features,
    );
    encoder.backward(obs, &cache.d_features, &mut cache.encoder, encoder_grad);
}
