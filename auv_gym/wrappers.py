"""Gymnasium wrappers of the project.

:class:`RecordEpisodes` writes every episode of any Gymnasium env to its own Rerun
recording, ``<directory>/<name_prefix>-<k>.rrd``, with the project's entity tree and
default blueprint (:mod:`auv_gym.rerun_log`). Rerun itself is imported only when the first
episode is written: wrapping costs one numpy copy per step, nothing more.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from auv_gym.rerun_log import EpisodeRecorder

#: The ``info`` keys of the auv_gym env that are logged when present (SPEC §7):
#: ``time`` (s), ``state`` (6), ``position_ned`` (3), ``quaternion`` (4, scalar first w, x,
#: y, z) describe the point reached; ``tau`` (6, N and N·m) the forces applied during the step.
INFO_POINT_KEYS = ("time", "state", "position_ned", "quaternion")
INFO_TRANSITION_KEYS = ("tau",)


class RecordEpisodes(gym.Wrapper):
    """Write each episode to ``<directory>/<name_prefix>-<k>.rrd`` (k = 0, 1, …).

    Logged: observations (``obs/…``), actions (``action/…``), rewards (``reward``), and,
    when the env's ``info`` has them (the auv_gym contract, :data:`INFO_POINT_KEYS` and
    :data:`INFO_TRANSITION_KEYS`), the state, simulated time, applied forces, position and
    attitude (the 3-D view). Without ``info["time"]`` the ``sim_time`` timeline is
    ``step * dt`` when the env has a ``dt`` attribute, and absent otherwise (``step`` only).

    An episode is written when it terminates or is truncated, when ``reset`` is called in
    the middle of one, and on ``close`` (a partial episode). Each file is written under a
    temporary name and renamed when complete (:class:`auv_gym.rerun_log.EpisodeRecorder`).

    Args:
        env: Any Gymnasium env (observations and actions flattened to float vectors).
        directory: Where the recordings go (created if needed).
        name_prefix: File name prefix.
        blueprint: Blueprint kind or object for every file (default ``"episode"``).
        **log_kwargs: Passed on to :func:`auv_gym.rerun_log.log_episode`
            (e.g. ``action_names``, ``obs_names``).

    Attributes:
        episode_paths: The files written so far, in order.
    """

    def __init__(self, env: gym.Env, directory: str | os.PathLike[str],
                 name_prefix: str = "episode", *, blueprint: Any = "episode",
                 **log_kwargs: Any) -> None:
        super().__init__(env)
        self.recorder = EpisodeRecorder(directory, name_prefix, blueprint=blueprint,
                                        **log_kwargs)
        self._steps = 0
        dt = getattr(env.unwrapped, "dt", None)
        self._dt = float(dt) if isinstance(dt, (int, float)) and dt > 0 else None

    @property
    def episode_paths(self) -> list[Path]:
        return self.recorder.paths

    def _flat(self, space: gym.Space, value: Any) -> np.ndarray:
        try:
            return np.asarray(value, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            return np.asarray(gym.spaces.flatten(space, value), dtype=np.float64)

    def _points(self, obs: Any, info: dict[str, Any]) -> dict[str, Any]:
        pts: dict[str, Any] = {"obs": self._flat(self.observation_space, obs)}
        for key in INFO_POINT_KEYS:
            if info.get(key) is not None:
                pts[key] = np.asarray(info[key], dtype=np.float64)
        if "time" not in pts and self._dt is not None:
            pts["time"] = self._steps * self._dt
        return pts

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._steps = 0
        self.recorder.begin(**self._points(obs, info))  # writes an episode cut short first
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps += 1
        tau = info.get("tau")
        self.recorder.step(action=self._flat(self.action_space, action), reward=float(reward),
                           tau=None if tau is None else np.asarray(tau, dtype=np.float64),
                           **self._points(obs, info))
        if terminated or truncated:
            self.recorder.end()
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self.recorder.close()
        super().close()
