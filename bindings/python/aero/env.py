"""`Env`: the car-design environment over `aero_env_*`. Threads sharing one env take turns."""

from __future__ import annotations

import ctypes

from typing import Any, Union

import numpy as np
import numpy.typing as npt

from . import _abi, _defs, _lib
from ._arrays import as_float32, check_uint, fptr
from ._handle import Handle, new_handle_slot
from .errors import InvalidArgumentError
from .metrics import Metrics
from .model import Model

# The end-of-episode flags aero_env_step writes after the reward, as the header names them
# (`done`, or `terminated` and `truncated`).
_STEP_FLAGS = tuple(
    n for n in _abi.FUNCTIONS.get("aero_env_step", (None, (), ()))[2]
    if n in ("done", "terminated", "truncated")
) or ("done",)


#: An objective: "ke", "ke+df", "ke+df+vcc", or a dict of weights (`w_ke`, `w_df`, ...).
Objective = Union[str, dict[str, float]]

#: The paper's objectives as weights (w_ke, w_df, w_vcc) of the design potential; the
#: height-sum weight keeps the library's default.
OBJECTIVES = {"ke": (1.0, 0.0, 0.0), "ke+df": (1.0, 1.0, 0.0), "ke+df+vcc": (1.0, 1.0, 1.0)}


def _objective_fields(struct: ctypes.Structure, objective: Objective) -> dict[str, Any]:
    names = {name for name, *_ in type(struct)._fields_}
    if isinstance(objective, dict):
        return dict(objective)
    if "objective" in names:
        return {"objective": objective}
    key = "".join(str(objective).split()).lower()
    if key not in OBJECTIVES:
        raise InvalidArgumentError(
            f"unknown objective {objective!r}; expected one of {', '.join(OBJECTIVES)}", 1
        )
    return dict(zip(("w_ke", "w_df", "w_vcc"), OBJECTIVES[key]))


def env_def(
    objective: Objective | None = None, tunnel: dict[str, Any] | None = None, **fields: Any
) -> "_abi.AeroEnvDef":
    """`aero_env_def_default()` with `fields` set (names of `AeroEnvDef`).

    `objective` takes "ke", "ke+df" or "ke+df+vcc" (or a dict of weights); `tunnel` is a dict
    of `AeroTunnelDef` fields for the evaluations inside the env.
    """
    d: _abi.AeroEnvDef = _lib.raw("aero_env_def_default")()
    if objective is not None:
        fields = {**_objective_fields(d, objective), **fields}
    if tunnel is not None:
        fields["tunnel"] = dict(tunnel)
    _defs.apply(d, fields, _abi)
    return d


class Env(Handle):
    """The design environment around `model`: `reset(seed)` → observation, `step(action)` →
    `(observation, reward, terminated, truncated)`, `heights()` → the current design."""

    _free_fn = "aero_env_free"

    def __init__(
        self,
        model: Model,
        objective: Objective | None = None,
        tunnel: dict[str, Any] | None = None,
        **fields: Any,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
        d = env_def(objective, tunnel, **fields)
        out = new_handle_slot()
        with model.in_use():
            _lib.call("aero_env_new", model, ctypes.byref(d), ctypes.byref(out))
        super().__init__(out)
        self.model = model
        self.definition = _defs.as_dict(d)
        obs, act = ctypes.c_uint32(), ctypes.c_uint32()
        self._call("aero_env_sizes", ctypes.byref(obs), ctypes.byref(act))
        self.observation_size = obs.value
        self.action_size = act.value
        self._shape = model.shape
        self._metrics = _abi.AeroMetrics()

    def reset(self, seed: int = 0) -> npt.NDArray[np.float32]:
        """Back to the original design; returns the first observation (float32)."""
        obs = np.empty(self.observation_size, dtype=np.float32)
        self._call("aero_env_reset", check_uint(seed, "seed", 64), fptr(obs), obs.size)
        return obs

    def step(self, action: npt.ArrayLike) -> tuple[npt.NDArray[np.float32], float, bool, bool]:
        """Applies one action in [-1, 1]^K; returns `(obs, reward, terminated, truncated)`."""
        a = as_float32(action, "action", (self.action_size,))
        obs = np.empty(self.observation_size, dtype=np.float32)
        reward = ctypes.c_float()
        flags = [ctypes.c_uint32() for _ in _STEP_FLAGS]
        self._call(
            "aero_env_step",
            fptr(a),
            a.size,
            fptr(obs),
            obs.size,
            ctypes.byref(reward),
            *[ctypes.byref(f) for f in flags],
        )
        ended = dict(zip(_STEP_FLAGS, (bool(f.value) for f in flags)))
        # A design episode only ends at its time horizon: that is a truncation.
        terminated = ended.get("terminated", False)
        truncated = ended.get("truncated", ended.get("done", False))
        return obs, float(reward.value), terminated, truncated

    def heights(self) -> npt.NDArray[np.float32]:
        """The current design's column heights, m, float32 `[ny][nx]`."""
        out = np.empty(self._shape, dtype=np.float32)
        self._call("aero_env_heights", fptr(out), out.size)
        return out

    def metrics(self) -> tuple[Metrics, Metrics]:
        """`(current, original)`: the metrics of the current design (measured by the last
        step; the original's after a reset) and of the original design."""
        current, original = _abi.AeroMetrics(), _abi.AeroMetrics()
        self._call("aero_env_metrics", ctypes.byref(current), ctypes.byref(original))
        return Metrics(current), Metrics(original)
