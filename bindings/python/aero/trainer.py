"""`Trainer`: PPO training of a design policy inside the library, with a Python progress callback."""

from __future__ import annotations

import ctypes
import os
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from . import _abi, _defs, _lib
from ._arrays import check_uint, fptr
from ._handle import Handle, new_handle_slot
from ._types import StrPath
from .env import env_def
from .errors import CancelledError
from .metrics import Metrics
from .model import Model
from .policy import Policy

# `aero train`'s default budget: the schedules of a preset end there unless `max_steps` is given.
DEFAULT_PRESET_STEPS = 131072


class Progress:
    """What the library reports after each PPO update: `step` (environment steps so far),
    `mean_reward`, and `metrics` of the current design (`aero.Metrics`)."""

    __slots__ = ("step", "mean_reward", "metrics")

    def __init__(self, step: int, mean_reward: float, metrics: Metrics | None):
        self.step = int(step)
        self.mean_reward = float(mean_reward)
        self.metrics = metrics

    def __repr__(self) -> str:
        return f"Progress(step={self.step}, mean_reward={self.mean_reward:.6g})"


class Trainer(Handle):
    """Trains a PPO policy that reshapes `model` (defaults: the paper's Table I).

    `objective`, `tunnel` (dict of tunnel fields) and `env` (dict of env fields) configure the
    environment. `preset` ("paper" or "tuned", the preset `aero train` uses) starts from that
    design preset with its schedules spanning `max_steps` (default 131072) instead of Table I;
    other keywords are `AeroTrainerDef` fields. One thread at a time.
    """

    _free_fn = "aero_trainer_free"

    def __init__(
        self,
        model: Model,
        objective: str | dict[str, float] | None = None,
        tunnel: dict[str, Any] | None = None,
        env: dict[str, Any] | None = None,
        preset: str | None = None,
        **fields: Any,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
        e = env_def(objective, tunnel, **(env or {}))
        if preset is None:
            d = _lib.raw("aero_trainer_def_default")()
        else:
            if not isinstance(preset, str):
                raise TypeError(f"preset must be a str, got {type(preset).__name__}")
            d = _abi.AeroTrainerDef()
            steps = check_uint(fields.get("max_steps", DEFAULT_PRESET_STEPS), "max_steps", 64)
            _lib.call("aero_trainer_def_preset", preset.encode(), steps, ctypes.byref(d))
        _defs.apply(d, fields, _abi)
        out = new_handle_slot()
        with model.in_use():
            _lib.call("aero_trainer_new", model, ctypes.byref(e), ctypes.byref(d), ctypes.byref(out))
        super().__init__(out)
        self.model = model
        self.definition = _defs.as_dict(d)

    def train(self, steps: int, progress: Callable[[Progress], object] | None = None) -> None:
        """Trains until `steps` more environment steps are done.

        `progress(p: Progress)` is called after every PPO update (on the calling thread); it
        returns False to stop cleanly (other return values continue). An exception raised by
        `progress` stops training and is re-raised here.
        """
        steps = check_uint(steps, "steps", 64)
        failure: list[BaseException] = []
        stopped: list[bool] = []

        def on_progress(step: int, mean_reward: float, metrics_ptr: Any, _user: object) -> int:
            if progress is None:
                return 0
            try:
                metrics = Metrics(metrics_ptr.contents) if metrics_ptr else None
                if progress(Progress(step, mean_reward, metrics)) is False:
                    stopped.append(True)
                    return 1
            except BaseException as e:  # noqa: BLE001 — re-raised below, never into C
                failure.append(e)
                return 1
            return 0

        callback = _abi.AeroProgressFn(on_progress)  # kept alive for the whole call
        try:
            self._call("aero_trainer_train", steps, callback, None)
        except CancelledError:
            if not (failure or stopped):
                raise
        if failure:
            raise failure[0]

    def policy(self) -> Policy:
        """A snapshot of the current policy."""
        out = new_handle_slot()
        self._call("aero_trainer_policy", ctypes.byref(out))
        return Policy(out)

    def best_heights(self) -> npt.NDArray[np.float32]:
        """The best design seen so far (by the training objective), m, float32 `[ny][nx]`."""
        out = np.empty(self.model.shape, dtype=np.float32)
        self._call("aero_trainer_best_heights", fptr(out), out.size)
        return out

    def save_checkpoint(self, path: StrPath) -> None:
        """Writes a resumable checkpoint (atomically)."""
        self._call("aero_trainer_save_checkpoint", os.fsencode(path))

    def load_checkpoint(self, path: StrPath) -> None:
        """Restores a checkpoint written by `save_checkpoint`."""
        self._call("aero_trainer_load_checkpoint", os.fsencode(path))
