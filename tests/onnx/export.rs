//! Exported policies pass `onnx.checker.check_model(full_check=True)`, carry the ML-Agents
//! interface, and ONNX Runtime (Python) computes the same deterministic actions as a plain
//! forward pass; sampled actions follow the policy's distribution.

use crate::common::onnx as support;

use aero::onnx::write_policy_onnx;
use aero::rl::{ActionSpace, Activation, Policy};
use support::{
    python, random_policy, read_f32, reference_act, run_python, scratch, write_f32, Rng,
};

const OBSERVATIONS: usize = 1024;

fn check(name: &str, policy: &Policy) {
    let Some(python) = python() else { return };
    let dir = scratch(&format!("onnx_export_{name}"));
    let model = dir.join("policy.onnx");
    write_policy_onnx(policy, &model).unwrap();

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
        let expected = reference_act(policy, o);
        let mut native = vec![0.0; act];
        policy.act_deterministic(o, &mut native).unwrap();
        assert!(
            support::max_abs_diff(&expected, &native) <= 1e-5,
            "{name} row {row}: reference vs native"
        );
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
    let p = random_policy(
        1,
        8,
        &[16, 16],
        ActionSpace::Continuous(2),
        Activation::Swish,
    );
    check("continuous_swish_small", &p);
}

#[test]
fn continuous_tanh_paper_size() {
    let p = random_policy(
        2,
        133,
        &[128, 128],
        ActionSpace::Continuous(128),
        Activation::Tanh,
    );
    check("continuous_tanh_paper", &p);
}

#[test]
fn continuous_single_layer() {
    let p = random_policy(3, 5, &[], ActionSpace::Continuous(3), Activation::Tanh);
    check("continuous_single_layer", &p);
}

#[test]
fn discrete_one_branch() {
    let p = random_policy(
        4,
        6,
        &[32],
        ActionSpace::Discrete(vec![4]),
        Activation::Swish,
    );
    check("discrete_one_branch", &p);
}

#[test]
fn discrete_three_branches() {
    let p = random_policy(
        5,
        20,
        &[64, 64],
        ActionSpace::Discrete(vec![3, 1, 5]),
        Activation::Tanh,
    );
    check("discrete_three_branches", &p);
}

#[test]
fn invalid_policies_are_rejected() {
    let mut p = random_policy(6, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    p.log_std.push(0.0);
    let err = aero::onnx::policy_model(&p).unwrap_err();
    assert!(matches!(err, aero::Error::InvalidArgument(_)), "{err}");

    let mut p = random_policy(6, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    p.actor.layers[0].weight[3] = f32::NAN;
    let err = aero::onnx::policy_model(&p).unwrap_err();
    assert!(matches!(err, aero::Error::Numerical(_)), "{err}");

    let mut p = random_policy(6, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    p.actor.layers.remove(0);
    let err = aero::onnx::policy_model(&p).unwrap_err();
    assert!(matches!(err, aero::Error::InvalidArgument(_)), "{err}");

    let p = random_policy(6, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    let err = write_policy_onnx(&p, std::path::Path::new("/nonexistent-dir/x.onnx")).unwrap_err();
    assert!(matches!(err, aero::Error::Io { .. }), "{err}");
}

/// The ML-Agents reference models' interfaces, read from the files without ONNX Runtime.
#[test]
fn mlagents_reference_interfaces_parse_without_onnx_runtime() {
    use aero::onnx::interface::{parse, Head, ACTION_MASKS};
    let read = |path: &std::path::Path| parse(&std::fs::read(path).unwrap(), "model").unwrap();
    let Some(ball) = support::mlagents_model("3DBall.onnx") else {
        return;
    };
    let i = read(&ball);
    assert_eq!(i.observation_inputs, [("obs_0".to_owned(), 8)]);
    assert_eq!(i.head, Head::Continuous { size: 2 });
    assert_eq!(
        (i.memory_size, i.masks.is_none(), i.api_version),
        (0, true, 3.0)
    );
    let Some(hallway) = support::mlagents_model("Hallway.onnx") else {
        return;
    };
    let i = read(&hallway);
    let widths: Vec<usize> = i.observation_inputs.iter().map(|o| o.1).collect();
    assert_eq!(widths, [105, 3]);
    assert_eq!(i.action_space(), ActionSpace::Discrete(vec![5]));
    // Hallway only samples: the deterministic action is the argmax of the sampled branch.
    assert!(matches!(&i.head, Head::DiscreteLogProbs { outputs, .. } if outputs.len() == 1));
    assert_eq!(i.masks, Some((ACTION_MASKS.to_owned(), 5)));
    assert_eq!(i.memory_size, 128);
}
