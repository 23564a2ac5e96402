//! Reading an ONNX model's graph without running it: where a sampled discrete action comes
//! from, and adding graph outputs to an encoded model.

use prost::Message;

use super::proto::{GraphProto, ModelProto, NodeProto, ValueInfoProto, DATA_TYPE_FLOAT};

/// Decode the model in `bytes` (`origin` names it in errors).
pub fn decode_model(bytes: &[u8], origin: &str) -> crate::Result<ModelProto> {
    let model = ModelProto::decode(bytes).map_err(|e| crate::Error::Format {
        path: origin.to_owned(),
        message: format!("not an ONNX model: {e}"),
    })?;
    if model.graph.is_none() {
        return Err(crate::Error::Format {
            path: origin.to_owned(),
            message: "not an ONNX model: no graph".into(),
        });
    }
    Ok(model)
}

/// For a model whose `output` (such as `discrete_actions`) is a Concat of Multinomial samples
/// (one per branch), or one Multinomial, the names of the tensors the Multinomials sample
/// from (masked log-probabilities per branch), in branch order. `None` when the output is
/// not built that way.
pub fn multinomial_sources(graph: &GraphProto, output: &str) -> Option<Vec<String>> {
    fn producer<'g>(graph: &'g GraphProto, name: &str) -> Option<&'g NodeProto> {
        graph
            .node
            .iter()
            .find(|n| n.output.iter().any(|o| o == name))
    }
    // Follow single-input pass-through nodes back to the sampling node.
    let sampled_from = |start: &str| -> Option<String> {
        let mut name = start.to_owned();
        for _ in 0..8 {
            let node = producer(graph, &name)?;
            match node.op_type.as_str() {
                "Multinomial" => return node.input.first().cloned(),
                "Identity" | "Cast" | "Reshape" | "Squeeze" | "Unsqueeze" => {
                    name = node.input.first()?.clone()
                }
                _ => return None,
            }
        }
        None
    };
    let node = producer(graph, output)?;
    if node.op_type == "Concat" {
        node.input.iter().map(|i| sampled_from(i)).collect()
    } else {
        sampled_from(output).map(|s| vec![s])
    }
}

/// `bytes` with float32 graph outputs `names` appended. Uses protobuf's merge rule (a message
/// field seen twice is merged, repeated fields concatenate), so every byte of the original
/// model is kept as it was.
pub fn with_extra_outputs(bytes: &[u8], names: &[String]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let extra = ModelProto {
        graph: Some(GraphProto {
            output: names
                .iter()
                .map(|name| {
                    let mut value = ValueInfoProto::tensor(name, DATA_TYPE_FLOAT, Vec::new());
                    // Unknown rank: drop the (empty) shape so the type says only "float tensor".
                    if let Some(t) = value.r#type.as_mut().and_then(|t| t.tensor_type.as_mut()) {
                        t.shape = None;
                    }
                    value
                })
                .collect(),
            ..GraphProto::default()
        }),
        ..ModelProto::default()
    };
    out.extend_from_slice(&extra.encode_to_vec());
    out
}
