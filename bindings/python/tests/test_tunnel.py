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
