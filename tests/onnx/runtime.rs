//! ONNX Runtime inference in Rust (`aero::onnx::runtime`) against ONNX Runtime in Python, on
//! ML-Agents' own models (3DBall: continuous; Hallway: discrete with LSTM memory and two
//! observation inputs) and on aero's exports; bad models and bad input.
#![cfg(feature = "onnxruntime")]

use crate::common::onnx as support;

use crate::common::design as design_common;

use aero::onnx::runtime::{init, OnnxPolicy};
use aero::onnx::{policy_onnx_bytes, write_policy_onnx};
use aero::rl::{ActionSpace, Activation};
use support::*;

/// Runtime, Python and a scratch directory, or None (skip).
fn setup(name: &str) -> Option<(std::path::PathBuf, std::path::PathBuf)> {
    let python = python()?;
    init_ort()?;
    Some((python, scratch(name)))
}

/// `policy.act` on every row one at a time, and in batches of `batch`.
fn act_rows(policy: &mut OnnxPolicy, obs: &[f32], batch: usize) -> Vec<f32> {
    let rows = obs.len() / policy.observation_size();
    let mut actions = vec![0.0; rows * policy.action_size()];
    let obs_chunk = batch * policy.observation_size();
    let act_chunk = batch * policy.action_size();
    for (o, a) in obs.chunks(obs_chunk).zip(actions.chunks_mut(act_chunk)) {
        policy.act(o, a).unwrap();
    }
    actions
}

#[test]
fn ball3d_matches_python_onnxruntime() {
    let Some(model) = mlagents_model("3DBall.onnx") else {
        return;
    };
    let Some((python, dir)) = setup("onnx_runtime_3dball") else {
        return;
    };
    let mut policy = OnnxPolicy::load(&model).unwrap();
    assert_eq!(policy.observation_size(), 8);
    assert_eq!(policy.action_space(), ActionSpace::Continuous(2));
    assert_eq!(policy.memory_size(), 0);
    assert_eq!(policy.api_version(), 3.0);

    let obs = Rng::new(7).vec(1024 * 8, -3.0, 3.0);
    let reference = python_actions(&python, &dir, &model, &obs, 1, false);
    let single = act_rows(&mut policy, &obs, 1);
    let batched = act_rows(&mut policy, &obs, 64);
    assert!(max_abs_diff(&single, &reference) <= 1e-5);
    assert!(max_abs_diff(&batched, &reference) <= 1e-5);
    assert!(
        reference.iter().any(|a| a.abs() > 0.05),
        "actions are not all ~0"
    );
}

#[test]
fn hallway_memory_is_carried_and_reset() {
    let Some(model) = mlagents_model("Hallway.onnx") else {
        return;
    };
    let Some((python, dir)) = setup("onnx_runtime_hallway") else {
        return;
    };
    let mut policy = OnnxPolicy::load(&model).unwrap();
    assert_eq!(policy.observation_widths(), vec![105, 3]);
    assert_eq!(policy.observation_size(), 108);
    assert_eq!(policy.action_space(), ActionSpace::Discrete(vec![5]));
    assert_eq!(policy.memory_size(), 128);

    // Ray-cast observations are mostly zero; the goal colour is one-hot.
    let steps = 60;
    let mut rng = Rng::new(11);
    let mut obs = Vec::with_capacity(steps * 108);
    for t in 0..steps {
        for _ in 0..105 {
            let hit = rng.uniform(0.0, 1.0) < 0.2;
            let value = rng.uniform(0.0, 1.0);
            obs.push(if hit { value } else { 0.0 });
        }
        obs.extend((0..3).map(|k| (k == t % 3) as u8 as f32));
    }
    let (carried, carried_memory) = python_actions_memory(&python, &dir, &model, &obs, 1, true);
    let (memoryless, _) = python_actions_memory(&python, &dir, &model, &obs, 1, false);
    assert_ne!(
        carried, memoryless,
        "memory must change some action, or the test proves nothing"
    );
    assert!(
        carried.iter().any(|a| *a != carried[0]),
        "actions vary: {carried:?}"
    );

    let mut ours = Vec::new();
    for (t, row) in obs.chunks(108).enumerate() {
        let mut a = [0.0];
        policy.act(row, &mut a).unwrap();
        ours.push(a[0]);
        let expected = &carried_memory[t * 128..(t + 1) * 128];
        assert!(
            max_abs_diff(policy.memory(), expected) <= 1e-5,
            "memory after step {t}"
        );
    }
    assert_eq!(ours, carried, "actions with memory carried between calls");
    policy.reset();
    assert!(policy.memory().iter().all(|m| *m == 0.0));
    let again = act_rows(&mut policy, &obs, 1);
    assert_eq!(again, carried, "reset clears the memory");

    let mut fresh_each_step = Vec::new();
    for row in obs.chunks(108) {
        policy.reset();
        let mut a = [0.0];
        policy.act(row, &mut a).unwrap();
        fresh_each_step.push(a[0]);
    }
    assert_eq!(fresh_each_step, memoryless);
}

#[test]
fn exported_policies_run_in_rust() {
    let Some((_, dir)) = setup("onnx_runtime_exported") else {
        return;
    };
    let cases = [
        random_policy(
            21,
            133,
            &[128, 128],
            ActionSpace::Continuous(128),
            Activation::Tanh,
        ),
        random_policy(
            22,
            10,
            &[32],
            ActionSpace::Discrete(vec![2, 4]),
            Activation::Swish,
        ),
    ];
    for (k, test_policy) in cases.iter().enumerate() {
        let path = dir.join(format!("policy{k}.onnx"));
        write_policy_onnx(test_policy, &path).unwrap();
        let mut policy = OnnxPolicy::load(&path).unwrap();
        assert_eq!(policy.observation_size(), test_policy.observation_size);
        assert_eq!(policy.action_space(), test_policy.action_space);
        let obs = Rng::new(5).vec(256 * test_policy.observation_size, -4.0, 4.0);
        let expected: Vec<f32> = obs
            .chunks(test_policy.observation_size)
            .flat_map(|o| reference_act(test_policy, o))
            .collect();
        assert!(max_abs_diff(&act_rows(&mut policy, &obs, 1), &expected) <= 1e-5);
        assert!(max_abs_diff(&act_rows(&mut policy, &obs, 64), &expected) <= 1e-5);
    }
}

#[test]
fn bad_models_and_input_are_errors() {
    let Some((_, dir)) = setup("onnx_runtime_bad") else {
        return;
    };

    let garbage = dir.join("garbage.onnx");
    std::fs::write(&garbage, b"\xff\xfe this is not a protobuf \x00\x01").unwrap();
    let err = OnnxPolicy::load(&garbage).unwrap_err();
    assert!(matches!(err, aero::Error::Format { .. }), "{err}");

    let test_policy = random_policy(31, 6, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    let bytes = policy_onnx_bytes(&test_policy).unwrap();
    for cut in [bytes.len() / 3, bytes.len() - 7] {
        let err = OnnxPolicy::from_bytes(&bytes[..cut], "truncated.onnx").unwrap_err();
        assert!(matches!(err, aero::Error::Format { .. }), "{err}");
    }

    // A valid ONNX model (Identity) without the ML-Agents outputs.
    let err = OnnxPolicy::from_bytes(&support::identity_model_bytes(&[1, 3]), "identity.onnx")
        .unwrap_err();
    assert!(err.to_string().contains("version_number"), "{err}");

    let missing = dir.join("missing.onnx");
    assert!(matches!(
        OnnxPolicy::load(&missing).unwrap_err(),
        aero::Error::Io { .. }
    ));

    let mut policy = OnnxPolicy::from_bytes(&bytes, "policy.onnx").unwrap();
    let mut action = [0.0; 2];
    let err = policy.act(&[0.0; 5], &mut action).unwrap_err();
    assert!(err.to_string().contains("multiple of 6"), "{err}");
    let err = policy.act(&[0.0; 6], &mut [0.0; 3]).unwrap_err();
    assert!(matches!(err, aero::Error::InvalidArgument(_)), "{err}");
    let err = policy
        .act(&[0.0, 1.0, f32::NAN, 0.0, 0.0, 0.0], &mut action)
        .unwrap_err();
    assert!(err.to_string().contains("NaN"), "{err}");
    policy.act(&[0.0; 6], &mut action).unwrap();
}

#[test]
fn wrong_runtime_library_is_unsupported() {
    // Bad paths first: in a fresh process (nextest) they reach the library probe; after a
    // successful load they are refused as a switch of library. Both name the path.
    let dir = scratch("onnx_runtime_library");
    let nowhere = dir.join("no-such-libonnxruntime.so");
    let err = init(Some(&nowhere)).unwrap_err();
    assert!(matches!(err, aero::Error::Unsupported(_)), "{err}");
    assert!(
        err.to_string().contains("no-such-libonnxruntime.so"),
        "{err}"
    );

    let fake = dir.join("libfake.so");
    std::fs::write(&fake, b"not a shared library").unwrap();
    let err = init(Some(&fake)).unwrap_err();
    assert!(matches!(err, aero::Error::Unsupported(_)), "{err}");
    assert!(err.to_string().contains("libfake.so"), "{err}");

    // The real library loads, and stays loaded.
    if init_ort().is_none() {
        return;
    }
    let loaded = aero::onnx::runtime::loaded_library().unwrap();
    assert_eq!(init(Some(&loaded)).unwrap(), loaded);
    assert_eq!(init(None).unwrap(), loaded);
}

/// `design::apply_policy` runs the ONNX export of a policy through `InferencePolicy` as it
/// runs the native policy: the same control grid, the same design up to ONNX Runtime's
/// rounding of the actions.
#[test]
fn apply_policy_runs_an_onnx_policy_like_the_native_one() {
    use aero::design::apply_policy;
    use aero::onnx::InferencePolicy;
    if init_ort().is_none() {
        return;
    }
    let dir = scratch("onnx_runtime_apply_policy");
    let (car, config) = (design_common::small_car(24), design_common::quick_config());
    let cells = config.env.grid_x * config.env.grid_y;
    let policy = random_policy(
        71,
        cells + aero::design::OBSERVATION_EXTRAS,
        &[16],
        ActionSpace::Continuous(cells),
        Activation::Tanh,
    );
    let onnx_path = dir.join("policy.onnx");
    write_policy_onnx(&policy, &onnx_path).unwrap();
    let mut native = InferencePolicy::native(policy).unwrap();
    let mut onnx = InferencePolicy::load(&onnx_path).unwrap();
    assert!(onnx.as_native().is_none());
    let from_native = apply_policy(&car, &config, &mut native).unwrap();
    let from_onnx = apply_policy(&car, &config, &mut onnx).unwrap();
    assert_eq!(from_native.len(), from_onnx.len());
    assert!(
        max_abs_diff(&from_native, &from_onnx) < 1e-4,
        "heights differ"
    );
    assert_ne!(from_native, car.heights(), "the policy changed the design");
}
