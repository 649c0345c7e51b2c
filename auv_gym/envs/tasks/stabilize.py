"""``AUVStabilize-v0``'s task: bring the tumbling vehicle to rest (SPEC §7).

The error state is the body velocity state itself, ``s = x = (v, ω)``; the observation
(state mode) is ``x``; the reward is ``-(Σ w_i x_i² + λ |a|²)``. The env classes
(:class:`AUVStabilizeEnv`, :class:`AUVStabilizeVectorEnv`) live in
:mod:`auv_gym.envs.stabilize` and :mod:`auv_gym.envs.vector` for compatibility.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, Array
from auv_gym.envs.tasks.base import OBS_LIMIT_FACTOR, Task, vector

#: SPEC §7 half-widths of the uniform initial state (m/s, rad/s).
DEFAULT_INIT_HIGH = (0.5,) * STATE_DIM
#: Reward weights w_i = 1/s_i² with s_i the initial half-width.
DEFAULT_STATE_WEIGHTS = tuple(1.0 / s**2 for s in DEFAULT_INIT_HIGH)


class StabilizeTask(Task):
    """Stabilize x = (v, ω) at 0 from a uniform start (see AUVStabilizeEnv's docstring)."""

    name: ClassVar[str] = "stabilize"
    env_id: ClassVar[str] = "AUVStabilize-v0"
    uses_pose: ClassVar[bool] = False
    state_names: ClassVar[tuple[str, ...]] = tuple(STATE_NAMES)

    def __init__(self, state_weights: Array, init_state_high: Array,
                 x0: Array | None) -> None:
        self.state_weights = tuple(float(v) for v in state_weights)
        self.init_state_high = tuple(float(v) for v in init_state_high)
        self.x0 = None if x0 is None else tuple(float(v) for v in x0)
        self.weights = np.asarray(self.state_weights)
        self._init_high = np.asarray(self.init_state_high)

    @property
    def init_high(self) -> Array:
        return self._init_high

    @classmethod
    def build(cls, *, state_weights: Any = DEFAULT_STATE_WEIGHTS,
              init_state_high: Any = DEFAULT_INIT_HIGH, x0: Any = None) -> StabilizeTask:
        w = vector("state_weights", state_weights, STATE_DIM)
        high = vector("init_state_high", init_state_high, STATE_DIM)
        x = None
        if x0 is not None:
            arr = np.asarray(x0)
            if arr.ndim == 0:
                raise ValueError(f"x0 must be 6 numbers, got {x0!r}")
            x = vector("x0", x0, STATE_DIM, lower=None)
        return cls(w, high, x)

    def box_corners_speed(self) -> tuple[float, float]:
        """Largest |v| and |ω| the initial box allows (its corners)."""
        h = self.init_high
        return float(np.linalg.norm(h[:3])), float(np.linalg.norm(h[3:]))

    def initial(self, rng: np.random.Generator, m: int,
                x0: Array | None) -> tuple[Array, Array | None]:
        if x0 is None and self.x0 is not None:
            x0 = np.asarray(self.x0)
        if x0 is None:
            x0 = rng.uniform(-self.init_high, self.init_high, size=(m, STATE_DIM))
        return np.broadcast_to(x0, (m, STATE_DIM)), None

    def observe(self, x: Array, pose: Array, t: Array) -> Array:
        return x

    def cost(self, x: Array, pose: Array, t: Array) -> Array:
        return (x * x) @ self.weights

    def obs_names(self) -> list[str]:
        return list(STATE_NAMES)

    def obs_bounds(self, max_speed: float, max_rate: float) -> tuple[Array, Array]:
        lim = np.array([max_speed] * 3 + [max_rate] * 3) * OBS_LIMIT_FACTOR
        return -lim, lim

    def state_weights_vector(self) -> Array:
        return self.weights

    def velocity_from_obs(self, obs: Any) -> Array:
        return np.asarray(obs, dtype=np.float64)[..., :STATE_DIM]
