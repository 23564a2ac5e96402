//! An ML-Agents-interface ONNX policy run through ONNX Runtime.

use std::borrow::Cow;
use std::path::Path;

use ort::session::builder::GraphOptimizationLevel;
use ort::session::run_options::OutputSelector;
use ort::session::{HasSelectedOutputs, RunOptions, Session, SessionInputValue};
use ort::value::{DynValue, Tensor};

use super::library;
use crate::onnx::inspect;
use crate::rl::ActionSpace;
use crate::Error;

/// How the deterministic action is read from the model.
#[derive(Debug, Clone)]
enum Head {
    /// `deterministic_continuous_actions`, float32 `[batch, n]`.
    Continuous { size: usize },
    /// `deterministic_discrete_actions`, int64 `[batch, branches]`.
    DiscreteIndices { branches: Vec<usize> },
    /// Models that only sample (`discrete_actions` from Multinomial, as older ML-Agents
    /// exports): the masked log-probabilities of each branch, argmax taken here.
    DiscreteLogProbs {
        branches: Vec<usize>,
        outputs: Vec<String>,
    },
}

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

const DETERMINISTIC_CONTINUOUS: &str = "deterministic_continuous_actions";
const DETERMINISTIC_DISCRETE: &str = "deterministic_discrete_actions";
const RECURRENT_IN: &str = "recurrent_in";
const RECURRENT_OUT: &str = "recurrent_out";
const ACTION_MASKS: &str = "action_masks";

impl OnnxPolicy {
    /// Load the model at `path`. ONNX Runtime is loaded first if needed
    /// ([`init`](super::init) with no path: `$ORT_DYLIB_PATH`).
    pub fn load(path: &Path) -> crate::Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }

    /// Load a model from its encoded bytes; `origin` names it in error messages.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> crate::Result<Self> {
        let format = |message: String| Error::Format {
            path: origin.to_owned(),
            message,
        };
        let model = inspect::decode_model(bytes, origin)?;
        let graph = model
            .graph
            .as_ref()
            .ok_or_else(|| format("no graph".into()))?;
        let outputs: Vec<&str> = graph.output.iter().map(|o| o.name.as_str()).collect();
        for required in ["version_number", "memory_size"] {
            if !outputs.contains(&required) {
                return Err(format(format!(
                    "not an ML-Agents policy: no output `{required}` (outputs: {outputs:?})"
                )));
            }
        }
        // Decide how deterministic actions are read; branch sizes are filled in below.
        let mut model_bytes = Cow::Borrowed(bytes);
        let mut head = if outputs.contains(&DETERMINISTIC_CONTINUOUS) {
            Head::Continuous { size: 0 }
        } else if outputs.contains(&DETERMINISTIC_DISCRETE) {
            Head::DiscreteIndices {
                branches: Vec::new(),
            }
        } else if outputs.contains(&"discrete_actions") {
            let sources = inspect::multinomial_sources(graph, "discrete_actions").ok_or_else(|| {
                format("`discrete_actions` is not sampled by Multinomial and there is no deterministic output".into())
            })?;
            model_bytes = Cow::Owned(inspect::with_extra_outputs(bytes, &sources));
            Head::DiscreteLogProbs {
                branches: Vec::new(),
                outputs: sources,
            }
        } else if outputs.contains(&"continuous_actions") {
            return Err(Error::Unsupported(format!(
                "{origin}: only sampled `continuous_actions`, no `{DETERMINISTIC_CONTINUOUS}` output"
            )));
        } else {
            return Err(format(format!(
                "not an ML-Agents policy: no action output (outputs: {outputs:?})"
            )));
        };

        library::init(None)?;
        let ort_error = |e: ort::Error| format(format!("ONNX Runtime: {e}"));
        let session = Session::builder()
            .and_then(|b| b.with_intra_threads(1))
            .and_then(|b| b.with_optimization_level(GraphOptimizationLevel::Level3))
            .and_then(|b| b.commit_from_memory(&model_bytes))
            .map_err(ort_error)?;

        let mut observation_inputs: Vec<(usize, String, usize)> = Vec::new();
        let mut masks = None;
        let mut memory_width = None;
        for input in &session.inputs {
            let dims = input
                .input_type
                .tensor_dimensions()
                .cloned()
                .unwrap_or_default();
            let fixed = |k: usize| dims.get(k).copied().filter(|d| *d > 0).map(|d| d as usize);
            let name = input.name.as_str();
            if let Some(index) = name
                .strip_prefix("obs_")
                .and_then(|i| i.parse::<usize>().ok())
            {
                match (dims.len(), fixed(1)) {
                    (2, Some(width)) => observation_inputs.push((index, name.to_owned(), width)),
                    _ => {
                        return Err(Error::Unsupported(format!(
                            "{origin}: observation input {name} has shape {dims:?}; only vector observations [batch, n] are supported"
                        )))
                    }
                }
            } else if name == ACTION_MASKS {
                let width = fixed(1).ok_or_else(|| format(format!("{name} has shape {dims:?}")))?;
                masks = Some((name.to_owned(), width));
            } else if name == RECURRENT_IN {
                let width = match (dims.len(), fixed(2)) {
                    (3, Some(w)) => w,
                    _ => {
                        return Err(format(format!(
                            "{name} has shape {dims:?}, expected [batch, 1, memory]"
                        )))
                    }
                };
                memory_width = Some(width);
            } else {
                return Err(Error::Unsupported(format!(
                    "{origin}: input `{name}` is not part of the ML-Agents interface"
                )));
            }
        }
        observation_inputs.sort();
        if observation_inputs.is_empty() {
            return Err(format("not an ML-Agents policy: no `obs_0` input".into()));
        }
        if observation_inputs.iter().enumerate().any(|(k, o)| o.0 != k) {
            return Err(format(
                "observation inputs are not numbered obs_0, obs_1, …".into(),
            ));
        }
        let observation_inputs: Vec<(String, usize)> = observation_inputs
            .into_iter()
            .map(|(_, name, width)| (name, width))
            .collect();
        let observation_size = observation_inputs.iter().map(|o| o.1).sum();

        let selected = match &head {
            Head::Continuous { .. } => vec![DETERMINISTIC_CONTINUOUS.to_owned()],
            Head::DiscreteIndices { .. } => vec![DETERMINISTIC_DISCRETE.to_owned()],
            Head::DiscreteLogProbs { outputs, .. } => outputs.clone(),
        };
        let mut selector = OutputSelector::no_default();
        for name in selected
            .iter()
            .map(String::as_str)
            .chain(memory_width.map(|_| RECURRENT_OUT))
        {
            selector = selector.with(name);
        }
        let run_options = RunOptions::new().map_err(ort_error)?.with_outputs(selector);

        let mut policy = OnnxPolicy {
            session,
            origin: origin.to_owned(),
            observation_inputs,
            observation_size,
            head: head.clone(),
            masks,
            memory: memory_width.map(|size| Memory {
                size,
                batch: 1,
                state: vec![0.0; size],
            }),
            run_options,
            api_version: 0.0,
        };

        // The interface constants are graph outputs: run once on zeros to read them.
        let zeros = vec![0.0; observation_size];
        let inputs = policy.inputs(&zeros, 1)?;
        let outputs = policy.session.run(inputs).map_err(ort_error)?;
        let constant = |name: &str| -> crate::Result<Vec<f32>> {
            let value = outputs
                .get(name)
                .ok_or_else(|| format(format!("no output `{name}`")))?;
            Ok(float_values(value, name, origin)?.to_vec())
        };
        let version = constant("version_number")?;
        let memory_size = constant("memory_size")?;
        let (Some(&version), Some(&memory_size)) = (version.first(), memory_size.first()) else {
            return Err(format("empty version_number or memory_size".into()));
        };
        if !(2.0..=3.0).contains(&version) {
            return Err(Error::Unsupported(format!(
                "{origin}: ML-Agents model interface version {version} (2 or 3 supported)"
            )));
        }
        let memory_size = memory_size as usize;
        if memory_size != memory_width.unwrap_or(0) {
            return Err(format(format!(
                "memory_size {memory_size} but recurrent_in holds {}",
                memory_width.unwrap_or(0)
            )));
        }
        match &mut head {
            Head::Continuous { size } => {
                let shape = constant("continuous_action_output_shape")?;
                *size = shape.first().copied().unwrap_or(0.0) as usize;
                let width = float_values(
                    outputs
                        .get(DETERMINISTIC_CONTINUOUS)
                        .ok_or_else(|| format("no deterministic output".into()))?,
                    DETERMINISTIC_CONTINUOUS,
                    origin,
                )?
                .len();
                if *size == 0 || width != *size {
                    return Err(format(format!(
                        "continuous_action_output_shape says {size} actions, {DETERMINISTIC_CONTINUOUS} has {width}"
                    )));
                }
            }
            Head::DiscreteIndices { branches } | Head::DiscreteLogProbs { branches, .. } => {
                let shape = constant("discrete_action_output_shape")?;
                *branches = shape.iter().map(|s| *s as usize).collect();
                if branches.is_empty() || branches.contains(&0) {
                    return Err(format(format!("discrete_action_output_shape {shape:?}")));
                }
                let total: usize = branches.iter().sum();
                if let Some((_, width)) = &policy.masks {
                    if *width != total {
                        return Err(format(format!(
                            "action_masks has {width} columns for branches {branches:?}"
                        )));
                    }
                }
            }
        }
        if let Head::DiscreteLogProbs {
            branches,
            outputs: sources,
        } = &head
        {
            if branches.len() != sources.len() {
                return Err(format(format!(
                    "{} sampled branches but discrete_action_output_shape lists {}",
                    sources.len(),
                    branches.len()
                )));
            }
        }
        drop(outputs);
        policy.head = head;
        policy.api_version = version;
        Ok(policy)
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
                memory.batch = batch;
                memory.state = vec![0.0; batch * memory.size];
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
            let mut data = Vec::with_capacity(batch * width);
            for row in observations.chunks_exact(self.observation_size) {
                data.extend_from_slice(&row[offset..offset + width]);
            }
            offset += width;
            let tensor = Tensor::from_array(([batch, *width], data)).map_err(tensor_error)?;
            inputs.push((Cow::Owned(name.clone()), tensor.into()));
        }
        if let Some((name, width)) = &self.masks {
            let tensor = Tensor::from_array(([batch, *width], vec![1.0f32; batch * width]))
                .map_err(tensor_error)?;
            inputs.push((Cow::Owned(name.clone()), tensor.into()));
        }
        if let Some(memory) = &self.memory {
            let state = if memory.state.len() == batch * memory.size {
                memory.state.clone()
            } else {
                vec![0.0; batch * memory.size]
            };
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
