//! The trained policy: observation normaliser + actor MLP + log-std, with inference and
//! safetensors save/load.

use std::path::Path;

use super::env::ActionSpace;
use super::mlp::{Activation, Dense, Mlp};
use super::normaliser::Normaliser;
use super::recurrent::{self, Recurrent, StepScratch};
use super::tensor_file::{TensorReader, TensorWriter};

/// Value of the `format` metadata entry of a policy file.
pub const POLICY_FORMAT: &str = "aero.policy";
/// Version of the policy file layout: 2 requires the content checksum (version 1 files,
/// written before checksums existed, still load without one).
pub const POLICY_FORMAT_VERSION: u32 = 2;
/// Continuous actions are clamped to `[-ACTION_CLIP, ACTION_CLIP]` and divided by it.
pub const ACTION_CLIP: f32 = 3.0;

/// A policy for inference and export.
///
/// File layout (safetensors): tensors `actor.{k}.weight` `[outputs, inputs]`,
/// `actor.{k}.bias` `[outputs]`, `log_std` `[n]` (continuous only), `normaliser.mean` and
/// `normaliser.var` `[observation_size]`; metadata `format` = `aero.policy`,
/// `format_version`, `observation_size`, `action_space` (JSON), `activation`, `actor_sizes`
/// (JSON array), `normaliser_count`, `config` (the training configuration as JSON).
/// A recurrent policy adds metadata `memory_size` and tensors `memory.lstm.w_input`
/// `[4h, features]`, `memory.lstm.w_hidden` `[4h, h]`, `memory.lstm.bias` `[4h]` (gate blocks
/// i, o, f, c), `memory.head.weight` `[outputs, h]` and `memory.head.bias` `[outputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// Observation length.
    pub observation_size: usize,
    /// Action shape.
    pub action_space: ActionSpace,
    /// Observation normaliser applied before the actor.
    pub normaliser: Normaliser,
    /// Continuous: `n` outputs = action mean; discrete: `Σ branches` logits. For a recurrent
    /// policy, the observation encoder (every layer followed by the activation).
    pub actor: Mlp,
    /// Recurrent policies: the LSTM over the encoder's output and the head that gives the
    /// actor outputs. Each agent then carries `memory_size()` values from step to step.
    pub memory: Option<Recurrent>,
    /// Continuous: `n` state-independent log standard deviations; discrete: empty.
    pub log_std: Vec<f32>,
    /// The training configuration, as JSON (metadata).
    pub config_json: String,
}

/// Number of actor outputs an action space needs.
pub fn actor_outputs(space: &ActionSpace) -> usize {
    match space {
        ActionSpace::Continuous(n) => *n,
        ActionSpace::Discrete(b) => b.iter().sum(),
    }
}

/// Write `mlp`'s layers as `{prefix}.{k}.weight` / `{prefix}.{k}.bias`.
pub(crate) fn write_mlp(w: &mut TensorWriter, prefix: &str, mlp: &Mlp) {
    for (k, l) in mlp.layers.iter().enumerate() {
        w.f32(
            format!("{prefix}.{k}.weight"),
            &[l.outputs, l.inputs],
            &l.weight,
        );
        w.f32(format!("{prefix}.{k}.bias"), &[l.outputs], &l.bias);
    }
}

/// Read an MLP of widths `sizes` written by [`write_mlp`].
pub(crate) fn read_mlp(
    r: &TensorReader,
    prefix: &str,
    sizes: &[usize],
    activation: Activation,
) -> crate::Result<Mlp> {
    let layers = sizes
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            Ok(Dense {
                inputs: w[0],
                outputs: w[1],
                weight: r.f32(&format!("{prefix}.{k}.weight"), &[w[1], w[0]])?,
                bias: r.f32(&format!("{prefix}.{k}.bias"), &[w[1]])?,
            })
        })
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(Mlp { layers, activation })
}

/// Write `m` as `{prefix}.lstm.{w_input,w_hidden,bias}` and `{prefix}.head.{weight,bias}`.
pub(crate) fn write_recurrent(w: &mut TensorWriter, prefix: &str, m: &Recurrent) {
    let (l, h) = (&m.lstm, &m.head);
    let g = 4 * l.hidden;
    w.f32(format!("{prefix}.lstm.w_input"), &[g, l.inputs], &l.w_input);
    w.f32(
        format!("{prefix}.lstm.w_hidden"),
        &[g, l.hidden],
        &l.w_hidden,
    );
    w.f32(format!("{prefix}.lstm.bias"), &[g], &l.bias);
    w.f32(
        format!("{prefix}.head.weight"),
        &[h.outputs, h.inputs],
        &h.weight,
    );
    w.f32(format!("{prefix}.head.bias"), &[h.outputs], &h.bias);
}

/// Read what [`write_recurrent`] wrote for `features` inputs, `memory_size` memory and
/// `outputs` head outputs.
pub(crate) fn read_recurrent(
    r: &TensorReader,
    prefix: &str,
    features: usize,
    memory_size: usize,
    outputs: usize,
) -> crate::Result<Recurrent> {
    let hidden = memory_size / 2;
    let g = 4 * hidden;
    Ok(Recurrent {
        lstm: super::lstm::Lstm {
            inputs: features,
            hidden,
            w_input: r.f32(&format!("{prefix}.lstm.w_input"), &[g, features])?,
            w_hidden: r.f32(&format!("{prefix}.lstm.w_hidden"), &[g, hidden])?,
            bias: r.f32(&format!("{prefix}.lstm.bias"), &[g])?,
        },
        head: Dense {
            inputs: hidden,
            outputs,
            weight: r.f32(&format!("{prefix}.head.weight"), &[outputs, hidden])?,
            bias: r.f32(&format!("{prefix}.head.bias"), &[outputs])?,
        },
    })
}

impl Policy {
    /// A freshly initialised policy: actor widths `[observation_size, hidden.., outputs]`,
    /// orthogonal weights (gain √2 hidden, 0.01 head), log-std 0, identity normaliser.
    pub fn init(
        observation_size: usize,
        action_space: ActionSpace,
        hidden: &[usize],
        activation: Activation,
        seed: u64,
    ) -> crate::Result<Policy> {
        let mut sizes = vec![observation_size];
        sizes.extend_from_slice(hidden);
        sizes.push(actor_outputs(&action_space));
        let mut rng = crate::rng::Rng::new(seed);
        let actor = Mlp::orthogonal(&sizes, activation, std::f32::consts::SQRT_2, 0.01, &mut rng)?;
        let log_std = match action_space {
            ActionSpace::Continuous(n) => vec![0.0; n],
            ActionSpace::Discrete(_) => Vec::new(),
        };
        let policy = Policy {
            observation_size,
            action_space,
            normaliser: Normaliser::new(observation_size),
            actor,
            memory: None,
            log_std,
            config_json: "{}".into(),
        };
        policy.validate()?;
        Ok(policy)
    }

    /// Check that every size agrees and every parameter is finite.
    pub fn validate(&self) -> crate::Result<()> {
        if self.observation_size == 0 {
            return Err(crate::Error::invalid("policy with empty observations"));
        }
        let outputs = actor_outputs(&self.action_space);
        match &self.action_space {
            ActionSpace::Continuous(0) => {
                return Err(crate::Error::invalid("policy with no actions"));
            }
            ActionSpace::Discrete(b) if b.is_empty() || b.contains(&0) => {
                return Err(crate::Error::invalid(format!(
                    "discrete branches {b:?} must be non-empty and non-zero"
                )));
            }
            _ => {}
        }
        self.actor.validate()?;
        if self.actor.input_size() != self.observation_size {
            return Err(crate::Error::invalid(format!(
                "actor takes {} inputs, observations have {}",
                self.actor.input_size(),
                self.observation_size
            )));
        }
        let head_outputs = match &self.memory {
            Some(m) => {
                m.check(self.actor.output_size())?;
                m.head.outputs
            }
            None => self.actor.output_size(),
        };
        if head_outputs != outputs {
            return Err(crate::Error::invalid(format!(
                "actor has {head_outputs} outputs, the action space needs {outputs}"
            )));
        }
        let want_log_std = match self.action_space {
            ActionSpace::Continuous(n) => n,
            ActionSpace::Discrete(_) => 0,
        };
        if self.log_std.len() != want_log_std {
            return Err(crate::Error::invalid(format!(
                "policy has {} log-std values, expected {want_log_std}",
                self.log_std.len()
            )));
        }
        self.normaliser.validate(self.observation_size)?;
        if !self.actor.is_finite()
            || !self.log_std.iter().all(|v| v.is_finite())
            || !self.memory.as_ref().is_none_or(Recurrent::is_finite)
        {
            return Err(crate::Error::Numerical(
                "policy parameters are not finite".into(),
            ));
        }
        Ok(())
    }

    /// Memory values each agent carries between steps (`[h, c]`); 0 for a feed-forward
    /// policy.
    pub fn memory_size(&self) -> usize {
        self.memory.as_ref().map_or(0, Recurrent::memory_size)
    }

    /// Number of actor outputs (action means or logits).
    pub fn output_size(&self) -> usize {
        match &self.memory {
            Some(m) => m.head.outputs,
            None => self.actor.output_size(),
        }
    }

    /// Raw actor output for one observation: continuous → action mean (before clamping),
    /// discrete → logits. Errors on wrong lengths or non-finite input, and on a recurrent
    /// policy (which needs its memory: [`Policy::actor_output_with_memory`]).
    pub fn actor_output(&self, obs: &[f32], out: &mut [f32]) -> crate::Result<()> {
        if self.memory.is_some() {
            return Err(crate::Error::invalid(format!(
                "the policy is recurrent (memory of {} values per agent): act with memory",
                self.memory_size()
            )));
        }
        self.check_obs_out(obs, out)?;
        let mut x = vec![0.0; self.observation_size];
        self.normaliser.normalise(obs, &mut x);
        let width = self.actor.max_width();
        let (mut a, mut b) = (vec![0.0; width], vec![0.0; width]);
        self.actor.forward_one(&x, out, &mut a, &mut b);
        Ok(())
    }

    /// [`Policy::actor_output`] of a recurrent policy: `memory_in` is the agent's memory
    /// before this step (zeros at an episode start), `memory_out` receives it after
    /// (`memory_size()` values each). A feed-forward policy takes empty memories.
    pub fn actor_output_with_memory(
        &self,
        obs: &[f32],
        memory_in: &[f32],
        memory_out: &mut [f32],
        out: &mut [f32],
    ) -> crate::Result<()> {
        let m = self.memory_size();
        if memory_in.len() != m || memory_out.len() != m {
            return Err(crate::Error::invalid(format!(
                "memory buffers have {} and {} values, the policy carries {m}",
                memory_in.len(),
                memory_out.len()
            )));
        }
        let Some(rec) = &self.memory else {
            return self.actor_output(obs, out);
        };
        self.check_obs_out(obs, out)?;
        if let Some(k) = memory_in.iter().position(|v| !v.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "memory[{k}] = {} is not finite",
                memory_in[k]
            )));
        }
        let mut x = vec![0.0; self.observation_size];
        self.normaliser.normalise(obs, &mut x);
        memory_out.copy_from_slice(memory_in);
        let wt = recurrent::transposed(&self.actor, rec);
        recurrent::step(
            &self.actor,
            rec,
            &wt,
            &x,
            memory_out,
            out,
            &mut StepScratch::default(),
        );
        Ok(())
    }

    fn check_obs_out(&self, obs: &[f32], out: &[f32]) -> crate::Result<()> {
        if obs.len() != self.observation_size {
            return Err(crate::Error::invalid(format!(
                "observation has {} values, the policy expects {}",
                obs.len(),
                self.observation_size
            )));
        }
        let outputs = self.output_size();
        if out.len() != outputs {
            return Err(crate::Error::invalid(format!(
                "actor output buffer has {} values, expected {outputs}",
                out.len()
            )));
        }
        if let Some(k) = obs.iter().position(|v| !v.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "observation[{k}] = {} is not finite",
                obs[k]
            )));
        }
        Ok(())
    }

    /// Deterministic action: continuous → `clamp(mean, -3, 3) / 3` (ML-Agents' convention);
    /// discrete → argmax index per branch, as f32. Errors on wrong lengths / NaN input.
    pub fn act_deterministic(&self, obs: &[f32], action: &mut [f32]) -> crate::Result<()> {
        if action.len() != self.action_space.len() {
            return Err(crate::Error::invalid(format!(
                "action buffer has {} values, the policy produces {}",
                action.len(),
                self.action_space.len()
            )));
        }
        let mut out = vec![0.0; self.output_size()];
        self.actor_output(obs, &mut out)?;
        self.action_from_output(&out, action)
    }

    /// [`Policy::act_deterministic`] with memory (see [`Policy::actor_output_with_memory`]).
    pub fn act_deterministic_with_memory(
        &self,
        obs: &[f32],
        memory_in: &[f32],
        memory_out: &mut [f32],
        action: &mut [f32],
    ) -> crate::Result<()> {
        if action.len() != self.action_space.len() {
            return Err(crate::Error::invalid(format!(
                "action buffer has {} values, the policy produces {}",
                action.len(),
                self.action_space.len()
            )));
        }
        let mut out = vec![0.0; self.output_size()];
        self.actor_output_with_memory(obs, memory_in, memory_out, &mut out)?;
        self.action_from_output(&out, action)
    }

    /// The deterministic action for one row of actor output (`out`: `actor.output_size()`
    /// values; `action`: `action_space.len()`): continuous → `clamp(mean, -3, 3) / 3`,
    /// discrete → argmax index per branch. Errors when the result is not finite.
    pub fn action_from_output(&self, out: &[f32], action: &mut [f32]) -> crate::Result<()> {
        match &self.action_space {
            ActionSpace::Continuous(_) => {
                for (a, m) in action.iter_mut().zip(out) {
                    *a = m.clamp(-ACTION_CLIP, ACTION_CLIP) / ACTION_CLIP;
                }
            }
            ActionSpace::Discrete(branches) => {
                let mut start = 0;
                for (a, &n) in action.iter_mut().zip(branches) {
                    let logits = &out[start..start + n];
                    let mut best = 0;
                    for (k, &v) in logits.iter().enumerate() {
                        if v > logits[best] {
                            best = k;
                        }
                    }
                    *a = best as f32;
                    start += n;
                }
            }
        }
        if action.iter().any(|v| !v.is_finite()) {
            return Err(crate::Error::Numerical(
                "policy produced a non-finite action".into(),
            ));
        }
        Ok(())
    }

    /// Write the policy as safetensors with JSON metadata (atomically).
    pub fn save(&self, path: &Path) -> crate::Result<()> {
        self.validate()?;
        let mut w = TensorWriter::new();
        self.write_into(&mut w)?;
        w.write_atomic(path)
    }

    pub(crate) fn write_into(&self, w: &mut TensorWriter) -> crate::Result<()> {
        w.meta("format", POLICY_FORMAT);
        w.meta("format_version", POLICY_FORMAT_VERSION.to_string());
        w.meta("observation_size", self.observation_size.to_string());
        w.meta(
            "action_space",
            serde_json::to_string(&self.action_space)
                .map_err(|e| crate::Error::invalid(e.to_string()))?,
        );
        w.meta("activation", self.actor.activation.name());
        w.meta(
            "actor_sizes",
            serde_json::to_string(&self.actor.sizes())
                .map_err(|e| crate::Error::invalid(e.to_string()))?,
        );
        w.meta("normaliser_count", format!("{:?}", self.normaliser.count));
        w.meta("config", self.config_json.clone());
        write_mlp(w, "actor", &self.actor);
        if let Some(m) = &self.memory {
            w.meta("memory_size", m.memory_size().to_string());
            write_recurrent(w, "memory", m);
        }
        if !self.log_std.is_empty() {
            w.f32("log_std", &[self.log_std.len()], &self.log_std);
        }
        let n = self.observation_size;
        w.f32("normaliser.mean", &[n], &self.normaliser.mean);
        w.f32("normaliser.var", &[n], &self.normaliser.var);
        Ok(())
    }

    /// Read a policy written by [`Policy::save`]; corrupt, truncated or inconsistent files are
    /// [`crate::Error::Format`].
    pub fn load(path: &Path) -> crate::Result<Policy> {
        let r = TensorReader::open(path)?;
        Self::read_from(&r, path)
    }

    pub(crate) fn read_from(r: &TensorReader, path: &Path) -> crate::Result<Policy> {
        let format = r.meta("format")?;
        if format != POLICY_FORMAT {
            return Err(crate::Error::format(
                path,
                format!("format is {format:?}, expected {POLICY_FORMAT:?}"),
            ));
        }
        let version: u32 = r.meta_parse("format_version")?;
        if !(1..=POLICY_FORMAT_VERSION).contains(&version) {
            return Err(crate::Error::format(
                path,
                format!("policy format version {version} is not supported"),
            ));
        }
        // Without this a damaged file could pass by losing its checksum entry.
        if version >= 2 && !r.has_checksum() {
            return Err(crate::Error::format(
                path,
                format!(
                    "policy format version {version} has no checksum entry: the file is damaged"
                ),
            ));
        }
        let observation_size: usize = r.meta_parse("observation_size")?;
        let action_space: ActionSpace = r.meta_json("action_space")?;
        let activation = Activation::from_name(r.meta("activation")?)
            .map_err(|e| crate::Error::format(path, e.to_string()))?;
        let sizes: Vec<usize> = r.meta_json("actor_sizes")?;
        if sizes.len() < 2 || sizes.contains(&0) || sizes.iter().any(|&s| s > 1 << 20) {
            return Err(crate::Error::format(
                path,
                format!("actor sizes {sizes:?} are not valid"),
            ));
        }
        let actor = read_mlp(r, "actor", &sizes, activation)?;
        let memory = match r.meta("memory_size") {
            Ok(text) => {
                let m: usize = text
                    .parse()
                    .ok()
                    .filter(|m: &usize| m.is_multiple_of(2) && (2..=1 << 16).contains(m))
                    .ok_or_else(|| {
                        crate::Error::format(path, format!("memory_size {text:?} is not valid"))
                    })?;
                let outputs = actor_outputs(&action_space);
                Some(read_recurrent(
                    r,
                    "memory",
                    actor.output_size(),
                    m,
                    outputs,
                )?)
            }
            Err(_) => None,
        };
        let log_std = match action_space {
            ActionSpace::Continuous(n) => r.f32("log_std", &[n])?,
            ActionSpace::Discrete(_) => Vec::new(),
        };
        let normaliser = Normaliser {
            mean: r.f32("normaliser.mean", &[observation_size])?,
            var: r.f32("normaliser.var", &[observation_size])?,
            count: r.meta_parse("normaliser_count")?,
        };
        let policy = Policy {
            observation_size,
            action_space,
            normaliser,
            actor,
            memory,
            log_std,
            config_json: r.meta("config")?.to_string(),
        };
        policy
            .validate()
            .map_err(|e| crate::Error::format(path, e.to_string()))?;
        Ok(policy)
    }
}
