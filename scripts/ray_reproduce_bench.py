#!/usr/bin/env python3
"""BENCHMARKS.md's Ray figure for `aero.ray.reproduce`: the wall time of the paper's matrix
in this process (the anchor: the cells one after another), on a loopback Ray cluster of one
node and of two (each node one CPU, each cell one thread), in one run, with the results
checked equal to the anchor's.

    AERO_LIBRARY=target/release/libaero.so PYTHONPATH=bindings/python \\
        .venv/bin/python scripts/ray_reproduce_bench.py --quick --steps 256 --nx 24
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

# Ray reads this when imported: every process then takes the loopback address as its own.
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import ray  # noqa: E402
from ray.cluster_utils import Cluster  # noqa: E402

import aero.ray  # noqa: E402

LOOPBACK = "127.0.0.1"


def without_seconds(value):
    if isinstance(value, dict):
        return {k: without_seconds(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [without_seconds(v) for v in value]
    return value


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    p.add_argument("--steps", type=int)
    p.add_argument("--nx", type=int)
    p.add_argument("--no-lattice-check", action="store_true")
    args = p.parse_args()
    kwargs = dict(quick=args.quick, steps=args.steps, nx=args.nx,
                  lattice_check=not args.no_lattice_check, progress=sys.stderr)
    # The nodes find the package under test through this process's environment.
    os.environ["PYTHONPATH"] = os.pathsep.join(
        x for x in (os.path.dirname(os.path.dirname(aero.__file__)),
                    os.environ.get("PYTHONPATH")) if x
    )
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        anchor = aero.ray.reproduce(os.path.join(tmp, "local"), **kwargs)
        times = {"in process": time.perf_counter() - t}
        cluster = Cluster(initialize_head=False)
        try:
            head = cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK, include_dashboard=False)
            ray.init(address=head.gcs_address, _node_ip_address=LOOPBACK, log_to_driver=False)
            for nodes in (1, 2):
                if nodes == 2:
                    cluster.add_node(num_cpus=1, node_ip_address=LOOPBACK)
                    cluster.wait_for_nodes(timeout=60)
                t = time.perf_counter()
                rows = aero.ray.reproduce(os.path.join(tmp, f"ray{nodes}"),
                                          address=head.gcs_address, **kwargs)
                times[f"{nodes} node{'s' if nodes > 1 else ''}"] = time.perf_counter() - t
                assert without_seconds(rows) == without_seconds(anchor), "results differ"
        finally:
            ray.shutdown()
            cluster.shutdown()
    print(json.dumps({k: round(v, 1) for k, v in times.items()}))
    print(f"load average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
