"""The task suite: one module per task, one line per task in :data:`TASKS`.

Each entry names the task class, the single env and the native vector env (all three in
the task's module, except ``AUVStabilize-v0`` whose envs keep their historical modules)
and the horizon. :func:`auv_gym.envs.register_envs` registers every id from it, and the
CLI's ``--task`` choices are its keys. Importing this module imports no task.
"""

from __future__ import annotations

import importlib
from typing import Any

#: env id -> (task class, single env, vector env, max_episode_steps), as "module:attr".
TASKS: dict[str, tuple[str, str, str, int]] = {
    "AUVStabilize-v0": ("auv_gym.envs.tasks.stabilize:StabilizeTask",
                        "auv_gym.envs.stabilize:AUVStabilizeEnv",
                        "auv_gym.envs.vector:AUVStabilizeVectorEnv", 300),
    "AUVStationKeep-v0": ("auv_gym.envs.tasks.station_keep:StationKeepTask",
                          "auv_gym.envs.tasks.station_keep:AUVStationKeepEnv",
                          "auv_gym.envs.tasks.station_keep:AUVStationKeepVectorEnv", 300),
    "AUVTrack-v0": ("auv_gym.envs.tasks.track:TrackTask",
                    "auv_gym.envs.tasks.track:AUVTrackEnv",
                    "auv_gym.envs.tasks.track:AUVTrackVectorEnv", 300),
}


def _load(ref: str) -> Any:
    module, attr = ref.split(":")
    return getattr(importlib.import_module(module), attr)


def task_class(env_id: str) -> Any:
    """The task class of an env id; ValueError names the known ids."""
    try:
        return _load(TASKS[env_id][0])
    except KeyError:
        raise ValueError(f"unknown task {env_id!r}; known: {', '.join(TASKS)}") from None
