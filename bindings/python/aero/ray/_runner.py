"""Where chunks of designs are measured: in this process (`address=None`) or as Ray tasks on
the cluster at `address`, with a progress line (tasks done, nodes in use, time left)."""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Callable, Sequence, TextIO

import numpy as np
import numpy.typing as npt

from ..errors import UnsupportedError
from ..metrics import Metrics
from ..model import Model
from ._tasks import measure_chunk, measure_chunk_task

#: Retries of a task whose worker or node died (Ray reruns it elsewhere; the result is the
#: same wherever it runs).
TASK_RETRIES = 5


def import_ray() -> Any:
    """The `ray` module, or a clear error naming the install."""
    try:
        import ray
    except ImportError as e:
        raise UnsupportedError(
            "aero.ray needs Ray on the driver and on every node: pip install 'ray[default]>=2.60'"
        ) from e
    return ray


def connect(address: str) -> Any:
    """The `ray` module, connected to the cluster at `address` (once per process)."""
    ray = import_ray()
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    return ray


class Reporter:
    """Prints one progress line per finished task to `stream` (None = silent)."""

    def __init__(self, stream: TextIO | None, label: str):
        self.stream = stream
        self.label = label

    def __call__(self, done: int, total: int, nodes: int, started: float, extra: str = "") -> None:
        if self.stream is None:
            return
        elapsed = time.monotonic() - started
        left = elapsed / done * (total - done) if done else math.nan
        left_text = f"~{left:.0f} s left" if math.isfinite(left) else "time left unknown"
        node_text = f", {nodes} node{'s' if nodes != 1 else ''} in use" if nodes else ""
        print(
            f"{self.label}: {done}/{total} tasks{node_text}, {left_text}{extra}",
            file=self.stream,
            flush=True,
        )


def chunks(count: int, size: int) -> list[range]:
    """`range(count)` cut into consecutive pieces of at most `size`."""
    return [range(k, min(k + size, count)) for k in range(0, count, size)]


class Runner:
    """Measures chunks of designs of one car locally or on a Ray cluster."""

    def __init__(self, model: Model, address: str | None, timeout: float | None = None):
        self.model = model
        self.address = address
        self.timeout = timeout
        self._heights = np.ascontiguousarray(model.heights(), dtype=np.float32)
        self._voxel = float(model.voxel_size)
        self._ray: Any = None
        self._remote: Any = None
        self._car: Any = None
        if address is not None:
            ray = connect(address)
            self._ray = ray
            # SPREAD: a batch goes over every node instead of queueing behind the first
            # worker that frees up (Ray reuses a leased worker for short tasks otherwise).
            self._remote = ray.remote(
                max_retries=TASK_RETRIES, num_cpus=1, scheduling_strategy="SPREAD"
            )(measure_chunk_task)
            self._car = ray.put(self._heights)

    def cpus(self) -> int:
        """CPUs of the cluster (1 in process)."""
        if self._ray is None:
            return 1
        return max(1, int(self._ray.cluster_resources().get("CPU", 1)))

    def chunk_size(self, count: int, requested: int | None) -> int:
        """Designs per task: `requested`, else enough tasks for two per CPU."""
        if requested is not None:
            if requested < 1:
                raise ValueError(f"chunk_size must be >= 1, got {requested}")
            return requested
        return max(1, math.ceil(count / (2 * self.cpus())))

    def measure(
        self,
        designs: Sequence[npt.NDArray[np.float32]],
        tunnel: dict[str, Any],
        domain_height: float | None,
        chunk_size: int | None,
        report: Callable[..., None],
    ) -> list[Metrics]:
        """Metrics of every design, in order."""
        pieces = chunks(len(designs), self.chunk_size(len(designs), chunk_size))
        started = time.monotonic()
        if self._ray is None:
            out: list[Metrics] = []
            for k, piece in enumerate(pieces):
                out.extend(
                    measure_chunk(
                        self._heights, self._voxel, [designs[i] for i in piece], tunnel,
                        domain_height,
                    )
                )
                report(k + 1, len(pieces), 0, started)
            return out
        ray = self._ray
        refs = [
            self._remote.remote(
                self._car, self._voxel, [designs[i] for i in piece], tunnel, domain_height
            )
            for piece in pieces
        ]
        index = {ref: k for k, ref in enumerate(refs)}
        results: list[list[Metrics] | None] = [None] * len(refs)
        nodes: set[str] = set()
        pending = list(refs)
        deadline = None if self.timeout is None else started + self.timeout
        while pending:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, pending = ray.wait(pending, num_returns=1, timeout=wait)
            if not ready:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise TimeoutError(
                    f"{len(pending)} of {len(refs)} tasks unfinished after {self.timeout} s"
                )
            for ref in ready:
                node, metrics = ray.get(ref)
                nodes.add(node)
                results[index[ref]] = metrics
            report(len(refs) - len(pending), len(refs), len(nodes), started)
        return [m for chunk in results for m in (chunk or [])]


def stream_for(progress: bool | TextIO | None) -> TextIO | None:
    """Where progress lines go: True = standard error, a stream, or None/False = nowhere."""
    if progress is True:
        return sys.stderr
    if not progress:
        return None
    return progress
