//! The policy C API (`aero_policy_*`, `aero_ort_init`) called through its C ABI: native and
//! ONNX Runtime policies against ONNX Runtime in Python, the ML-Agents reference models, the
//! safetensors → ONNX round trip, bad input; and the C example `act.c` on both paths.

use crate::common::onnx as support;

use crate::common;

use std::ffi::{CStr, CString};
use std::path::Path;

use aero::ffi::*;
use aero::rl::{ActionSpace, Activation, CartPole, Env, Pendulum, Policy, Trainer, TrainerConfig};
use support::*;

/// The policy fixture `act.c` runs on in the C example tests.
const ACT_FIXTURE: &str = "tests/onnx/act_policy.safetensors";

fn act_fixture_policy() -> Policy {
    random_policy(
        2024,
        6,
        &[16, 16],
        ActionSpace::Continuous(2),
        Activation::Swish,
    )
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

/// An owned `AeroPolicy*`.
struct Handle(*mut AeroPolicy);

impl Handle {
    fn load(path: &Path) -> Result<Handle, (AeroStatus, String)> {
        let mut p = std::ptr::null_mut();
        // SAFETY: a NUL-terminated path and a valid out-pointer.
        let status = unsafe { aero_policy_load(c_path(path).as_ptr(), Some(&mut p)) };
        if status == AERO_OK {
            assert!(!p.is_null());
            Ok(Handle(p))
        } else {
            assert!(p.is_null(), "out written on failure");
            Err((status, last_error()))
        }
    }

    fn get(&self) -> &AeroPolicy {
        // SAFETY: a live handle from aero_policy_load, used by this thread only.
        unsafe { &*self.0 }
    }

    fn sizes(&self) -> (usize, usize) {
        let (mut obs, mut act) = (0, 0);
        assert_eq!(
            aero_policy_sizes(Some(self.get()), Some(&mut obs), Some(&mut act)),
            AERO_OK
        );
        (obs as usize, act as usize)
    }

    fn act_status(&self, obs: &[f32], action: &mut [f32]) -> AeroStatus {
        // SAFETY: both buffers are valid for their lengths.
        unsafe {
            aero_policy_act(
                self.0,
                obs.as_ptr(),
                obs.len(),
                action.as_mut_ptr(),
                action.len(),
            )
        }
    }

    /// Actions of all rows of `obs`, `batch` rows per call.
    fn act_rows(&self, obs: &[f32], batch: usize) -> Vec<f32> {
        let (obs_size, act_size) = self.sizes();
        let mut actions = vec![0.0; obs.len() / obs_size * act_size];
        for (o, a) in obs
            .chunks(batch * obs_size)
            .zip(actions.chunks_mut(batch * act_size))
        {
            let status = self.act_status(o, a);
            assert_eq!(status, AERO_OK, "{}", last_error());
        }
        actions
    }

    fn reset(&self) {
        // SAFETY: a live handle.
        assert_eq!(unsafe { aero_policy_reset(self.0) }, AERO_OK);
    }
}

impl Drop for Handle {
    fn drop(&mut self) {
        // SAFETY: the handle came from aero_policy_load and is released once.
        unsafe { aero_policy_free(self.0) };
    }
}

fn export(handle: &Handle, path: &Path) {
    // SAFETY: NUL-terminated path.
    let status = unsafe { aero_policy_export_onnx(Some(handle.get()), c_path(path).as_ptr()) };
    assert_eq!(status, AERO_OK, "{}", last_error());
}

#[cfg(feature = "onnxruntime")]
fn ort_ready() -> bool {
    init_ort().is_some()
}

/// Without the feature, ONNX paths are compiled out by design: skip them, even under
/// `AERO_TEST_ALL=1`.
#[cfg(not(feature = "onnxruntime"))]
fn ort_ready() -> bool {
    eprintln!("skipping the ONNX Runtime part: built without the onnxruntime feature");
    false
}

/// Exported policies: Python ONNX Runtime on the `.onnx` = `aero_policy_act` on the native
/// policy = `aero_policy_act` on the `.onnx`, on 1024 random observations, batches 1 and 64.
#[test]
fn exported_policies_agree_with_onnxruntime_through_the_c_abi() {
    let Some(python) = python() else { return };
    let cases = [
        (
            "continuous",
            random_policy(
                51,
                133,
                &[128, 128],
                ActionSpace::Continuous(128),
                Activation::Tanh,
            ),
        ),
        (
            "discrete",
            random_policy(
                52,
                17,
                &[64, 64],
                ActionSpace::Discrete(vec![3, 2, 4]),
                Activation::Swish,
            ),
        ),
    ];
    for (name, policy) in cases {
        let dir = scratch(&format!("onnx_c_api_export_{name}"));
        let saved = dir.join("policy.safetensors");
        policy.save(&saved).unwrap();
        let native = Handle::load(&saved).unwrap();
        assert_eq!(
            native.sizes(),
            (policy.observation_size, policy.action_space.len())
        );
        let model = dir.join("policy.onnx");
        export(&native, &model);

        let obs = Rng::new(77).vec(1024 * policy.observation_size, -4.0, 4.0);
        let reference = python_actions(&python, &dir, &model, &obs, 64, false);
        let single = native.act_rows(&obs, 1);
        let batched = native.act_rows(&obs, 64);
        // Batched rows may sum in another order than single rows: equal up to rounding.
        let batch_diff = max_abs_diff(&single, &batched);
        assert!(
            batch_diff <= 1e-5,
            "{name}: native batch 64 vs batch 1 differ by {batch_diff}"
        );
        assert!(
            max_abs_diff(&single, &reference) <= 1e-5,
            "{name}: native vs ONNX Runtime"
        );
        assert!(
            max_abs_diff(&batched, &reference) <= 1e-5,
            "{name}: native batch 64 vs ONNX Runtime"
        );
        if name == "discrete" {
            assert!(reference.iter().any(|a| *a > 0.0) && reference.contains(&0.0));
        }

        if ort_ready() {
            let onnx = Handle::load(&model).unwrap();
            assert_eq!(onnx.sizes(), native.sizes());
            assert!(max_abs_diff(&onnx.act_rows(&obs, 1), &reference) <= 1e-5);
            assert!(max_abs_diff(&onnx.act_rows(&obs, 64), &reference) <= 1e-5);
        }
    }
}

/// Train a small policy, save it as safetensors, export ONNX through the C ABI; both load
/// through the C ABI and act alike (continuous: Pendulum; discrete: CartPole).
#[test]
fn round_trip_trained_policy_safetensors_onnx() {
    if !ort_ready() {
        return;
    }
    let dir = scratch("onnx_c_api_round_trip");
    let pendulum = train_small("pendulum", (0..4).map(|_| Pendulum::new()).collect());
    let cartpole = train_small("cartpole", (0..4).map(|_| CartPole::new()).collect());
    for (name, policy) in [("pendulum", pendulum), ("cartpole", cartpole)] {
        let saved = dir.join(format!("{name}.safetensors"));
        policy.save(&saved).unwrap();
        let native = Handle::load(&saved).unwrap();
        let model = dir.join(format!("{name}.onnx"));
        export(&native, &model);
        let onnx = Handle::load(&model).unwrap();
        assert_eq!(onnx.sizes(), native.sizes());
        let obs_size = policy.observation_size;
        let obs = Rng::new(9).vec(500 * obs_size, -3.0, 3.0);
        let a = native.act_rows(&obs, 1);
        let b = onnx.act_rows(&obs, 1);
        assert!(max_abs_diff(&a, &b) <= 1e-5, "{name}");
        assert!(max_abs_diff(&onnx.act_rows(&obs, 64), &a) <= 1e-5, "{name}");
        let mut direct = vec![0.0; policy.action_space.len()];
        policy
            .act_deterministic(&obs[..obs_size], &mut direct)
            .unwrap();
        assert_eq!(&a[..direct.len()], &direct[..], "{name}");

        // Saving works for the native handle, is unsupported for the ONNX one.
        let resaved = dir.join(format!("{name}-again.safetensors"));
        // SAFETY: NUL-terminated paths.
        unsafe {
            assert_eq!(
                aero_policy_save(Some(native.get()), c_path(&resaved).as_ptr()),
                AERO_OK
            );
            let other = dir.join("x.safetensors");
            let status = aero_policy_save(Some(onnx.get()), c_path(&other).as_ptr());
            assert_eq!(status, AERO_ERROR_UNSUPPORTED);
        }
        assert!(last_error().contains("ONNX"), "{}", last_error());
        assert_eq!(Policy::load(&resaved).unwrap(), policy);
        // Exporting an ONNX-loaded policy writes its model back unchanged.
        let copy = dir.join(format!("{name}-copy.onnx"));
        export(&onnx, &copy);
        assert_eq!(
            std::fs::read(&copy).unwrap(),
            std::fs::read(&model).unwrap()
        );
    }
}

/// A few PPO updates with a small network.
fn train_small<E: Env>(preset: &str, envs: Vec<E>) -> Policy {
    let mut config = TrainerConfig::preset(preset).unwrap();
    config.buffer_size = 256;
    config.batch_size = 64;
    config.num_epoch = 2;
    config.hidden_units = 32;
    config.time_horizon = 16;
    let mut trainer = Trainer::new(config, envs, 5).unwrap();
    let target = 3 * trainer.steps_per_update();
    let mut updates = 0;
    trainer
        .train(target, &mut |_| {
            updates += 1;
            true
        })
        .unwrap();
    assert_eq!(updates, 3, "{preset}: trained");
    trainer.policy()
}

#[test]
fn mlagents_3dball_through_the_c_abi() {
    let Some(model) = mlagents_model("3DBall.onnx") else {
        return;
    };
    let Some(python) = python() else { return };
    if !ort_ready() {
        return;
    }
    let dir = scratch("onnx_c_api_3dball");
    let handle = Handle::load(&model).unwrap();
    assert_eq!(handle.sizes(), (8, 2));
    let obs = Rng::new(3).vec(1024 * 8, -3.0, 3.0);
    let reference = python_actions(&python, &dir, &model, &obs, 1, false);
    assert!(max_abs_diff(&handle.act_rows(&obs, 1), &reference) <= 1e-5);
    assert!(max_abs_diff(&handle.act_rows(&obs, 64), &reference) <= 1e-5);
}

#[test]
fn mlagents_hallway_memory_through_the_c_abi() {
    let Some(model) = mlagents_model("Hallway.onnx") else {
        return;
    };
    let Some(python) = python() else { return };
    if !ort_ready() {
        return;
    }
    let dir = scratch("onnx_c_api_hallway");
    let handle = Handle::load(&model).unwrap();
    assert_eq!(handle.sizes(), (108, 1));
    let mut rng = Rng::new(12);
    let steps = 50;
    let mut obs = Vec::new();
    for t in 0..steps {
        for _ in 0..105 {
            let hit = rng.uniform(0.0, 1.0) < 0.2;
            let value = rng.uniform(0.0, 1.0);
            obs.push(if hit { value } else { 0.0 });
        }
        obs.extend((0..3).map(|k| (k == t % 3) as u8 as f32));
    }
    let carried = python_actions(&python, &dir, &model, &obs, 1, true);
    let memoryless = python_actions(&python, &dir, &model, &obs, 1, false);
    assert_ne!(carried, memoryless, "memory matters for this sequence");
    assert_eq!(handle.act_rows(&obs, 1), carried);
    handle.reset();
    assert_eq!(
        handle.act_rows(&obs, 1),
        carried,
        "reset restarts the episode"
    );
    let mut fresh = Vec::new();
    for row in obs.chunks(108) {
        handle.reset();
        fresh.extend(handle.act_rows(row, 1));
    }
    assert_eq!(fresh, memoryless);
}

/// An ONNX model with a NaN bias (a damaged or hostile file) loads, but `aero_policy_act`
/// returns `AERO_ERROR_NUMERICAL` instead of handing NaN actions to the host, single rows
/// and batches alike, and writes nothing.
#[test]
fn onnx_policy_with_a_nan_bias_is_a_numerical_error() {
    if !ort_ready() {
        return;
    }
    let policy = random_policy(62, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    let mut model = aero::onnx::policy_model(&policy).unwrap();
    let graph = model.graph.as_mut().unwrap();
    let head = policy.actor.layers.len() - 1;
    let bias = (graph.initializer.iter_mut())
        .find(|t| t.name == format!("actor.{head}.bias"))
        .unwrap();
    bias.raw_data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
    let path = scratch("onnx_c_api_nan_bias").join("nan_bias.onnx");
    std::fs::write(&path, prost::Message::encode_to_vec(&model)).unwrap();

    let handle = Handle::load(&path).expect("a NaN weight is not a format error");
    assert_eq!(handle.sizes(), (4, 2));
    for rows in [1, 3] {
        let mut action = vec![7.0f32; 2 * rows];
        assert_eq!(
            handle.act_status(&vec![0.25; 4 * rows], &mut action),
            AERO_ERROR_NUMERICAL,
            "{rows} row(s)"
        );
        assert!(last_error().contains("not finite"), "{}", last_error());
        assert_eq!(action, vec![7.0; 2 * rows], "nothing written on failure");
    }
}

#[test]
fn bad_input_gives_status_and_message() {
    let dir = scratch("onnx_c_api_bad");
    let policy = random_policy(61, 4, &[8], ActionSpace::Continuous(2), Activation::Tanh);
    let saved = dir.join("p.safetensors");
    policy.save(&saved).unwrap();
    let handle = Handle::load(&saved).unwrap();

    let mut action = [7.0f32; 2];
    assert_eq!(
        handle.act_status(&[0.0; 3], &mut action),
        AERO_ERROR_INVALID_ARGUMENT
    );
    assert!(
        last_error().contains("multiple of the observation size 4"),
        "{}",
        last_error()
    );
    assert_eq!(
        handle.act_status(&[0.0, f32::NAN, 0.0, 0.0], &mut action),
        AERO_ERROR_INVALID_ARGUMENT
    );
    assert!(last_error().contains("NaN"), "{}", last_error());
    assert_eq!(
        handle.act_status(&[0.0; 4], &mut action[..1]),
        AERO_ERROR_BUFFER_TOO_SMALL
    );
    assert_eq!(action, [7.0; 2], "nothing written on failure");
    // SAFETY: NULL pointers are checked.
    unsafe {
        let status = aero_policy_act(handle.0, std::ptr::null(), 4, action.as_mut_ptr(), 2);
        assert_eq!(status, AERO_ERROR_NULL_POINTER);
        let status = aero_policy_act(
            std::ptr::null_mut(),
            [0.0f32; 4].as_ptr(),
            4,
            action.as_mut_ptr(),
            2,
        );
        assert_eq!(status, AERO_ERROR_NULL_POINTER);
        assert_eq!(
            aero_policy_load(std::ptr::null(), Some(&mut std::ptr::null_mut())),
            AERO_ERROR_NULL_POINTER
        );
    }
    assert_eq!(handle.act_status(&[0.0; 4], &mut action), AERO_OK);
    // SAFETY: freeing NULL is allowed and does nothing.
    unsafe { aero_policy_free(std::ptr::null_mut()) };

    assert_eq!(
        Handle::load(&dir.join("missing.onnx")).err().unwrap().0,
        AERO_ERROR_IO
    );
    let garbage = dir.join("garbage.onnx");
    std::fs::write(&garbage, b"\x12\x34 definitely not ONNX").unwrap();
    let (status, message) = Handle::load(&garbage).err().unwrap();
    assert_eq!(status, AERO_ERROR_FORMAT, "{message}");
    assert!(message.contains("garbage.onnx"), "{message}");
    let truncated = dir.join("truncated.safetensors");
    let bytes = std::fs::read(&saved).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert_eq!(Handle::load(&truncated).err().unwrap().0, AERO_ERROR_FORMAT);

    if ort_ready() {
        let model = dir.join("p.onnx");
        export(&handle, &model);
        let onnx_bytes = std::fs::read(&model).unwrap();
        let cut = dir.join("cut.onnx");
        std::fs::write(&cut, &onnx_bytes[..onnx_bytes.len() - 5]).unwrap();
        assert_eq!(Handle::load(&cut).err().unwrap().0, AERO_ERROR_FORMAT);

        // A valid ONNX model (Identity) without the ML-Agents outputs.
        let plain = dir.join("identity.onnx");
        std::fs::write(&plain, support::identity_model_bytes(&[3])).unwrap();
        let (status, message) = Handle::load(&plain).err().unwrap();
        assert_eq!(status, AERO_ERROR_FORMAT);
        assert!(message.contains("not an ML-Agents policy"), "{message}");

        let onnx = Handle::load(&model).unwrap();
        action = [7.0; 2];
        assert_eq!(
            onnx.act_status(&[0.0; 5], &mut action),
            AERO_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(
            onnx.act_status(&[f32::INFINITY, 0.0, 0.0, 0.0], &mut action),
            AERO_ERROR_INVALID_ARGUMENT
        );
        assert_eq!(action, [7.0; 2]);
    }

    // A runtime library that does not exist: unsupported, naming the path.
    let nowhere = dir.join("libonnxruntime-missing.so");
    // SAFETY: NUL-terminated path.
    let status = unsafe { aero_ort_init(c_path(&nowhere).as_ptr()) };
    assert_eq!(status, AERO_ERROR_UNSUPPORTED);
    assert!(
        last_error().contains("libonnxruntime-missing.so"),
        "{}",
        last_error()
    );
}

#[test]
fn act_fixture_is_current() {
    let path = repo().join(ACT_FIXTURE);
    let expected = act_fixture_policy();
    if std::env::var("AERO_UPDATE_FIXTURE").is_ok_and(|v| v == "1") {
        expected.save(&path).unwrap();
    }
    let loaded = Policy::load(&path)
        .unwrap_or_else(|e| panic!("{e}; regenerate with AERO_UPDATE_FIXTURE=1 cargo test --release --test onnx c_api::act_fixture_is_current"));
    assert_eq!(loaded, expected, "regenerate with AERO_UPDATE_FIXTURE=1");
}

/// The observation `act.c` feeds at `step` (same formula).
fn act_c_observation(size: usize, step: usize) -> Vec<f32> {
    (0..size)
        .map(|k| ((k * 7 + step * 3) % 17) as f32 / 8.0 - 1.0)
        .collect()
}

/// Parses `act.c`'s "action T: ..." lines.
fn act_c_actions(stdout: &str) -> Vec<Vec<f32>> {
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix("action "))
        .map(|l| {
            l.split_once(':')
                .unwrap()
                .1
                .split_whitespace()
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect()
}

fn act_c_expected(handle_path: &Path, steps: usize) -> Vec<Vec<f32>> {
    let handle = Handle::load(handle_path).unwrap();
    let (obs_size, _) = handle.sizes();
    (0..steps)
        .map(|t| handle.act_rows(&act_c_observation(obs_size, t), 1))
        .collect()
}

/// `act.c` on a native policy: plain, ASan+UBSan and valgrind; its actions are the
/// library's.
#[test]
fn act_example_native_under_sanitizers() {
    use common::{have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};
    if !have_tools("act_example_native_under_sanitizers", &["gcc"]) {
        return;
    }
    let fixture = repo().join(ACT_FIXTURE);
    let expected = act_c_expected(&fixture, 6);
    let dir = scratch_dir("act_native");
    let source = repo().join("examples_c/act.c");
    let mut runs = vec![(Sanitizer::None, Runner::Direct(Sanitizer::None))];
    runs.push((
        Sanitizer::AddressUndefined,
        Runner::Direct(Sanitizer::AddressUndefined),
    ));
    if have_tools("act_example_native_under_sanitizers", &["valgrind"]) {
        runs.push((Sanitizer::None, Runner::Valgrind));
    }
    for (sanitizer, runner) in runs {
        let exe =
            Build::c99()
                .sanitized(sanitizer)
                .compile(std::slice::from_ref(&source), &dir, "act");
        let onnx = dir.join("act.onnx");
        let args = vec![
            fixture.display().to_string(),
            "6".into(),
            onnx.display().to_string(),
        ];
        let out = stdout(&run(&exe, &args, &dir, runner));
        assert!(out.contains("policy: 6 observations, 2 actions"), "{out}");
        assert!(out.contains("reset: step 0 repeats"), "{out}");
        assert_eq!(act_c_actions(&out), expected, "{runner:?}");
        assert!(onnx.exists());
    }
}

/// `act.c` on ONNX models through ONNX Runtime: plain and ASan+UBSan on 3DBall and Hallway,
/// and valgrind on 3DBall with `tests/onnx/onnxruntime.supp` (one harmless overlapping copy
/// inside ONNX Runtime's environment set-up).
#[test]
fn act_example_onnx_runtime() {
    use common::{have_tools, run, scratch_dir, stdout, Build, Runner, Sanitizer};
    let Some(ball) = mlagents_model("3DBall.onnx") else {
        return;
    };
    let Some(hallway) = mlagents_model("Hallway.onnx") else {
        return;
    };
    let Some(library) = ort_library() else { return };
    if !ort_ready() || !have_tools("act_example_onnx_runtime", &["gcc"]) {
        return;
    }
    let dir = scratch_dir("act_onnx");
    let source = repo().join("examples_c/act.c");
    for sanitizer in [Sanitizer::None, Sanitizer::AddressUndefined] {
        let exe =
            Build::c99()
                .sanitized(sanitizer)
                .compile(std::slice::from_ref(&source), &dir, "act");
        for model in [&ball, &hallway] {
            let expected = act_c_expected(model, 8);
            std::env::set_var("ORT_DYLIB_PATH", &library);
            let out = stdout(&run(
                &exe,
                &[model.display().to_string(), "8".into()],
                &dir,
                Runner::Direct(sanitizer),
            ));
            assert!(out.contains("reset: step 0 repeats"), "{out}");
            let got = act_c_actions(&out);
            assert_eq!(got.len(), expected.len());
            for (g, e) in got.iter().zip(&expected) {
                assert!(max_abs_diff(g, e) <= 1e-6, "{model:?}: {g:?} vs {e:?}");
            }
        }
    }
    if !have_tools("act_example_onnx_runtime", &["valgrind"]) {
        return;
    }
    let exe = Build::c99().compile(std::slice::from_ref(&source), &dir, "act");
    let out = std::process::Command::new("valgrind")
        .args(["--quiet", "--error-exitcode=86", "--leak-check=full"])
        .args([
            "--show-leak-kinds=definite,indirect",
            "--errors-for-leak-kinds=definite,indirect",
        ])
        .arg(format!(
            "--suppressions={}",
            repo().join("tests/onnx/onnxruntime.supp").display()
        ))
        .arg(&exe)
        .args([ball.display().to_string(), "3".into()])
        .env("ORT_DYLIB_PATH", &library)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "valgrind on act with ONNX Runtime:\n{stderr}"
    );
    let expected = act_c_expected(&ball, 3);
    assert_eq!(
        act_c_actions(&String::from_utf8_lossy(&out.stdout)).len(),
        expected.len()
    );
}
