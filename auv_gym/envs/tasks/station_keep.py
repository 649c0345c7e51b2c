"""``AUVStationKeep-v0``'s task: hold a NED position and attitude against a current.

Error state (body frame, 12): position error ``e = R(q)ᵀ (p - p*)`` (m), attitude error
``θ = log(q*⁻¹ ⊗ q)`` as a rotation vector (rad), ``v`` (m/s), ``ω`` (rad/s); the
observation (state mode) is exactly ``s``. Kinematics: ``ṗ = R(q) v``, ``q̇ = ½ q ⊗ ω``
(:mod:`auv_gym.envs.kinematics`), so at the set point ``ė ≈ v``, ``θ̇ ≈ ω``. The default
disturbance is an Ornstein–Uhlenbeck current force (σ = 2 N, 0.1 N·m, T = 5 s) on top of
the paper's white noise.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.envs.kinematics import IDENTITY_QUATERNION, quat_exp, quat_multiply, rotate
from auv_gym.envs.tasks.base import (
    OBS_LIMIT_FACTOR,
    Task,
    attitude_error,
    positive,
    rotate_inv,
    vector,
)

#: The current of AUVStationKeep-v0 when ``disturbance`` is not given.
DEFAULT_CURRENT = {"std": (2.0, 2.0, 2.0, 0.1, 0.1, 0.1), "correlation_time": 5.0}

POSE_STATE_NAMES = ("e_x", "e_y", "e_z", "theta_x", "theta_y", "theta_z",
                    "vx", "vy", "vz", "p", "q", "r")


def pose_linearization() -> tuple[Array, Array]:
    """(A, E) of s = (e, θ, v, ω) at the set point: ė = v, θ̇ = ω, (v̇, ω̇) = u."""
    A = np.zeros((12, 12))
    A[0:3, 6:9] = np.eye(3)
    A[3:6, 9:12] = np.eye(3)
    E = np.zeros((12, STATE_DIM))
    E[6:12] = np.eye(STATE_DIM)
    return A, E


def pose_params(position_weight: Any, attitude_weight: Any, velocity_weight: Any,
                rate_weight: Any, init_position_high: Any, init_attitude_high: Any,
                init_state_high: Any, max_position_error: Any,
                failure_penalty: Any = None) -> dict[str, Any]:
    """The checked parameters every pose task has (station keeping, tracking): error
    weights, start box, failure distance and the failure penalty (default
    :func:`default_failure_penalty`); errors name the keyword."""
    pos_w = positive("position_weight", position_weight, strict=False)
    max_err = positive("max_position_error", max_position_error)
    penalty = (default_failure_penalty(pos_w, max_err) if failure_penalty is None
               else positive("failure_penalty", failure_penalty, strict=False))
    return {
        "position_weight": pos_w,
        "attitude_weight": positive("attitude_weight", attitude_weight, strict=False),
        "velocity_weight": positive("velocity_weight", velocity_weight, strict=False),
        "rate_weight": positive("rate_weight", rate_weight, strict=False),
        "init_position_high": vector("init_position_high", init_position_high, 3),
        "init_attitude_high": vector("init_attitude_high", init_attitude_high, 3),
        "init_state_high": vector("init_state_high", init_state_high, STATE_DIM),
        "max_position_error": max_err,
        "failure_penalty": penalty,
    }


#: Steps of the registered horizon (``max_episode_steps=300``) the default failure penalty
#: charges for.
FAILURE_HORIZON = 300


def default_failure_penalty(position_weight: float, max_position_error: float) -> float:
    """The cost a failed episode pays once, on its last step: the position cost at the
    failure distance held for the whole registered horizon,
    ``FAILURE_HORIZON · position_weight · max_position_error²``. A failed episode stops
    paying its per-step cost; without this charge failing early could cost less than
    staying inside the limit to the horizon, and the return would reward failure."""
    return FAILURE_HORIZON * position_weight * max_position_error**2


class StationKeepTask(Task):
    """Hold p* and q* (see AUVStationKeepEnv's docstring)."""

    name: ClassVar[str] = "station_keep"
    env_id: ClassVar[str] = "AUVStationKeep-v0"
    uses_pose: ClassVar[bool] = True
    state_names: ClassVar[tuple[str, ...]] = POSE_STATE_NAMES
    config_defaults: ClassVar[dict[str, Any]] = {"disturbance": DEFAULT_CURRENT}

    def __init__(self, **p: Any) -> None:
        self.p = p
        self.target = p["target_position"]
        self.q_target = IDENTITY_QUATERNION
        self.weights = np.repeat([p["position_weight"], p["attitude_weight"],
                                  p["velocity_weight"], p["rate_weight"]], 3)

    @classmethod
    def build(cls, *, target_position: Any = (0.0, 0.0, 0.0), position_weight: Any = 1.0,
              attitude_weight: Any = 4.0, velocity_weight: Any = 1.0, rate_weight: Any = 1.0,
              init_position_high: Any = 1.0, init_attitude_high: Any = 0.3,
              init_state_high: Any = 0.1, max_position_error: Any = 10.0,
              failure_penalty: Any = None) -> StationKeepTask:
        return cls(
            target_position=vector("target_position", target_position, 3, lower=None),
            **pose_params(position_weight, attitude_weight, velocity_weight, rate_weight,
                          init_position_high, init_attitude_high, init_state_high,
                          max_position_error, failure_penalty),
        )

    def box_corners_speed(self) -> tuple[float, float]:
        h = self.init_high
        return float(np.linalg.norm(h[:3])), float(np.linalg.norm(h[3:]))

    def check_box(self) -> None:
        """The start box must lie inside the failure limit on the position error."""
        r = float(np.linalg.norm(self.p["init_position_high"]))
        if r >= self.p["max_position_error"]:
            raise ValueError(f"init_position_high reaches {r:.3g} m from the target, beyond "
                             f"max_position_error = {self.p['max_position_error']} m")
        if np.any(self.p["init_attitude_high"] > np.pi):
            raise ValueError("init_attitude_high must be <= π rad")

    def initial(self, rng: np.random.Generator, m: int,
                x0: Array | None) -> tuple[Array, Array | None]:
        if x0 is None:
            x = rng.uniform(-self.init_high, self.init_high, size=(m, STATE_DIM))
        else:
            x = np.broadcast_to(x0, (m, STATE_DIM)).copy()
        ph, ah = self.p["init_position_high"], self.p["init_attitude_high"]
        pos = self.target + rng.uniform(-ph, ph, size=(m, 3))
        q = quat_multiply(self.q_target, quat_exp(rng.uniform(-ah, ah, size=(m, 3))))
        return x, np.concatenate([pos, q], axis=1)

    def error_state(self, x: Array, pose: Array) -> Array:
        q = pose[:, 3:]
        e = rotate_inv(q, pose[:, :3] - self.target)
        th = attitude_error(q, np.broadcast_to(self.q_target, q.shape))
        return np.concatenate([e, th, x], axis=1)

    def observe(self, x: Array, pose: Array, t: Array) -> Array:
        return self.error_state(x, pose)

    def cost(self, x: Array, pose: Array, t: Array) -> Array:
        s = self.error_state(x, pose)
        return (s * s) @ self.weights

    def failed(self, x: Array, pose: Array, t: Array) -> Any:
        d = pose[:, :3] - self.target
        return np.einsum("ij,ij->i", d, d) > self.p["max_position_error"] ** 2

    def obs_names(self) -> list[str]:
        return list(POSE_STATE_NAMES)

    def obs_bounds(self, max_speed: float, max_rate: float) -> tuple[Array, Array]:
        e = self.p["max_position_error"] * OBS_LIMIT_FACTOR
        hi = np.r_[[e] * 3, [np.pi] * 3, [max_speed * OBS_LIMIT_FACTOR] * 3,
                   [max_rate * OBS_LIMIT_FACTOR] * 3]
        return -hi, hi

    def linearization(self) -> tuple[Array, Array]:
        return pose_linearization()

    def state_weights_vector(self) -> Array:
        return self.weights

    def velocity_from_obs(self, obs: Any) -> Array:
        return np.asarray(obs, dtype=np.float64)[..., 6:12]

    def physical_from_obs(self, obs: Any, t: Any = None) -> tuple[Array, Array]:
        """q = q* ⊗ exp(θ), p = p* + R(q) e (the inverse of :meth:`error_state`)."""
        o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        q = quat_multiply(self.q_target, quat_exp(o[:, 3:6]))
        p = self.target + rotate(q, o[:, 0:3])
        return o[:, 6:12].copy(), np.concatenate([p, q], axis=1)


# ----- the envs (imported late: the env modules import the configuration, which imports
# the tasks' base) ---------------------------------------------------------------------------
from auv_gym.envs.single import AUVEnv  # noqa: E402
from auv_gym.envs.vector import AUVVectorEnv  # noqa: E402


class AUVStationKeepEnv(AUVEnv):
    r"""Hold a NED position and attitude against a time-correlated current.

    ## Description

    The vehicle of ``AUVStabilize-v0`` (paper eq. 1–3, SPEC §1, the same make keywords for
    physics, noise and actuation), now with its pose in the task: the NED position ``p``
    and the attitude quaternion ``q`` (body→NED, scalar first) are integrated from the
    body velocities (``ṗ = R(q) v``, ``q̇ = ½ q ⊗ ω``; :mod:`auv_gym.envs.kinematics`). The
    agent must hold ``p* = target_position`` with the identity attitude while an
    Ornstein–Uhlenbeck current force and moment (default σ = 2 N / 0.1 N·m per axis,
    correlation time 5 s; ``disturbance``) and the paper's white noise push it away. The
    vehicle has no restoring or damping terms, so an uncontrolled vehicle drifts off.

    ## Action Space

    ``Box(-1, 1, (m,), float32)`` of the ``actuation`` (:mod:`auv_gym.envs.actuation`):
    ``wrench`` (m = 6: X, Y, Z, K, M, N scaled by ``tau_max``), ``thrusters`` (m = 8,
    each thruster's command, saturated per thruster), ``torpedo`` (m = 4: surge X and
    fin moments K, M, N; no sway/heave force). Out-of-box actions are clipped; NaN/inf
    raise ``ValueError``, non-real actions (None, bool, complex, strings) ``TypeError``.

    ## Observation Space

    ``obs_mode="state"``: ``Box((12,), float32)``, the error state in the body frame.

    | Num  | Observation                                     | Min   | Max  | Unit  |
    |------|-------------------------------------------------|-------|------|-------|
    | 0–2  | position error ``R(q)ᵀ (p - p*)``               | -20   | 20   | m     |
    | 3–5  | attitude error ``log(q*⁻¹ ⊗ q)`` (rotation vec) | -π    | π    | rad   |
    | 6–8  | body velocity v                                 | -10   | 10   | m/s   |
    | 9–11 | body rate ω                                     | -10   | 10   | rad/s |

    (position bounds: twice ``max_position_error``). ``obs_mode="sensors"``:
    ``Box((21,), float32)``: the same 12 entries computed from the held sensor readings
    (DVL v at 5 Hz, σ 0.01 m/s; gyro ω at 50 Hz, σ 1e-3 rad/s; position fix of north and
    east at 1 Hz, σ 0.1 m; depth at 10 Hz, σ 0.02 m; AHRS attitude at 20 Hz, σ 0.01 rad;
    :class:`~auv_gym.envs.sensing.PoseSensorSuite`), then 6 freshness flags of DVL/gyro
    components and 3 of the position fix, depth sensor and AHRS.

    ## Rewards

    *r = -( w_p |e|² + w_θ |θ|² + w_v |v|² + w_ω |ω|² + λ |a|² )* with defaults
    ``w_p = 1`` (1/m²), ``w_θ = 4`` (1/rad²), ``w_v = w_ω = 1``, ``λ = 0.01``.

    The step on which an episode terminates (below) also pays ``failure_penalty`` once:
    by default the position cost at the failure distance held for the registered horizon,
    ``300 · w_p · max_position_error²`` (30000 = 300 · 1 · 10²). A terminated episode stops paying
    its per-step cost; without the penalty failing early could cost less than staying
    inside the limit, and the return would rank a controller that fails above one that
    holds on.

    ## Starting State

    Position uniform within ±``init_position_high`` (1 m) of ``p*`` per axis, attitude
    ``q* ⊗ exp(½ θ₀)`` with θ₀ uniform in ±``init_attitude_high`` (0.3 rad), velocities
    uniform in ±``init_state_high`` (0.1), the current from its stationary law.

    ## Episode End

    1. Termination: lost control (``|v| > max_speed`` or ``|ω| > max_angular_rate``) or
       ``|p - p*| > max_position_error`` (10 m).
    2. Truncation: 300 steps (30 s) by the ``TimeLimit`` of ``gymnasium.make``.

    ## Info

    As ``AUVStabilize-v0`` (``state``, ``time``, ``tau``, ``position_ned``,
    ``quaternion``, ``lost_control``, ``disturbance``, ``sensors`` with, in sensor mode,
    also ``position``, ``quaternion``, ``pose_fresh``).

    ## Arguments

    Common (see ``AUVStabilize-v0``): vehicle, noise, gamma, noise_rel, scheme,
    control_dt, substeps, tau_max, actuation, thruster_max, action_weight, max_speed,
    max_angular_rate, obs_mode, sensors, pose_sensors, disturbance (default: the current
    above; None turns it off), render_mode ("rerun", "rgb_array", "human"), rerun_dir,
    rerun_flush_every. Task: target_position (0, 0, 0), position_weight, attitude_weight,
    velocity_weight, rate_weight, init_position_high, init_attitude_high,
    init_state_high, max_position_error, failure_penalty. Unknown keywords raise
    ``TypeError``, bad values ``ValueError``. Make it with
    ``gymnasium.make("auv_gym:AUVStationKeep-v0")``.

    ## Version History

    * v0: Initial version; since 2026-12-15 (before any release) a terminating step pays
      ``failure_penalty``.
    """

    env_id: ClassVar[str] = "AUVStationKeep-v0"


class AUVStationKeepVectorEnv(AUVVectorEnv):
    """N rows of ``AUVStationKeep-v0`` (see :class:`~auv_gym.envs.vector.AUVVectorEnv`)."""

    env_id: ClassVar[str] = "AUVStationKeep-v0"
