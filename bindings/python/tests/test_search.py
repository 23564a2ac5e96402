"""`aero.Search` (ask/tell over the C search handle) and `aero.ray` in process (no Ray)."""

import pickle
import threading

import numpy as np
import pytest

import aero
import aero.ray
from aero.search import measure

from conftest import requires

TUNNEL = dict(particles=2048, bursts=2)
GRID = dict(grid_x=4, grid_y=2)


def run_to_end(search, model, batches=None):
    told = 0
    while (batches is None or told < batches) and (batch := search.ask()) is not None:
        search.tell([measure(model, batch, k) for k in range(len(batch))])
        told += 1
    return told


@requires("aero_search_new")
@pytest.mark.parametrize("method", ["cmaes", "random"])
def test_a_loaded_checkpoint_continues_exactly(f1, scratch, method):
    kwargs = dict(method=method, evaluations=60, seed=5, tunnel=TUNNEL, **GRID)
    with aero.Search(f1, **kwargs) as whole:
        run_to_end(whole, f1)
        expected = whole.best()
        assert whole.progress()["finished"] and whole.progress()["evaluations"] <= 60
    path = scratch / "s.ckpt"
    with aero.Search(f1, **kwargs) as first:
        assert run_to_end(first, f1, batches=2) == 2
        first.save(path)
    with aero.Search.load(f1, path, **kwargs) as resumed:
        assert resumed.progress()["batches"] == 2
        run_to_end(resumed, f1)
        heights, scores = resumed.best()
    np.testing.assert_array_equal(heights, expected[0])
    assert scores == expected[1]
    # The checkpoint belongs to this search only.
    with pytest.raises(aero.InvalidArgumentError, match="another search"):
        aero.Search.load(f1, path, **{**kwargs, "seed": 6})


@requires("aero_search_new")
def test_batches_describe_their_measurement(f1):
    with aero.Search(f1, evaluations=30, seed=2, tunnel=TUNNEL, **GRID) as s:
        batch = s.ask()
        assert batch.original and len(batch) == 11  # the original + 4 + 3 ln 8 candidates
        np.testing.assert_array_equal(batch.designs[0], f1.heights())
        assert batch.tunnel["particles"] == 2048 and batch.domain_height > f1.heights().max()
        again = s.ask()
        np.testing.assert_array_equal(again.designs, batch.designs)
        assert again.tunnel == batch.tunnel
        with pytest.raises(aero.InvalidArgumentError, match="designs"):
            s.tell([measure(f1, batch, 0)])
        with pytest.raises(TypeError):
            s.tell([None] * len(batch))
        with pytest.raises(aero.InvalidArgumentError, match="no design"):
            s.best()
        s.tell([measure(f1, batch, k) for k in range(len(batch))])
        assert s.ask().tunnel["seed"] != batch.tunnel["seed"]  # a new seed per generation


@requires("aero_search_new")
def test_bad_definitions_are_refused(f1):
    with pytest.raises(aero.InvalidArgumentError, match="method"):
        aero.Search(f1, method="ppo")
    with pytest.raises(aero.InvalidArgumentError, match="evaluations"):
        aero.Search(f1, evaluations=1)
    with pytest.raises(TypeError):
        aero.Search("f1")
    with pytest.raises(aero.AeroIOError):
        aero.Search.load(f1, "/nonexistent/search.ckpt")
    s = aero.Search(f1, evaluations=20, **GRID)
    s.close()
    with pytest.raises(aero.ClosedError):
        s.ask()


@requires("aero_search_new")
def test_calls_from_several_threads_are_serialised(f1):
    with aero.Search(f1, evaluations=40, tunnel=TUNNEL, **GRID) as s:
        errors = []

        def poll():
            try:
                for _ in range(50):
                    s.progress()
                    s.ask()
            except Exception as e:  # noqa: BLE001 — reported below
                errors.append(e)

        threads = [threading.Thread(target=poll) for _ in range(4)]
        for t in threads:
            t.start()
        run_to_end(s, f1)
        for t in threads:
            t.join()
        assert not errors


def test_metrics_pickle_by_value(f1):
    m = aero.evaluate(f1, **TUNNEL)
    assert pickle.loads(pickle.dumps(m)) == m


def test_evaluate_many_in_process_equals_tunnels(f1):
    rng = np.random.default_rng(3)
    base = f1.heights()
    designs = [np.maximum(base + rng.normal(0, 0.05, base.shape).astype(np.float32), 0)
               for _ in range(5)]
    got = aero.ray.evaluate_many(f1, designs, chunk_size=2, **TUNNEL, yaw_deg=5.0)
    for d, m in zip(designs, got):
        with aero.Tunnel(f1, **TUNNEL, yaw_deg=5.0) as t:
            t.set_heights(d)
            assert t.run() == m
    assert aero.ray.evaluate_many(f1, []) == []
    with pytest.raises(aero.InvalidArgumentError, match="shape"):
        aero.ray.evaluate_many(f1, [np.zeros((2, 2))])
    with pytest.raises(TypeError, match="unknown field 'speed'"):
        aero.ray.evaluate_many(f1, designs, address="127.0.0.1:1", speed=3)


@requires("aero_search_new")
def test_search_in_process_matches_the_ask_tell_loop(f1):
    result = aero.ray.search(
        f1, objective="ke+df+vcc", evaluations=33, seed=4, env=GRID, **TUNNEL
    )
    with aero.Search(f1, evaluations=33, seed=4, objective="ke+df+vcc", tunnel=TUNNEL,
                     **GRID) as s:
        run_to_end(s, f1)
        heights, best = s.best()
    np.testing.assert_array_equal(result.best_heights, heights)
    assert result.best_score == best["improvement"]
    assert result.evaluations == 33 and result.generations == 3
    assert result.improvement_pct["drag"] == pytest.approx(100 * (best["drag_ratio"] - 1))


def test_a_cluster_without_ray_is_a_clear_error(f1, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("no ray here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(aero.UnsupportedError, match="pip install"):
        aero.ray.evaluate_many(f1, [f1.heights()], address="127.0.0.1:1", **TUNNEL)
