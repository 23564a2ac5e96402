"""aero on a Ray cluster: batch evaluations, population searches and the paper's experiment
as Ray tasks.

    import aero, aero.ray
    car = aero.Model.preset("f1", nx=48)
    metrics = aero.ray.evaluate_many(car, designs, address="auto", particles=16384)
    result = aero.ray.search(car, objective="ke+df+vcc", evaluations=300,
                             address="ray-head:6379", checkpoint="f1.search")
    rows = aero.ray.reproduce("paper", quick=True, address="auto")


`address=None` runs everything in this process without Ray; any other value is handed to
`ray.init` (a `host:port` of a running cluster, or "auto"). Each task measures a chunk of
designs with the `aero` installed on its node, so every node needs this package (and its
libaero) installed; nothing from the driver's file system is used. Results do not depend on
where or in which order tasks run: the Ray path gives the same numbers as the local one.
Ray is an optional dependency (`pip install 'aero[ray]'`); importing this module without
it works, and using a cluster then raises `aero.UnsupportedError`.

`reproduce` runs each cell of `aero reproduce` (one optimisation or the F1 policy's
transfer) with the `aero` command line inside the package on the task's node, in a
temporary folder there; the cell's files come back as the task's result and the driver
writes them and the tables, as `aero reproduce` would.
"""

from __future__ import annotations

import dataclasses
import os
import time
from typing import Any, Sequence, TextIO

import numpy as np
import numpy.typing as npt

from .._arrays import as_float32
from ..env import Objective
from ..errors import InvalidArgumentError
from ..metrics import Metrics
from ..model import Model
from ..search import Search
from ..tunnel import tunnel_def
from ._reproduce import reproduce as _reproduce
from ._runner import Reporter, Runner, stream_for

__all__ = ["SearchResult", "evaluate_many", "reproduce", "search"]


def evaluate_many(
    model: Model,
    designs: Sequence[npt.ArrayLike],
    *,
    address: str | None = None,
    chunk_size: int | None = None,
    progress: bool | TextIO | None = None,
    timeout: float | None = None,
    **tunnel_fields: Any,
) -> list[Metrics]:
    """Metrics of each design (column heights shaped like `model.heights()`, m), each measured
    in a fresh `aero.Tunnel(model, **tunnel_fields)` exactly as
    `Tunnel.set_heights(design); Tunnel.run()` would locally.

    With an `address`, one Ray task measures each chunk of `chunk_size` designs (default:
    two tasks per CPU of the cluster). `progress` prints a line per finished task (True =
    standard error); `timeout` (s) bounds the wait for the whole batch.
    """
    if not isinstance(model, Model):
        raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
    arrays = [as_float32(d, f"designs[{k}]", model.shape) for k, d in enumerate(designs)]
    arrays = [a.reshape(model.shape) for a in arrays]
    tunnel_def(**tunnel_fields)  # unknown or ill-typed fields fail here, before any task
    if not arrays:
        return []
    runner = Runner(model, address, timeout)
    report = Reporter(stream_for(progress), "evaluate")
    return runner.measure(arrays, tunnel_fields, None, chunk_size, report)


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """What `search` found."""

    #: The best design's column heights, m, float32 `[ny][nx]`.
    best_heights: npt.NDArray[np.float32]
    #: Its objective improvement Φ − Φ₀ over the original (dimensionless; > 0 is better),
    #: measured under common random numbers with the original.
    best_score: float
    #: Percentage change of drag, kinetic energy, collision count and height-map sum of the
    #: best design against the original under the same tunnel seed (negative = lower).
    improvement_pct: dict[str, float]
    #: Tunnel evaluations used (the original's measurements included).
    evaluations: int
    #: Batches (generations) measured.
    generations: int


def search(
    model: Model,
    *,
    objective: Objective,
    method: str = "cmaes",
    evaluations: int,
    seed: int = 1,
    address: str | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    env: dict[str, Any] | None = None,
    chunk_size: int | None = None,
    progress: bool | TextIO | None = None,
    timeout: float | None = None,
    stop_after: int | None = None,
    **tunnel_fields: Any,
) -> SearchResult:
    """CMA-ES (`method="cmaes"`) or random search (`"random"`) of `model` for `objective`
    ("ke", "ke+df", "ke+df+vcc" or a dict of weights) within `evaluations` tunnel
    evaluations, seeded by `seed`; each generation's population is measured as Ray tasks
    on the cluster at `address` (None: in this process).

    `checkpoint` names a file written after every generation; when it exists the search
    resumes from it (it must come from the same call), so a restarted driver continues
    where the last one stopped, with the result an uninterrupted run would give.
    `env` holds `AeroEnvDef` fields (`grid_x`, `grid_y`, `max_cut`, `max_add`);
    `tunnel_fields` the `AeroTunnelDef` fields of the measurements (their seed is set per
    generation). `stop_after` stops after that many generations of this call (the
    checkpoint stays resumable). `timeout` (s) bounds each generation's wait.
    """
    if not isinstance(model, Model):
        raise TypeError(f"model must be an aero.Model, got {type(model).__name__}")
    kwargs: dict[str, Any] = dict(
        method=method,
        evaluations=evaluations,
        seed=seed,
        objective=objective,
        tunnel=tunnel_fields,
        **(env or {}),
    )
    resume = checkpoint is not None and os.path.exists(checkpoint)
    stream = stream_for(progress)
    with Search(model, checkpoint=checkpoint if resume else None, **kwargs) as s:
        if resume and stream is not None:
            p = s.progress()
            print(
                f"search: resumed from {os.fspath(checkpoint or '')} after "
                f"{p['batches']} generations ({p['evaluations']} evaluations)",
                file=stream,
                flush=True,
            )
        runner = Runner(model, address, timeout)
        started = time.monotonic()
        evaluations_before = s.progress()["evaluations"]
        done_here = 0
        while (batch := s.ask()) is not None:
            if stop_after is not None and done_here >= stop_after:
                break
            p = s.progress()
            label = f"search generation {p['batches'] + 1}"
            metrics = runner.measure(
                list(batch.designs), batch.tunnel, batch.domain_height, chunk_size,
                Reporter(stream, label),
            )
            s.tell(metrics)
            if checkpoint is not None:
                s.save(checkpoint)
            done_here += 1
            if stream is not None:
                p = s.progress()
                spent = time.monotonic() - started
                per_eval = spent / max(1, p["evaluations"] - evaluations_before)
                left = per_eval * (p["budget"] - p["evaluations"])
                _, best = s.best()
                print(
                    f"search: {p['evaluations']}/{p['budget']} evaluations, best "
                    f"{best['improvement']:+.4f}, ~{left:.0f} s left",
                    file=stream,
                    flush=True,
                )
        p = s.progress()
        if not p["has_best"]:
            raise InvalidArgumentError(
                f"the budget of {evaluations} evaluations has no room for a generation", 1
            )
        heights, best = s.best()
        pct = {
            name: 100.0 * (best[f"{name}_ratio"] - 1.0)
            for name in ("drag", "kinetic_energy", "collision_count", "heightmap_sum")
        }
        return SearchResult(
            best_heights=heights,
            best_score=float(best["improvement"]),
            improvement_pct=pct,
            evaluations=int(p["evaluations"]),
            generations=int(p["batches"]),
        )


def reproduce(
    out_dir: str | os.PathLike[str],
    *,
    quick: bool = True,
    steps: int | None = None,
    nx: int | None = None,
    seed: int = 1,
    config: str | os.PathLike[str] | None = None,
    lattice_check: bool = True,
    solver: str | None = None,
    address: str | None = None,
    cpus_per_cell: int = 1,
    progress: bool | TextIO | None = None,
    timeout: float | None = None,
) -> list[dict[str, Any]]:
    """The paper's experiment, as `aero reproduce` runs it, with each of its 17 cells (3 cars
    × 3 objectives with PPO, CMA-ES and random search on the full objective, and the F1
    policy transferred to the other two cars) as a Ray task on the cluster at `address`
    (None: one after another in this process). Writes into `out_dir` what `aero reproduce
    --out out_dir` writes (table_*.md/csv, summary.md, results.json, curves_*.png, runs/)
    and returns results.json's rows; the numbers do not depend on where the cells ran.

    `quick`, `steps` (PPO environment steps per run), `nx` (columns along each car), `seed`,
    `config` (a TOML file, read here and sent to the tasks) and `lattice_check` are the
    flags of `aero reproduce`. Each task reserves `cpus_per_cell` CPUs and its cell uses
    that many threads. `progress` prints a line per finished cell (True = standard error);
    `timeout` (s) bounds the whole run. `solver="lattice"` (the cross-check) is refused
    with `aero.UnsupportedError`: it is not split into cells.
    """
    return _reproduce(
        out_dir, quick=quick, steps=steps, nx=nx, seed=seed, config=config,
        lattice_check=lattice_check, solver=solver, address=address,
        cpus_per_cell=cpus_per_cell, progress=progress, timeout=timeout,
    )
