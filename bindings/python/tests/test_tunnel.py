"""Models and tunnels through the real library: presets, runs, streaming, height edits."""

import math

import numpy as np
import pytest

import aero

from conftest import SMALL, requires


@requires("aero_model_preset")
@pytest.mark.parametrize("name", aero.PRESETS)
def test_each_preset_evaluates(name):
    with aero.Model.preset(name, 32) as car, aero.Tunnel(car, **SMALL) as tunnel:
        assert car.nx == 32 and car.ny > 4 and car.voxel_size > 0
        heights = car.heights()
        assert heights.shape == (car.ny, car.nx) and heights.dtype == np.float32
        assert heights.max() > 0 and heights.min() >= 0
        m = tunnel.run()
        assert isinstance(m, aero.Metrics)
        assert m.particles_emitted == SMALL["particles"] * SMALL["bursts"]
        assert m.particles_exited + m.particles_absorbed == m.particles_emitted
        assert m.drag_force > 0 and m.frontal_area > 0 and m.collisions > 0
        assert 0 < m.kinetic_energy_ratio <= 1 + 1e-9
        assert math.isfinite(m.drag_force_stderr)
        assert m.heightmap_sum == pytest.approx(np.round(heights / car.voxel_size).sum())
        assert set(m.as_dict()) == set(aero.metrics.FIELDS)
        heat = tunnel.heatmap()
        assert heat.shape == (car.ny, car.nx) and heat.sum() > 0
        # Only columns of the car collect collisions.
        assert np.all(heat[heights == 0] == 0)


def test_same_seed_same_metrics(f1):
    with aero.Tunnel(f1, **SMALL) as a, aero.Tunnel(f1, **SMALL, threads=1) as b:
        assert a.run().as_dict() == pytest.approx(b.run().as_dict(), nan_ok=True)


def test_tunnel_def_fields_and_defaults(f1):
    d = aero.tunnel_def()
    assert d.air_speed_mph == 60 and d.particles == 65536 and d.internal_cookie != 0
    with aero.Tunnel(f1, surface="smooth", solver="free", air_speed_mph=30, **SMALL) as t:
        assert t.definition["surface"] == aero._abi.AERO_SURFACE_SMOOTH
        assert t.definition["air_speed_mph"] == 30
        assert "internal_cookie" not in t.definition
        slow = t.run().drag_force
    with aero.Tunnel(f1, surface="smooth", air_speed_mph=60, **SMALL) as t:
        fast = t.run().drag_force
    # Drag grows with the square of the air speed (same particles, same seed).
    assert fast / slow == pytest.approx(4.0, rel=0.05)


def test_stream_particles_frame_by_frame(f1):
    with aero.Tunnel(f1, **SMALL) as tunnel:
        counts = []
        for _ in range(15):
            tunnel.step(4)
            xyz = tunnel.particles()
            assert xyz.ndim == 2 and xyz.shape[1] == 3 and xyz.dtype == np.float32
            assert np.all(np.isfinite(xyz))
            counts.append(len(xyz))
        assert max(counts) > 0
        m = tunnel.metrics()
        assert m.simulated_time > 0
        tunnel.reset()
        assert len(tunnel.particles()) == 0


def test_edit_heights_changes_the_result(f1):
    heights = f1.heights()
    with aero.Tunnel(f1, **SMALL) as tunnel:
        before = tunnel.run()
        tunnel.set_heights(heights * 0.5)
        after = tunnel.run()
        assert after.heightmap_sum < before.heightmap_sum
        assert after.frontal_area < before.frontal_area
        # float64 and flat arrays are accepted (converted once).
        tunnel.set_heights(heights.astype(np.float64).ravel())
        again = tunnel.run()
        assert again.heightmap_sum == before.heightmap_sum
        # Lowering and restoring the car kept the domain, so the original's numbers repeat.
        assert again.kinetic_energy == before.kinetic_energy


@requires("aero_tunnel_reserve_height")
def test_reserved_height_keeps_one_inlet(f1):
    heights = f1.heights()
    raised = heights.copy()
    k = np.unravel_index(np.argmax(heights), heights.shape)
    raised[k] += 4 * f1.voxel_size
    with aero.Tunnel(f1, **SMALL) as tunnel:
        tunnel.reserve_height(float(raised.max()))
        before = tunnel.run()
        tunnel.set_heights(raised)
        after = tunnel.run()
        # One more column in the beam can only take energy out of the same inflow.
        assert after.kinetic_energy < before.kinetic_energy
        with pytest.raises(aero.InvalidArgumentError, match="reserved height"):
            tunnel.reserve_height(float("nan"))
        with pytest.raises(TypeError):
            tunnel.reserve_height("tall")
        with pytest.raises(TypeError):
            tunnel.reserve_height(np.bool_(True))
        # numpy scalars are numbers like any other.
        tunnel.reserve_height(np.float32(raised.max()))
        assert tunnel.run() == after
    with aero.Tunnel(f1, particles=np.int64(2048), bursts=np.uint32(2), seed=3,
                     margin_side=np.float32(1.0)) as tunnel:
        assert tunnel.definition["particles"] == 2048


def test_model_from_heights_round_trip():
    h = np.zeros((6, 10), dtype=np.float32)
    h[1:5, 2:8] = 0.3
    with aero.Model.from_heights(h, 0.1) as m:
        assert (m.nx, m.ny) == (10, 6) and m.voxel_size == pytest.approx(0.1)
        np.testing.assert_array_equal(m.heights(), h)
        with aero.Tunnel(m, **SMALL) as t:
            r = t.run()
        # A box: C_d = 2(1+e) w.r.t. its frontal area (e = 0.5 by default).
        assert r.drag_coefficient == pytest.approx(3.0, rel=0.05)


def test_model_shared_by_many_tunnels(f1):
    tunnels = [aero.Tunnel(f1, **SMALL) for _ in range(3)]
    results = [t.run().drag_force for t in tunnels]
    for t in tunnels:
        t.close()
    assert results[0] == results[1] == results[2]


def box_mesh(length=2.0, width=1.0, height=0.5):
    """A closed box (8 vertices, 12 triangles) in aero axes, metres."""
    v = np.array(
        [[x, y, z] for z in (0, height) for y in (0, width) for x in (0, length)], dtype=np.float32
    )
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return v, np.array(tris, dtype=np.uint32)


@requires("aero_model_from_mesh")
def test_model_from_mesh_box():
    v, t = box_mesh()
    with aero.Model.from_mesh(v, t, nx=22) as m:
        h = m.heights()
        assert m.nx == 22
        # One empty margin column at each end: 20 columns over 2 m.
        assert m.voxel_size == pytest.approx(0.1, rel=1e-4)
        inside = h[h > 0]
        assert inside.size == 20 * 10
        np.testing.assert_allclose(inside, 0.5, atol=1e-5)
    # int64 indices and a flat vertex list are accepted.
    with aero.Model.from_mesh(v.ravel(), t.astype(np.int64), nx=22) as m2:
        assert m2.nx == 22
    with pytest.raises(aero.InvalidArgumentError):
        aero.Model.from_mesh(v, t + 100, nx=22)  # index out of range
    with pytest.raises(TypeError):
        aero.Model.from_mesh(v, t.astype(np.float32), nx=22)
    with pytest.raises(aero.InvalidArgumentError):
        aero.Model.from_mesh(v, -t.astype(np.int64) - 1, nx=22)


@requires("aero_model_load")
def test_model_load_obj(scratch):
    v, t = box_mesh(length=3.0, width=1.5, height=0.6)
    path = scratch / "box.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in t]
    path.write_text("\n".join(lines) + "\n")
    with aero.Model.load(path, 0.1) as m:
        assert m.voxel_size == pytest.approx(0.1)
        assert m.heights().max() == pytest.approx(0.6, abs=1e-5)
        with aero.Tunnel(m, **SMALL) as tunnel:
            assert tunnel.run().drag_force > 0
