"""sb3-contrib's RecurrentPPO with rl-baselines3-zoo's ppo_lstm preset for CartPoleNoVel-v1
(the anchor of aero's recurrent PPO; run by scripts/recurrent_check.sh in its own venv).

Usage: sb3_cartpole_novel.py STEPS SEED   → one JSON line: mean return of the last 100
training episodes (unnormalised, from the Monitor), episodes, steps/s.
"""
import json
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize


class NoVelocity(gym.ObservationWrapper):
    """CartPole-v1 observing [x, θ] only (the zoo's CartPoleNoVel-v1)."""

    def __init__(self, env):
        super().__init__(env)
        high = np.array([env.unwrapped.x_threshold * 2, env.unwrapped.theta_threshold_radians * 2],
                        dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)

    def observation(self, obs):
        return np.array([obs[0], obs[2]], dtype=np.float32)


def linear(start):
    return lambda progress: progress * start


def main():
    steps, seed = int(sys.argv[1]), int(sys.argv[2])
    torch.set_num_threads(1)
    env = make_vec_env("CartPole-v1", n_envs=8, seed=seed, wrapper_class=NoVelocity)
    env = VecNormalize(env, gamma=0.98)  # zoo `normalize: true`
    model = RecurrentPPO(
        "MlpLstmPolicy", env, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98,
        n_epochs=20, ent_coef=0.0, learning_rate=linear(1e-3), clip_range=linear(0.2),
        policy_kwargs=dict(ortho_init=False, activation_fn=torch.nn.ReLU, lstm_hidden_size=64,
                           enable_critic_lstm=True, net_arch=dict(pi=[64], vf=[64])),
        seed=seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    returns = [e["r"] for e in model.ep_info_buffer]
    print(json.dumps({
        "env": "CartPoleNoVel-v1 (sb3-contrib RecurrentPPO)", "steps": model.num_timesteps,
        "mean_return_last_100": float(np.mean(returns)) if returns else None,
        "episodes_in_mean": len(returns), "steps_per_second": model.num_timesteps / seconds,
        "seconds": seconds,
    }))


if __name__ == "__main__":
    main()
