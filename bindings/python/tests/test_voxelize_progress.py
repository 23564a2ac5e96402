"""Voxelising with a progress callback: stopping it, exceptions from it, and results equal to
the calls without one."""

import numpy as np
import pytest

import aero

from conftest import requires

# A wedge 16 m long, 0.9 m wide: 8192 columns along it make 3.8 million rays (seconds).
WEDGE_VERTICES = np.array(
    [[0, 0, 0], [16, 0, 0.5], [16, 0.9, 0.5], [0, 0.9, 0]], dtype=np.float32
)
WEDGE_TRIANGLES = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)


@requires("aero_model_from_mesh_with_progress")
def test_false_from_progress_stops_the_voxelisation():
    seen = []

    def stop(done, total):
        seen.append((done, total))
        return False

    with pytest.raises(aero.CancelledError, match="voxelising stopped"):
        aero.Model.from_mesh(WEDGE_VERTICES, WEDGE_TRIANGLES, nx=8192, progress=stop)
    assert len(seen) == 1
    done, total = seen[0]
    assert total == 8192 * 463 and done < total


@requires("aero_model_from_mesh_with_progress")
def test_an_exception_in_progress_stops_and_is_raised():
    def fail(done, total):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        aero.Model.from_mesh(WEDGE_VERTICES, WEDGE_TRIANGLES, nx=8192, progress=fail)


@requires("aero_model_load_with_progress")
def test_a_progress_that_goes_on_gives_the_same_model(scratch):
    path = scratch / "wedge.obj"
    path.write_text("v 0 0 0\nv 16 0 0.5\nv 16 0.9 0.5\nv 0 0.9 0\nf 1 2 3\nf 1 3 4\n")
    calls = []
    with aero.Model.load(path, 0.004, progress=lambda d, t: calls.append(t) is None) as watched:
        with aero.Model.load(path, 0.004) as plain:
            assert watched.shape == plain.shape == (227, 4002)
            np.testing.assert_array_equal(watched.heights(), plain.heights())
    assert all(t in (0, 4002 * 227) for t in calls)
