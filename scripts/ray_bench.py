#!/usr/bin/env python3
"""Figures of BENCHMARKS.md's Ray section: Ray's overhead per task and the speed-up of
`aero.ray.evaluate_many` from one node to two, on a loopback cluster on this machine (each
node one CPU), against the anchor of the same designs measured one after another in this
process.

    AERO_LIBRARY=target/release/libaero.so PYTHONPATH=bindings/python \\
        .venv/bin/python scripts/ray_bench.py [--designs 32] [--repeats 3]

Prints medians over the repeats. Tunnels run one thread each (threads=1), so a node's one
CPU is what it uses.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

# Ray reads this when imported: every process then takes the loopback address as its own.
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np  # noqa: E402
import ray  # noqa: E402
from ray.cluster_utils import Cluster  # noqa: E402

import aero  # noqa: E402
import aero.ray  # noqa: E402

LOOPBACK = "127.0.0.1"


def designs_of(model: aero.Model, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    base = model.heights()
    return [
        np.maximum(base + rng.normal(0, 0.05, base.shape), 0).astype(np.float32)
        for _ in range(count)
    ]


def timed(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--designs", type=int, default=32)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--nx", type=int, default=48)
    p.add_argument("--particles", type=int, default=65536)
    args = p.parse_args()
    tunnel = dict(particles=args.particles, bursts=2, threads=1)
    tiny = dict(particles=1, bursts=1, threads=1)
    with aero.Model.preset("f1", args.nx) as car:
        designs = designs_of(car, args.designs)
        local = timed(lambda: aero.ray.evaluate_many(car, designs, **tunnel), args.repeats)
        local_tiny = timed(lambda: aero.ray.evaluate_many(car, designs, **tiny), args.repeats)
        print(f"car f1, {car.nx} x {car.ny} columns; {args.designs} designs; tunnel {tunnel}")
        print(f"in process: {local / args.designs * 1e3:.1f} ms per evaluation "
              f"(anchor); near-empty tunnel {local_tiny / args.designs * 1e3:.2f} ms")
        cluster = Cluster(initialize_head=False)
        try:
            head = cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK, include_dashboard=False)
            ray.init(address=head.gcs_address, _node_ip_address=LOOPBACK, log_to_driver=False)
            for nodes in (1, 2):
                if nodes == 2:
                    cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK)
                    cluster.wait_for_nodes(timeout=60)
                address = head.gcs_address
                # Warm the workers up (process start, library load) before timing.
                aero.ray.evaluate_many(car, designs[: 2 * nodes], address=address,
                                       chunk_size=1, **tiny)
                overhead = timed(
                    lambda: aero.ray.evaluate_many(car, designs, address=address,
                                                   chunk_size=1, **tiny),
                    args.repeats,
                )
                work = timed(
                    lambda: aero.ray.evaluate_many(car, designs, address=address,
                                                   chunk_size=1, **tunnel),
                    args.repeats,
                )
                chunked = timed(
                    lambda: aero.ray.evaluate_many(car, designs, address=address, **tunnel),
                    args.repeats,
                )
                per_task = (overhead - local_tiny) / args.designs
                print(
                    f"{nodes} node(s): {args.designs / overhead:.0f} near-empty tasks/s "
                    f"({per_task * 1e3:.2f} ms overhead per task); "
                    f"one design per task {work:.2f} s = {local / work:.2f} x the anchor; "
                    f"default chunks ({max(1, -(-args.designs // (2 * nodes)))} designs) "
                    f"{chunked:.2f} s = {local / chunked:.2f} x"
                )
        finally:
            ray.shutdown()
            cluster.shutdown()


if __name__ == "__main__":
    main()
