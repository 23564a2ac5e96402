//! Port of gymnasium's CartPole-v1 (Euler integration, 500-step limit).

use super::env::{ActionSpace, Env, Transition};
use crate::rng::Rng;

/// m/s².
pub const GRAVITY: f64 = 9.8;
/// kg.
pub const CART_MASS: f64 = 1.0;
/// kg.
pub const POLE_MASS: f64 = 0.1;
/// Half the pole's length, m.
pub const POLE_HALF_LENGTH: f64 = 0.5;
/// N.
pub const FORCE: f64 = 10.0;
/// Integration step, s.
pub const TAU: f64 = 0.02;
/// |x| beyond this (m) terminates.
pub const X_THRESHOLD: f64 = 2.4;
/// |θ| beyond this (rad, 12°) terminates.
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// Episode length limit (steps).
pub const MAX_EPISODE_STEPS: u32 = 500;

/// CartPole-v1. Observation `[x (m), ẋ (m/s), θ (rad), θ̇ (rad/s)]`; one discrete branch of
/// two actions (0 pushes left, 1 pushes right); reward 1 per step.
#[derive(Debug, Clone, PartialEq)]
pub struct CartPole {
    /// `[x, ẋ, θ, θ̇]` in SI units, f64 like gymnasium.
    pub state: [f64; 4],
    /// Steps taken in the current episode.
    pub steps: u32,
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl CartPole {
    /// An environment at the origin (call [`Env::reset`] before stepping).
    pub fn new() -> Self {
        CartPole {
            state: [0.0; 4],
            steps: 0,
        }
    }

    fn write_observation(&self, observation: &mut [f32]) {
        for (o, s) in observation.iter_mut().zip(&self.state) {
            *o = *s as f32;
        }
    }
}

fn check_len(observation: &[f32], want: usize) -> crate::Result<()> {
    if observation.len() != want {
        return Err(crate::Error::invalid(format!(
            "observation buffer has {} values, expected {want}",
            observation.len()
        )));
    }
    Ok(())
}

impl Env for CartPole {
    fn observation_size(&self) -> usize {
        4
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(vec![2])
    }

    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> crate::Result<()> {
        check_len(observation, 4)?;
        let mut rng = Rng::new(seed);
        for s in &mut self.state {
            *s = rng.uniform_range(-0.05, 0.05);
        }
        self.steps = 0;
        self.write_observation(observation);
        Ok(())
    }

    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> crate::Result<Transition> {
        check_len(observation, 4)?;
        let push_right = match action {
            [a] if *a == 1.0 => true,
            [a] if *a == 0.0 => false,
            _ => {
                return Err(crate::Error::invalid(format!(
                    "CartPole takes one action 0 or 1, got {action:?}"
                )))
            }
        };
        let force = if push_right { FORCE } else { -FORCE };
        let [x, x_dot, theta, theta_dot] = self.state;
        let total_mass = CART_MASS + POLE_MASS;
        let polemass_length = POLE_MASS * POLE_HALF_LENGTH;
        let (sin, cos) = theta.sin_cos();
        let temp = (force + polemass_length * theta_dot * theta_dot * sin) / total_mass;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (POLE_HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * cos * cos / total_mass));
        let x_acc = temp - polemass_length * theta_acc * cos / total_mass;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
        self.steps += 1;
        let [x, _, theta, _] = self.state;
        let terminated = !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta);
        self.write_observation(observation);
        Ok(Transition {
            reward: 1.0,
            terminated,
            truncated: !terminated && self.steps >= MAX_EPISODE_STEPS,
        })
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        let mut out: Vec<u8> = self.state.iter().flat_map(|v| v.to_le_bytes()).collect();
        out.extend(self.steps.to_le_bytes());
        Some(out)
    }

    fn load_state(&mut self, state: &[u8]) -> crate::Result<()> {
        if state.len() != 36 {
            return Err(crate::Error::invalid("CartPole state must be 36 bytes"));
        }
        for (k, s) in self.state.iter_mut().enumerate() {
            *s = f64::from_le_bytes(state[8 * k..8 * k + 8].try_into().expect("8 bytes"));
        }
        self.steps = u32::from_le_bytes(state[32..36].try_into().expect("4 bytes"));
        Ok(())
    }
}

/// CartPole-v1 with the velocities removed from the observation: `[x (m), θ (rad)]` only, a
/// standard partially observed task (rl-baselines3-zoo's CartPoleNoVel-v1). Acting well needs
/// memory: the velocities must be inferred from successive observations. Dynamics, actions,
/// rewards and limits are [`CartPole`]'s.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CartPoleNoVel {
    /// The full environment.
    pub inner: CartPole,
    full: [f32; 4],
}

impl CartPoleNoVel {
    /// An environment at the origin (call [`Env::reset`] before stepping).
    pub fn new() -> Self {
        Self::default()
    }

    fn write_observation(&self, observation: &mut [f32]) {
        observation[0] = self.full[0];
        observation[1] = self.full[2];
    }
}

impl Env for CartPoleNoVel {
    fn observation_size(&self) -> usize {
        2
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(vec![2])
    }

    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> crate::Result<()> {
        check_len(observation, 2)?;
        self.inner.reset(seed, &mut self.full)?;
        self.write_observation(observation);
        Ok(())
    }

    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> crate::Result<Transition> {
        check_len(observation, 2)?;
        let t = self.inner.step(action, &mut self.full)?;
        self.write_observation(observation);
        Ok(t)
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        self.inner.save_state()
    }

    fn load_state(&mut self, state: &[u8]) -> crate::Result<()> {
        self.inner.load_state(state)?;
        self.inner.write_observation(&mut self.full);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_velocity_variant_shows_position_and_angle_only() {
        let (mut full, mut novel) = (CartPole::new(), CartPoleNoVel::new());
        let (mut a, mut b) = ([0.0f32; 4], [0.0f32; 2]);
        full.reset(9, &mut a).unwrap();
        novel.reset(9, &mut b).unwrap();
        assert_eq!(b, [a[0], a[2]]);
        for k in 0..20 {
            let action = [(k % 3 == 0) as u8 as f32];
            let ta = full.step(&action, &mut a).unwrap();
            let tb = novel.step(&action, &mut b).unwrap();
            assert_eq!(ta, tb);
            assert_eq!(b, [a[0], a[2]]);
        }
        let saved = novel.save_state().unwrap();
        let mut other = CartPoleNoVel::new();
        other.load_state(&saved).unwrap();
        assert_eq!(other, novel);
        assert!(novel.step(&[0.0], &mut [0.0; 4]).is_err());
    }

    #[test]
    fn one_push_right_from_rest_matches_hand_computation() {
        let mut env = CartPole::new();
        env.state = [0.0; 4];
        let mut obs = [0.0f32; 4];
        let t = env.step(&[1.0], &mut obs).unwrap();
        // θ = 0: temp = 10 / 1.1; θ̈ = −temp / (0.5 (4/3 − 0.1/1.1)); ẍ = temp − 0.05 θ̈ / 1.1.
        let temp = 10.0 / 1.1;
        let theta_acc = -temp / (0.5 * (4.0 / 3.0 - 0.1 / 1.1));
        let x_acc = temp - 0.05 * theta_acc / 1.1;
        assert_eq!(env.state, [0.0, 0.02 * x_acc, 0.0, 0.02 * theta_acc]);
        assert!(
            (theta_acc + 14.634146341463413).abs() < 1e-12,
            "{theta_acc}"
        );
        assert!((x_acc - 9.75609756097561).abs() < 1e-12, "{x_acc}");
        assert_eq!(t.reward, 1.0);
        assert!(!t.terminated && !t.truncated);
    }

    #[test]
    fn tilted_pole_step_and_termination() {
        let mut env = CartPole::new();
        env.state = [0.1, -0.2, 0.05, 0.3];
        let mut obs = [0.0f32; 4];
        env.step(&[0.0], &mut obs).unwrap();
        // Hand-evaluated with the gymnasium formulas (F = −10 N).
        let (s, c) = 0.05f64.sin_cos();
        let temp = (-10.0 + 0.05 * 0.09 * s) / 1.1;
        let ta = (9.8 * s - c * temp) / (0.5 * (4.0 / 3.0 - 0.1 * c * c / 1.1));
        let xa = temp - 0.05 * ta * c / 1.1;
        let want = [0.1 - 0.004, -0.2 + 0.02 * xa, 0.05 + 0.006, 0.3 + 0.02 * ta];
        for (a, b) in env.state.iter().zip(&want) {
            assert!((a - b).abs() < 1e-15);
        }
        env.state = [2.39, 1.0, 0.0, 0.0];
        assert!(env.step(&[1.0], &mut obs).unwrap().terminated);
        env.state = [0.0, 0.0, 0.2, 1.0];
        assert!(env.step(&[1.0], &mut obs).unwrap().terminated);
    }

    #[test]
    fn reset_is_small_and_seeded_and_limit_truncates() {
        let mut env = CartPole::new();
        let mut a = [0.0f32; 4];
        let mut b = [0.0f32; 4];
        env.reset(4, &mut a).unwrap();
        env.reset(4, &mut b).unwrap();
        assert_eq!(a, b);
        assert!(a.iter().all(|v| v.abs() <= 0.05));
        env.steps = MAX_EPISODE_STEPS - 1;
        env.state = [0.0; 4];
        let t = env.step(&[1.0], &mut a).unwrap();
        assert!(t.truncated && !t.terminated);
        assert!(env.step(&[2.0], &mut a).is_err());
        assert!(env.step(&[0.0, 1.0], &mut a).is_err());
    }
}
