//! A trained policy for deterministic inference, whichever file it came from: a native
//! [`Policy`] (`.safetensors`, run by the library's own forward pass with reusable batch
//! buffers) or an ML-Agents-interface ONNX model (`.onnx`, run by ONNX Runtime with its
//! recurrent memory carried between calls).

use std::path::Path;

use crate::rl::{MlpCache, Policy};
use crate::{Error, Result};

/// A policy for deterministic inference. One policy is used by one thread at a time (it
/// keeps scratch buffers and, for recurrent ONNX models, memory); different policies may be
/// used on different threads.
///
/// ```no_run
/// # fn main() -> aero::Result<()> {
/// let mut policy = aero::onnx::InferencePolicy::load("out/f1/policy.safetensors".as_ref())?;
/// let observation = vec![0.0; policy.observation_size()];
/// let mut action = vec![0.0; policy.action_size()];
/// policy.act(&observation, &mut action)?;
/// # Ok(())
/// # }
/// ```
pub struct InferencePolicy {
    kind: Kind,
}

enum Kind {
    Native(Box<NativePolicy>),
    #[cfg(feature = "onnxruntime")]
    Onnx {
        policy: Box<super::runtime::OnnxPolicy>,
        /// The model file as loaded, written back by [`InferencePolicy::export_onnx`].
        model: Vec<u8>,
    },
}

impl std::fmt::Debug for InferencePolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match &self.kind {
            Kind::Native(_) => "native",
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { .. } => "onnx",
        };
        f.debug_struct("InferencePolicy")
            .field("kind", &kind)
            .field("observation_size", &self.observation_size())
            .field("action_size", &self.action_size())
            .field("memory_size", &self.memory_size())
            .finish()
    }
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
    fn new(policy: Policy) -> Result<Self> {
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
    fn act(&mut self, observations: &[f32], actions: &mut [f32]) -> Result<()> {
        let p = &self.policy;
        if p.memory.is_some() {
            return Err(Error::invalid(format!(
                "the policy is recurrent (memory of {} floats per agent): act with its memory \
                 (aero_policy_act_recurrent)",
                p.memory_size()
            )));
        }
        let (obs_size, act_size) = (p.observation_size, p.action_space.len());
        let rows = observations.len() / obs_size;
        let grow = observations.len().saturating_sub(self.normalised.len());
        crate::memory::reserve(&mut self.normalised, grow, "the normalised observations")?;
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
                // Free the old buffers first: the new ones may only just fit.
                self.cache = p.actor.cache(1);
                self.cache = p.actor.try_cache(rows)?;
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
    ) -> Result<()> {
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

/// An error when any value of `values` is NaN or infinite; `what` names them.
fn check_finite(values: &[f32], what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(Error::invalid(format!("{what} value {k} is {}", values[k]))),
        None => Ok(()),
    }
}

/// A model with NaN weights (a damaged or hostile file) must not hand NaN to the host.
fn check_actions(actions: &[f32]) -> Result<()> {
    match actions.iter().position(|a| !a.is_finite()) {
        Some(k) => Err(Error::Numerical(format!(
            "the policy produced action value {k} = {}; its weights are not finite",
            actions[k]
        ))),
        None => Ok(()),
    }
}

impl InferencePolicy {
    /// A native policy (checked: sizes and weights consistent).
    pub fn native(policy: Policy) -> Result<Self> {
        Ok(InferencePolicy {
            kind: Kind::Native(Box::new(NativePolicy::new(policy)?)),
        })
    }

    /// Loads `.safetensors` (native) or `.onnx` (ONNX Runtime, loaded on first use from
    /// `$ORT_DYLIB_PATH` unless [`super::runtime::init`] was called), by extension or, for
    /// other names, by content.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = crate::read_file::read(path, crate::read_file::MAX_STATE_BYTES, "policy file")?;
        match file_kind(path, &bytes) {
            FileKind::Safetensors => Self::native(Policy::load(path)?),
            FileKind::Onnx => Self::from_onnx(bytes, &path.display().to_string()),
        }
    }

    /// An ONNX model with the ML-Agents interface from its encoded bytes; `origin` names it
    /// in error messages.
    #[cfg(feature = "onnxruntime")]
    pub fn from_onnx(model: Vec<u8>, origin: &str) -> Result<Self> {
        let policy = super::runtime::OnnxPolicy::from_bytes(&model, origin)?;
        Ok(InferencePolicy {
            kind: Kind::Onnx {
                policy: Box::new(policy),
                model,
            },
        })
    }

    /// An ONNX model with the ML-Agents interface from its encoded bytes: without the
    /// `onnxruntime` feature always an error (a format error for a corrupt file).
    #[cfg(not(feature = "onnxruntime"))]
    pub fn from_onnx(model: Vec<u8>, origin: &str) -> Result<Self> {
        super::inspect::decode_model(&model, origin)?;
        Err(Error::Unsupported(format!(
            "{origin}: ONNX models need ONNX Runtime, and this build has no `onnxruntime` feature"
        )))
    }

    /// The native policy, when this one is native.
    pub fn as_native(&self) -> Option<&Policy> {
        match &self.kind {
            Kind::Native(native) => Some(&native.policy),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { .. } => None,
        }
    }

    /// Floats in one observation.
    pub fn observation_size(&self) -> usize {
        match &self.kind {
            Kind::Native(native) => native.policy.observation_size,
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => policy.observation_size(),
        }
    }

    /// Floats per action (continuous actions, or one index per discrete branch).
    pub fn action_size(&self) -> usize {
        match &self.kind {
            Kind::Native(native) => native.policy.action_space.len(),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => policy.action_size(),
        }
    }

    /// The action space (continuous size, or discrete branch sizes).
    pub fn action_space(&self) -> crate::rl::ActionSpace {
        match &self.kind {
            Kind::Native(native) => native.policy.action_space.clone(),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => policy.action_space(),
        }
    }

    /// Floats of memory per agent (0 for a memoryless policy).
    pub fn memory_size(&self) -> usize {
        match &self.kind {
            Kind::Native(native) => native.policy.memory_size(),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => policy.memory_size(),
        }
    }

    /// Rows in `observations`: an error unless its length is a positive multiple of the
    /// observation size.
    pub fn batch_of(&self, observations: &[f32]) -> Result<usize> {
        let size = self.observation_size();
        if observations.is_empty() || !observations.len().is_multiple_of(size) {
            return Err(Error::invalid(format!(
                "obs_len is {}; it must be a positive multiple of the observation size {size}",
                observations.len()
            )));
        }
        Ok(observations.len() / size)
    }

    /// `batch` rows after checking that `actions` holds exactly `batch` actions.
    fn check_lengths(&self, observations: &[f32], actions: &[f32]) -> Result<usize> {
        let batch = self.batch_of(observations)?;
        let needed = batch * self.action_size();
        if actions.len() != needed {
            return Err(Error::invalid(format!(
                "action_len is {}; {batch} observation(s) give exactly {needed} floats",
                actions.len()
            )));
        }
        Ok(batch)
    }

    /// Deterministic actions: continuous `clamp(mean, -3, 3) / 3`, discrete the most likely
    /// index per branch. `observations` holds a batch of rows, `actions` receives exactly as
    /// many rows. A recurrent ONNX policy carries its memory from call to call (per row; a
    /// change of batch size restarts it); a native recurrent policy is refused (use
    /// [`InferencePolicy::act_recurrent`]). Errors on NaN or infinite observations, and with
    /// [`Error::Numerical`] when an action comes out NaN or infinite.
    pub fn act(&mut self, observations: &[f32], actions: &mut [f32]) -> Result<()> {
        self.check_lengths(observations, actions)?;
        match &mut self.kind {
            Kind::Native(native) => {
                check_finite(observations, "observation")?;
                native.act(observations, actions)?
            }
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => policy.act(observations, actions)?,
        }
        check_actions(actions)
    }

    /// Deterministic actions of a recurrent policy with caller-held memory: `memory_in` holds
    /// one row of [`InferencePolicy::memory_size`] floats per observation row, `memory_out`
    /// receives the memory after the step (the policy keeps none of it). A memoryless policy
    /// is an error.
    pub fn act_recurrent(
        &mut self,
        observations: &[f32],
        memory_in: &[f32],
        memory_out: &mut [f32],
        actions: &mut [f32],
    ) -> Result<()> {
        let m = self.memory_size();
        if m == 0 {
            return Err(Error::invalid(
                "the policy has no memory: act without memory (aero_policy_act)",
            ));
        }
        let batch = self.check_lengths(observations, actions)?;
        for (name, len) in [
            ("memory_in", memory_in.len()),
            ("memory_out", memory_out.len()),
        ] {
            if len != batch * m {
                return Err(Error::invalid(format!(
                    "{name} holds {len} floats; {batch} agent(s) with {m} floats of memory each \
                     need {}",
                    batch * m
                )));
            }
        }
        check_finite(memory_in, "memory")?;
        match &mut self.kind {
            Kind::Native(native) => {
                native.act_recurrent(observations, memory_in, memory_out, actions)?
            }
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { policy, .. } => {
                // The policy's own memory is left as it was.
                let kept = policy.memory().to_vec();
                policy.set_memory(batch, memory_in)?;
                let result = policy.act(observations, actions);
                memory_out.copy_from_slice(policy.memory());
                policy.set_memory(kept.len() / m, &kept)?;
                result?;
            }
        }
        check_actions(actions)
    }

    /// Clears the recurrent memory an ONNX policy carries between [`InferencePolicy::act`]
    /// calls (no-op otherwise).
    pub fn reset(&mut self) {
        #[cfg(feature = "onnxruntime")]
        if let Kind::Onnx { policy, .. } = &mut self.kind {
            policy.reset();
        }
    }

    /// Saves as safetensors, atomically (native policies only).
    pub fn save(&self, path: &Path) -> Result<()> {
        match &self.kind {
            Kind::Native(native) => native.policy.save(path),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { .. } => Err(Error::Unsupported(format!(
                "{}: a policy loaded from ONNX cannot be saved as safetensors (its weights stay \
                 inside ONNX Runtime)",
                path.display()
            ))),
        }
    }

    /// Writes as ONNX: the ML-Agents-interface export of a native policy, or the model file
    /// an ONNX policy was loaded from, unchanged.
    pub fn export_onnx(&self, path: &Path) -> Result<()> {
        match &self.kind {
            Kind::Native(native) => super::write_policy_onnx(&native.policy, path),
            #[cfg(feature = "onnxruntime")]
            Kind::Onnx { model, .. } => crate::safe_file::write(path, model),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::{ActionSpace, Activation};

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

    #[test]
    fn batches_match_single_rows_and_bad_lengths_are_refused() {
        let policy =
            Policy::init(3, ActionSpace::Continuous(2), &[4], Activation::Tanh, 1).unwrap();
        let mut p = InferencePolicy::native(policy.clone()).unwrap();
        let obs = [0.1, -0.2, 0.3, 0.5, 0.0, -1.0];
        let mut batch = [0.0f32; 4];
        p.act(&obs, &mut batch).unwrap();
        for row in 0..2 {
            let mut one = [0.0f32; 2];
            policy
                .act_deterministic(&obs[row * 3..row * 3 + 3], &mut one)
                .unwrap();
            assert_eq!(one, batch[row * 2..row * 2 + 2]);
        }
        assert!(p.act(&obs, &mut batch[..3]).is_err());
        assert!(p.act(&obs[..5], &mut batch).is_err());
        assert!(p.act(&[0.0, f32::NAN, 0.0], &mut batch[..2]).is_err());
        assert!(p.act_recurrent(&obs, &[], &mut [], &mut batch).is_err());
    }

    #[test]
    fn native_policies_with_non_finite_weights_are_refused() {
        // ONNX models are not checked on load; their non-finite actions are (tests of the C
        // ABI build one with a NaN bias).
        let mut policy =
            Policy::init(3, ActionSpace::Continuous(2), &[4], Activation::Tanh, 1).unwrap();
        policy.actor.layers.last_mut().unwrap().bias[0] = f32::NAN;
        assert!(InferencePolicy::native(policy).is_err());
        assert!(check_actions(&[0.5, f32::NAN]).is_err());
        assert!(check_actions(&[0.5, -1.0]).is_ok());
    }
}
