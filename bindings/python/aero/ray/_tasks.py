"""What a Ray task runs: a chunk of designs measured in fresh tunnels, on whatever node it
lands. The worker imports the `aero` installed on its node (its own libaero), rebuilds the
car from its column heights and returns the metrics with the node's id."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from ..metrics import Metrics
from ..model import Model
from ..search import measure_heights


def measure_chunk(
    car_heights: npt.NDArray[np.float32],
    voxel_size: float,
    designs: Sequence[npt.NDArray[np.float32]],
    tunnel: dict[str, Any],
    domain_height: float | None,
) -> list[Metrics]:
    """Metrics of each design (heights, m) in a fresh tunnel around the car given by
    `car_heights` and `voxel_size`, as `aero.search.measure_heights` measures it."""
    with Model.from_heights(car_heights, voxel_size) as model:
        return [measure_heights(model, d, tunnel, domain_height) for d in designs]


def measure_chunk_task(
    car_heights: npt.NDArray[np.float32],
    voxel_size: float,
    designs: Sequence[npt.NDArray[np.float32]],
    tunnel: dict[str, Any],
    domain_height: float | None,
) -> tuple[str, list[Metrics]]:
    """`measure_chunk` inside a Ray task, with the id of the node that ran it."""
    import ray

    node = ray.get_runtime_context().get_node_id()
    return node, measure_chunk(car_heights, voxel_size, designs, tunnel, domain_height)
