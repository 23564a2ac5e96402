"""`aero.gym.DesignEnv`: the car-design environment as a `gymnasium.Env` (needs gymnasium).

Observations and actions are float32 boxes; an action in `[-1, 1]^K` moves the control-grid
cells of the car's height map (DESIGN.md §6). Episodes end by truncation after the env's time
horizon. Seeding follows gymnasium: `reset(seed=s)` reseeds the tunnel's random streams.
"""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from .env import Env
from .model import Model


class DesignEnv(gymnasium.Env):
    """A gymnasium view of `aero.Env`.

    `car` is a preset name or an `aero.Model`; `nx` the preset's resolution; `objective` one of
    "ke", "ke+df", "ke+df+vcc"; other keywords go to `aero.Env` (env definition fields, and
    `tunnel=dict(...)` for the tunnel). `render_mode="rgb_array"` renders the height map.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, car="f1", nx: int = 32, objective: str = "ke+df+vcc", render_mode=None, **fields):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._own_model = not isinstance(car, Model)
        self.model = Model.preset(car, nx) if self._own_model else car
        self.env = Env(self.model, objective=objective, **fields)
        n_obs, n_act = self.env.observation_size, self.env.action_size
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self._max_height = float(self.model.heights().max()) or 1.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            # Draw the env's seed from gymnasium's generator so unseeded resets still vary
            # deterministically after a seeded one.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        obs = self.env.reset(seed)
        return obs, self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape}")
        obs, reward, terminated, truncated = self.env.step(np.clip(action, -1.0, 1.0))
        return obs, float(reward), bool(terminated), bool(truncated), self._info()

    def _info(self):
        return {}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        h = self.env.heights()
        level = np.clip(h / self._max_height, 0.0, 1.0)
        rgb = np.stack([level, level ** 0.5, 1.0 - level], axis=-1)
        return (255 * rgb).astype(np.uint8)

    def close(self):
        self.env.close()
        if self._own_model:
            self.model.close()
        super().close()
