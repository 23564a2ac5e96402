//! The Unity ML-Agents model interface (versions 2 and 3) of an ONNX policy, read from the
//! model file alone, without ONNX Runtime: observation inputs, how the deterministic action
//! is read, action masks, recurrent memory and the interface version.

use std::borrow::Cow;

use super::inspect;
use super::proto::{GraphProto, TensorProto, DATA_TYPE_FLOAT, DATA_TYPE_INT64};
use crate::rl::ActionSpace;
use crate::Error;

/// Deterministic continuous actions, float32 `[batch, n]`.
pub const DETERMINISTIC_CONTINUOUS: &str = "deterministic_continuous_actions";
/// Deterministic discrete actions, int64 `[batch, branches]`.
pub const DETERMINISTIC_DISCRETE: &str = "deterministic_discrete_actions";
/// Recurrent memory input, float32 `[batch, 1, memory_size]`.
pub const RECURRENT_IN: &str = "recurrent_in";
/// Recurrent memory output, the same shape as [`RECURRENT_IN`].
pub const RECURRENT_OUT: &str = "recurrent_out";
/// Allowed discrete actions, float32 `[batch, sum of branch sizes]`.
pub const ACTION_MASKS: &str = "action_masks";

/// How the deterministic action is read from the model.
#[derive(Debug, Clone, PartialEq)]
pub enum Head {
    /// [`DETERMINISTIC_CONTINUOUS`], float32 `[batch, size]`.
    Continuous { size: usize },
    /// [`DETERMINISTIC_DISCRETE`], int64 `[batch, branches]`.
    DiscreteIndices { branches: Vec<usize> },
    /// Models that only sample (`discrete_actions` from Multinomial, as older ML-Agents
    /// exports): `outputs` are the masked log-probabilities of each branch, whose argmax is
    /// the action.
    DiscreteLogProbs {
        branches: Vec<usize>,
        outputs: Vec<String>,
    },
}

/// The interface of an ML-Agents policy model.
#[derive(Debug, Clone, PartialEq)]
pub struct Interface {
    /// `(name, width)` of each observation input `obs_0`, `obs_1`, …, in index order; one
    /// flat observation is their concatenation.
    pub observation_inputs: Vec<(String, usize)>,
    /// How actions are read.
    pub head: Head,
    /// `(name, width)` of [`ACTION_MASKS`], when the model has it.
    pub masks: Option<(String, usize)>,
    /// Floats of recurrent memory per agent (0 without memory).
    pub memory_size: usize,
    /// The declared interface version (`version_number`, 2 or 3).
    pub api_version: f32,
}

impl Interface {
    /// Floats in one flat observation.
    pub fn observation_size(&self) -> usize {
        self.observation_inputs.iter().map(|o| o.1).sum()
    }

    /// The action space.
    pub fn action_space(&self) -> ActionSpace {
        match &self.head {
            Head::Continuous { size } => ActionSpace::Continuous(*size),
            Head::DiscreteIndices { branches } | Head::DiscreteLogProbs { branches, .. } => {
                ActionSpace::Discrete(branches.clone())
            }
        }
    }

    /// The outputs an inference run needs: the action head's, then [`RECURRENT_OUT`] with
    /// memory.
    pub fn run_outputs(&self) -> Vec<&str> {
        let mut names: Vec<&str> = match &self.head {
            Head::Continuous { .. } => vec![DETERMINISTIC_CONTINUOUS],
            Head::DiscreteIndices { .. } => vec![DETERMINISTIC_DISCRETE],
            Head::DiscreteLogProbs { outputs, .. } => outputs.iter().map(String::as_str).collect(),
        };
        if self.memory_size > 0 {
            names.push(RECURRENT_OUT);
        }
        names
    }

    /// The model to run: `bytes` unchanged, or, for [`Head::DiscreteLogProbs`], with the
    /// sampled log-probabilities as extra graph outputs.
    pub fn session_model<'a>(&self, bytes: &'a [u8]) -> Cow<'a, [u8]> {
        match &self.head {
            Head::DiscreteLogProbs { outputs, .. } => {
                Cow::Owned(inspect::with_extra_outputs(bytes, outputs))
            }
            _ => Cow::Borrowed(bytes),
        }
    }
}

/// Reads the ML-Agents interface of the encoded model `bytes` (`origin` names it in errors):
/// [`Error::Format`] when it is not an ML-Agents policy or contradicts itself,
/// [`Error::Unsupported`] for interface features aero does not run (visual observations,
/// sampled-only continuous actions, other interface versions, extra inputs).
pub fn parse(bytes: &[u8], origin: &str) -> crate::Result<Interface> {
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
    let head = action_head(graph, &outputs, origin)?;
    let (observation_inputs, masks, memory_width) = inputs(graph, origin)?;

    let constant = |name: &str| -> crate::Result<Vec<f32>> {
        constant_values(graph, name).ok_or_else(|| {
            Error::Unsupported(format!(
                "{origin}: output `{name}` is not a constant (an initializer or Constant node); \
                 aero reads the interface constants without running the model"
            ))
        })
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
    let head = match head {
        Head::Continuous { .. } => {
            let shape = constant("continuous_action_output_shape")?;
            let size = shape.first().copied().unwrap_or(0.0) as usize;
            if size == 0 {
                return Err(format(format!(
                    "continuous_action_output_shape {shape:?} declares no actions"
                )));
            }
            Head::Continuous { size }
        }
        Head::DiscreteIndices { .. } | Head::DiscreteLogProbs { .. } => {
            let shape = constant("discrete_action_output_shape")?;
            let branches: Vec<usize> = shape.iter().map(|s| *s as usize).collect();
            if branches.is_empty() || branches.contains(&0) {
                return Err(format(format!("discrete_action_output_shape {shape:?}")));
            }
            let total: usize = branches.iter().sum();
            if let Some((_, width)) = &masks {
                if *width != total {
                    return Err(format(format!(
                        "action_masks has {width} columns for branches {branches:?}"
                    )));
                }
            }
            match head {
                Head::DiscreteLogProbs { outputs, .. } => {
                    if branches.len() != outputs.len() {
                        return Err(format(format!(
                            "{} sampled branches but discrete_action_output_shape lists {}",
                            outputs.len(),
                            branches.len()
                        )));
                    }
                    Head::DiscreteLogProbs { branches, outputs }
                }
                _ => Head::DiscreteIndices { branches },
            }
        }
    };
    Ok(Interface {
        observation_inputs,
        head,
        masks,
        memory_size,
        api_version: version,
    })
}

/// Which output gives the deterministic action (sizes are filled in later).
fn action_head(graph: &GraphProto, outputs: &[&str], origin: &str) -> crate::Result<Head> {
    let format = |message: String| Error::Format {
        path: origin.to_owned(),
        message,
    };
    if outputs.contains(&DETERMINISTIC_CONTINUOUS) {
        Ok(Head::Continuous { size: 0 })
    } else if outputs.contains(&DETERMINISTIC_DISCRETE) {
        Ok(Head::DiscreteIndices {
            branches: Vec::new(),
        })
    } else if outputs.contains(&"discrete_actions") {
        let sources = inspect::multinomial_sources(graph, "discrete_actions").ok_or_else(|| {
            format(
                "`discrete_actions` is not sampled by Multinomial and there is no deterministic \
                 output"
                    .into(),
            )
        })?;
        Ok(Head::DiscreteLogProbs {
            branches: Vec::new(),
            outputs: sources,
        })
    } else if outputs.contains(&"continuous_actions") {
        Err(Error::Unsupported(format!(
            "{origin}: only sampled `continuous_actions`, no `{DETERMINISTIC_CONTINUOUS}` output"
        )))
    } else {
        Err(format(format!(
            "not an ML-Agents policy: no action output (outputs: {outputs:?})"
        )))
    }
}

/// Observation inputs in index order, the action masks and the recurrent memory's width,
/// from the graph's inputs (initializers listed as inputs by older IR versions excluded).
// Three results named in the doc comment; a struct for one private caller would add nothing.
#[allow(clippy::type_complexity)]
fn inputs(
    graph: &GraphProto,
    origin: &str,
) -> crate::Result<(Vec<(String, usize)>, Option<(String, usize)>, Option<usize>)> {
    let format = |message: String| Error::Format {
        path: origin.to_owned(),
        message,
    };
    let mut observation_inputs: Vec<(usize, String, usize)> = Vec::new();
    let (mut masks, mut memory_width) = (None, None);
    let is_initializer = |name: &str| graph.initializer.iter().any(|t| t.name == name);
    for input in graph.input.iter().filter(|i| !is_initializer(&i.name)) {
        let dims = input.tensor_shape().map(|(_, d)| d).unwrap_or_default();
        let fixed = |k: usize| {
            dims.get(k)
                .copied()
                .flatten()
                .filter(|d| *d > 0)
                .map(|d| d as usize)
        };
        let shape: Vec<i64> = dims.iter().map(|d| d.unwrap_or(-1)).collect();
        let name = input.name.as_str();
        if let Some(index) = name
            .strip_prefix("obs_")
            .and_then(|i| i.parse::<usize>().ok())
        {
            match (dims.len(), fixed(1)) {
                (2, Some(width)) => observation_inputs.push((index, name.to_owned(), width)),
                _ => {
                    return Err(Error::Unsupported(format!(
                        "{origin}: observation input {name} has shape {shape:?}; only vector \
                         observations [batch, n] are supported"
                    )))
                }
            }
        } else if name == ACTION_MASKS {
            let width = fixed(1).ok_or_else(|| format(format!("{name} has shape {shape:?}")))?;
            masks = Some((name.to_owned(), width));
        } else if name == RECURRENT_IN {
            match (dims.len(), fixed(2)) {
                (3, Some(width)) => memory_width = Some(width),
                _ => {
                    return Err(format(format!(
                        "{name} has shape {shape:?}, expected [batch, 1, memory]"
                    )))
                }
            }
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
    let observation_inputs = observation_inputs
        .into_iter()
        .map(|(_, name, width)| (name, width))
        .collect();
    Ok((observation_inputs, masks, memory_width))
}

/// The values of graph value `name` when it is a constant: an initializer or a `Constant`
/// node's `value`, possibly behind Identity nodes (how ML-Agents and aero export the
/// interface constants).
fn constant_values(graph: &GraphProto, name: &str) -> Option<Vec<f32>> {
    let mut name = name.to_owned();
    for _ in 0..8 {
        if let Some(t) = graph.initializer.iter().find(|t| t.name == name) {
            return tensor_values(t);
        }
        let node = graph.node.iter().find(|n| n.output.contains(&name))?;
        match node.op_type.as_str() {
            "Identity" => name = node.input.first()?.clone(),
            "Constant" => {
                let value = node.attribute.iter().find(|a| a.name == "value")?;
                return tensor_values(value.t.as_ref()?);
            }
            _ => return None,
        }
    }
    None
}

/// A float32 or int64 tensor's values as f32.
fn tensor_values(t: &TensorProto) -> Option<Vec<f32>> {
    match t.data_type {
        DATA_TYPE_FLOAT if !t.float_data.is_empty() => Some(t.float_data.clone()),
        DATA_TYPE_FLOAT => Some(
            t.raw_data
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        ),
        DATA_TYPE_INT64 if !t.int64_data.is_empty() => {
            Some(t.int64_data.iter().map(|&v| v as f32).collect())
        }
        DATA_TYPE_INT64 => Some(
            t.raw_data
                .chunks_exact(8)
                .map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes")) as f32)
                .collect(),
        ),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::onnx::policy_model;
    use crate::onnx::proto::{Dimension, ModelProto, ValueInfoProto};
    use crate::rl::{Activation, Policy};
    use prost::Message;

    fn policy(space: ActionSpace) -> Policy {
        Policy::init(5, space, &[8], Activation::Tanh, 3).unwrap()
    }

    fn encoded(model: &ModelProto) -> Vec<u8> {
        model.encode_to_vec()
    }

    #[test]
    fn exported_policies_declare_their_interface() {
        let bytes = encoded(&policy_model(&policy(ActionSpace::Continuous(2))).unwrap());
        let i = parse(&bytes, "c.onnx").unwrap();
        assert_eq!(i.observation_inputs, [("obs_0".to_owned(), 5)]);
        assert_eq!(i.observation_size(), 5);
        assert_eq!(i.action_space(), ActionSpace::Continuous(2));
        assert_eq!(i.head, Head::Continuous { size: 2 });
        assert_eq!(
            (i.memory_size, i.masks.is_some(), i.api_version),
            (0, false, 3.0)
        );
        assert_eq!(i.run_outputs(), [DETERMINISTIC_CONTINUOUS]);
        assert!(matches!(i.session_model(&bytes), Cow::Borrowed(_)));

        let bytes = encoded(&policy_model(&policy(ActionSpace::Discrete(vec![3, 2]))).unwrap());
        let i = parse(&bytes, "d.onnx").unwrap();
        assert_eq!(i.action_space(), ActionSpace::Discrete(vec![3, 2]));
        assert_eq!(i.masks, Some((ACTION_MASKS.to_owned(), 5)));
    }

    /// `model` with graph output `name`'s initializer (behind its Identity) set to `values`.
    fn with_constant(mut model: ModelProto, name: &str, values: &[f32]) -> ModelProto {
        let graph = model.graph.as_mut().unwrap();
        let source = graph
            .node
            .iter()
            .find(|n| n.output.iter().any(|o| o == name))
            .unwrap()
            .input[0]
            .clone();
        let t = graph
            .initializer
            .iter_mut()
            .find(|t| t.name == source)
            .unwrap();
        t.dims = vec![values.len() as i64];
        t.raw_data = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        model
    }

    fn error(model: &ModelProto) -> String {
        parse(&encoded(model), "m.onnx").unwrap_err().to_string()
    }

    #[test]
    fn contradictions_and_unsupported_features_are_named() {
        let base = policy_model(&policy(ActionSpace::Discrete(vec![3, 2]))).unwrap();
        let e = error(&with_constant(base.clone(), "version_number", &[4.0]));
        assert!(e.contains("version 4"), "{e}");
        let e = error(&with_constant(base.clone(), "memory_size", &[16.0]));
        assert!(e.contains("memory_size 16"), "{e}");
        let e = error(&with_constant(
            base.clone(),
            "discrete_action_output_shape",
            &[4.0, 2.0],
        ));
        assert!(e.contains("action_masks has 5 columns"), "{e}");

        let mut visual = base.clone();
        let input = &mut visual.graph.as_mut().unwrap().input[0];
        *input = ValueInfoProto::tensor(
            &input.name.clone(),
            DATA_TYPE_FLOAT,
            vec![
                Dimension::symbolic("batch"),
                Dimension::fixed(84),
                Dimension::fixed(84),
                Dimension::fixed(3),
            ],
        );
        let e = error(&visual);
        assert!(e.contains("only vector observations"), "{e}");

        let mut unnamed = base.clone();
        unnamed
            .graph
            .as_mut()
            .unwrap()
            .output
            .retain(|o| o.name != "memory_size");
        assert!(error(&unnamed).contains("no output `memory_size`"));
        assert!(parse(b"not a model", "x.onnx").is_err());
    }
}
