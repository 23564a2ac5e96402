//! Exported policies pass `onnx.checker.check_model(full_check=True)`, carry the ML-Agents
//! interface, and ONNX Runtime (Python) computes the same deterministic actions as a plain
//! forward pass; sampled actions follow the policy's distribution.

#[path = "onnx/support.rs"]
mod support;

use aero::onnx::{write_policy_onnx, HiddenActivation};
use aero::rl::ActionSpace;
use support::{python, read_f32, run_python, scratch, write_f32, Rng, TestPolicy};

const OBSERVATIONS: usize = 1024;

fn check(name: &str, policy: &TestPolicy) {
    let Some(python) = python() else { return };
    let dir = scratch(&format!("onnx_export_{name}"));
    let model = dir.join("policy.onnx");
    write_policy_onnx(&policy.view(), &model).unwrap();

    let mut rng = Rng::new(99);
    let obs = rng.vec(OBSERVATIONS * policy.observation_size, -4.0, 4.0);
    write_f32(&dir.join("obs.f32"), &obs);
    let (kind, branches, action_std) = match &policy.action_space {
        ActionSpace::Continuous(_) => {
            let std: Vec<f32> = policy.log_std.iter().map(|l| l.exp()).collect();
            ("continuous", Vec::new(), std)
        }
        ActionSpace::Discrete(b) => ("discrete", b.clone(), Vec::new()),
    };
    let spec = serde_json::json!({
        "model": model,
        "obs_path": dir.join("obs.f32"),
        "out_path": dir.join("out.f32"),
        "obs_size": policy.observation_size,
        "kind": kind,
        "act_size": policy.action_space.len(),
        "branches": branches,
        "action_std": action_std,
    });
    let spec_path = dir.join("spec.json");
    std::fs::write(&spec_path, spec.to_string()).unwrap();
    run_python(&python, "check_export.py", &[spec_path.to_str().unwrap()]);

    let ort_actions = read_f32(&dir.join("out.f32"));
    let act = policy.action_space.len();
    assert_eq!(ort_actions.len(), OBSERVATIONS * act);
    for (row, o) in obs.chunks(policy.observation_size).enumerate() {
        let expected = policy.reference_act(o);
        let got = &ort_actions[row * act..(row + 1) * act];
        for (e, g) in expected.iter().zip(got) {
            assert!(
                (e - g).abs() <= 1e-5,
                "{name} row {row}: reference {expected:?} vs ONNX Runtime {got:?}"
            );
        }
    }
}

#[test]
fn continuous_swish_small() {
    let p = TestPolicy::random(
        1,
        8,
        &[16, 16],
        ActionSpace::Continuous(2),
        HiddenActivation::Swish,
    );
    check("continuous_swish_small", &p);
}

#[test]
fn continuous_tanh_paper_size() {
    let p = TestPolicy::random(
        2,
        133,
        &[128, 128],
        ActionSpace::Continuous(128),
        HiddenActivation::Tanh,
    );
    check("continuous_tanh_paper", &p);
}

#[test]
fn continuous_single_layer() {
    let p = TestPolicy::random(
        3,
        5,
        &[],
        ActionSpace::Continuous(3),
        HiddenActivation::Tanh,
    );
    check("continuous_single_layer", &p);
}

#[test]
fn discrete_one_branch() {
    let p = TestPolicy::random(
        4,
        6,
        &[32],
        ActionSpace::Discrete(vec![4]),
        HiddenActivation::Swish,
    );
    check("discrete_one_branch", &p);
}

#[test]
fn discrete_three_branches() {
    let p = TestPolicy::random(
        5,
        20,
        &[64, 64],
        ActionSpace::Discrete(vec![3, 1, 5]),
        HiddenActivation::Tanh,
    );
    check("discrete_three_branches", &p);
}

#[test]
fn invalid_policies_are_rejected() {
    let mut p = TestPolicy::random(
        6,
        4,
        &[8],
        ActionSpace::Continuous(2),
        HiddenActivation::Tanh,
    );
    p.log_std.push(0.0);
    let err = aero::onnx::policy_model(&p.view()).unwrap_err();
    assert!(matches!(err, aero::Error::InvalidArgument(_)), "{err}");

    let mut p = TestPolicy::random(
        6,
        4,
        &[8],
        ActionSpace::Continuous(2),
        HiddenActivation::Tanh,
    );
    p.layers[0].2[3] = f32::NAN;
    let err = aero::onnx::policy_model(&p.view()).unwrap_err();
    assert!(err.to_string().contains("NaN"), "{err}");

    let mut p = TestPolicy::random(
        6,
        4,
        &[8],
        ActionSpace::Continuous(2),
        HiddenActivation::Tanh,
    );
    p.layers.remove(0);
    let err = aero::onnx::policy_model(&p.view()).unwrap_err();
    assert!(err.to_string().contains("layer 0"), "{err}");

    let p = TestPolicy::random(
        6,
        4,
        &[8],
        ActionSpace::Continuous(2),
        HiddenActivation::Tanh,
    );
    let err =
        write_policy_onnx(&p.view(), std::path::Path::new("/nonexistent-dir/x.onnx")).unwrap_err();
    assert!(matches!(err, aero::Error::Io { .. }), "{err}");
}
