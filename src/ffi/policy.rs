//! `AeroPolicy`: a trained policy for deterministic inference from C — either a native
//! [`crate::rl::Policy`] (from `.safetensors`) or an ONNX model run by ONNX Runtime (from
//! `.onnx`, with recurrent memory carried between calls).

use std::ffi::c_char;
use std::path::Path;

use crate::rl::{MlpCache, Policy};

use super::{c_path, call, call_value, input_slice, into_handle, required, write_buffer};
use super::{AeroStatus, Failure};

/// A policy for deterministic inference. One policy is used by one thread at a time (it
/// keeps scratch buffers and, for recurrent ONNX models, memory); different policies may be
/// used on different threads. Release it with `aero_policy_free`.
pub struct AeroPolicy {
    kind: PolicyKind,
    /// Actions of the call in progress, copied out only on success.
    actions: Vec<f32>,
    /// Memory after the call in progress (`aero_policy_act_recurrent`), copied out only on
    /// success.
    memory: Vec<f32>,
}

enum PolicyKind {
    Native(Box<NativePolicy>),
    #[cfg(feature = "onnxruntime")]
    Onnx {
        policy: Box<crate::onnx::runtime::OnnxPolicy>,
        /// The model file as loaded, written back by `aero_policy_export_onnx`.
        model: Vec<u8>,
    },
}

/// A native policy with the scratch buffers of its forward pass (allocation-free once a
/// batch size has been seen).
struct NativePolicy {
    policy: Policy,
    /// Normalised observations, `[rows][observation_size]`.
    normalised: Vec<f32>,
    /// Actor output of one row (single-observation path).
    head: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
    /// Batched forward pass (rows computed independently, so the result per row is the
    /// same as the single-row path and does not depend on the thread count).
    cache: MlpCache,
}

impl NativePolicy {
    fn new(policy: Policy) -> crate::Result<Self> {
        policy.validate()?;
        let width = policy.actor.max_width();
        Ok(NativePolicy {
            normalised: vec![0.0; policy.observation_size],
            head: vec![0.0; policy.output_size()],
            a: vec![0.0; width],
            b: vec![0.0; width],
            cache: policy.actor.cache(1),
            policy,
        })
    }

    /// Deterministic actions (as [`Policy::act_deterministic`]) of the rows of
    /// `observations` into `actions` (lengths checked by the caller).
    fn act(&mut self, observations: &[f32], actions: &mut [f32]) -> crate::Result<()> {
        if let Some(k) = observations.iter().position(|v| !v.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "observation value {k} is {}",
                observations[k]
            )));
        }
        let p = &self.policy;
        if p.memory.is_some() {
            return Err(crate::Error::invalid(format!(
                "the policy is recurrent (memory of {} floats per agent): act with \
                 aero_policy_act_recurrent",
                p.memory_size()
            )));
        }
        let (obs_size, act_size) = (p.observation_size, p.action_space.len());
        let rows = observations.len() / obs_size;
        self.normalised.resize(observations.len(), 0.0);
        for (obs, x) in observations
            .chunks_exact(obs_size)
            .zip(self.normalised.chunks_exact_mut(obs_size))
        {
            p.normaliser.normalise(obs, x);
        }
        let head: &[f32] = if rows == 1 {
            p.actor
                .forward_one(&self.normalised, &mut self.head, &mut self.a, &mut self.b);
            &self.head
        } else {
            if self.cache.capacity() < rows {
                self.cache = p.actor.cache(rows);
            }
            p.actor.forward(&self.normalised, rows, &mut self.cache);
            self.cache.output()
        };
        let head_size = p.actor.output_size();
        for (out, action) in head
            .chunks_exact(head_size)
            .zip(actions.chunks_exact_mut(act_size))
        {
            p.action_from_output(out, action)?;
        }
        Ok(())
    }

    /// Deterministic actions of a recurrent policy, row by row with each row's memory
    /// (`memory_in` / `memory_out`: `[rows][memory_size]`).
    fn act_recurrent(
        &mut self,
        observations: &[f32],
        memory_in: &[f32],
        memory_out: &mut [f32],
        actions: &mut [f32],
    ) -> crate::Result<()> {
        let p = &self.policy;
        let (obs_size, act_size, m) = (p.observation_size, p.action_space.len(), p.memory_size());
        for (((obs, action), m_in), m_out) in observations
            .chunks_exact(obs_size)
            .zip(actions.chunks_exact_mut(act_size))
            .zip(memory_in.chunks_exact(m.max(1)))
            .zip(memory_out.chunks_exact_mut(m.max(1)))
        {
            p.actor_output_with_memory(obs, m_in, m_out, &mut self.head)?;
            p.action_from_output(&self.head, action)?;
        }
        Ok(())
    }
}

/// How a policy file is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FileKind {
    Safetensors,
    Onnx,
}

/// `.safetensors` / `.onnx` by extension; otherwise by content: a safetensors file starts
/// with an 8-byte header length followed by the JSON header's `{`.
fn file_kind(path: &Path, bytes: &[u8]) -> FileKind {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    {
        Some(e) if e == "safetensors" => FileKind::Safetensors,
        Some(e) if e == "onnx" => FileKind::Onnx,
        _ if bytes.get(8) == Some(&b'{') => FileKind::Safetensors,
        _ => FileKind::Onnx,
    }
}

impl AeroPolicy {
    /// A handle over a native policy.
    pub fn from_policy(policy: Policy) -> crate::Result<Self> {
        Ok(AeroPolicy {
            kind: PolicyKind::Native(Box::new(NativePolicy::new(policy)?)),
            actions: Vec::new(),
            memory: Vec::new(),
        })
    }

    /// Load `.safetensors` (native) or `.onnx` (ONNX Runtime), by extension or content.
    pub fn load(path: &Path) -> crate::Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
        match file_kind(path, &bytes) {
            FileKind::Safetensors => Self::from_policy(Policy::load(path)?),
            FileKind::Onnx => Self::load_onnx(path, bytes),
        }
    }

    #[cfg(feature = "onnxruntime")]
    fn load_onnx(path: &Path, model: Vec<u8>) -> crate::Result<Self> {
        let policy =
            crate::onnx::runtime::OnnxPolicy::from_bytes(&model, &path.display().to_string())?;
        Ok(AeroPolicy {
            kind: PolicyKind::Onnx {
                policy: Box::new(policy),
                model,
            },
            actions: Vec::new(),
            memory: Vec::new(),
        })
    }

    #[cfg(not(feature = "onnxruntime"))]
    fn load_onnx(path: &Path, model: Vec<u8>) -> crate::Result<Self> {
        // A corrupt file is still a format error; a valid model needs the runtime.
        crate::onnx::inspect::decode_model(&model, &path.display().to_string())?;
        Err(crate::Error::Unsupported(format!(
            "{}: ONNX models need ONNX Runtime, and this build has no `onnxruntime` feature",
            path.display()
        )))
    }

    /// The native policy, when this handle holds one.
    pub fn native(&self) -> Option<&Policy> {
        match &self.kind {
            PolicyKind::Native(native) => Some(&native.policy),
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { .. } => None,
        }
    }

    /// Observation length.
    pub fn observation_size(&self) -> usize {
        match &self.kind {
            PolicyKind::Native(native) => native.policy.observation_size,
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { policy, .. } => policy.observation_size(),
        }
    }

    /// Floats per action (continuous actions, or one index per discrete branch).
    pub fn action_size(&self) -> usize {
        match &self.kind {
            PolicyKind::Native(native) => native.policy.action_space.len(),
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { policy, .. } => policy.action_size(),
        }
    }

    /// Floats of memory per agent (0 for a memoryless policy).
    pub fn memory_size(&self) -> usize {
        match &self.kind {
            PolicyKind::Native(native) => native.policy.memory_size(),
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { policy, .. } => policy.memory_size(),
        }
    }

    /// Deterministic actions of a recurrent policy with caller-held memory: `memory_in` holds
    /// `batch` rows of [`AeroPolicy::memory_size`] floats; returns the actions and the new
    /// memory (the handle's own buffers). A memoryless policy is an error.
    fn compute_recurrent(
        &mut self,
        observations: &[f32],
        memory_in: &[f32],
        action_len: usize,
    ) -> Result<(&[f32], &[f32]), Failure> {
        let m = self.memory_size();
        if m == 0 {
            return Err(Failure::invalid(
                "the policy has no memory: act with aero_policy_act",
            ));
        }
        let batch = self.check_lengths(observations, action_len)?;
        if memory_in.len() != batch * m {
            return Err(Failure::invalid(format!(
                "memory_len is {}; {batch} agent(s) with {m} floats of memory each need {}",
                memory_in.len(),
                batch * m
            )));
        }
        if let Some(k) = memory_in.iter().position(|v| !v.is_finite()) {
            return Err(Failure::invalid(format!(
                "memory value {k} is {}",
                memory_in[k]
            )));
        }
        self.actions.resize(action_len, 0.0);
        self.memory.resize(memory_in.len(), 0.0);
        match &mut self.kind {
            PolicyKind::Native(native) => native.act_recurrent(
                observations,
                memory_in,
                &mut self.memory,
                &mut self.actions,
            )?,
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { policy, .. } => {
                // The handle's own memory is left as it was.
                let kept = policy.memory().to_vec();
                policy.set_memory(batch, memory_in)?;
                let result = policy.act(observations, &mut self.actions);
                self.memory.copy_from_slice(policy.memory());
                policy.set_memory(kept.len() / m, &kept)?;
                result?;
            }
        }
        Ok((&self.actions, &self.memory))
    }

    /// `batch = observations.len() / observation_size` after checking that it is whole and
    /// positive and that `action_len` is exactly `batch * action_size`.
    fn check_lengths(&self, observations: &[f32], action_len: usize) -> Result<usize, Failure> {
        let (obs_size, act_size) = (self.observation_size(), self.action_size());
        if observations.is_empty() || !observations.len().is_multiple_of(obs_size) {
            return Err(Failure::invalid(format!(
                "obs_len is {}; it must be a positive multiple of the observation size {obs_size}",
                observations.len()
            )));
        }
        let batch = observations.len() / obs_size;
        let needed = batch * act_size;
        if action_len < needed {
            return Err(Failure::buffer_too_small("action", action_len, needed));
        }
        if action_len > needed {
            return Err(Failure::invalid(format!(
                "action_len is {action_len}; {batch} observation(s) give exactly {needed} floats"
            )));
        }
        Ok(batch)
    }

    /// Deterministic actions of `batch = observations.len() / observation_size` rows, computed
    /// into the handle's own buffer after checking that `action_len` is exactly
    /// `batch * action_size`.
    fn compute(&mut self, observations: &[f32], action_len: usize) -> Result<&[f32], Failure> {
        let needed = self.check_lengths(observations, action_len)?;
        let needed = needed * self.action_size();
        self.actions.resize(needed, 0.0);
        match &mut self.kind {
            PolicyKind::Native(native) => native.act(observations, &mut self.actions)?,
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { policy, .. } => policy.act(observations, &mut self.actions)?,
        }
        // A model with NaN weights (a damaged or hostile file) must not hand NaN to the host.
        if let Some(k) = self.actions.iter().position(|a| !a.is_finite()) {
            return Err(crate::Error::Numerical(format!(
                "the policy produced action value {k} = {}; its weights are not finite",
                self.actions[k]
            ))
            .into());
        }
        Ok(&self.actions)
    }

    /// Clear recurrent memory (no-op for memoryless policies).
    pub fn reset(&mut self) {
        #[cfg(feature = "onnxruntime")]
        if let PolicyKind::Onnx { policy, .. } = &mut self.kind {
            policy.reset();
        }
    }

    /// Save as safetensors (native policies only).
    pub fn save(&self, path: &Path) -> crate::Result<()> {
        match &self.kind {
            PolicyKind::Native(native) => native.policy.save(path),
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { .. } => Err(crate::Error::Unsupported(format!(
                "{}: a policy loaded from ONNX cannot be saved as safetensors (its weights stay inside ONNX Runtime)",
                path.display()
            ))),
        }
    }

    /// Write as ONNX: the ML-Agents-interface export of a native policy, or the model file an
    /// ONNX policy was loaded from, unchanged.
    pub fn export_onnx(&self, path: &Path) -> crate::Result<()> {
        match &self.kind {
            PolicyKind::Native(native) => crate::onnx::write_policy_onnx(&native.policy, path),
            #[cfg(feature = "onnxruntime")]
            PolicyKind::Onnx { model, .. } => crate::safe_file::write(path, model),
        }
    }
}

/// Loads ONNX Runtime for ONNX policies. Optional: without it, the first `.onnx` load uses
/// the library named by the environment variable `ORT_DYLIB_PATH`.
///
/// @param library_path path of the ONNX Runtime shared library (`libonnxruntime.so.*`), or
///                     NULL to use `ORT_DYLIB_PATH`.
/// @return `AERO_OK` (also when the same library is already loaded),
///         `AERO_ERROR_UNSUPPORTED` (no such file, not ONNX Runtime, too old, a different
///         library already loaded, or a build without ONNX Runtime support; the message names
///         the path tried), `AERO_ERROR_INVALID_ARGUMENT` (path not UTF-8). Thread-safe; one
///         ONNX Runtime per process.
///
/// # Safety
/// `library_path` must be NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_ort_init(library_path: *const c_char) -> AeroStatus {
    call("aero_ort_init", || {
        let path = if library_path.is_null() {
            None
        } else {
            // SAFETY: non-NULL and NUL-terminated (header contract).
            Some(unsafe { c_path(library_path, "library_path") }?)
        };
        ort_init(path.as_deref())
    })
}

#[cfg(feature = "onnxruntime")]
fn ort_init(path: Option<&Path>) -> Result<(), Failure> {
    crate::onnx::runtime::init(path)?;
    Ok(())
}

#[cfg(not(feature = "onnxruntime"))]
fn ort_init(path: Option<&Path>) -> Result<(), Failure> {
    let tried = path.map_or_else(
        || format!("${}", "ORT_DYLIB_PATH"),
        |p| p.display().to_string(),
    );
    Err(crate::Error::Unsupported(format!(
        "cannot load ONNX Runtime from {tried}: this build has no `onnxruntime` feature"
    ))
    .into())
}

/// Loads a policy: `.safetensors` (saved by training; runs natively) or `.onnx` (a model with
/// the Unity ML-Agents interface, e.g. exported by aero or by ML-Agents; runs in ONNX
/// Runtime, see `aero_ort_init`). Other extensions are recognised by content.
///
/// @param path policy file (UTF-8).
/// @param out  receives the new policy on success (untouched on failure); free it with
///             `aero_policy_free`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO` (cannot read),
///         `AERO_ERROR_FORMAT` (corrupt or truncated file, not an ML-Agents policy),
///         `AERO_ERROR_UNSUPPORTED` (ONNX Runtime missing, unsupported model features such
///         as visual observations). Thread-safe.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_load(
    path: *const c_char,
    out: Option<&mut *mut AeroPolicy>,
) -> AeroStatus {
    call("aero_policy_load", || {
        let out = required(out, "out")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        let policy = AeroPolicy::load(&path)?;
        into_handle(out, policy);
        Ok(())
    })
}

/// Observation and action lengths of a policy.
///
/// @param p   the policy.
/// @param obs receives the floats in one observation.
/// @param act receives the floats in one action: continuous actions in [-1, 1], or one
///            chosen index per discrete branch (as a float).
/// @return `AERO_OK` or `AERO_ERROR_NULL_POINTER` (nothing written).
#[no_mangle]
pub extern "C" fn aero_policy_sizes(
    p: Option<&AeroPolicy>,
    obs: Option<&mut u32>,
    act: Option<&mut u32>,
) -> AeroStatus {
    call("aero_policy_sizes", || {
        let p = required(p, "p")?;
        let (obs, act) = (required(obs, "obs")?, required(act, "act")?);
        let sizes = (
            u32::try_from(p.observation_size()),
            u32::try_from(p.action_size()),
        );
        let (Ok(o), Ok(a)) = sizes else {
            return Err(Failure::invalid("policy sizes do not fit in 32 bits"));
        };
        (*obs, *act) = (o, a);
        Ok(())
    })
}

/// Deterministic actions: continuous `clamp(mean, -3, 3) / 3`, discrete the most likely
/// index per branch (all actions allowed). Several observations may be passed at once
/// (a batch, row after row). Recurrent ONNX policies carry their memory from call to call
/// (per batch row; a change of batch size restarts it) until `aero_policy_reset`. A native
/// recurrent policy (trained with memory) is refused with `AERO_ERROR_INVALID_ARGUMENT`
/// rather than run without memory: act with `aero_policy_act_recurrent`.
///
/// @param p          the policy.
/// @param obs        `obs_len` floats: `batch` observations of the policy's observation size.
/// @param obs_len    a positive multiple of the observation size.
/// @param action     receives `batch` actions of the policy's action size.
/// @param action_len exactly `batch * act` floats.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (obs_len
///         not a multiple, action_len too long, NaN or infinite observation, native
///         recurrent policy),
///         `AERO_ERROR_BUFFER_TOO_SMALL` (action_len too short), `AERO_ERROR_NUMERICAL` (an
///         action came out NaN or infinite, e.g. a model with NaN weights); on failure
///         nothing is written (a recurrent ONNX policy's memory has then advanced). Not
///         thread-safe per policy.
///
/// # Safety
/// `obs` must be NULL or point to `obs_len` readable floats, `action` NULL or to
/// `action_len` writable floats.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_act(
    p: Option<&mut AeroPolicy>,
    obs: *const f32,
    obs_len: usize,
    action: *mut f32,
    action_len: usize,
) -> AeroStatus {
    call("aero_policy_act", || {
        let p = required(p, "p")?;
        // SAFETY: `obs_len` readable floats (header contract).
        let obs = unsafe { input_slice(obs, obs_len, "obs") }?;
        // Check `action` (NULL, alignment) before any work; it is written only at the end.
        // SAFETY: writing nothing reads no caller memory.
        unsafe { write_buffer(action, action_len, "action", &[]) }?;
        let actions = p.compute(obs, action_len)?;
        // SAFETY: `action_len` writable floats (header contract), not overlapping the policy.
        unsafe { write_buffer(action, action_len, "action", actions) }
    })
}

/// Floats of memory each agent carries between steps: 0 for a memoryless policy, the LSTM
/// memory (`[h, c]`) for a recurrent one.
///
/// @param p   the policy.
/// @param out receives the memory size.
/// @return `AERO_OK` or `AERO_ERROR_NULL_POINTER` (nothing written).
#[no_mangle]
pub extern "C" fn aero_policy_memory_size(
    p: Option<&AeroPolicy>,
    out: Option<&mut u32>,
) -> AeroStatus {
    call("aero_policy_memory_size", || {
        let p = required(p, "p")?;
        let out = required(out, "out")?;
        *out = u32::try_from(p.memory_size())
            .map_err(|_| Failure::invalid("memory size does not fit in 32 bits"))?;
        Ok(())
    })
}

/// Deterministic actions of a recurrent policy, with the memory held by the caller: one row
/// of `aero_policy_memory_size` floats per agent, zeros at the start of an agent's episode.
/// Each row of `obs` acts with its row of `memory_in`; the memory after the step is written to
/// `memory_out`, which the caller passes back as `memory_in` next step. The handle keeps no
/// memory of these calls, so any number of agents, in any order or batch size, can share one
/// policy. `memory_out` may be the same buffer as `memory_in` (updated in place); it must not
/// overlap `obs` or `action`.
///
/// @param p          the policy (must have memory: `aero_policy_memory_size` > 0).
/// @param obs        `obs_len` floats: `batch` observations.
/// @param obs_len    a positive multiple of the observation size.
/// @param memory_in  `memory_len` floats: `batch` rows of memory.
/// @param memory_out receives `memory_len` floats: the new memory rows.
/// @param memory_len exactly `batch * memory_size`.
/// @param action     receives `batch` actions of the policy's action size.
/// @param action_len exactly `batch * act` floats.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (memoryless
///         policy, lengths that do not match, NaN or infinite observation or memory),
///         `AERO_ERROR_BUFFER_TOO_SMALL` (action_len too short), `AERO_ERROR_NUMERICAL`; on
///         failure nothing is written. Not thread-safe per policy.
///
/// # Safety
/// `obs` must be NULL or point to `obs_len` readable floats, `memory_in` NULL or to
/// `memory_len` readable floats, `memory_out` NULL or to `memory_len` writable floats,
/// `action` NULL or to `action_len` writable floats.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn aero_policy_act_recurrent(
    p: Option<&mut AeroPolicy>,
    obs: *const f32,
    obs_len: usize,
    memory_in: *const f32,
    memory_out: *mut f32,
    memory_len: usize,
    action: *mut f32,
    action_len: usize,
) -> AeroStatus {
    call("aero_policy_act_recurrent", || {
        let p = required(p, "p")?;
        // SAFETY: `obs_len` readable floats (header contract).
        let obs = unsafe { input_slice(obs, obs_len, "obs") }?;
        // Copied first: `memory_out` may alias `memory_in`.
        // SAFETY: `memory_len` readable floats (header contract).
        let memory = unsafe { input_slice(memory_in, memory_len, "memory_in") }?.to_vec();
        // SAFETY: writing nothing reads no caller memory.
        unsafe { write_buffer(action, action_len, "action", &[]) }?;
        // SAFETY: as above.
        unsafe { write_buffer(memory_out, memory_len, "memory_out", &[]) }?;
        let (actions, new_memory) = p.compute_recurrent(obs, &memory, action_len)?;
        // SAFETY: `action_len` / `memory_len` writable floats (header contract), not
        // overlapping the policy.
        unsafe { write_buffer(action, action_len, "action", actions) }?;
        unsafe { write_buffer(memory_out, memory_len, "memory_out", new_memory) }
    })
}

/// Clears a policy's recurrent memory (start of a new episode). No-op for policies without
/// memory.
///
/// @param p the policy.
/// @return `AERO_OK` or `AERO_ERROR_NULL_POINTER`. Not thread-safe per policy.
#[no_mangle]
pub extern "C" fn aero_policy_reset(p: Option<&mut AeroPolicy>) -> AeroStatus {
    call("aero_policy_reset", || {
        required(p, "p")?.reset();
        Ok(())
    })
}

/// Saves a native policy as safetensors (the format training writes), atomically.
///
/// @param p    the policy.
/// @param path file to write (UTF-8).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`,
///         `AERO_ERROR_UNSUPPORTED` (the policy was loaded from ONNX).
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_save(
    p: Option<&AeroPolicy>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_policy_save", || {
        let p = required(p, "p")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(p.save(&path)?)
    })
}

/// Writes a policy as ONNX with the Unity ML-Agents model interface (version 3, opset 9,
/// observation normaliser inside the graph). A policy loaded from ONNX writes its model file
/// back unchanged.
///
/// @param p    the policy.
/// @param path file to write (UTF-8).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_export_onnx(
    p: Option<&AeroPolicy>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_policy_export_onnx", || {
        let p = required(p, "p")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(p.export_onnx(&path)?)
    })
}

/// Releases a policy. NULL is a no-op.
#[no_mangle]
pub extern "C" fn aero_policy_free(p: Option<Box<AeroPolicy>>) {
    call_value((), || drop(p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::ActionSpace;

    #[test]
    fn file_kind_by_extension_then_content() {
        let safetensors = b"\x10\0\0\0\0\0\0\0{\"a\":1}";
        assert_eq!(
            file_kind(Path::new("p.safetensors"), b""),
            FileKind::Safetensors
        );
        assert_eq!(file_kind(Path::new("p.ONNX"), safetensors), FileKind::Onnx);
        assert_eq!(
            file_kind(Path::new("policy"), safetensors),
            FileKind::Safetensors
        );
        assert_eq!(
            file_kind(Path::new("policy.bin"), b"\x08\x07\x12"),
            FileKind::Onnx
        );
    }

    fn act(p: &mut AeroPolicy, obs: &[f32], out: &mut [f32]) -> Result<(), Failure> {
        let actions = p.compute(obs, out.len())?;
        out.copy_from_slice(actions);
        Ok(())
    }

    #[test]
    fn buffer_errors_are_statuses() {
        let policy = Policy::init(
            3,
            ActionSpace::Continuous(2),
            &[4],
            crate::rl::Activation::Tanh,
            1,
        )
        .unwrap();
        let mut p = AeroPolicy::from_policy(policy).unwrap();
        let mut out = [9.0f32; 4];
        let e = act(&mut p, &[0.0; 6], &mut out[..3]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_BUFFER_TOO_SMALL);
        let e = act(&mut p, &[0.0; 3], &mut out[..]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        assert_eq!(out, [9.0; 4]);
        let e = act(&mut p, &[0.0; 5], &mut out).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        let e = act(&mut p, &[0.0, f32::NAN, 0.0], &mut out[..2]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        assert_eq!(out, [9.0; 4]);
        act(&mut p, &[0.0; 6], &mut out).unwrap();
        act(&mut p, &[0.0; 3], &mut out[..2]).unwrap();
    }
}
