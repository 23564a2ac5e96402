//! `aero_policy_act` latency for the paper's policy (2 × 128 tanh, 133 observations, 128
//! continuous actions): native and through ONNX Runtime, one observation and a batch of 64.
//!
//! `ORT_DYLIB_PATH=$(.venv/bin/python tests/ort_path.py) cargo bench --bench policy`
//! (without `ORT_DYLIB_PATH` only the native cases run).

use std::ffi::CString;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

use aero::ffi::{aero_policy_act, aero_policy_free, aero_policy_load, AeroPolicy, AERO_OK};
use aero::rl::{ActionSpace, Activation, Policy};

const OBS: usize = 133;
const ACT: usize = 128;
const BATCH: usize = 64;

fn load(path: &std::path::Path) -> Option<*mut AeroPolicy> {
    let c_path = CString::new(path.to_str()?).ok()?;
    let mut p = std::ptr::null_mut();
    // SAFETY: NUL-terminated path, valid out-pointer.
    let status = unsafe { aero_policy_load(c_path.as_ptr(), Some(&mut p)) };
    if status == AERO_OK {
        Some(p)
    } else {
        // SAFETY: aero_last_error never returns NULL.
        let message = unsafe { std::ffi::CStr::from_ptr(aero::ffi::aero_last_error()) };
        eprintln!("skipping {}: {}", path.display(), message.to_string_lossy());
        None
    }
}

fn bench_act(c: &mut Criterion, name: &str, p: *mut AeroPolicy, rows: usize) {
    let obs: Vec<f32> = (0..rows * OBS)
        .map(|k| ((k * 37) % 101) as f32 / 50.0 - 1.0)
        .collect();
    let mut action = vec![0.0f32; rows * ACT];
    c.bench_function(name, |b| {
        b.iter(|| {
            // SAFETY: live handle; buffers valid for their lengths.
            let status = unsafe {
                aero_policy_act(
                    p,
                    black_box(obs.as_ptr()),
                    obs.len(),
                    action.as_mut_ptr(),
                    action.len(),
                )
            };
            assert_eq!(status, AERO_OK);
            black_box(&action);
        })
    });
}

fn policy_act(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("aero-bench-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let policy = Policy::init(
        OBS,
        ActionSpace::Continuous(ACT),
        &[128, 128],
        Activation::Tanh,
        1,
    )
    .unwrap();
    let native_path = dir.join("paper.safetensors");
    policy.save(&native_path).unwrap();
    let onnx_path = dir.join("paper.onnx");
    aero::onnx::write_policy_onnx(&policy, &onnx_path).unwrap();

    let native = load(&native_path).expect("native policy loads");
    bench_act(c, "policy_act/native/1", native, 1);
    bench_act(c, "policy_act/native/64", native, BATCH);
    if let Some(onnx) = load(&onnx_path) {
        bench_act(c, "policy_act/onnxruntime/1", onnx, 1);
        bench_act(c, "policy_act/onnxruntime/64", onnx, BATCH);
        // SAFETY: handle from aero_policy_load, released once.
        unsafe { aero_policy_free(onnx) };
    }
    // SAFETY: as above.
    unsafe { aero_policy_free(native) };
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, policy_act);
criterion_main!(benches);
