"""A stable-baselines3 ``VecEnv`` over the native batched env (the fast path for training).

stable-baselines3 cannot take a Gymnasium ``VectorEnv``; this adapter gives it
:class:`~auv_gym.envs.vector.AUVVectorEnv` of any task directly, with SB3's semantics:

- autoreset in the *same* step: a row that terminates or truncates is reset at once and
  ``obs[i]`` is already the new episode's first observation; the last observation of the
  finished episode is ``infos[i]["terminal_observation"]``;
- ``done = terminated | truncated`` and ``infos[i]["TimeLimit.truncated"] = truncated and not
  terminated`` (so SB3 bootstraps through time-limit ends);
- ``seed(s)`` takes effect at the next ``reset()``; the batch has a single generator, seeded
  with the first of SB3's per-env seeds (``s``); ``set_options({"x0": ...})`` likewise
  (the first env's options apply to the batch);
- observations float32 (N, obs_dim), rewards float32 (N,), dones bool (N,).

Each ``infos[i]`` holds ``"TimeLimit.truncated"``, ``"lost_control"`` and, on episode end,
``"terminal_observation"``; the full batched info of the vector env (state, pose, tau, …)
of the last step is :attr:`AUVStabilizeSB3VecEnv.last_info` (building N dicts of arrays
every step would cost more than the physics).

Requires stable-baselines3 (the ``rl`` extra).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from auv_gym.envs.tasks import TASKS, _load


class AUVStabilizeSB3VecEnv(VecEnv):
    """stable-baselines3 VecEnv of ``num_envs`` rows of a task (default AUVStabilize).

    Args:
        num_envs: number of parallel rows.
        max_episode_steps: horizon in control steps (default 300, SPEC §7).
        seed: optional seed for the first ``reset()`` (same as calling ``seed(seed)``).
        env_id: the task, a key of :data:`auv_gym.envs.tasks.TASKS`.
        **kwargs: the env configuration (see the task's env docstring).
    """

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 300,
                 seed: int | None = None, env_id: str = "AUVStabilize-v0",
                 **kwargs: Any) -> None:
        if env_id not in TASKS:
            raise ValueError(f"unknown task {env_id!r}; known: {', '.join(TASKS)}")
        vector_cls = _load(TASKS[env_id][2])
        self.venv = vector_cls(num_envs=num_envs, max_episode_steps=max_episode_steps,
                               **kwargs)
        self._actions: np.ndarray | None = None
        self.last_info: dict[str, Any] = {}
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        if seed is not None:
            self.seed(seed)

    # ----- VecEnv API ------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seed = self._seeds[0]
        options = dict(self._options[0]) if self._options[0] else None
        obs, info = self.venv.reset(seed=seed, options=options)
        self.last_info = info
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        venv = self.venv
        reward, terminated, truncated = venv.advance(self._actions)
        self._actions = None
        obs = venv.observations()
        done = terminated | truncated
        time_limit = truncated & ~terminated
        lost = venv.lost_control
        infos: list[dict[str, Any]] = [
            {"TimeLimit.truncated": bool(t), "lost_control": bool(lo)}
            for t, lo in zip(time_limit.tolist(), lost.tolist())
        ]
        if done.any():
            for i in np.flatnonzero(done).tolist():
                infos[i]["terminal_observation"] = obs[i].copy()
            venv.reset_rows(done)
            obs = venv.observations()
        self.last_info = venv.batch_info()
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes are the batch's: every index gets the vector env's value."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets the attribute on the (shared) vector env, whatever the indices."""
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        """Calls the vector env's method once; every index gets its result."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
