"""Every Gymnasium id that auv_gym registers: checker, seeded determinism, reward range."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import auv_gym  # noqa: F401  (registers the ids)
from auv_gym.envs import ENV_IDS


def _package_ids() -> list[str]:
    ids = {
        env_id for env_id, spec in gym.registry.items()
        if isinstance(spec.entry_point, str) and spec.entry_point.startswith("auv_gym")
    }
    return sorted(ids)


def test_registry_lists_exactly_the_package_ids():
    assert set(_package_ids()) == set(ENV_IDS)
    assert "AUVStabilize-v0" in ENV_IDS


@pytest.mark.parametrize("env_id", _package_ids())
def test_every_registered_env(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id).unwrapped)

    def rollout(seed):
        env = gym.make(env_id)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out, rewards = [obs], []
        for _ in range(env.spec.max_episode_steps or 200):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(obs)
            rewards.append(r)
            if term or trunc:
                break
        return np.array(out), np.array(rewards), trunc or not term

    o1, r1, trunc = rollout(0)
    o2, r2, _ = rollout(0)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert np.all(r1 <= 0.0) and np.all(np.isfinite(r1))
    if env_id == "AUVStabilize-v0":
        assert trunc  # random actions do not lose control within the horizon
    assert gym.make(env_id).observation_space.contains(o1[-1])
