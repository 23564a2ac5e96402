//! `AeroPolicy`: a trained policy for deterministic inference from C, over
//! [`crate::onnx::InferencePolicy`] (native `.safetensors` or ONNX through ONNX Runtime).

use std::ffi::c_char;
use std::path::Path;

use crate::onnx::InferencePolicy;
use crate::rl::Policy;

use super::in_use::{handle_ref, Guarded};
use super::{c_path, call, call_value, input_slice, into_handle, required, write_buffer};
use super::{AeroStatus, Failure};

/// A policy for deterministic inference. One call at a time per policy: a call made while
/// another runs on the same policy (on another thread) returns `AERO_ERROR_BUSY`; different
/// policies may be used on different threads. Release it with `aero_policy_free`.
pub struct AeroPolicy {
    state: Guarded<PolicyState>,
}

struct PolicyState {
    policy: InferencePolicy,
    /// Actions of the call in progress, copied out only on success.
    actions: Vec<f32>,
    /// Memory after the call in progress (`aero_policy_act_recurrent`), copied out only on
    /// success.
    memory: Vec<f32>,
}

impl AeroPolicy {
    fn new(policy: InferencePolicy) -> Self {
        AeroPolicy {
            state: Guarded::new(
                "policy",
                PolicyState {
                    policy,
                    actions: Vec::new(),
                    memory: Vec::new(),
                },
            ),
        }
    }

    /// A handle over a native policy.
    pub fn from_policy(policy: Policy) -> crate::Result<Self> {
        Ok(Self::new(InferencePolicy::native(policy)?))
    }
}

impl PolicyState {
    /// `batch` after checking that `action_len` is exactly `batch * action_size` (a short
    /// buffer is `AERO_ERROR_BUFFER_TOO_SMALL`).
    fn check_action_len(&self, observations: &[f32], action_len: usize) -> Result<usize, Failure> {
        let batch = self.policy.batch_of(observations)?;
        let needed = batch * self.policy.action_size();
        if action_len < needed {
            return Err(Failure::buffer_too_small("action", action_len, needed));
        }
        Ok(batch)
    }

    /// Deterministic actions into the handle's own buffer (`action_len` floats).
    fn compute(&mut self, observations: &[f32], action_len: usize) -> Result<&[f32], Failure> {
        self.check_action_len(observations, action_len)?;
        let grow = action_len.saturating_sub(self.actions.len());
        crate::memory::reserve(&mut self.actions, grow, "the actions")?;
        self.actions.resize(action_len, 0.0);
        self.policy.act(observations, &mut self.actions)?;
        Ok(&self.actions)
    }

    /// Deterministic actions and new memory of a recurrent policy into the handle's own
    /// buffers.
    fn compute_recurrent(
        &mut self,
        observations: &[f32],
        memory_in: &[f32],
        action_len: usize,
    ) -> Result<(&[f32], &[f32]), Failure> {
        let m = self.policy.memory_size();
        if m > 0 {
            let batch = self.check_action_len(observations, action_len)?;
            if memory_in.len() != batch * m {
                return Err(Failure::invalid(format!(
                    "memory_len is {}; {batch} agent(s) with {m} floats of memory each need {}",
                    memory_in.len(),
                    batch * m
                )));
            }
        }
        self.actions.resize(action_len, 0.0);
        self.memory.resize(memory_in.len(), 0.0);
        self.policy
            .act_recurrent(observations, memory_in, &mut self.memory, &mut self.actions)?;
        Ok((&self.actions, &self.memory))
    }
}

/// Loads ONNX Runtime for ONNX policies. Optional: without it, the first `.onnx` load uses
/// the library named by the environment variable `ORT_DYLIB_PATH`.
///
/// @param library_path path of the ONNX Runtime shared library (`libonnxruntime.so.*`), or
///                     NULL to use `ORT_DYLIB_PATH`; borrowed for the call.
/// @return `AERO_OK` (also when the same library is already loaded),
///         `AERO_ERROR_UNSUPPORTED` (no such file, not ONNX Runtime, too old, a different
///         library already loaded, or a build without ONNX Runtime support; the message names
///         the path tried), `AERO_ERROR_INVALID_ARGUMENT` (path not UTF-8).
///
/// Threads: safe from any thread; one ONNX Runtime per process.
/// @pre `library_path` is NULL or a NUL-terminated string.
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
/// @param path policy file (UTF-8); borrowed for the call.
/// @param out  receives the new policy on success (untouched on failure). The caller owns it
///             and releases it with `aero_policy_free`.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO` (cannot read),
///         `AERO_ERROR_FORMAT` (corrupt or truncated file, not an ML-Agents policy),
///         `AERO_ERROR_UNSUPPORTED` (ONNX Runtime missing, unsupported model features such
///         as visual observations).
///
/// Threads: safe from any thread.
/// @pre `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_load(
    path: *const c_char,
    out: Option<&mut *mut AeroPolicy>,
) -> AeroStatus {
    call("aero_policy_load", || {
        let out = required(out, "out")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        let policy = InferencePolicy::load(&path)?;
        into_handle(out, AeroPolicy::new(policy));
        Ok(())
    })
}

/// Observation and action lengths of a policy.
///
/// @param p   the policy; borrowed, only read.
/// @param obs receives the floats in one observation.
/// @param act receives the floats in one action: continuous actions in [-1, 1], or one
///            chosen index per discrete branch (as a float).
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` or `AERO_ERROR_BUSY` (nothing written).
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `p`.
#[no_mangle]
pub extern "C" fn aero_policy_sizes(
    p: Option<&AeroPolicy>,
    obs: Option<&mut u32>,
    act: Option<&mut u32>,
) -> AeroStatus {
    call("aero_policy_sizes", || {
        let p = required(p, "p")?;
        let (obs, act) = (required(obs, "obs")?, required(act, "act")?);
        let sizes = p.state.read(|s| {
            (
                u32::try_from(s.policy.observation_size()),
                u32::try_from(s.policy.action_size()),
            )
        })?;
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
/// @param p          the policy; borrowed (its scratch buffers and ONNX memory change).
/// @param obs        `obs_len` floats: `batch` observations of the policy's observation size;
///                   borrowed for the call.
/// @param obs_len    a positive multiple of the observation size.
/// @param action     receives `batch` actions of the policy's action size; caller-owned.
/// @param action_len exactly `batch * act` floats.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (obs_len
///         not a multiple, action_len too long, NaN or infinite observation, native
///         recurrent policy), `AERO_ERROR_BUFFER_TOO_SMALL` (action_len too short),
///         `AERO_ERROR_NUMERICAL` (an action came out NaN or infinite, e.g. a model with NaN
///         weights), `AERO_ERROR_BUSY`; on failure nothing is written (a recurrent ONNX
///         policy's memory has then advanced, except after `AERO_ERROR_BUSY`).
///
/// Threads: one call at a time per policy; a call on `p` while another runs on it returns
/// `AERO_ERROR_BUSY` and changes nothing. Different policies run in parallel.
/// @pre `obs` is NULL or points to `obs_len` readable floats; `action` is NULL or points to
///      `action_len` writable floats that do not overlap `obs`.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_act(
    p: *mut AeroPolicy,
    obs: *const f32,
    obs_len: usize,
    action: *mut f32,
    action_len: usize,
) -> AeroStatus {
    call("aero_policy_act", || {
        // SAFETY: NULL or live (header contract).
        let p = unsafe { handle_ref(p, "p") }?;
        // SAFETY: `obs_len` readable floats (header contract).
        let obs = unsafe { input_slice(obs, obs_len, "obs") }?;
        // Check `action` (NULL, alignment) before any work; it is written only at the end.
        // SAFETY: writing nothing reads no caller memory.
        unsafe { write_buffer(action, action_len, "action", &[]) }?;
        p.state.change(|s| {
            let actions = s.compute(obs, action_len)?;
            // SAFETY: `action_len` writable floats (header contract), not overlapping the
            // policy.
            unsafe { write_buffer(action, action_len, "action", actions) }
        })?
    })
}

/// Floats of memory each agent carries between steps: 0 for a memoryless policy, the LSTM
/// memory (`[h, c]`) for a recurrent one.
///
/// @param p   the policy; borrowed, only read.
/// @param out receives the memory size.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` or `AERO_ERROR_BUSY` (nothing written).
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `p`.
#[no_mangle]
pub extern "C" fn aero_policy_memory_size(
    p: Option<&AeroPolicy>,
    out: Option<&mut u32>,
) -> AeroStatus {
    call("aero_policy_memory_size", || {
        let p = required(p, "p")?;
        let out = required(out, "out")?;
        *out = u32::try_from(p.state.read(|s| s.policy.memory_size())?)
            .map_err(|_| Failure::invalid("memory size does not fit in 32 bits"))?;
        Ok(())
    })
}

/// Deterministic actions of a recurrent policy, with the memory held by the caller: one row
/// of `aero_policy_memory_size` floats per agent, zeros at the start of an agent's episode.
/// Each row of `obs` acts with its row of `memory_in`; the memory after the step is written to
/// `memory_out`, which the caller passes back as `memory_in` next step. The handle keeps no
/// memory of these calls, so any number of agents, in any order or batch size, can share one
/// policy.
///
/// @param p          the policy (must have memory: `aero_policy_memory_size` > 0); borrowed.
/// @param obs        `obs_len` floats: `batch` observations; borrowed for the call.
/// @param obs_len    a positive multiple of the observation size.
/// @param memory_in  `memory_len` floats: `batch` rows of memory; borrowed for the call.
/// @param memory_out receives `memory_len` floats: the new memory rows; caller-owned. It may
///                   be the same buffer as `memory_in` (updated in place).
/// @param memory_len exactly `batch * memory_size`.
/// @param action     receives `batch` actions of the policy's action size; caller-owned.
/// @param action_len exactly `batch * act` floats.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_INVALID_ARGUMENT` (memoryless
///         policy, lengths that do not match, NaN or infinite observation or memory),
///         `AERO_ERROR_BUFFER_TOO_SMALL` (action_len too short), `AERO_ERROR_NUMERICAL`,
///         `AERO_ERROR_BUSY`; on failure nothing is written.
///
/// Threads: one call at a time per policy, as `aero_policy_act`.
/// @pre `obs` is NULL or points to `obs_len` readable floats, `memory_in` NULL or to
///      `memory_len` readable floats, `memory_out` NULL or to `memory_len` writable floats,
///      `action` NULL or to `action_len` writable floats; `memory_out` and `action` overlap
///      neither `obs` nor each other.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_act_recurrent(
    p: *mut AeroPolicy,
    obs: *const f32,
    obs_len: usize,
    memory_in: *const f32,
    memory_out: *mut f32,
    memory_len: usize,
    action: *mut f32,
    action_len: usize,
) -> AeroStatus {
    call("aero_policy_act_recurrent", || {
        // SAFETY: NULL or live (header contract).
        let p = unsafe { handle_ref(p, "p") }?;
        // SAFETY: `obs_len` readable floats (header contract).
        let obs = unsafe { input_slice(obs, obs_len, "obs") }?;
        // Copied first: `memory_out` may alias `memory_in`.
        // SAFETY: `memory_len` readable floats (header contract).
        let memory = unsafe { input_slice(memory_in, memory_len, "memory_in") }?.to_vec();
        // SAFETY: writing nothing reads no caller memory.
        unsafe { write_buffer(action, action_len, "action", &[]) }?;
        // SAFETY: as above.
        unsafe { write_buffer(memory_out, memory_len, "memory_out", &[]) }?;
        p.state.change(|s| {
            let (actions, new_memory) = s.compute_recurrent(obs, &memory, action_len)?;
            // SAFETY: `action_len` writable floats (header contract), not overlapping the
            // policy.
            unsafe { write_buffer(action, action_len, "action", actions) }?;
            // SAFETY: `memory_len` writable floats (header contract), not overlapping the
            // policy; `memory_in` was copied before.
            unsafe { write_buffer(memory_out, memory_len, "memory_out", new_memory) }
        })?
    })
}

/// Clears a policy's recurrent memory (start of a new episode). No-op for policies without
/// memory.
///
/// @param p the policy; borrowed.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER` or `AERO_ERROR_BUSY` (nothing changed).
///
/// Threads: one call at a time per policy, as `aero_policy_act`.
/// @pre `p` is NULL or a live policy.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_reset(p: *mut AeroPolicy) -> AeroStatus {
    call("aero_policy_reset", || {
        // SAFETY: NULL or live (header contract).
        unsafe { handle_ref(p, "p") }?
            .state
            .change(|s| s.policy.reset())
    })
}

/// Saves a native policy as safetensors (the format training writes), atomically.
///
/// @param p    the policy; borrowed, only read.
/// @param path file to write (UTF-8); borrowed for the call.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`,
///         `AERO_ERROR_UNSUPPORTED` (the policy was loaded from ONNX), `AERO_ERROR_BUSY`.
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `p`.
/// @pre `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_save(
    p: Option<&AeroPolicy>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_policy_save", || {
        let p = required(p, "p")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(p.state.read(|s| s.policy.save(&path))??)
    })
}

/// Writes a policy as ONNX with the Unity ML-Agents model interface (version 3, opset 9,
/// observation normaliser inside the graph). A policy loaded from ONNX writes its model file
/// back unchanged.
///
/// @param p    the policy; borrowed, only read.
/// @param path file to write (UTF-8); borrowed for the call.
/// @return `AERO_OK`, `AERO_ERROR_NULL_POINTER`, `AERO_ERROR_IO`, `AERO_ERROR_BUSY`.
///
/// Threads: `AERO_ERROR_BUSY` while another call runs on `p`.
/// @pre `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_export_onnx(
    p: Option<&AeroPolicy>,
    path: *const c_char,
) -> AeroStatus {
    call("aero_policy_export_onnx", || {
        let p = required(p, "p")?;
        // SAFETY: NULL or NUL-terminated (header contract).
        let path = unsafe { c_path(path, "path") }?;
        Ok(p.state.read(|s| s.policy.export_onnx(&path))??)
    })
}

/// Releases a policy. NULL is a no-op. A call running on the policy on another thread is
/// waited for.
///
/// @param p the policy from `aero_policy_load` or `aero_trainer_policy`, or NULL; ownership
///          returns to the library, and `p` must not be used afterwards.
/// @pre `p` is NULL or a live policy, not freed before.
#[no_mangle]
pub unsafe extern "C" fn aero_policy_free(p: *mut AeroPolicy) {
    // SAFETY: NULL or live, given up by the caller (header contract).
    call_value((), || unsafe { Guarded::free(p, |h| &h.state) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::ActionSpace;

    fn act(p: &AeroPolicy, obs: &[f32], out: &mut [f32]) -> Result<(), Failure> {
        p.state.change(|s| {
            let actions = s.compute(obs, out.len())?;
            out.copy_from_slice(actions);
            Ok(())
        })?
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
        let p = AeroPolicy::from_policy(policy).unwrap();
        let mut out = [9.0f32; 4];
        let e = act(&p, &[0.0; 6], &mut out[..3]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_BUFFER_TOO_SMALL);
        let e = act(&p, &[0.0; 3], &mut out[..]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        assert_eq!(out, [9.0; 4]);
        let e = act(&p, &[0.0; 5], &mut out).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        let e = act(&p, &[0.0, f32::NAN, 0.0], &mut out[..2]).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_INVALID_ARGUMENT);
        assert_eq!(out, [9.0; 4]);
        act(&p, &[0.0; 6], &mut out).unwrap();
        act(&p, &[0.0; 3], &mut out[..2]).unwrap();
    }

    #[test]
    fn a_batch_too_large_for_memory_is_out_of_memory() {
        // 2^22 rows through a layer of 2^18 units: 4 TiB of layer buffers.
        let policy = Policy::init(
            1,
            ActionSpace::Continuous(1),
            &[1 << 18],
            crate::rl::Activation::Tanh,
            1,
        )
        .unwrap();
        let p = AeroPolicy::from_policy(policy).unwrap();
        let rows = 1 << 22;
        let obs = vec![0.0f32; rows];
        let mut out = vec![0.0f32; rows];
        let e = act(&p, &obs, &mut out).unwrap_err();
        assert_eq!(e.status, super::super::AERO_ERROR_OUT_OF_MEMORY, "{e:?}");
        assert!(e.message.contains("4194304 rows"), "{}", e.message);
        act(&p, &obs[..2], &mut out[..2]).unwrap();
    }
}
