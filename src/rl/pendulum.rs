//! Port of gymnasium's Pendulum-v1 (semi-implicit Euler, 200-step limit).

use super::env::{ActionSpace, Env, Transition};
use crate::rng::Rng;

/// rad/s.
pub const MAX_SPEED: f64 = 8.0;
/// N·m.
pub const MAX_TORQUE: f64 = 2.0;
/// s.
pub const DT: f64 = 0.05;
/// m/s².
pub const GRAVITY: f64 = 10.0;
/// kg.
pub const MASS: f64 = 1.0;
/// m.
pub const LENGTH: f64 = 1.0;
/// Episode length limit (steps).
pub const MAX_EPISODE_STEPS: u32 = 200;

/// Pendulum-v1. Observation `[cos θ, sin θ, θ̇ (rad/s)]`; one continuous action in `[-1, 1]`
/// scaled to a torque of `±MAX_TORQUE` N·m (so the trainer's `clamp(a, -3, 3) / 3` maps to
/// gymnasium's torque range); reward `−(θ² + 0.1 θ̇² + 0.001 u²)` with θ wrapped to `[-π, π)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Pendulum {
    /// Angle from upright, rad.
    pub theta: f64,
    /// Angular velocity, rad/s.
    pub theta_dot: f64,
    /// Steps taken in the current episode.
    pub steps: u32,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

/// Wrap an angle to `[-π, π)`.
pub fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    /// A pendulum hanging still (call [`Env::reset`] before stepping).
    pub fn new() -> Self {
        Pendulum {
            theta: std::f64::consts::PI,
            theta_dot: 0.0,
            steps: 0,
        }
    }

    fn write_observation(&self, observation: &mut [f32]) {
        observation[0] = self.theta.cos() as f32;
        observation[1] = self.theta.sin() as f32;
        observation[2] = self.theta_dot as f32;
    }
}

fn check_len(observation: &[f32]) -> crate::Result<()> {
    if observation.len() != 3 {
        return Err(crate::Error::invalid(format!(
            "observation buffer has {} values, expected 3",
            observation.len()
        )));
    }
    Ok(())
}

impl Env for Pendulum {
    fn observation_size(&self) -> usize {
        3
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous(1)
    }

    fn reset(&mut self, seed: u64, observation: &mut [f32]) -> crate::Result<()> {
        check_len(observation)?;
        let mut rng = Rng::new(seed);
        self.theta = rng.uniform_range(-std::f64::consts::PI, std::f64::consts::PI);
        self.theta_dot = rng.uniform_range(-1.0, 1.0);
        self.steps = 0;
        self.write_observation(observation);
        Ok(())
    }

    fn step(&mut self, action: &[f32], observation: &mut [f32]) -> crate::Result<Transition> {
        check_len(observation)?;
        let a = match action {
            [a] if a.is_finite() => *a as f64,
            _ => {
                return Err(crate::Error::invalid(format!(
                    "Pendulum takes one finite action, got {action:?}"
                )))
            }
        };
        let u = (a * MAX_TORQUE).clamp(-MAX_TORQUE, MAX_TORQUE);
        let th = self.theta;
        let thdot = self.theta_dot;
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot
            + (3.0 * GRAVITY / (2.0 * LENGTH) * th.sin() + 3.0 / (MASS * LENGTH * LENGTH) * u)
                * DT)
            .clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + new_thdot * DT;
        self.theta_dot = new_thdot;
        self.steps += 1;
        self.write_observation(observation);
        Ok(Transition {
            reward: -cost as f32,
            terminated: false,
            truncated: self.steps >= MAX_EPISODE_STEPS,
        })
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        let mut out = Vec::with_capacity(20);
        out.extend(self.theta.to_le_bytes());
        out.extend(self.theta_dot.to_le_bytes());
        out.extend(self.steps.to_le_bytes());
        Some(out)
    }

    fn load_state(&mut self, state: &[u8]) -> crate::Result<()> {
        if state.len() != 20 {
            return Err(crate::Error::invalid("Pendulum state must be 20 bytes"));
        }
        self.theta = f64::from_le_bytes(state[0..8].try_into().expect("8 bytes"));
        self.theta_dot = f64::from_le_bytes(state[8..16].try_into().expect("8 bytes"));
        self.steps = u32::from_le_bytes(state[16..20].try_into().expect("4 bytes"));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn step_matches_hand_computation() {
        let mut env = Pendulum::new();
        env.theta = PI / 2.0;
        env.theta_dot = 1.0;
        let mut obs = [0.0f32; 3];
        // Action 0.5 → torque 1 N·m.
        let t = env.step(&[0.5], &mut obs).unwrap();
        // cost = (π/2)² + 0.1 + 0.001; θ̇' = 1 + (15 · 1 + 3 · 1) · 0.05 = 1.9; θ' = π/2 + 0.095.
        let cost = (PI / 2.0).powi(2) + 0.1 + 0.001;
        assert!((t.reward as f64 + cost).abs() < 1e-6);
        assert!((env.theta_dot - 1.9).abs() < 1e-12);
        assert!((env.theta - (PI / 2.0 + 0.095)).abs() < 1e-12);
        assert!((obs[1] as f64 - (PI / 2.0 + 0.095).sin()).abs() < 1e-6);
        assert!(!t.terminated && !t.truncated);
    }

    #[test]
    fn torque_and_speed_clamp_and_angle_wraps() {
        let mut env = Pendulum::new();
        env.theta = 3.0 * PI; // wraps to −π
        env.theta_dot = 7.9;
        let mut obs = [0.0f32; 3];
        let t = env.step(&[5.0], &mut obs).unwrap(); // torque clamps to 2
        let cost = PI * PI + 0.1 * 7.9 * 7.9 + 0.001 * 4.0;
        assert!((t.reward as f64 + cost).abs() < 1e-4, "{}", t.reward);
        assert_eq!(env.theta_dot, MAX_SPEED);
        assert!((angle_normalize(-PI) + PI).abs() < 1e-15);
        assert!(env.step(&[f32::NAN], &mut obs).is_err());
    }

    #[test]
    fn reset_ranges_and_time_limit() {
        let mut env = Pendulum::new();
        let mut obs = [0.0f32; 3];
        for seed in 0..50 {
            env.reset(seed, &mut obs).unwrap();
            assert!(env.theta.abs() <= PI && env.theta_dot.abs() <= 1.0);
        }
        let mut last = None;
        for _ in 0..MAX_EPISODE_STEPS {
            last = Some(env.step(&[0.0], &mut obs).unwrap());
        }
        assert!(last.unwrap().truncated);
    }
}
