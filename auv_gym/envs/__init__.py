"""Gymnasium environments of auv_gym: the task suite (SPEC §7).

Every id of :data:`auv_gym.envs.tasks.TASKS` (``AUVStabilize-v0``, ``AUVStationKeep-v0``,
``AUVTrack-v0``) is registered by :func:`register_envs`, which ``import auv_gym`` calls.
Gymnasium 1.x imports the module named before the colon of an id, so
``gymnasium.make("auv_gym:AUVStabilize-v0")`` works without importing the package first
(that is the form to use in tools that only take an id, e.g. rl-zoo3's ``record_video``),
as does ``gymnasium.make_vec("auv_gym:AUVStabilize-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` (the native vector env). Keywords: the
``actuation`` (``wrench``, ``thrusters``, ``torpedo``; :mod:`auv_gym.envs.actuation`), the
``obs_mode`` (``state``, ``sensors``) and the physics keywords are common to all tasks;
each task adds its own (see the env classes' docstrings).

The classes are imported lazily (``auv_gym.envs.AUVStabilizeEnv`` works), so importing the
package costs only Gymnasium's registry.
"""

from __future__ import annotations

from typing import Any

from auv_gym.envs.tasks import TASKS

#: Every env id this package registers, with its registration arguments (from TASKS).
ENV_SPECS: dict[str, dict[str, Any]] = {
    env_id: {"entry_point": single, "vector_entry_point": vector,
             "max_episode_steps": steps}
    for env_id, (_, single, vector, steps) in TASKS.items()
}

ENV_IDS = tuple(ENV_SPECS)

_LAZY = {
    "AUVStabilizeEnv": "auv_gym.envs.stabilize",
    "AUVStabilizeVectorEnv": "auv_gym.envs.vector",
    "AUVStationKeepEnv": "auv_gym.envs.tasks.station_keep",
    "AUVStationKeepVectorEnv": "auv_gym.envs.tasks.station_keep",
    "AUVTrackEnv": "auv_gym.envs.tasks.track",
    "AUVTrackVectorEnv": "auv_gym.envs.tasks.track",
    "AUVEnv": "auv_gym.envs.single",
    "AUVVectorEnv": "auv_gym.envs.vector",
    "EnvConfig": "auv_gym.envs.config",
    "StabilizeConfig": "auv_gym.envs.config",
    "ACTUATIONS": "auv_gym.envs.actuation",
    "OUDisturbance": "auv_gym.envs.disturbances",
    "AUVStabilizeSB3VecEnv": "auv_gym.envs.sb3",  # needs stable-baselines3
}


def register_envs() -> None:
    """Register the package's env ids with Gymnasium; calling it again does nothing."""
    from gymnasium.envs.registration import register, registry

    for env_id, kwargs in ENV_SPECS.items():
        if env_id not in registry:
            register(id=env_id, **kwargs)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ENV_IDS", "ENV_SPECS", "register_envs", *_LAZY]
