//! Shared helpers of the ONNX integration tests: external tools (skip, or fail under
//! `AERO_TEST_ALL=1`), random policies with a plain-Rust reference forward pass, f32 files.
use std::path::{Path, PathBuf};
use std::process::Command;

use aero::rl::{ActionSpace, Activation, Dense, Mlp, Normaliser, Policy};

pub use super::test_all;

/// Report a missing prerequisite: panic under `AERO_TEST_ALL=1`, else print and return None.
pub fn missing<T>(what: &str) -> Option<T> {
    if test_all() {
        panic!("AERO_TEST_ALL=1 but {what}");
    }
    eprintln!("skipping: {what}");
    None
}

pub use super::repo_root as repo;

/// The Python interpreter with onnx, onnxruntime and numpy (`$AERO_PYTHON`, else the
/// repository's `.venv`), or None (skip) when there is none.
pub fn python() -> Option<PathBuf> {
    let candidate = match std::env::var_os("AERO_PYTHON") {
        Some(p) if !p.is_empty() => PathBuf::from(p),
        _ => repo().join(".venv/bin/python"),
    };
    if !candidate.exists() {
        return missing("no Python with onnx/onnxruntime: set AERO_PYTHON (make venv)");
    }
    let ok = Command::new(&candidate)
        .args(["-c", "import onnx, onnxruntime, numpy"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        return missing(&format!(
            "{} lacks onnx/onnxruntime/numpy",
            candidate.display()
        ));
    }
    Some(candidate)
}

/// Run `tests/onnx/SCRIPT` with `args`; panics with its output when it fails.
pub fn run_python(python: &Path, script: &str, args: &[&str]) -> String {
    let out = Command::new(python)
        .arg(repo().join("tests/onnx").join(script))
        .args(args)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{script} failed:\n{stdout}\n{stderr}");
    stdout
}

/// A reference model of ML-Agents (3DBall.onnx, Hallway.onnx), or None (skip) when the
/// shared test data is absent.
pub fn mlagents_model(name: &str) -> Option<PathBuf> {
    let path = repo().join("../shared/testdata/mlagents").join(name);
    if path.exists() {
        Some(path)
    } else {
        missing(&format!("{} not found", path.display()))
    }
}

/// A scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn write_f32(path: &Path, values: &[f32]) {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

pub fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path)
        .unwrap()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// xorshift64* — a small deterministic generator for test data.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let u = (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        lo + (hi - lo) * u
    }

    pub fn vec(&mut self, n: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// A policy with random parameters: `hidden` widths between the observation and the head,
/// a non-trivial normaliser and (continuous) log-std.
pub fn random_policy(
    seed: u64,
    observation_size: usize,
    hidden: &[usize],
    action_space: ActionSpace,
    activation: Activation,
) -> Policy {
    let mut rng = Rng::new(seed);
    let head = aero::rl::actor_outputs(&action_space);
    let mut widths = vec![observation_size];
    widths.extend_from_slice(hidden);
    widths.push(head);
    let layers = widths
        .windows(2)
        .map(|w| {
            let scale = 1.5 / (w[0] as f32).sqrt();
            Dense {
                inputs: w[0],
                outputs: w[1],
                weight: rng.vec(w[0] * w[1], -scale, scale),
                bias: rng.vec(w[1], -0.2, 0.2),
            }
        })
        .collect();
    let log_std = match &action_space {
        ActionSpace::Continuous(n) => rng.vec(*n, -1.5, 0.5),
        ActionSpace::Discrete(_) => Vec::new(),
    };
    let std = rng.vec(observation_size, 0.5, 2.0);
    Policy {
        observation_size,
        action_space,
        normaliser: Normaliser {
            mean: rng.vec(observation_size, -1.0, 1.0),
            var: std.iter().map(|s| s * s).collect(),
            count: 100.0,
        },
        actor: Mlp { layers, activation },
        memory: None,
        log_std,
        config_json: format!("{{\"seed\":{seed},\"hidden\":{hidden:?}}}"),
    }
}

/// Plain forward pass written out here: the deterministic action as the ML-Agents interface
/// defines it (an independent check of both the exporter and `Policy::act_deterministic`).
pub fn reference_act(policy: &Policy, obs: &[f32]) -> Vec<f32> {
    let n = &policy.normaliser;
    let mut x: Vec<f32> = obs
        .iter()
        .zip(n.mean.iter().zip(&n.var))
        .map(|(o, (m, v))| ((o - m) / v.max(1e-8).sqrt()).clamp(-5.0, 5.0))
        .collect();
    let last = policy.actor.layers.len() - 1;
    for (k, layer) in policy.actor.layers.iter().enumerate() {
        let mut y = layer.bias.clone();
        for (j, yj) in y.iter_mut().enumerate() {
            let row = &layer.weight[j * layer.inputs..(j + 1) * layer.inputs];
            *yj += row.iter().zip(&x).map(|(w, v)| w * v).sum::<f32>();
        }
        if k != last {
            for v in &mut y {
                *v = match policy.actor.activation {
                    Activation::Tanh => v.tanh(),
                    Activation::Swish => *v / (1.0 + (-*v).exp()),
                };
            }
        }
        x = y;
    }
    match &policy.action_space {
        ActionSpace::Continuous(_) => x.iter().map(|m| m.clamp(-3.0, 3.0) / 3.0).collect(),
        ActionSpace::Discrete(branches) => {
            let mut start = 0;
            branches
                .iter()
                .map(|&size| {
                    let logits = &x[start..start + size];
                    start += size;
                    let mut best = 0;
                    for (i, v) in logits.iter().enumerate() {
                        if *v > logits[best] {
                            best = i;
                        }
                    }
                    best as f32
                })
                .collect()
        }
    }
}

/// The ONNX Runtime shared library: `$ORT_DYLIB_PATH`, else the one in the Python wheel
/// (`tests/ort_path.py`); None (skip) when there is none.
pub fn ort_library() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(path));
    }
    let python = python()?;
    let out = Command::new(&python)
        .arg(repo().join("tests/ort_path.py"))
        .output()
        .ok()?;
    if !out.status.success() {
        return missing("tests/ort_path.py found no ONNX Runtime library");
    }
    Some(PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()))
}

/// Load ONNX Runtime into this process; None (skip) when it is not available.
#[cfg(feature = "onnxruntime")]
pub fn init_ort() -> Option<PathBuf> {
    let library = ort_library()?;
    Some(aero::onnx::runtime::init(Some(&library)).expect("load ONNX Runtime"))
}

/// Deterministic actions of `model` for `obs` rows computed by ONNX Runtime in Python
/// (`tests/onnx/ort_reference.py`).
pub fn python_actions(
    python: &Path,
    dir: &Path,
    model: &Path,
    obs: &[f32],
    batch: usize,
    carry_memory: bool,
) -> Vec<f32> {
    python_actions_memory(python, dir, model, obs, batch, carry_memory).0
}

/// As [`python_actions`], with the recurrent memory after every run (empty without memory).
pub fn python_actions_memory(
    python: &Path,
    dir: &Path,
    model: &Path,
    obs: &[f32],
    batch: usize,
    carry_memory: bool,
) -> (Vec<f32>, Vec<f32>) {
    let obs_path = dir.join("ref_obs.f32");
    let out_path = dir.join("ref_out.f32");
    write_f32(&obs_path, obs);
    let spec = serde_json::json!({
        "model": model, "obs_path": obs_path, "out_path": out_path,
        "batch": batch, "carry_memory": carry_memory,
    });
    let spec_path = dir.join("ref_spec.json");
    std::fs::write(&spec_path, spec.to_string()).unwrap();
    run_python(python, "ort_reference.py", &[spec_path.to_str().unwrap()]);
    let memory_path = dir.join("ref_out.f32.memory");
    let memory = if memory_path.exists() {
        read_f32(&memory_path)
    } else {
        Vec::new()
    };
    let _ = std::fs::remove_file(&memory_path);
    (read_f32(&out_path), memory)
}

/// Largest absolute difference of two equally long slices.
pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// A valid ONNX model (one Identity node `x → y` of float tensors shaped `dims`) that lacks
/// every ML-Agents output: loaders must refuse it with a clear message.
pub fn identity_model_bytes(dims: &[i64]) -> Vec<u8> {
    use aero::onnx::proto::*;
    let shape = || {
        dims.iter()
            .map(|&d| Dimension::fixed(d))
            .collect::<Vec<_>>()
    };
    let model = ModelProto {
        ir_version: 7,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        graph: Some(GraphProto {
            name: "identity".into(),
            node: vec![NodeProto {
                input: vec!["x".into()],
                output: vec!["y".into()],
                op_type: "Identity".into(),
                ..NodeProto::default()
            }],
            input: vec![ValueInfoProto::tensor("x", DATA_TYPE_FLOAT, shape())],
            output: vec![ValueInfoProto::tensor("y", DATA_TYPE_FLOAT, shape())],
            ..GraphProto::default()
        }),
        ..ModelProto::default()
    };
    prost::Message::encode_to_vec(&model)
}
