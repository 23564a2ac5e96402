"""F1 in the lattice tunnel at the design loop's resolution (BENCHMARKS.md): a cold
evaluation, then a warm re-evaluation after a one-column edit, with steps, wall time and
cell updates per second.

    AERO_LIBRARY=target/release/libaero.so PYTHONPATH=bindings/python python3 scripts/lattice_f1.py [nx]
"""

import sys
import time

import numpy as np

import aero

nx = int(sys.argv[1]) if len(sys.argv) > 1 else 64
model = aero.Model.preset("f1", nx)
tunnel = aero.Tunnel(model, solver="lattice")


def run(label):
    start = time.perf_counter()
    m = tunnel.run()
    seconds = time.perf_counter() - start
    print(
        f"{label}: drag {m.drag_force:.1f} ± {m.drag_force_stderr:.1f} N, Cd {m.drag_coefficient:.3f}, "
        f"Re {m.reynolds_number:.3g}, {m.lattice_steps} steps, converged {m.converged}, {seconds:.1f} s"
    )
    return m, seconds


cold, cold_s = run("cold")
heights = model.heights().copy()
j, i = np.unravel_index(np.argmax(heights), heights.shape)
heights[j, i] -= model.voxel_size
tunnel.set_heights(heights)
warm, warm_s = run("warm (one column lowered by a voxel)")
print(
    f"warm/cold steps: {warm.lattice_steps / cold.lattice_steps:.1%}, "
    f"time: {warm_s / cold_s:.1%}"
)
