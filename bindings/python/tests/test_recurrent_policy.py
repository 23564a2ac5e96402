"""Recurrent policies: acting with caller-held memory, errors, and the ONNX export run in
ONNX Runtime with the memory carried from step to step."""

import os

import numpy as np
import pytest

import aero

from conftest import HERE, requires

FIXTURE = os.path.join(HERE, "..", "..", "..", "tests", "onnx", "recurrent_policy.safetensors")

pytestmark = requires("aero_policy_act_recurrent", "aero_policy_memory_size")


@pytest.fixture
def policy():
    with aero.Policy.load(FIXTURE) as p:
        yield p


def rollout(policy, obs):
    """Actions and memories of `obs` `(steps, agents, obs)`, every agent from zero memory."""
    memory = policy.initial_memory(obs.shape[1])
    actions, memories = [], []
    for step in obs:
        action, memory = policy.act_recurrent(step, memory)
        actions.append(action)
        memories.append(memory)
    return np.array(actions), np.array(memories)


def test_memory_is_carried_by_the_caller(policy):
    assert policy.memory_size > 0 and "memory=" in repr(policy)
    obs = np.random.default_rng(3).normal(size=(64, 3, policy.observation_size)).astype(np.float32)
    actions, memories = rollout(policy, obs)
    assert actions.shape == (64, 3, policy.action_size) and np.all(np.abs(actions) <= 1)
    # Agents are independent rows: agent 1 alone gives the same result as inside the batch.
    memory = policy.initial_memory()
    for t in range(64):
        action, memory = policy.act_recurrent(obs[t, 1], memory)
        np.testing.assert_allclose(action, actions[t, 1], atol=1e-6)
    np.testing.assert_allclose(memory, memories[-1, 1], atol=1e-6)
    # The memory matters, and the input memory is left untouched.
    start = policy.initial_memory()
    a0, m0 = policy.act_recurrent(obs[0, 0], start)
    assert not np.any(start) and np.any(m0)
    a1, _ = policy.act_recurrent(obs[0, 0], memories[-1, 0])
    assert not np.array_equal(a0, a1)


def test_recurrent_misuse_is_a_clear_error(policy, scratch):
    obs = np.zeros(policy.observation_size, dtype=np.float32)
    with pytest.raises(aero.InvalidArgumentError, match="aero_policy_act_recurrent"):
        policy.act(obs)
    with pytest.raises(aero.InvalidArgumentError):
        policy.act_recurrent(obs, np.zeros(policy.memory_size + 1, dtype=np.float32))
    with pytest.raises(aero.InvalidArgumentError):
        policy.act_recurrent(obs, np.full(policy.memory_size, np.nan, dtype=np.float32))
    plain = os.path.join(HERE, "..", "..", "..", "tests", "onnx", "act_policy.safetensors")
    with aero.Policy.load(plain) as ff:
        assert ff.memory_size == 0
        with pytest.raises(aero.InvalidArgumentError, match="no memory"):
            ff.act_recurrent(np.zeros(ff.observation_size, np.float32), np.zeros(0, np.float32))


def test_export_runs_in_onnxruntime_with_memory(policy, scratch):
    import onnxruntime as ort

    path = scratch / "recurrent.onnx"
    policy.export_onnx(path)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    inputs = {i.name: i.shape for i in session.get_inputs()}
    assert inputs["recurrent_in"][1:] == [1, policy.memory_size]
    obs = np.random.default_rng(4).normal(size=(64, 2, policy.observation_size)).astype(np.float32)
    actions, memories = rollout(policy, obs)
    state = np.zeros((2, 1, policy.memory_size), dtype=np.float32)
    size, = session.run(["memory_size"], {"obs_0": obs[0], "recurrent_in": state})
    assert size[0] == policy.memory_size
    for t in range(64):
        det, state = session.run(["deterministic_continuous_actions", "recurrent_out"],
                                 {"obs_0": obs[t], "recurrent_in": state})
        np.testing.assert_allclose(det, actions[t], atol=1e-5)
        np.testing.assert_allclose(state[:, 0, :], memories[t], atol=1e-5)
