"""What a task is: initial-state law, observation, reward, termination, info, over rows.

A task knows nothing of integration, random streams or spaces' batching: the batched
vehicle core (:mod:`auv_gym.envs.core`) holds the physics of N rows; the single env (N = 1)
and the native vector env (N rows) ask the task, with the core's arrays, for what the
Gymnasium API returns. Every method is vectorized over rows (arrays (N, ...)).

A task's *error state* ``s`` is what its classical baselines feed back on (the
linearization of :meth:`Task.linearization`); its observation in ``obs_mode="state"``
starts with ``s`` (:meth:`Task.lqr_state` reads it back), and in ``obs_mode="sensors"``
the same layout is computed from the sensor readings, followed by freshness flags.
"""

from __future__ import annotations

import inspect
import math
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.envs.kinematics import quat_multiply, rotate

OBS_LIMIT_FACTOR = 2.0


# ----- quaternion helpers (scalar first, body -> NED) ------------------------------------
def quat_conj(q: npt.ArrayLike) -> Array:
    """q* (the inverse of a unit quaternion), batch-first (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: npt.ArrayLike) -> Array:
    """Rotation vector θ (..., 3) of unit quaternions q (..., 4), |θ| <= π (shortest way)."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)  # q and -q are the same rotation
    w = np.clip(q[..., 0], -1.0, 1.0)
    u = q[..., 1:]
    s = np.linalg.norm(u, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    # θ = angle · u/|u|; angle/s → 2 as s → 0
    k = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return k[..., None] * u


def rotate_inv(q: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """R(q)ᵀ v: NED vectors v (..., 3) into the body frame."""
    return rotate(quat_conj(q), v)


def yaw_quaternion(yaw: npt.ArrayLike) -> Array:
    """Unit quaternions (..., 4) of a rotation by ``yaw`` (rad) about NED down."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw),
                     np.sin(yaw / 2)], axis=-1)


def attitude_error(q: npt.ArrayLike, q_ref: npt.ArrayLike) -> Array:
    """Rotation vector of q_ref* ⊗ q (body-frame attitude error, rad), (..., 3)."""
    return quat_log(quat_multiply(quat_conj(q_ref), q))


# ----- parameter validation ------------------------------------------------------------
def positive(name: str, value: Any, *, strict: bool = True) -> float:
    """A finite real number > 0 (>= 0 if not strict); ValueError names it."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (v <= 0 if strict else v < 0):
        rel = ">" if strict else ">="
        raise ValueError(f"{name} must be finite and {rel} 0, got {value!r}")
    return v


def vector(name: str, value: Any, n: int, *, lower: float | None = 0.0,
           strict: bool = False) -> Array:
    """n finite real numbers (a scalar broadcast), each >= lower; ValueError names it."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be real numbers, got {value!r}")
    arr = arr.astype(np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be {n} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if lower is not None and np.any(arr <= lower if strict else arr < lower):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {lower}, got {arr.tolist()}")
    return arr


class Task:
    """Base class of the tasks; subclasses set the class attributes and the methods.

    The task's keyword arguments are those of :meth:`build` (validated there).
    """

    #: registry name, e.g. "stabilize"
    name: ClassVar[str] = "task"
    #: the Gymnasium id
    env_id: ClassVar[str] = ""
    #: whether the observation needs the pose (then sensors add position/attitude fixes)
    uses_pose: ClassVar[bool] = False
    #: names of the error state s (the LQR state)
    state_names: ClassVar[tuple[str, ...]] = ()
    #: whether observe() needs the time (a time-varying reference); else it gets None
    uses_time: ClassVar[bool] = False

    #: the task's checked make keywords (the pose tasks keep them here)
    p: dict[str, Any]

    @property
    def init_high(self) -> Array:
        """Half-widths (6,) of the uniform start box of the body velocities (the
        ``init_state_high`` keyword; AUVTrack adds the reference velocity to its draws)."""
        return self.p["init_state_high"]

    @classmethod
    def parameters(cls) -> list[str]:
        """Names of the task's make keywords."""
        return [p for p in inspect.signature(cls.build).parameters if p != "cls"]

    @classmethod
    def build(cls, **kwargs: Any) -> Task:  # pragma: no cover - abstract
        raise NotImplementedError

    # ----- episode ------------------------------------------------------------------------
    def initial(self, rng: np.random.Generator, m: int,
                x0: Array | None) -> tuple[Array, Array | None]:
        """(x (m, 6), pose (m, 7) or None for origin/identity) of m new episodes."""
        raise NotImplementedError

    def observe(self, x: Array, pose: Array, t: Array) -> Array:
        """Observation (N, d) float64 from (possibly estimated) states, poses and times
        (t is None unless the task sets ``uses_time``)."""
        raise NotImplementedError

    def cost(self, x: Array, pose: Array, t: Array) -> Array:
        """Weighted squared error (N,) of the true states (the reward's state term)."""
        raise NotImplementedError

    @property
    def failure_penalty(self) -> float:
        """Charged once, on the step an episode terminates (lost control or the task's
        failure): the pose tasks' ``failure_penalty`` keyword; 0 for a task without it
        (AUVStabilize: SPEC §7's reward)."""
        return float(self.p.get("failure_penalty", 0.0))

    def failed(self, x: Array, pose: Array, t: Array) -> npt.NDArray[np.bool_]:
        """Task-specific failure (N,) besides lost control (default: none)."""
        return np.zeros(x.shape[0], dtype=bool)

    def info(self, x: Array, pose: Array, t: Array) -> dict[str, Array]:
        """Extra info entries (N, ...) of the task (default: none)."""
        return {}

    # ----- spaces ---------------------------------------------------------------------------
    def obs_names(self) -> list[str]:
        raise NotImplementedError

    def obs_bounds(self, max_speed: float, max_rate: float) -> tuple[Array, Array]:
        """(low, high) float64 (d,) of the state-mode observation."""
        raise NotImplementedError

    # ----- classical control ------------------------------------------------------------
    def linearization(self) -> tuple[Array, Array]:
        """(A (n, n), E (n, 6)): ṡ ≈ A s + E u with u the body accelerations
        ``(X/m, Y/m, Z/m, K/Ix, M/Iy, N/Iz)`` at the task's set point."""
        n = len(self.state_names)
        return np.zeros((n, n)), np.eye(n, STATE_DIM)

    def state_weights_vector(self) -> Array:
        """Q's diagonal (n,): the weights of the reward's state term on s."""
        raise NotImplementedError

    def lqr_state(self, obs: npt.ArrayLike) -> Array:
        """The error state s (..., n) of an observation (state or sensor mode)."""
        o = np.asarray(obs, dtype=np.float64)
        return o[..., :len(self.state_names)]

    def velocity_from_obs(self, obs: npt.ArrayLike) -> Array:
        """The body velocities x = (v, ω) (..., 6) an observation implies."""
        raise NotImplementedError

    def physical_from_obs(self, obs: npt.ArrayLike, t: npt.ArrayLike | None = None
                          ) -> tuple[Array, Array]:
        """(x (N, 6), pose (N, 7)) that a state-mode observation (N, d) implies at times t.

        The inverse of :meth:`observe` (``observe(*physical_from_obs(o, t), t)`` gives o
        back), used by model-predictive control to start its prediction. Tasks without a
        pose return the identity pose.
        """
        o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        pose = np.zeros((o.shape[0], 7))
        pose[:, 3] = 1.0
        return self.velocity_from_obs(o), pose
