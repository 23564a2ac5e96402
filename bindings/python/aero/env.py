"""`Env`: the car-design environment (DESIGN.md §6) over `aero_env_*`. One thread at a time."""

from __future__ import annotations

import ctypes

import numpy as np

from . import _abi, _defs, _lib
from ._arrays import as_float32, check_uint, fptr
from ._handle import Handle, new_handle_slot
from .model import Model


def env_def(objective: str | None = None, tunnel: dict | None = None, **fields):
    """`aero_env_def_default()` with `fields` set (names of `AeroEnvDef`).

    `objective` takes "ke", "ke+df" or "ke+df+vcc"; `tunnel` is a dict of `AeroTunnelDef`
    fields for the evaluations inside the env.
    """
    d = _lib.raw("aero_env_def_default")()
    if objective is not None:
        fields["objective"] = objective
    if tunnel is not None:
        fields["tunnel"] = dict(tunnel)
    _defs.apply(d, fields, _abi)
    return d


class Env(Handle):
    """The design environment around `model`: `reset(seed)` → observation, `step(action)` →
    `(observation, reward, terminated, truncated)`, `heights()` → the current design."""

    _free_fn = "aero_env_free"

    def __init__(self, model: Model, objective: str | None = None, tunnel: dict | None = None, **fields):
        if not isinstance(model, Model):
            raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
        d = env_def(objective, tunnel, **fields)
        out = new_handle_slot()
        _lib.call("aero_env_new", model, ctypes.byref(d), ctypes.byref(out))
        super().__init__(out)
        self.model = model
        self.definition = _defs.as_dict(d)
        obs, act = ctypes.c_uint32(), ctypes.c_uint32()
        _lib.call("aero_env_sizes", self, ctypes.byref(obs), ctypes.byref(act))
        self.observation_size = obs.value
        self.action_size = act.value
        self._shape = model.shape
        self._metrics = _abi.AeroMetrics()

    def reset(self, seed: int = 0) -> np.ndarray:
        """Back to the original design; returns the first observation (float32)."""
        obs = np.empty(self.observation_size, dtype=np.float32)
        _lib.call("aero_env_reset", self, check_uint(seed, "seed", 64), fptr(obs), obs.size)
        return obs

    def step(self, action):
        """Applies one action in [-1, 1]^K; returns `(obs, reward, terminated, truncated)`."""
        a = as_float32(action, "action", (self.action_size,))
        obs = np.empty(self.observation_size, dtype=np.float32)
        reward = ctypes.c_float()
        terminated, truncated = ctypes.c_uint32(), ctypes.c_uint32()
        _lib.call(
            "aero_env_step",
            self,
            fptr(a),
            a.size,
            fptr(obs),
            obs.size,
            ctypes.byref(reward),
            ctypes.byref(terminated),
            ctypes.byref(truncated),
        )
        return obs, float(reward.value), bool(terminated.value), bool(truncated.value)

    def heights(self) -> np.ndarray:
        """The current design's column heights, m, float32 `[ny][nx]`."""
        out = np.empty(self._shape, dtype=np.float32)
        _lib.call("aero_env_heights", self, fptr(out), out.size)
        return out
