"""TorchRL drives the envs the way its users do: ``GymEnv`` by id (it passes keywords such
as ``frameskip`` and retries on ``TypeError``), and ``GymWrapper`` on the native vector env
(TorchRL needs same-step autoreset there). Needs the ``clients`` extra (torchrl)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_gym  # noqa: F401  (registers the ids)

torchrl_gym = pytest.importorskip("torchrl.envs.libs.gym",
                                  reason="torchrl is in the 'clients' extra (make install)")
from torchrl.envs.utils import check_env_specs  # noqa: E402


def test_gymenv_by_id_passes_torchrl_spec_check():
    env = torchrl_gym.GymEnv("auv_gym:AUVStabilize-v0")
    check_env_specs(env, seed=0)
    td = env.rollout(20)
    assert tuple(td["observation"].shape) == (20, 6)
    assert tuple(td["action"].shape) == (20, 6)
    assert np.all(np.abs(td["action"].numpy()) <= 1.0)
    env.close()


def test_gymenv_takes_task_keywords():
    env = torchrl_gym.GymEnv("auv_gym:AUVTrack-v0", actuation="thrusters")
    td = env.rollout(5)
    assert tuple(td["action"].shape) == (5, 8)
    env.close()


def test_gymwrapper_on_the_native_vector_env_same_step_autoreset():
    venv = gym.make_vec("auv_gym:AUVStabilize-v0", num_envs=4,
                        vectorization_mode="vector_entry_point", autoreset_mode="same-step",
                        max_episode_steps=8)
    env = torchrl_gym.GymWrapper(venv)
    check_env_specs(env, seed=0)
    td = env.rollout(20, break_when_any_done=False)
    assert tuple(td["observation"].shape) == (4, 20, 6)
    # episodes of 8 steps: every row is truncated at steps 8 and 16 and goes on (reset)
    trunc = td["next", "truncated"].squeeze(-1).numpy()
    assert trunc[:, [7, 15]].all() and trunc.sum() == 8
    assert np.all(np.isfinite(td["next", "observation"].numpy()))
    env.close()
