"""auv_gym: stochastic six-degree-of-freedom underwater-vehicle dynamics.

The paper's Itô SDE (eq. 3), its Gaussian-closure moment predictor (eq. 5–8), a
Gymnasium environment, an estimation benchmark, RL baselines and Rerun logging.
See SPEC.md for the equations (with the paper's errata corrected).
"""

from __future__ import annotations

__version__ = "0.1.0"


def _register() -> None:
    # Gymnasium ids of SPEC §7; idempotent (see auv_gym.envs.register_envs).
    from auv_gym.envs import register_envs

    register_envs()


_register()
