//! ONNX model files as aero reads them before handing them to ONNX Runtime: protobuf
//! decoding and the ML-Agents interface inspection.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(model) = aero::onnx::inspect::decode_model(data, "fuzz.onnx") {
        if let Some(graph) = &model.graph {
            for output in &graph.output {
                let _ = aero::onnx::inspect::multinomial_sources(graph, &output.name);
            }
        }
        let _ = aero::onnx::inspect::with_extra_outputs(
            data,
            &["deterministic_continuous_actions".to_string()],
        );
    }
});
