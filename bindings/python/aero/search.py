"""`Search`: CMA-ES or random search with an ask/tell face over `aero_search_*`.

    with aero.Search(model, objective="ke+df+vcc", evaluations=120) as search:
        while (batch := search.ask()) is not None:
            search.tell([aero.search.measure(model, batch, k) for k in range(len(batch))])
        heights, best = search.best()

The host measures each asked design wherever it likes (`aero.ray` sends them to a Ray
cluster); measuring them as `measure` does gives the library's built-in search result.
A search is used by one thread at a time; the wrapper serialises calls with a lock.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import threading
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from . import _abi, _defs, _lib
from ._arrays import fptr
from ._handle import Handle, new_handle_slot
from ._types import StrPath
from .env import Objective, _objective_fields
from .errors import InvalidArgumentError
from .metrics import FIELDS, Metrics
from .model import Model
from .tunnel import Tunnel

#: Search methods by name.
METHODS = {"cmaes": "AERO_SEARCH_CMAES", "random": "AERO_SEARCH_RANDOM"}


@dataclasses.dataclass(frozen=True)
class Batch:
    """One batch a search asked for: measure every design with `tunnel` (its seed is the
    batch's) in a domain sized for `domain_height` m, then tell the metrics in order."""

    #: Column heights of each design, m, float32 `(count, ny, nx)`.
    designs: npt.NDArray[np.float32]
    #: True when `designs[0]` is the original car.
    original: bool
    #: `AeroTunnelDef` fields of every measurement of the batch.
    tunnel: dict[str, Any]
    #: Car height the tunnels are sized for, m (`Tunnel.reserve_height`).
    domain_height: float

    def __len__(self) -> int:
        return int(self.designs.shape[0])


def search_def(
    method: str = "cmaes",
    evaluations: int = 300,
    seed: int = 1,
    objective: Objective | None = None,
    tunnel: dict[str, Any] | None = None,
    **env_fields: Any,
) -> "_abi.AeroSearchDef":
    """`aero_search_def_default()` with the method ("cmaes" or "random"), evaluation budget,
    seed, objective ("ke", "ke+df", "ke+df+vcc" or a dict of weights), tunnel fields and
    `AeroEnvDef` fields (`grid_x`, `grid_y`, `max_cut`, `max_add`, ...) set."""
    d: _abi.AeroSearchDef = _lib.raw("aero_search_def_default")()
    key = str(method).strip().lower()
    if key not in METHODS:
        raise InvalidArgumentError(
            f"unknown search method {method!r}; expected one of {', '.join(METHODS)}", 1
        )
    env = dict(env_fields)
    if objective is not None:
        env = {**_objective_fields(d.env, objective), **env}
    if tunnel is not None:
        env["tunnel"] = dict(tunnel)
    _defs.apply(
        d,
        {
            "method": getattr(_abi, METHODS[key]),
            "evaluations": evaluations,
            "seed": seed,
            "env": env,
        },
        _abi,
    )
    return d


def measure(model: Model, batch: Batch, index: int) -> Metrics:
    """Measures design `index` of `batch` as the library's built-in search does: a fresh
    tunnel around `model` with the batch's settings and domain height."""
    return measure_heights(model, batch.designs[index], batch.tunnel, batch.domain_height)


def measure_heights(
    model: Model,
    heights: npt.ArrayLike,
    tunnel: dict[str, Any],
    domain_height: float | None = None,
) -> Metrics:
    """One design (`heights`, m, `[ny][nx]`) in a fresh tunnel around `model` with `tunnel`
    fields, the domain sized for `domain_height` m when given."""
    with Tunnel(model, **tunnel) as t:
        if domain_height is not None:
            t.reserve_height(domain_height)
        t.set_heights(heights)
        return t.run()


class Search(Handle):
    """An ask/tell search over `model`'s control cells (see the module documentation).

    `method` "cmaes" or "random", `evaluations` the tunnel-evaluation budget (the original's
    measurements included), `objective` and `tunnel` as for `aero.Env`, `env_fields`
    further `AeroEnvDef` fields. `Search.load` resumes a checkpoint of `save`.
    """

    _free_fn = "aero_search_free"

    def __init__(
        self,
        model: Model,
        method: str = "cmaes",
        evaluations: int = 300,
        seed: int = 1,
        objective: Objective | None = None,
        tunnel: dict[str, Any] | None = None,
        *,
        checkpoint: StrPath | None = None,
        **env_fields: Any,
    ):
        if not isinstance(model, Model):
            raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
        d = search_def(method, evaluations, seed, objective, tunnel, **env_fields)
        out = new_handle_slot()
        with model.in_use():
            if checkpoint is None:
                _lib.call("aero_search_new", ctypes.byref(d), model, ctypes.byref(out))
            else:
                _lib.call(
                    "aero_search_load", ctypes.byref(d), model, os.fsencode(checkpoint),
                    ctypes.byref(out),
                )
        super().__init__(out)
        self._lock = threading.RLock()
        self.model = model
        self.definition = _defs.as_dict(d)
        self._shape = model.shape

    @classmethod
    def load(cls, model: Model, path: StrPath, **kwargs: Any) -> "Search":
        """The search of `path` (written by `save`); `kwargs` must describe the same search
        it was saved from (method, evaluations, seed, objective, tunnel, env fields)."""
        return cls(model, checkpoint=path, **kwargs)

    def ask(self) -> Batch | None:
        """The batch to measure next, or None when the budget is spent. Asking again before
        `tell` gives the same batch."""
        with self._lock:
            count = ctypes.c_uint32()
            _lib.call("aero_search_ask", self, None, 0, ctypes.byref(count))
            if count.value == 0:
                return None
            designs = np.empty((count.value, *self._shape), dtype=np.float32)
            _lib.call("aero_search_ask", self, fptr(designs), designs.size, ctypes.byref(count))
            raw = _abi.AeroSearchBatch()
            _lib.call("aero_search_batch", self, ctypes.byref(raw))
            return Batch(
                designs=designs,
                original=bool(raw.original),
                tunnel=_defs.as_dict(raw.tunnel),
                domain_height=float(raw.domain_height),
            )

    def tell(self, metrics: Sequence[Metrics]) -> None:
        """Tells the metrics of the asked batch's designs, in the batch's order."""
        items = list(metrics)
        for m in items:
            if not isinstance(m, Metrics):
                raise TypeError(f"metrics must be aero.Metrics, got {type(m).__name__}")
        raw = (_abi.AeroMetrics * max(len(items), 1))()
        for k, m in enumerate(items):
            for name in FIELDS:
                setattr(raw[k], name, getattr(m, name))
        with self._lock:
            _lib.call("aero_search_tell", self, raw, len(items))

    def progress(self) -> dict[str, int | bool]:
        """`evaluations` used, `budget`, `batches` told, `finished`, `has_best`."""
        raw = _abi.AeroSearchProgress()
        with self._lock:
            _lib.call("aero_search_progress", self, ctypes.byref(raw))
        return {
            "evaluations": int(raw.evaluations),
            "budget": int(raw.budget),
            "batches": int(raw.batches),
            "finished": bool(raw.finished),
            "has_best": bool(raw.has_best),
        }

    def best(self) -> tuple[npt.NDArray[np.float32], dict[str, float]]:
        """The best design told so far: its heights (m, `[ny][nx]`) and scores
        (`improvement` = Φ − Φ₀, the four ratios to the original, `seed`)."""
        heights = np.empty(self._shape, dtype=np.float32)
        raw = _abi.AeroSearchBest()
        with self._lock:
            _lib.call("aero_search_best", self, fptr(heights), heights.size, ctypes.byref(raw))
        scores = {name: getattr(raw, name) for name, *_ in _abi.AeroSearchBest._fields_}
        return heights, scores

    def save(self, path: StrPath) -> None:
        """Writes a checkpoint (atomically); `Search.load` continues exactly from it."""
        with self._lock:
            _lib.call("aero_search_save", self, os.fsencode(path))

    def close(self) -> None:
        lock = self.__dict__.get("_lock")
        if lock is None:
            super().close()
            return
        with lock:
            super().close()

    def __repr__(self) -> str:
        if self.closed:
            return "Search(closed)"
        p = self.progress()
        return f"Search({p['evaluations']}/{p['budget']} evaluations, {p['batches']} batches)"
