//! An ML-Agents-interface ONNX policy run through ONNX Runtime: the session and its memory.
//! The interface itself is read by [`crate::onnx::interface`].

use std::borrow::Cow;
use std::path::Path;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::run_options::OutputSelector;
use ort::session::{HasSelectedOutputs, RunOptions, Session, SessionInputValue};
use ort::value::{DynValue, Tensor};

use super::library;
use crate::onnx::interface::{
    self, Head, Interface, DETERMINISTIC_CONTINUOUS, DETERMINISTIC_DISCRETE, RECURRENT_IN,
    RECURRENT_OUT,
};
use crate::rl::ActionSpace;
use crate::Error;

/// Recurrent state (`recurrent_in` → `recurrent_out`), carried between calls.
#[derive(Debug, Clone)]
struct Memory {
    /// Floats per agent (h then c of the LSTM).
    size: usize,
    /// Batch size the state was built for.
    batch: usize,
    /// `[batch][size]`.
    state: Vec<f32>,
}

/// A loaded ONNX policy with the Unity ML-Agents model interface (versions 2 and 3):
/// observation inputs `obs_0`, `obs_1`, … (fed from one flat observation vector, in order),
/// optional `action_masks` (fed all ones) and `recurrent_in`/`recurrent_out` memory.
///
/// Not for concurrent use: one policy is acted on by one thread at a time.
pub struct OnnxPolicy {
    session: Session,
    origin: String,
    /// `(name, width)` of each observation input, in index order.
    observation_inputs: Vec<(String, usize)>,
    observation_size: usize,
    head: Head,
    /// `(name, width)` of `action_masks`, when the model has it.
    masks: Option<(String, usize)>,
    memory: Option<Memory>,
    run_options: RunOptions<HasSelectedOutputs>,
    api_version: f32,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("origin", &self.origin)
            .field("observation_inputs", &self.observation_inputs)
            .field("head", &self.head)
            .field("memory_size", &self.memory_size())
            .finish()
    }
}

impl OnnxPolicy {
    /// Load the model at `path`. ONNX Runtime is loaded first if needed
    /// ([`init`](super::init) with no path: `$ORT_DYLIB_PATH`).
    pub fn load(path: &Path) -> crate::Result<Self> {
        let bytes = crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "ONNX model")?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }

    /// Load a model from its encoded bytes; `origin` names it in error messages. The
    /// interface is read from the file ([`interface::parse`]); the session is then checked
    /// by one run on zeros, so a model whose outputs do not match its declared interface
    /// fails here rather than on the first call.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> crate::Result<Self> {
        let interface = interface::parse(bytes, origin)?;
        let mut policy = Self::with_session(bytes, origin, interface)?;
        let mut actions = vec![0.0; policy.action_size()];
        policy.act(&vec![0.0; policy.observation_size], &mut actions)?;
        policy.reset();
        Ok(policy)
    }

    /// An ONNX Runtime session for the model `bytes` with the interface `interface`.
    fn with_session(bytes: &[u8], origin: &str, interface: Interface) -> crate::Result<Self> {
        library::init(None)?;
        let ort_error = |e: ort::Error| Error::Format {
            path: origin.to_owned(),
            message: format!("ONNX Runtime: {e}"),
        };
        let session = Session::builder()
            .and_then(|b| b.with_intra_threads(1))
            .and_then(|b| b.with_optimization_level(GraphOptimizationLevel::Level3))
            .and_then(|b| b.commit_from_memory(&interface.session_model(bytes)))
            .map_err(ort_error)?;
        let mut selector = OutputSelector::no_default();
        for name in interface.run_outputs() {
            selector = selector.with(name);
        }
        let run_options = RunOptions::new().map_err(ort_error)?.with_outputs(selector);
        let observation_size = interface.observation_size();
        let memory_size = interface.memory_size;
        Ok(OnnxPolicy {
            session,
            origin: origin.to_owned(),
            observation_inputs: interface.observation_inputs,
            observation_size,
            head: interface.head,
            masks: interface.masks,
            memory: (memory_size > 0).then(|| Memory {
                size: memory_size,
                batch: 1,
                state: vec![0.0; memory_size],
            }),
            run_options,
            api_version: interface.api_version,
        })
    }

    /// Length of one (flat) observation: the observation inputs' widths added up.
    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    /// Floats in one action: continuous actions, or one chosen index per discrete branch.
    pub fn action_size(&self) -> usize {
        self.action_space().len()
    }

    /// The model's action space.
    pub fn action_space(&self) -> ActionSpace {
        match &self.head {
            Head::Continuous { size } => ActionSpace::Continuous(*size),
            Head::DiscreteIndices { branches } | Head::DiscreteLogProbs { branches, .. } => {
                ActionSpace::Discrete(branches.clone())
            }
        }
    }

    /// Floats of recurrent memory per agent (0 without memory).
    pub fn memory_size(&self) -> usize {
        self.memory.as_ref().map_or(0, |m| m.size)
    }

    /// The recurrent memory after the last call, `[batch][memory_size]` (empty without memory).
    pub fn memory(&self) -> &[f32] {
        self.memory.as_ref().map_or(&[], |m| &m.state)
    }

    /// ML-Agents model interface version the model declares (`version_number`).
    pub fn api_version(&self) -> f32 {
        self.api_version
    }

    /// Widths of the observation inputs `obs_0`, `obs_1`, …, in order.
    pub fn observation_widths(&self) -> Vec<usize> {
        self.observation_inputs.iter().map(|o| o.1).collect()
    }

    /// Replace the recurrent memory by `state` (`batch` rows of
    /// [`memory_size`](Self::memory_size) floats), as if the previous call had had `batch`
    /// rows and returned `state`. Errors on a length mismatch or for a model without memory
    /// (unless `state` is empty).
    pub fn set_memory(&mut self, batch: usize, state: &[f32]) -> crate::Result<()> {
        match &mut self.memory {
            Some(memory) if state.len() == batch * memory.size => {
                memory.batch = batch;
                memory.state = state.to_vec();
                Ok(())
            }
            Some(memory) => Err(Error::invalid(format!(
                "memory of {} floats for {batch} agents of {} floats each",
                state.len(),
                memory.size
            ))),
            None if state.is_empty() => Ok(()),
            None => Err(Error::invalid("the model has no recurrent memory")),
        }
    }

    /// Clear the recurrent memory (start of an episode). No-op without memory.
    pub fn reset(&mut self) {
        if let Some(memory) = &mut self.memory {
            memory.state.fill(0.0);
        }
    }

    /// Deterministic actions for a batch: `observations` holds `batch` rows of
    /// [`observation_size`](Self::observation_size) floats, `actions` receives `batch` rows of
    /// [`action_size`](Self::action_size) (continuous: `clip(mean, -3, 3) / 3`; discrete: the
    /// chosen index per branch, as f32). All actions are allowed (masks of ones). Memory is
    /// carried from the previous call; a change of batch size restarts it from zeros.
    pub fn act(&mut self, observations: &[f32], actions: &mut [f32]) -> crate::Result<()> {
        let obs_size = self.observation_size;
        let act_size = self.action_size();
        if observations.is_empty() || !observations.len().is_multiple_of(obs_size) {
            return Err(Error::invalid(format!(
                "observation length {} is not a positive multiple of {obs_size}",
                observations.len()
            )));
        }
        let batch = observations.len() / obs_size;
        if actions.len() != batch * act_size {
            return Err(Error::invalid(format!(
                "action buffer holds {} floats; {batch} observation(s) need {}",
                actions.len(),
                batch * act_size
            )));
        }
        if let Some(k) = observations.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "observation value {k} is {}",
                observations[k]
            )));
        }
        if let Some(memory) = &mut self.memory {
            if memory.batch != batch {
                memory.state = crate::memory::zeroed_vec(batch * memory.size, "recurrent state")?;
                memory.batch = batch;
            }
        }
        let inputs = self.inputs(observations, batch)?;
        let origin = self.origin.as_str();
        let ort_error = |e: ort::Error| Error::Format {
            path: origin.to_owned(),
            message: format!("ONNX Runtime: {e}"),
        };
        let outputs = self
            .session
            .run_with_options(inputs, &self.run_options)
            .map_err(ort_error)?;
        let output = |name: &str| {
            outputs.get(name).ok_or_else(|| Error::Format {
                path: origin.to_owned(),
                message: format!("no output `{name}`"),
            })
        };
        match &self.head {
            Head::Continuous { .. } => {
                let values = float_values(
                    output(DETERMINISTIC_CONTINUOUS)?,
                    DETERMINISTIC_CONTINUOUS,
                    origin,
                )?;
                expect_len(
                    values.len(),
                    actions.len(),
                    DETERMINISTIC_CONTINUOUS,
                    origin,
                )?;
                actions.copy_from_slice(values);
            }
            Head::DiscreteIndices { .. } => {
                let value = output(DETERMINISTIC_DISCRETE)?;
                let (_, values) = value.try_extract_raw_tensor::<i64>().map_err(ort_error)?;
                expect_len(values.len(), actions.len(), DETERMINISTIC_DISCRETE, origin)?;
                for (a, v) in actions.iter_mut().zip(values) {
                    *a = *v as f32;
                }
            }
            Head::DiscreteLogProbs {
                branches,
                outputs: names,
            } => {
                for (b, (name, &size)) in names.iter().zip(branches).enumerate() {
                    let values = float_values(output(name)?, name, origin)?;
                    expect_len(values.len(), batch * size, name, origin)?;
                    for (row, logits) in values.chunks_exact(size).enumerate() {
                        actions[row * act_size + b] = argmax(logits) as f32;
                    }
                }
            }
        }
        if let Some(memory) = &mut self.memory {
            let values = float_values(output(RECURRENT_OUT)?, RECURRENT_OUT, origin)?;
            expect_len(values.len(), memory.state.len(), RECURRENT_OUT, origin)?;
            memory.state.copy_from_slice(values);
        }
        Ok(())
    }

    /// Session inputs for `batch` flat observation rows.
    fn inputs(
        &self,
        observations: &[f32],
        batch: usize,
    ) -> crate::Result<Vec<(Cow<'static, str>, SessionInputValue<'static>)>> {
        let mut inputs = Vec::with_capacity(self.observation_inputs.len() + 2);
        let tensor_error = |e: ort::Error| Error::Format {
            path: self.origin.clone(),
            message: format!("ONNX Runtime tensor: {e}"),
        };
        let mut offset = 0;
        for (name, width) in &self.observation_inputs {
            let mut data = crate::memory::with_capacity(batch * width, "ONNX observation batch")?;
            for row in observations.chunks_exact(self.observation_size) {
                data.extend_from_slice(&row[offset..offset + width]);
            }
            offset += width;
            let tensor = Tensor::from_array(([batch, *width], data)).map_err(tensor_error)?;
            inputs.push((Cow::Owned(name.clone()), tensor.into()));
        }
        if let Some((name, width)) = &self.masks {
            let mut ones = crate::memory::zeroed_vec(batch * width, "ONNX action masks")?;
            ones.fill(1.0f32);
            let tensor = Tensor::from_array(([batch, *width], ones)).map_err(tensor_error)?;
            inputs.push((Cow::Owned(name.clone()), tensor.into()));
        }
        if let Some(memory) = &self.memory {
            let mut state =
                crate::memory::with_capacity(batch * memory.size, "ONNX recurrent state")?;
            if memory.state.len() == batch * memory.size {
                state.extend_from_slice(&memory.state);
            } else {
                state.resize(batch * memory.size, 0.0);
            }
            let tensor =
                Tensor::from_array(([batch, 1, memory.size], state)).map_err(tensor_error)?;
            inputs.push((Cow::Borrowed(RECURRENT_IN), tensor.into()));
        }
        Ok(inputs)
    }
}

fn float_values<'a>(value: &'a DynValue, name: &str, origin: &str) -> crate::Result<&'a [f32]> {
    value
        .try_extract_raw_tensor::<f32>()
        .map(|(_, values)| values)
        .map_err(|e| Error::Format {
            path: origin.to_owned(),
            message: format!("output `{name}`: {e}"),
        })
}

fn expect_len(got: usize, expected: usize, name: &str, origin: &str) -> crate::Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::Format {
            path: origin.to_owned(),
            message: format!("output `{name}` has {got} values, expected {expected}"),
        })
    }
}

/// Index of the first largest value.
fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (k, v) in values.iter().enumerate() {
        if *v > values[best] {
            best = k;
        }
    }
    best
}
