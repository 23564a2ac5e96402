"""`Policy`: a trained policy for inference (safetensors or ONNX), save and ONNX export."""

from __future__ import annotations

import ctypes
import os

import numpy as np
import numpy.typing as npt

from . import _lib
from ._arrays import as_float32, fptr
from ._handle import Handle, new_handle_slot
from ._types import StrPath
from .errors import InvalidArgumentError


def ort_init(library_path: StrPath | None = None) -> None:
    """Loads ONNX Runtime for `.onnx` policies from `library_path` (None: `ORT_DYLIB_PATH`).

    Optional: without it the first `.onnx` load uses `ORT_DYLIB_PATH`. One runtime per process.
    """
    path = None if library_path is None else os.fsencode(library_path)
    _lib.call("aero_ort_init", path)


class Policy(Handle):
    """A policy loaded from `.safetensors` (native) or `.onnx` (through ONNX Runtime).

    `act(obs)` gives the deterministic action. A recurrent policy (`memory_size > 0`) acts
    with memory held by the caller, one row per agent: `act_recurrent(obs, memory)` returns
    the action and the new memory to pass next step (start each episode from
    `initial_memory()`); `act` then fails with InvalidArgumentError, except on recurrent ONNX
    models, which also keep a memory per batch row inside the handle until `reset()`. Threads
    sharing one policy take turns (the handle's lock).
    """

    _free_fn = "aero_policy_free"

    def __init__(self, ptr: ctypes.c_void_p):
        super().__init__(ptr)
        obs, act = ctypes.c_uint32(), ctypes.c_uint32()
        self._call("aero_policy_sizes", ctypes.byref(obs), ctypes.byref(act))
        self.observation_size = obs.value
        self.action_size = act.value
        memory = ctypes.c_uint32()
        self._call("aero_policy_memory_size", ctypes.byref(memory))
        self.memory_size = memory.value

    @classmethod
    def load(cls, path: StrPath) -> "Policy":
        """Loads a policy file (`.safetensors` or `.onnx`)."""
        out = new_handle_slot()
        _lib.call("aero_policy_load", os.fsencode(path), ctypes.byref(out))
        return cls(out)

    def act(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """Deterministic action for one observation `(observation_size,)` → `(action_size,)`,
        or for a batch `(batch, observation_size)` → `(batch, action_size)`.

        Continuous actions lie in [-1, 1]; discrete ones are branch indices as floats.
        """
        self.ptr  # noqa: B018 — a closed policy raises ClosedError before any shape check
        o = as_float32(obs, "obs")
        if o.ndim == 1:
            o = as_float32(o, "obs", (self.observation_size,))
            shape: tuple[int, ...] = (self.action_size,)
        elif o.ndim == 2 and o.shape[1] == self.observation_size and o.shape[0] > 0:
            shape = (o.shape[0], self.action_size)
        else:
            raise InvalidArgumentError(
                f"obs has shape {o.shape}, expected ({self.observation_size},) or "
                f"(batch, {self.observation_size})",
                1,
            )
        action = np.empty(shape, dtype=np.float32)
        self._call("aero_policy_act", fptr(o), o.size, fptr(action), action.size)
        return action

    def initial_memory(self, batch: int | None = None) -> npt.NDArray[np.float32]:
        """Zero memory, the start of an episode: `(memory_size,)` or `(batch, memory_size)`."""
        shape = (self.memory_size,) if batch is None else (batch, self.memory_size)
        return np.zeros(shape, dtype=np.float32)

    def act_recurrent(
        self, obs: npt.ArrayLike, memory: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Deterministic action of a recurrent policy with the agent's memory: one observation
        `(observation_size,)` and memory `(memory_size,)`, or a batch `(batch, ·)` of both
        (one row per agent). Returns `(action, new_memory)`; `memory` is not modified.
        """
        self.ptr  # noqa: B018
        o = as_float32(obs, "obs")
        m = as_float32(memory, "memory")
        shape: tuple[int, ...]
        if o.ndim == 1 and m.ndim == 1:
            o = as_float32(o, "obs", (self.observation_size,))
            m = as_float32(m, "memory", (self.memory_size,))
            shape = (self.action_size,)
        elif (o.ndim == 2 and o.shape[1] == self.observation_size and o.shape[0] > 0
              and m.shape == (o.shape[0], self.memory_size)):
            shape = (o.shape[0], self.action_size)
        else:
            raise InvalidArgumentError(
                f"obs {o.shape} and memory {m.shape} must be ({self.observation_size},) and "
                f"({self.memory_size},), or (batch, {self.observation_size}) and "
                f"(batch, {self.memory_size})",
                1,
            )
        action = np.empty(shape, dtype=np.float32)
        new_memory = np.empty(m.shape, dtype=np.float32)
        self._call("aero_policy_act_recurrent", fptr(o), o.size, fptr(m), fptr(new_memory),
                   m.size, fptr(action), action.size)
        return action, new_memory

    def reset(self) -> None:
        """Clears the recurrent memory (no-op for a feed-forward policy)."""
        self._call("aero_policy_reset")

    def save(self, path: StrPath) -> None:
        """Writes the policy as `.safetensors`."""
        self._call("aero_policy_save", os.fsencode(path))

    def export_onnx(self, path: StrPath) -> None:
        """Writes the policy as ONNX with the Unity ML-Agents interface."""
        self._call("aero_policy_export_onnx", os.fsencode(path))

    def __repr__(self) -> str:
        if self.closed:
            return "Policy(closed)"
        memory = f", memory={self.memory_size}" if self.memory_size else ""
        return f"Policy(obs={self.observation_size}, act={self.action_size}{memory})"
