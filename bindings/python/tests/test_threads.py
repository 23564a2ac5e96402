"""Threads sharing one env or policy: the wrappers' per-handle lock makes them take turns
(ctypes releases the GIL inside every call); without it the library refuses the second
call with BusyError instead of racing on the handle."""

import os
import threading

import numpy as np

import aero
from aero import _lib
from aero._arrays import fptr

from conftest import HERE, SMALL, requires

FIXTURE = os.path.join(HERE, "..", "..", "..", "tests", "onnx", "act_policy.safetensors")
ROWS = 4096


def run_threads(count, body):
    """Runs `body(k)` on `count` threads; returns their results, re-raising the first error."""
    results, errors = [None] * count, []

    def worker(k):
        try:
            results[k] = body(k)
        except Exception as e:  # noqa: BLE001 — handed to the test thread
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
    return results


@requires("aero_policy_load", "aero_policy_act")
def test_threads_sharing_a_policy_take_turns():
    rng = np.random.default_rng(1)
    with aero.Policy.load(FIXTURE) as policy:
        batches = [rng.normal(size=(ROWS, policy.observation_size)).astype(np.float32)
                   for _ in range(4)]
        alone = [policy.act(b) for b in batches]
        shared = run_threads(4, lambda k: [policy.act(batches[k]) for _ in range(20)])
    for k, actions in enumerate(shared):
        for a in actions:
            np.testing.assert_array_equal(a, alone[k])


@requires("aero_policy_load", "aero_policy_act")
def test_the_library_refuses_a_second_call_on_a_busy_policy():
    with aero.Policy.load(FIXTURE) as policy:
        obs = np.zeros((ROWS, policy.observation_size), dtype=np.float32)
        busy = []

        def act_without_the_lock(k):
            action = np.empty((ROWS, policy.action_size), dtype=np.float32)
            for _ in range(2000):
                if busy:
                    return
                try:
                    _lib.call("aero_policy_act", policy, fptr(obs), obs.size, fptr(action),
                              action.size)
                except aero.BusyError as e:
                    busy.append(str(e))

        run_threads(2, act_without_the_lock)
    assert busy, "two threads never met inside aero_policy_act"
    assert "aero_policy_act" in busy[0] and "in use" in busy[0], busy[0]


@requires("aero_env_new", "aero_env_reset", "aero_env_step", "aero_env_heights")
def test_threads_sharing_an_env_take_turns(f1):
    with aero.Env(f1, tunnel=SMALL) as env, aero.Env(f1, tunnel=SMALL) as alone:
        actions = [np.cos(np.arange(env.action_size) + t).astype(np.float32) for t in range(6)]
        done = threading.Event()

        def drive(k):
            if k == 0:
                env.reset(9)
                for a in actions:
                    env.step(a)
                done.set()
                return None
            reads = 0
            while not done.is_set():
                assert env.heights().shape == f1.heights().shape
                env.metrics()
                reads += 1
            return reads

        run_threads(3, drive)
        alone.reset(9)
        for a in actions:
            alone.step(a)
        np.testing.assert_array_equal(env.heights(), alone.heights())
        assert env.metrics() == alone.metrics()


@requires("aero_policy_load", "aero_policy_act")
def test_close_while_another_thread_acts_is_safe():
    policy = aero.Policy.load(FIXTURE)
    obs = np.zeros((ROWS, policy.observation_size), dtype=np.float32)
    started, outcome = threading.Event(), []

    def act():
        acts = 0
        try:
            while True:
                policy.act(obs)
                acts += 1
                started.set()
        except aero.ClosedError:
            outcome.append(acts)

    t = threading.Thread(target=act)
    t.start()
    started.wait()
    policy.close()  # waits for the act in progress (the handle's lock), then frees
    t.join()
    assert policy.closed and outcome and outcome[0] >= 1


@requires("aero_model_from_heights", "aero_model_heights", "aero_tunnel_new")
def test_close_of_a_model_while_other_threads_use_it_is_safe():
    heights = np.zeros((2048, 2048), dtype=np.float32)
    heights[1024, 1024] = 0.1
    model = aero.Model.from_heights(heights, 0.01)
    small = aero.Model.from_heights(heights[:64, :64] + 0.05, 0.01)
    started, outcomes = threading.Barrier(3), []

    def read(k):
        calls = 0
        try:
            while True:
                if k == 0:
                    model.heights()
                else:
                    aero.Tunnel(model, particles=16, bursts=1).close()
                calls += 1
                if calls == 1:
                    started.wait(timeout=60)
        except aero.ClosedError:
            outcomes.append(calls)

    threads = [threading.Thread(target=read, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    started.wait(timeout=60)
    model.close()  # waits for the calls in flight; the next ones raise ClosedError
    for t in threads:
        t.join()
    assert len(outcomes) == 2
    assert all(calls >= 1 for calls in outcomes)
    assert small.heights().shape == (64, 64)
    small.close()


@requires("aero_tunnel_run", "aero_tunnel_cancel")
def test_close_of_a_tunnel_cancels_its_run():
    import time

    tunnel = aero.Tunnel(aero.Model.from_heights(np.full((8, 16), 0.05, np.float32), 0.01),
                         particles=aero._abi.AERO_MAX_PARTICLES, bursts=64)
    outcome = []

    def run():
        try:
            tunnel.run()  # minutes unless cancelled
        except (aero.CancelledError, aero.ClosedError) as e:
            outcome.append(type(e))

    t = threading.Thread(target=run)
    t.start()
    time.sleep(0.05)
    start = time.monotonic()
    tunnel.close()
    t.join()
    assert time.monotonic() - start < 10, "close waited for the whole run"
    assert tunnel.closed and outcome and outcome[0] in (aero.CancelledError, aero.ClosedError)
