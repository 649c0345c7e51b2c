"""Gymnasium environments of auv_gym (SPEC §7).

``AUVStabilize-v0`` is registered by :func:`register_envs`, which ``import auv_gym`` calls,
and which the ``gymnasium.envs`` entry point of the package names, so both
``gymnasium.make("AUVStabilize-v0")`` after ``import auv_gym`` and
``gymnasium.make("auv_gym:AUVStabilize-v0")`` work, as does
``gymnasium.make_vec("AUVStabilize-v0", num_envs=N, vectorization_mode="vector_entry_point")``
(the native :class:`~auv_gym.envs.vector.AUVStabilizeVectorEnv`).

The classes are imported lazily (``auv_gym.envs.AUVStabilizeEnv`` works), so importing the
package costs only Gymnasium's registry.
"""

from __future__ import annotations

from typing import Any

#: Every env id this package registers, with its registration arguments.
ENV_SPECS: dict[str, dict[str, Any]] = {
    "AUVStabilize-v0": {
        "entry_point": "auv_gym.envs.stabilize:AUVStabilizeEnv",
        "vector_entry_point": "auv_gym.envs.vector:AUVStabilizeVectorEnv",
        "max_episode_steps": 300,
    },
}

ENV_IDS = tuple(ENV_SPECS)

_LAZY = {
    "AUVStabilizeEnv": "auv_gym.envs.stabilize",
    "AUVStabilizeVectorEnv": "auv_gym.envs.vector",
    "StabilizeConfig": "auv_gym.envs.config",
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
