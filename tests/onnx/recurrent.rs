//! Recurrent policies exported to ONNX in ML-Agents' recurrent layout: onnx's checker with
//! full_check and the interface of Hallway.onnx; a 64-step rollout of several agents with
//! the memory carried from step to step agrees with the native policy within 1e-5 in ONNX
//! Runtime (Python) and through the C ABI (`aero_policy_act` on the ONNX model,
//! `aero_policy_act_recurrent` on both); `aero_policy_act` on a native recurrent policy fails.

use crate::common::onnx as support;

use std::ffi::{CStr, CString};
use std::path::Path;

use aero::ffi::*;
use aero::onnx::write_policy_onnx;
use aero::rl::{CartPoleNoVel, Env, Pendulum, Policy, Trainer, TrainerConfig};
use support::*;

const STEPS: usize = 64;
const AGENTS: usize = 3;

fn config(preset: &str) -> TrainerConfig {
    let mut c = TrainerConfig::preset(preset).unwrap();
    c.buffer_size = 256;
    c.batch_size = 128;
    c.num_epoch = 2;
    c.hidden_units = 24;
    c.memory_size = 20;
    c.sequence_length = 16;
    c
}

/// A recurrent policy after two updates (trained weights, a non-trivial normaliser).
fn trained<E: Env>(preset: &str, envs: Vec<E>) -> Policy {
    let mut t = Trainer::new(config(preset), envs, 5).unwrap();
    let target = 2 * t.steps_per_update();
    t.train(target, &mut |_| true).unwrap();
    let p = t.policy();
    assert_eq!(p.memory_size(), 20);
    p
}

/// Observations `[step][agent][obs]` and the native rollout: actions and memories after each
/// step, each agent carrying its own memory from zeros.
fn native_rollout(p: &Policy, seed: u64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut rng = Rng::new(seed);
    let (n, a, m) = (p.observation_size, p.action_space.len(), p.memory_size());
    let obs = rng.vec(STEPS * AGENTS * n, -2.0, 2.0);
    let mut memory = vec![0.0f32; AGENTS * m];
    let (mut actions, mut memories) = (Vec::new(), Vec::new());
    for step in obs.chunks(AGENTS * n) {
        for (k, o) in step.chunks(n).enumerate() {
            let m_in = memory[k * m..(k + 1) * m].to_vec();
            let mut action = vec![0.0; a];
            p.act_deterministic_with_memory(o, &m_in, &mut memory[k * m..(k + 1) * m], &mut action)
                .unwrap();
            actions.extend(action);
        }
        memories.extend(&memory);
    }
    (obs, actions, memories)
}

fn c_path(path: &Path) -> CString {
    CString::new(path.to_str().unwrap()).unwrap()
}

fn last_error() -> String {
    // SAFETY: never NULL, valid until the next call on this thread.
    unsafe { CStr::from_ptr(aero_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn load(path: &Path) -> *mut AeroPolicy {
    let mut p = std::ptr::null_mut();
    // SAFETY: a NUL-terminated path and a valid out-pointer.
    let status = unsafe { aero_policy_load(c_path(path).as_ptr(), Some(&mut p)) };
    assert_eq!(status, AERO_OK, "{}", last_error());
    p
}

/// `aero_policy_act_recurrent` over the rollout with caller-held memory (updated in place).
fn c_rollout_recurrent(
    p: *mut AeroPolicy,
    obs: &[f32],
    n: usize,
    a: usize,
) -> (Vec<f32>, Vec<f32>) {
    // SAFETY: a live handle used by this thread only.
    let handle = unsafe { &*p };
    let mut m = 0u32;
    assert_eq!(aero_policy_memory_size(Some(handle), Some(&mut m)), AERO_OK);
    let m = m as usize;
    let mut memory = vec![0.0f32; AGENTS * m];
    let (mut actions, mut memories) = (Vec::new(), Vec::new());
    for step in obs.chunks(AGENTS * n) {
        let mut action = vec![0.0f32; AGENTS * a];
        let ptr = memory.as_mut_ptr();
        // SAFETY: every buffer is valid for its length; memory_out aliases memory_in, which
        // the function allows.
        let status = unsafe {
            aero_policy_act_recurrent(
                p,
                step.as_ptr(),
                step.len(),
                ptr,
                ptr,
                memory.len(),
                action.as_mut_ptr(),
                action.len(),
            )
        };
        assert_eq!(status, AERO_OK, "{}", last_error());
        actions.extend(action);
        memories.extend(&memory);
    }
    (actions, memories)
}

fn assert_close(what: &str, a: &[f32], b: &[f32]) {
    let d = max_abs_diff(a, b);
    assert!(d <= 1e-5, "{what}: max difference {d}");
}

fn check(name: &str, policy: &Policy) {
    let dir = scratch(&format!("onnx_recurrent_{name}"));
    let model = dir.join("policy.onnx");
    write_policy_onnx(policy, &model).unwrap();
    let (n, a) = (policy.observation_size, policy.action_space.len());
    let (obs, actions, memories) = native_rollout(policy, 17);

    // Native policy through the C ABI: plain acting fails clearly; acting with memory works.
    let native = dir.join("policy.safetensors");
    policy.save(&native).unwrap();
    let p = load(&native);
    let mut action = vec![0.0f32; a];
    // SAFETY: live handle, valid buffers.
    let status = unsafe { aero_policy_act(p, obs.as_ptr(), n, action.as_mut_ptr(), action.len()) };
    assert_eq!(status, AERO_ERROR_INVALID_ARGUMENT);
    assert!(
        last_error().contains("aero_policy_act_recurrent"),
        "{}",
        last_error()
    );
    let (c_actions, c_memories) = c_rollout_recurrent(p, &obs, n, a);
    assert_eq!(c_actions, actions, "{name}: C ABI native actions");
    assert_eq!(c_memories, memories, "{name}: C ABI native memory");
    // Wrong memory length, NaN memory, memoryless misuse: clear errors, nothing written.
    let mut memory = vec![0.0f32; policy.memory_size() + 1];
    let before = action.clone();
    // SAFETY: live handle, valid buffers.
    let status = unsafe {
        aero_policy_act_recurrent(
            p,
            obs.as_ptr(),
            n,
            memory.as_ptr(),
            memory.as_mut_ptr(),
            memory.len(),
            action.as_mut_ptr(),
            action.len(),
        )
    };
    assert_eq!(status, AERO_ERROR_INVALID_ARGUMENT);
    assert!(last_error().contains("memory_len"), "{}", last_error());
    memory.pop();
    memory[0] = f32::NAN;
    // SAFETY: as above.
    let status = unsafe {
        aero_policy_act_recurrent(
            p,
            obs.as_ptr(),
            n,
            memory.as_ptr(),
            memory.as_mut_ptr(),
            memory.len(),
            action.as_mut_ptr(),
            action.len(),
        )
    };
    assert_eq!(status, AERO_ERROR_INVALID_ARGUMENT);
    assert_eq!(action, before);
    assert!(memory[0].is_nan());
    // SAFETY: a live handle, released once.
    unsafe { aero_policy_free(p) };

    let Some(python) = python() else { return };
    let hallway = mlagents_model("Hallway.onnx");
    let mut args = vec![
        model.to_str().unwrap().to_owned(),
        policy.memory_size().to_string(),
    ];
    args.extend(hallway.map(|h| h.to_str().unwrap().to_owned()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_eq!(
        run_python(&python, "check_recurrent.py", &args).trim(),
        "ok"
    );

    let (ort_actions, ort_memory) =
        python_actions_memory(&python, &dir, &model, &obs, AGENTS, true);
    if matches!(policy.action_space, aero::rl::ActionSpace::Discrete(_)) {
        assert_eq!(ort_actions, actions, "{name}: ONNX Runtime actions");
    } else {
        assert_close(
            &format!("{name}: ONNX Runtime actions"),
            &ort_actions,
            &actions,
        );
    }
    assert_close(
        &format!("{name}: ONNX Runtime memory"),
        &ort_memory,
        &memories,
    );

    if init_ort().is_none() {
        return;
    }
    // The exported model through the C ABI: with the memory held by the handle
    // (`aero_policy_act`, one batch row per agent) and with caller-held memory.
    let p = load(&model);
    let mut held = Vec::new();
    for step in obs.chunks(AGENTS * n) {
        let mut action = vec![0.0f32; AGENTS * a];
        // SAFETY: live handle, valid buffers.
        let status = unsafe {
            aero_policy_act(
                p,
                step.as_ptr(),
                step.len(),
                action.as_mut_ptr(),
                action.len(),
            )
        };
        assert_eq!(status, AERO_OK, "{}", last_error());
        held.extend(action);
    }
    assert_close(&format!("{name}: aero_policy_act on ONNX"), &held, &actions);
    let (c_actions, c_memories) = c_rollout_recurrent(p, &obs, n, a);
    assert_close(
        &format!("{name}: act_recurrent on ONNX"),
        &c_actions,
        &actions,
    );
    assert_close(
        &format!("{name}: act_recurrent memory"),
        &c_memories,
        &memories,
    );
    // SAFETY: a live handle, released once.
    unsafe { aero_policy_free(p) };
}

#[test]
fn continuous_recurrent_policy_matches_in_onnx_runtime_and_the_c_abi() {
    let policy = trained("pendulum", (0..2).map(|_| Pendulum::new()).collect());
    check("pendulum", &policy);
}

#[test]
fn discrete_recurrent_policy_matches_in_onnx_runtime_and_the_c_abi() {
    let policy = trained(
        "cartpole-lstm",
        (0..2).map(|_| CartPoleNoVel::new()).collect(),
    );
    check("novel", &policy);
}

#[test]
fn memoryless_policies_refuse_recurrent_acting() {
    let policy = trained(
        "cartpole-lstm",
        (0..2).map(|_| CartPoleNoVel::new()).collect(),
    );
    let plain = Policy {
        memory: None,
        actor: aero::rl::Mlp::orthogonal(
            &[2, 8, 2],
            aero::rl::Activation::Tanh,
            1.0,
            1.0,
            &mut aero::rl::Rng::new(1),
        )
        .unwrap(),
        ..policy
    };
    let dir = scratch("onnx_recurrent_plain");
    let path = dir.join("plain.safetensors");
    plain.save(&path).unwrap();
    let p = load(&path);
    let (obs, mut memory, mut action) = ([0.0f32; 2], [0.0f32; 1], [0.0f32; 1]);
    // SAFETY: live handle, valid buffers.
    let status = unsafe {
        aero_policy_act_recurrent(
            p,
            obs.as_ptr(),
            2,
            memory.as_ptr(),
            memory.as_mut_ptr(),
            0,
            action.as_mut_ptr(),
            1,
        )
    };
    assert_eq!(status, AERO_ERROR_INVALID_ARGUMENT);
    assert!(last_error().contains("no memory"), "{}", last_error());
    let mut m = 7u32;
    // SAFETY: live handle.
    let policy = unsafe { &*p };
    assert_eq!(aero_policy_memory_size(Some(policy), Some(&mut m)), AERO_OK);
    assert_eq!(m, 0);
    // SAFETY: a live handle, released once.
    unsafe { aero_policy_free(p) };
}

/// The recurrent policy fixture the Python and C# binding tests and `act_recurrent.c` use.
const RECURRENT_FIXTURE: &str = "tests/onnx/recurrent_policy.safetensors";

#[test]
fn recurrent_fixture_is_current() {
    let path = repo().join(RECURRENT_FIXTURE);
    let expected = trained("pendulum", (0..2).map(|_| Pendulum::new()).collect());
    if std::env::var("AERO_UPDATE_FIXTURE").is_ok_and(|v| v == "1") {
        expected.save(&path).unwrap();
    }
    let loaded = Policy::load(&path).unwrap_or_else(|e| {
        panic!("{e}; regenerate with AERO_UPDATE_FIXTURE=1 cargo test --release --test onnx recurrent::recurrent_fixture_is_current")
    });
    assert_eq!(loaded, expected, "regenerate with AERO_UPDATE_FIXTURE=1");
}
