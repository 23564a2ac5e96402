//! The environment interface PPO trains on (reference envs and the design environment).

/// Shape of an environment's actions.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ActionSpace {
    /// `n` real actions; the policy's output is meant to lie in `[-1, 1]` (environments clip).
    Continuous(usize),
    /// One categorical choice per branch; `branches[k]` options in branch `k`.
    Discrete(Vec<usize>),
}

impl ActionSpace {
    /// Floats in one action vector: `n` for continuous, one per branch for discrete
    /// (the chosen index as a float).
    pub fn len(&self) -> usize {
        match self {
            ActionSpace::Continuous(n) => *n,
            ActionSpace::Discrete(b) => b.len(),
        }
    }

    /// True when an action holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What one environment step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Reward for the step just taken.
    pub reward: f32,
    /// The episode ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// The episode was cut by a time limit (bootstrap from the value of the last observation).
    pub truncated: bool,
}

/// An episodic environment. `Send` so that parallel copies can step on worker threads.
pub trait Env: Send {
    /// Length of an observation vector.
    fn observation_size(&self) -> usize;
    /// Shape of the actions.
    fn action_space(&self) -> ActionSpace;
    /// Start an episode from a state drawn with `seed`; writes the first observation.
    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> crate::Result<()>;
    /// Apply `action`, write the next observation and return the transition.
    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> crate::Result<Transition>;

    /// Snapshot of the environment's internal state, for exact checkpoint resume. `None`
    /// (the default) means the environment cannot be saved: a resumed trainer then starts
    /// fresh episodes instead.
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Restore a snapshot made by [`Env::save_state`].
    fn load_state(&mut self, _state: &[u8]) -> crate::Result<()> {
        Err(crate::Error::Unsupported(
            "this environment cannot restore a saved state".into(),
        ))
    }
}
