//! `aero export-onnx POLICY.safetensors OUT.onnx`.

use crate::common::onnx as support;

use std::process::Command;

use aero::rl::{ActionSpace, Activation};
use support::{random_policy, scratch};

#[test]
fn export_onnx_converts_a_saved_policy() {
    let dir = scratch("onnx_cli");
    let policy = random_policy(
        41,
        12,
        &[16, 16],
        ActionSpace::Continuous(3),
        Activation::Swish,
    );
    let saved = dir.join("policy.safetensors");
    policy.save(&saved).unwrap();
    let out = dir.join("policy.onnx");
    let run = Command::new(env!("CARGO_BIN_EXE_aero"))
        .arg("export-onnx")
        .arg(&saved)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["observation_size"], 12);
    // The file is exactly the in-library export of the same policy.
    let expected = aero::onnx::policy_onnx_bytes(&policy).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), expected);
    assert_eq!(summary["bytes"], expected.len());

    let run = Command::new(env!("CARGO_BIN_EXE_aero"))
        .arg("export-onnx")
        .arg(dir.join("missing.safetensors"))
        .arg(dir.join("x.onnx"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("missing.safetensors"));
    assert!(!dir.join("x.onnx").exists());
}
