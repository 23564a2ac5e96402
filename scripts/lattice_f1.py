"""F1 in the lattice tunnel at the design loop's resolution (BENCHMARKS.md): a cold
evaluation, then warm re-evaluations after two edits (one column lowered by a voxel; every
column above the median lowered by one), each against a cold evaluation of the edited car,
with steps, wall time and cell updates per second.

    AERO_LIBRARY=target/release/libaero.so PYTHONPATH=bindings/python python3 scripts/lattice_f1.py [nx]
"""

import sys
import time

import numpy as np

import aero

nx = int(sys.argv[1]) if len(sys.argv) > 1 else 64
model = aero.Model.preset("f1", nx)
original = model.heights().copy()


def run(tunnel, label):
    start = time.perf_counter()
    m = tunnel.run()
    seconds = time.perf_counter() - start
    print(
        f"{label}: drag {m.drag_force:.1f} ± {m.drag_force_stderr:.1f} N, Cd {m.drag_coefficient:.3f}, "
        f"Re {m.reynolds_number:.3g}, {m.lattice_steps} steps, converged {m.converged}, {seconds:.1f} s",
        flush=True,
    )
    return m, seconds


def edited(kind):
    h = original.copy()
    if kind == "one":
        j, i = np.unravel_index(np.argmax(h), h.shape)
        h[j, i] -= model.voxel_size
    else:
        tall = h > np.median(h[h > 0])
        h[tall] -= model.voxel_size
    return h


for kind, what in [
    ("one", "one column lowered by a voxel"),
    ("wide", "every column above the median lowered by a voxel"),
]:
    h = edited(kind)
    tunnel = aero.Tunnel(model, solver="lattice")
    cold, cold_s = run(tunnel, "cold")
    tunnel.set_heights(h)
    warm, warm_s = run(tunnel, f"warm ({what})")
    reference = aero.Tunnel(model, solver="lattice")
    reference.set_heights(h)
    ref, _ = run(reference, f"cold ({what})")
    print(
        f"  warm/cold steps: {warm.lattice_steps / cold.lattice_steps:.1%}, "
        f"time: {warm_s / cold_s:.1%}; warm - cold drag of the edited car: "
        f"{warm.drag_force - ref.drag_force:+.1f} N; change from the original: "
        f"warm {(warm.drag_force - cold.drag_force) / cold.drag_force:+.2%}, "
        f"cold {(ref.drag_force - cold.drag_force) / cold.drag_force:+.2%}",
        flush=True,
    )
