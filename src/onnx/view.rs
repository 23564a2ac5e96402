//! What the exporter reads from a policy: a borrowed view of its normaliser, actor layers and
//! action distribution, validated before any graph is built.

use crate::rl::ActionSpace;

/// Hidden-layer activation of the actor MLP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HiddenActivation {
    /// `tanh(x)`.
    Tanh,
    /// `x * sigmoid(x)` (written as Sigmoid + Mul, as ML-Agents does).
    Swish,
}

/// One fully connected layer: `y = W x + b`.
#[derive(Debug, Clone, Copy)]
pub struct LayerView<'a> {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// `[outputs][inputs]`, row-major.
    pub weight: &'a [f32],
    /// `[outputs]`.
    pub bias: &'a [f32],
}

/// A policy as the exporter sees it.
#[derive(Debug, Clone)]
pub struct PolicyView<'a> {
    /// Length of one observation vector.
    pub observation_size: usize,
    /// Continuous (`n` means) or discrete (one logit group per branch).
    pub action_space: ActionSpace,
    /// Normaliser mean, `[observation_size]`.
    pub normaliser_mean: &'a [f32],
    /// Normaliser standard deviation `sqrt(max(var, 1e-8))`, `[observation_size]`.
    pub normaliser_std: &'a [f32],
    /// Actor layers, input first; the activation follows every layer but the last.
    pub layers: Vec<LayerView<'a>>,
    /// Hidden activation.
    pub activation: HiddenActivation,
    /// Continuous: state-independent log standard deviation, `[n]`; discrete: empty.
    pub log_std: &'a [f32],
    /// The training configuration as JSON, stored in the model's metadata.
    pub config_json: &'a str,
}

impl PolicyView<'_> {
    /// Number of actor outputs the action space needs (n means, or Σ branch sizes logits).
    pub fn head_size(&self) -> usize {
        match &self.action_space {
            ActionSpace::Continuous(n) => *n,
            ActionSpace::Discrete(branches) => branches.iter().sum(),
        }
    }

    /// Check every length and value; an inconsistent policy is an
    /// [`Error::InvalidArgument`](crate::Error::InvalidArgument).
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |message: String| Err(crate::Error::invalid(message));
        if self.observation_size == 0 {
            return bad("policy observation size is 0".into());
        }
        match &self.action_space {
            ActionSpace::Continuous(0) => return bad("continuous action size is 0".into()),
            ActionSpace::Continuous(n) if self.log_std.len() != *n => {
                return bad(format!(
                    "log_std has {} values for {n} continuous actions",
                    self.log_std.len()
                ))
            }
            ActionSpace::Discrete(branches) => {
                if branches.is_empty() || branches.contains(&0) {
                    return bad(format!(
                        "discrete branches {branches:?} must be non-empty and each > 0"
                    ));
                }
                if !self.log_std.is_empty() {
                    return bad("a discrete policy has no log_std".into());
                }
            }
            ActionSpace::Continuous(_) => {}
        }
        for (what, values) in [
            ("normaliser mean", self.normaliser_mean),
            ("normaliser std", self.normaliser_std),
        ] {
            if values.len() != self.observation_size {
                return bad(format!(
                    "{what} has {} values for observation size {}",
                    values.len(),
                    self.observation_size
                ));
            }
        }
        if self.normaliser_std.iter().any(|s| s.is_nan() || *s <= 0.0) {
            return bad("normaliser std must be positive".into());
        }
        if self.layers.is_empty() {
            return bad("actor has no layers".into());
        }
        let mut width = self.observation_size;
        for (k, layer) in self.layers.iter().enumerate() {
            if layer.inputs != width || layer.outputs == 0 {
                return bad(format!(
                    "actor layer {k} is {}→{} but its input is {width} wide",
                    layer.inputs, layer.outputs
                ));
            }
            if layer.weight.len() != layer.inputs * layer.outputs
                || layer.bias.len() != layer.outputs
            {
                return bad(format!(
                    "actor layer {k}: weight has {} values, bias {} (expected {} and {})",
                    layer.weight.len(),
                    layer.bias.len(),
                    layer.inputs * layer.outputs,
                    layer.outputs
                ));
            }
            width = layer.outputs;
        }
        if width != self.head_size() {
            return bad(format!(
                "actor head has {width} outputs, the action space needs {}",
                self.head_size()
            ));
        }
        let all_values = self
            .layers
            .iter()
            .flat_map(|l| l.weight.iter().chain(l.bias))
            .chain(self.normaliser_mean)
            .chain(self.normaliser_std)
            .chain(self.log_std);
        if all_values.into_iter().any(|v| !v.is_finite()) {
            return bad("policy parameters contain NaN or infinity".into());
        }
        Ok(())
    }
}
