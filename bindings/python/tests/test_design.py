"""Design environment, gymnasium wrapper and in-library training with a Python callback."""

import numpy as np
import pytest

import aero
from aero import _abi

from conftest import SMALL, requires

ENV_FUNCTIONS = ("aero_env_new", "aero_env_reset", "aero_env_step", "aero_env_heights")
TRAINER_FUNCTIONS = ("aero_trainer_new", "aero_trainer_train", "aero_trainer_policy",
                     "aero_trainer_best_heights")


@requires(*ENV_FUNCTIONS)
def test_env_episode(f1):
    with aero.Env(f1, objective="ke+df+vcc", tunnel=SMALL) as env:
        obs = env.reset(5)
        assert obs.shape == (env.observation_size,) and np.all(np.isfinite(obs))
        original = env.heights()
        np.testing.assert_array_equal(original, f1.heights())
        obs2, reward, terminated, truncated = env.step(np.ones(env.action_size))
        assert np.isfinite(reward) and not terminated
        changed = env.heights()
        assert changed.sum() > original.sum()  # +1 everywhere raises editable columns
        np.testing.assert_array_equal(env.reset(5), obs)  # same seed, same start
        with pytest.raises(aero.InvalidArgumentError):
            env.step(np.zeros(env.action_size + 1))
    with pytest.raises(aero.InvalidArgumentError):
        aero.Env(f1, objective="speed")
    with pytest.raises(aero.InvalidArgumentError):
        aero.Env(f1, max_step=-1.0)


@requires(*ENV_FUNCTIONS, "aero_env_metrics")
def test_env_metrics_follow_the_design(f1):
    with aero.Env(f1, objective="ke+df+vcc", tunnel=SMALL) as env:
        env.reset(5)
        current, original = env.metrics()
        assert current == original and original.drag_force > 0
        env.step(np.ones(env.action_size))
        current, after = env.metrics()
        assert after == original
        assert current.drag_force != original.drag_force  # the car grew


@requires(*ENV_FUNCTIONS, "aero_env_metrics")
def test_gymnasium_id_and_info_metrics():
    import gymnasium

    import aero.gym

    spec = gymnasium.spec("aero/Design-v0")
    assert spec.kwargs == {"car": "f1", "nx": 32, "objective": "ke+df+vcc"}
    env = gymnasium.make("aero/Design-v0", car="corvette-c8", nx=24, objective="ke+df",
                         tunnel=SMALL, time_horizon=2)
    assert isinstance(env.unwrapped, aero.gym.DesignEnv)
    _, info = env.reset(seed=3)
    assert info["drag_force"] == info["original"]["drag_force"] > 0
    _, _, _, _, info = env.step(np.ones(env.action_space.shape, dtype=np.float32))
    assert set(aero.Metrics.__slots__) <= set(info)
    assert info["drag_force"] != info["original"]["drag_force"]
    env.close()
    aero.gym.register_envs()  # again: a no-op


def test_evaluate_shortcut(f1):
    m = aero.evaluate("f1", nx=32, **SMALL)
    assert isinstance(m, aero.Metrics) and m.drag_force > 0
    assert aero.evaluate(f1, **SMALL) == aero.evaluate(f1, **SMALL)  # same seed, same result
    with pytest.raises(TypeError):
        aero.evaluate("f1", nx=32, no_such_field=1)


@requires(*ENV_FUNCTIONS)
def test_gymnasium_env_checker(f1):
    from gymnasium.utils.env_checker import check_env

    from aero.gym import DesignEnv

    env = DesignEnv(car=f1, objective="ke", tunnel=SMALL, time_horizon=4)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    done = False
    steps = 0
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
        steps += 1
    assert steps == 4
    env.close()


@requires(*TRAINER_FUNCTIONS, "aero_trainer_def_preset")
def test_trainer_presets_and_enum_fields(f1):
    with aero.Trainer(f1, tunnel=SMALL, preset="tuned", max_steps=4096) as trainer:
        d = trainer.definition
        assert d["gamma"] == 0.0 and d["max_steps"] == 4096 and d["buffer_size"] == 512
        assert d["activation"] == _abi.AERO_ACTIVATION_TANH
        assert d["epsilon_schedule"] == _abi.AERO_SCHEDULE_CONSTANT
    with aero.Trainer(f1, tunnel=SMALL, preset="paper", activation="tanh",
                      beta_schedule="linear") as trainer:
        d = trainer.definition
        assert d["buffer_size"] == 10240 and d["max_steps"] == 131072
        assert d["activation"] == _abi.AERO_ACTIVATION_TANH
        assert d["beta_schedule"] == _abi.AERO_SCHEDULE_LINEAR
    with pytest.raises(aero.InvalidArgumentError, match="unknown PPO preset"):
        aero.Trainer(f1, tunnel=SMALL, preset="tunde")
    with pytest.raises(aero.InvalidArgumentError, match="activation must be one of"):
        aero.Trainer(f1, tunnel=SMALL, activation="relu")


@requires(*TRAINER_FUNCTIONS)
def test_train_with_python_progress_callback(f1, scratch):
    seen = []
    # A tiny PPO: 2 envs, 32-step buffers, one epoch — a few updates in a second or two.
    small_ppo = dict(buffer_size=32, batch_size=16, num_epoch=1, hidden_units=16,
                     time_horizon=8, envs=2, seed=2)
    with aero.Trainer(f1, objective="ke+df+vcc", tunnel=SMALL, env=dict(time_horizon=8),
                      **small_ppo) as trainer:
        assert trainer.definition["buffer_size"] == 32
        trainer.train(64, progress=seen.append)
        assert len(seen) >= 2 and all(isinstance(p, aero.Progress) for p in seen)
        assert seen[-1].step >= 64 and np.isfinite(seen[-1].mean_reward)
        assert isinstance(seen[-1].metrics, aero.Metrics) and seen[-1].metrics.drag_force > 0
        best = trainer.best_heights()
        assert best.shape == f1.shape and np.all(best >= 0)
        trainer.save_checkpoint(scratch / "checkpoint")
        trainer.load_checkpoint(scratch / "checkpoint")
        with trainer.policy() as policy:
            onnx = scratch / "trained.onnx"
            policy.export_onnx(onnx)
            import onnxruntime as ort

            session = ort.InferenceSession(str(onnx), providers=["CPUExecutionProvider"])
            obs = np.zeros((1, policy.observation_size), dtype=np.float32)
            (det,) = session.run(["deterministic_continuous_actions"], {"obs_0": obs})
            np.testing.assert_allclose(det[0], policy.act(obs[0]), atol=1e-5)
        # Returning False stops cleanly after the first update.
        calls = []
        trainer.train(10_000, progress=lambda p: calls.append(p) or False)
        assert len(calls) == 1

        # An exception in the callback stops training and surfaces here.
        def boom(_p):
            raise RuntimeError("stop here")

        with pytest.raises(RuntimeError, match="stop here"):
            trainer.train(10_000, progress=boom)


@requires(*TRAINER_FUNCTIONS)
def test_train_in_the_lattice_tunnel(f1):
    """PPO scored by the lattice tunnel: the environments share one reference run of the
    original and start every evaluation warm from its flow."""
    lattice = dict(solver="lattice", lattice_tolerance=0.02)
    small_ppo = dict(buffer_size=8, batch_size=4, num_epoch=1, hidden_units=8,
                     time_horizon=4, envs=2, seed=2)
    seen = []
    with aero.Trainer(f1, objective="ke+df+vcc", tunnel=lattice,
                      env=dict(time_horizon=4, grid_x=4, grid_y=2), **small_ppo) as trainer:
        trainer.train(8, progress=seen.append)
        best = trainer.best_heights()
    assert seen and seen[-1].step >= 8
    m = seen[-1].metrics
    assert m.lattice_steps > 0 and m.reynolds_number > 0 and m.drag_force > 0
    assert best.shape == f1.shape and np.all(np.isfinite(best))


@requires(*TRAINER_FUNCTIONS)
def test_trainer_reads_inside_its_callback_and_takes_turns_across_threads(f1, scratch):
    """Inside the progress callback the trainer may be read (policy, best design, checkpoint)
    but not changed (BusyError); another thread's call waits for the training call to end
    (the per-handle lock) instead of racing it."""
    import threading

    small_ppo = dict(buffer_size=16, batch_size=8, num_epoch=1, hidden_units=8,
                     time_horizon=4, envs=2, seed=3)
    with aero.Trainer(f1, tunnel=SMALL, env=dict(time_horizon=4), **small_ppo) as trainer:
        inside = {}

        def progress(_p):
            with trainer.policy() as policy:
                inside["observation_size"] = policy.observation_size
            inside["best"] = trainer.best_heights()
            trainer.save_checkpoint(scratch / "inside.ckpt")
            try:
                trainer.train(16)
            except aero.BusyError as e:
                inside["busy"] = str(e)
            return False

        trainer.train(64, progress=progress)
        assert inside["observation_size"] > 0 and inside["best"].shape == f1.shape
        assert "aero_trainer_train" in inside["busy"]
        assert (scratch / "inside.ckpt").is_file()

        started, finished = threading.Event(), []

        def slow(_p):
            started.set()
            return True

        worker = threading.Thread(target=lambda: trainer.train(64, progress=slow))
        worker.start()
        assert started.wait(60)
        heights = trainer.best_heights()  # waits for the other thread's call
        finished.append(heights)
        worker.join(60)
        assert not worker.is_alive() and finished[0].shape == f1.shape
