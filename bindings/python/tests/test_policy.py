"""Policies: load, act, reset, save, export to ONNX and run the export in ONNX Runtime."""

import os

import numpy as np
import pytest

import aero

from conftest import HERE, requires

FIXTURE = os.path.join(HERE, "..", "..", "..", "tests", "onnx", "act_policy.safetensors")

pytestmark = requires("aero_policy_load", "aero_policy_act", "aero_policy_export_onnx")


@pytest.fixture
def policy():
    with aero.Policy.load(FIXTURE) as p:
        yield p


def test_act_is_deterministic_and_bounded(policy):
    assert policy.observation_size > 0 and policy.action_size > 0
    rng = np.random.default_rng(0)
    obs = rng.normal(size=policy.observation_size).astype(np.float32)
    a = policy.act(obs)
    assert a.shape == (policy.action_size,) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1)
    np.testing.assert_array_equal(a, policy.act(obs))
    policy.reset()
    np.testing.assert_array_equal(a, policy.act(obs.astype(np.float64)))  # feed-forward: no memory
    batch = rng.normal(size=(5, policy.observation_size)).astype(np.float32)
    out = policy.act(batch)
    assert out.shape == (5, policy.action_size)
    np.testing.assert_allclose(out[2], policy.act(batch[2]), atol=1e-6)  # batched maths may round differently


def test_save_round_trip(policy, scratch):
    path = scratch / "copy.safetensors"
    policy.save(path)
    with aero.Policy.load(path) as again:
        obs = np.linspace(-1, 1, policy.observation_size, dtype=np.float32)
        np.testing.assert_array_equal(policy.act(obs), again.act(obs))


def test_export_onnx_runs_in_onnxruntime(policy, scratch):
    import onnxruntime as ort

    path = scratch / "policy.onnx"
    policy.export_onnx(path)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = {o.name for o in session.get_outputs()}
    assert {"version_number", "memory_size", "continuous_actions",
            "deterministic_continuous_actions", "continuous_action_output_shape"} <= names
    obs = np.random.default_rng(1).normal(size=(4, policy.observation_size)).astype(np.float32)
    version, det, shape = session.run(
        ["version_number", "deterministic_continuous_actions", "continuous_action_output_shape"],
        {"obs_0": obs},
    )
    assert version[0] == 3 and shape[0] == policy.action_size
    np.testing.assert_allclose(det, policy.act(obs), atol=1e-5)
    # The exported file loads back through the library's ONNX Runtime path.
    with aero.Policy.load(path) as onnx_policy:
        assert (onnx_policy.observation_size, onnx_policy.action_size) == (
            policy.observation_size, policy.action_size)
        np.testing.assert_allclose(onnx_policy.act(obs), det, atol=1e-5)
        with pytest.raises(aero.UnsupportedError):
            onnx_policy.save(scratch / "back.safetensors")


def test_policy_bad_input(policy, scratch):
    with pytest.raises(aero.InvalidArgumentError, match="shape"):
        policy.act(np.zeros(policy.observation_size + 1))
    with pytest.raises(aero.InvalidArgumentError):
        policy.act(np.full(policy.observation_size, np.nan))
    with pytest.raises(TypeError):
        policy.act(["a"] * policy.observation_size)
    with pytest.raises(aero.AeroIOError):
        aero.Policy.load(scratch / "missing.safetensors")
    broken = scratch / "broken.safetensors"
    broken.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}")
    with pytest.raises(aero.FormatError):
        aero.Policy.load(broken)
    policy.close()
    with pytest.raises(aero.ClosedError):
        policy.act(np.zeros(3))
    with pytest.raises(aero.ClosedError):
        policy.export_onnx(scratch / "x.onnx")
