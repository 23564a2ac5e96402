"""`aero.gym.DesignEnv`: the car-design environment as a `gymnasium.Env` (needs gymnasium).

Observations and actions are float32 boxes; an action in `[-1, 1]^K` moves the control-grid
cells of the car's height map. Episodes end by truncation after the env's time horizon.
Seeding follows gymnasium: `reset(seed=s)` reseeds the tunnel's random streams. `info` holds the
current design's metrics (and the original's under "original").

    import gymnasium
    import aero.gym  # registers "aero/Design-v0"
    env = gymnasium.make("aero/Design-v0", car="corvette-c8", objective="ke+df")
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from .env import Env, Objective
from .model import Model


class DesignEnv(gymnasium.Env):
    """A gymnasium view of `aero.Env`.

    `car` is a preset name or an `aero.Model`; `nx` the preset's resolution; `objective` one of
    "ke", "ke+df", "ke+df+vcc"; other keywords go to `aero.Env` (env definition fields, and
    `tunnel=dict(...)` for the tunnel). `render_mode="rgb_array"` renders the height map.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        car: str | Model = "f1",
        nx: int = 32,
        objective: Objective = "ke+df+vcc",
        render_mode: str | None = None,
        **fields: Any,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._own_model = not isinstance(car, Model)
        self.model = car if isinstance(car, Model) else Model.preset(car, nx)
        self.env = Env(self.model, objective=objective, **fields)
        n_obs, n_act = self.env.observation_size, self.env.action_size
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self._max_height = float(self.model.heights().max()) or 1.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:
            # Draw the env's seed from gymnasium's generator so unseeded resets still vary
            # deterministically after a seeded one.
            seed = int(self.np_random.integers(0, 2**63 - 1))
        obs = self.env.reset(seed)
        return obs, self._info()

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action has shape {action.shape}, expected {self.action_space.shape}")
        obs, reward, terminated, truncated = self.env.step(np.clip(action, -1.0, 1.0))
        return obs, float(reward), bool(terminated), bool(truncated), self._info()

    def _info(self) -> dict[str, Any]:
        # The current design's metrics as flat numbers (gymnasium's vector envs stack them),
        # and the original design's under "original".
        current, original = self.env.metrics()
        return {**current.as_dict(), "original": original.as_dict()}

    def render(self) -> npt.NDArray[np.uint8] | None:
        if self.render_mode != "rgb_array":
            return None
        h = self.env.heights()
        level = np.clip(h / self._max_height, 0.0, 1.0)
        rgb = np.stack([level, level ** 0.5, 1.0 - level], axis=-1)
        # Annotated: some numpy releases type this arithmetic as Any.
        image: npt.NDArray[np.uint8] = (255 * rgb).astype(np.uint8)
        return image

    def close(self) -> None:
        self.env.close()
        if self._own_model:
            self.model.close()
        super().close()


#: gymnasium id of `DesignEnv`, with these keyword defaults.
DESIGN_V0 = "aero/Design-v0"
DESIGN_V0_KWARGS: dict[str, Any] = {"car": "f1", "nx": 32, "objective": "ke+df+vcc"}


def register_envs() -> None:
    """Registers aero's gymnasium ids (a no-op for ids already registered). Importing this
    module calls it, so `gymnasium.make("aero.gym:aero/Design-v0")` works without an import."""
    if DESIGN_V0 not in gymnasium.registry:
        gymnasium.register(id=DESIGN_V0, entry_point=DesignEnv, kwargs=dict(DESIGN_V0_KWARGS))


register_envs()
