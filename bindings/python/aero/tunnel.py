"""`Tunnel`: one wind-tunnel simulation around a model (mutable; one thread at a time)."""

from __future__ import annotations

import ctypes

from typing import Any

import numpy as np
import numpy.typing as npt

from . import _abi, _defs, _lib
from ._arrays import as_float32, check_real, check_uint, fptr
from ._handle import Handle, new_handle_slot
from .metrics import Metrics
from .model import Model


def tunnel_def(**fields: Any) -> "_abi.AeroTunnelDef":
    """`aero_tunnel_def_default()` with `fields` set (names of `AeroTunnelDef`).

    `surface` takes "voxel"/"smooth", `solver` "free"/"collisional"/"lattice" (or the integer codes).
    """
    d: _abi.AeroTunnelDef = _lib.raw("aero_tunnel_def_default")()
    _defs.apply(d, fields, _abi)
    return d


class Tunnel(Handle):
    """A wind tunnel around `model`, configured by `AeroTunnelDef` fields as keywords.

    `run()` performs one full evaluation; `step(n)` advances the time-stepped simulation for
    frame-by-frame display (`particles()`); `metrics()` reads the results.
    """

    _free_fn = "aero_tunnel_free"

    def __init__(self, model: Model, **fields: Any):
        if not isinstance(model, Model):
            raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
        d = tunnel_def(**fields)
        out = new_handle_slot()
        with model.in_use():
            _lib.call("aero_tunnel_new", model, ctypes.byref(d), ctypes.byref(out))
        super().__init__(out)
        self.model = model
        self.definition = _defs.as_dict(d)
        self._shape = model.shape

    def run(self) -> Metrics:
        """Runs one full evaluation (all bursts) and returns its metrics."""
        self._call("aero_tunnel_run")
        return self.metrics()

    def step(self, n: int = 1) -> None:
        """Advances the stepped simulation by `n` time steps."""
        self._call("aero_tunnel_step", check_uint(n, "n"))

    def cancel(self) -> None:
        """Stops a `run()` or `step()` in progress on another thread (it then raises
        `aero.CancelledError`), or the next one when none is running. Thread-safe."""
        # Without the lock: it must reach a run that holds it, from another thread.
        _lib.call("aero_tunnel_cancel", self)

    def reset(self) -> None:
        """Clears particles, metrics and the heat map; keeps the heights."""
        self._call("aero_tunnel_reset")

    def metrics(self) -> Metrics:
        """Metrics of the last evaluation, or of the stepped simulation so far."""
        raw = _abi.AeroMetrics()
        self._call("aero_metrics", ctypes.byref(raw))
        return Metrics(raw)

    def particles(self) -> np.ndarray:
        """Positions of the live particles of the stepped simulation, m, float32 `(n, 3)`."""
        count = ctypes.c_size_t()
        self._call("aero_tunnel_particles", None, 0, ctypes.byref(count))
        out = np.empty((count.value, 3), dtype=np.float32)
        if count.value:
            self._call("aero_tunnel_particles", fptr(out), out.size, ctypes.byref(count))
            out = out[: count.value]
        return out

    def heatmap(self) -> np.ndarray:
        """Collisions per column, float32 `[ny][nx]`."""
        out = np.empty(self._shape, dtype=np.float32)
        self._call("aero_tunnel_heatmap", fptr(out), out.size)
        return out

    def set_heights(self, heights: npt.ArrayLike) -> None:
        """Replaces the column heights (m, `[ny][nx]`) for the next evaluation. The domain keeps
        its size while the car fits under it, and grows for a taller car."""
        arr = as_float32(heights, "heights", self._shape)
        self._call("aero_tunnel_set_heights", fptr(arr), arr.size)

    def reserve_height(self, height: float) -> None:
        """Sizes the domain for cars up to `height` m tall, so that designs up to that height
        are measured with the same inlet (kinetic energy and collision count depend on it)."""
        self._call("aero_tunnel_reserve_height", check_real(height, "height"))

    def close(self) -> None:
        """Cancels a `run()` or `step()` in progress on another thread (it raises
        `aero.CancelledError`), waits for it to return, then frees the tunnel."""
        p = self.__dict__.get("_ptr")
        if p is not None:
            # Without the lock, which the running call holds; a handle that another thread
            # has just freed is refused by the library, not touched.
            _lib.raw("aero_tunnel_cancel")(p)
        super().close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else f"{self._shape[1]}x{self._shape[0]}"
        return f"Tunnel({state})"
