//! ONNX Runtime inference (in progress).
