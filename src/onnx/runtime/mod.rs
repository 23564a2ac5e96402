//! ONNX Runtime inference of ML-Agents-interface policies (cargo feature `onnxruntime`).
//!
//! ONNX Runtime is a shared library loaded at run time ([`init`]; `ORT_DYLIB_PATH` when no
//! path is given) — building never downloads it. [`OnnxPolicy`] runs one model.

mod library;
mod policy;

pub use library::{init, loaded_library, ORT_DYLIB_PATH};
pub use policy::OnnxPolicy;
