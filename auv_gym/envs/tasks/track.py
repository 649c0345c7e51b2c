"""``AUVTrack-v0``'s task: follow a reference trajectory in NED with its heading.

Reference paths (``path``), starting at the NED origin heading north, at depth 0:

- ``"lemniscate"`` (Gerono, horizontal): ``p*(t) = (A sin Ωt, ½A sin 2Ωt, 0)`` with
  ``A = path_size`` and ``Ω = path_speed / (√2 A)``, so the speed is ``path_speed`` at the
  crossing and lower elsewhere (never above it);
- ``"helix"``: ``p*(t) = (R sin Ωt, R (1 - cos Ωt), -c t)`` (turning to starboard while
  climbing at ``c = helix_climb`` m/s), ``R = path_size``, speed ``path_speed``.

The reference attitude ``q*`` is level with the heading of the path's tangent,
``ψ* = atan2(ṗ*_E, ṗ*_N)``; the reference angular velocity is ``(0, 0, ψ̇*)``.

Error state (body frame, 12): ``e = R(q)ᵀ (p - p*)``, ``θ = log(q*⁻¹ ⊗ q)``,
``e_v = v - R(q)ᵀ ṗ*``, ``e_ω = ω - R(q)ᵀ ω*``. The observation (state mode, 21) is
``s`` followed by the reference in the body frame: ``R(q)ᵀ ṗ*``, ``R(q)ᵀ ω*`` and the
reference acceleration ``R(q)ᵀ p̈*``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.envs.kinematics import quat_exp, quat_multiply, rotate
from auv_gym.envs.tasks.base import (
    OBS_LIMIT_FACTOR,
    Task,
    attitude_error,
    positive,
    rotate_inv,
    yaw_quaternion,
)
from auv_gym.envs.tasks.station_keep import POSE_STATE_NAMES, pose_linearization, pose_params

PATHS = ("lemniscate", "helix")
REF_NAMES = ("ref_vx", "ref_vy", "ref_vz", "ref_p", "ref_q", "ref_r",
             "ref_ax", "ref_ay", "ref_az")


class TrackTask(Task):
    """Follow p*(t), ψ*(t) (see AUVTrackEnv's docstring)."""

    name: ClassVar[str] = "track"
    env_id: ClassVar[str] = "AUVTrack-v0"
    uses_pose: ClassVar[bool] = True
    state_names: ClassVar[tuple[str, ...]] = POSE_STATE_NAMES
    uses_time: ClassVar[bool] = True

    def __init__(self, **p: Any) -> None:
        self.p = p
        self.weights = np.repeat([p["position_weight"], p["attitude_weight"],
                                  p["velocity_weight"], p["rate_weight"]], 3)

    @classmethod
    def build(cls, *, path: Any = "lemniscate", path_speed: Any = 0.5, path_size: Any = 10.0,
              helix_climb: Any = 0.05, position_weight: Any = 1.0, attitude_weight: Any = 4.0,
              velocity_weight: Any = 1.0, rate_weight: Any = 1.0,
              init_position_high: Any = 0.5, init_attitude_high: Any = 0.2,
              init_state_high: Any = 0.1, max_position_error: Any = 5.0,
              failure_penalty: Any = None) -> TrackTask:
        if path not in PATHS:
            raise ValueError(f"path must be one of {list(PATHS)}, got {path!r}")
        speed = positive("path_speed", path_speed)
        climb = positive("helix_climb", helix_climb, strict=False)
        if path == "helix" and climb >= speed:
            raise ValueError(f"helix_climb ({climb}) must be < path_speed ({speed})")
        return cls(
            path=path, path_speed=speed, path_size=positive("path_size", path_size),
            helix_climb=climb,
            **pose_params(position_weight, attitude_weight, velocity_weight, rate_weight,
                          init_position_high, init_attitude_high, init_state_high,
                          max_position_error, failure_penalty),
        )

    def box_corners_speed(self) -> tuple[float, float]:
        h = self.init_high
        return (float(np.linalg.norm(h[:3])) + self.p["path_speed"],
                float(np.linalg.norm(h[3:])) + self.p["path_speed"] / self.p["path_size"])

    def check_box(self) -> None:
        r = float(np.linalg.norm(self.p["init_position_high"]))
        if r >= self.p["max_position_error"]:
            raise ValueError(f"init_position_high reaches {r:.3g} m from the path, beyond "
                             f"max_position_error = {self.p['max_position_error']} m")
        if np.any(self.p["init_attitude_high"] > np.pi):
            raise ValueError("init_attitude_high must be <= π rad")

    # ----- the reference ------------------------------------------------------------------
    def reference(self, t: Array) -> tuple[Array, Array, Array, Array, Array]:
        """(p* (N, 3), ṗ* (N, 3), p̈* (N, 3), q* (N, 4), ω* NED (N, 3)) at times t (N,)."""
        t = np.asarray(t, dtype=np.float64)
        a, v = self.p["path_size"], self.p["path_speed"]
        z = np.zeros_like(t)
        if self.p["path"] == "lemniscate":
            w = v / (np.sqrt(2.0) * a)
            s1, c1, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
            pos = np.stack([a * s1, 0.5 * a * s2, z], axis=1)
            vel = np.stack([a * w * c1, a * w * c2, z], axis=1)
            acc = np.stack([-a * w * w * s1, -2 * a * w * w * s2, z], axis=1)
        else:
            c = self.p["helix_climb"]
            w = np.sqrt(v * v - c * c) / a
            s1, c1 = np.sin(w * t), np.cos(w * t)
            pos = np.stack([a * s1, a * (1 - c1), -c * t], axis=1)
            vel = np.stack([a * w * c1, a * w * s1, np.full_like(t, -c)], axis=1)
            acc = np.stack([-a * w * w * s1, a * w * w * c1, z], axis=1)
        yaw = np.arctan2(vel[:, 1], vel[:, 0])
        sp2 = vel[:, 0] ** 2 + vel[:, 1] ** 2
        yaw_rate = (vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]) / sp2
        omega = np.stack([z, z, yaw_rate], axis=1)
        return pos, vel, acc, yaw_quaternion(yaw), omega

    def initial(self, rng: np.random.Generator, m: int,
                x0: Array | None) -> tuple[Array, Array | None]:
        pos, vel, _, q_ref, om = self.reference(np.zeros(m))
        ph, ah = self.p["init_position_high"], self.p["init_attitude_high"]
        p0 = pos + rng.uniform(-ph, ph, size=(m, 3))
        q0 = quat_multiply(q_ref, quat_exp(rng.uniform(-ah, ah, size=(m, 3))))
        if x0 is None:
            x = rng.uniform(-self.init_high, self.init_high, size=(m, STATE_DIM))
            x[:, :3] += rotate_inv(q0, vel)
            x[:, 3:] += rotate_inv(q0, om)
        else:
            x = np.broadcast_to(x0, (m, STATE_DIM)).copy()
        return x, np.concatenate([p0, q0], axis=1)

    def observe(self, x: Array, pose: Array, t: Array) -> Array:
        pos, vel, acc, q_ref, om = self.reference(t)
        q = pose[:, 3:]
        v_b, w_b, a_b = rotate_inv(q, vel), rotate_inv(q, om), rotate_inv(q, acc)
        return np.concatenate([
            rotate_inv(q, pose[:, :3] - pos), attitude_error(q, q_ref),
            x[:, :3] - v_b, x[:, 3:] - w_b, v_b, w_b, a_b], axis=1)

    def cost(self, x: Array, pose: Array, t: Array) -> Array:
        s = self.observe(x, pose, t)[:, :12]
        return (s * s) @ self.weights

    def failed(self, x: Array, pose: Array, t: Array) -> Any:
        d = pose[:, :3] - self.reference(t)[0]
        return np.einsum("ij,ij->i", d, d) > self.p["max_position_error"] ** 2

    def info(self, x: Array, pose: Array, t: Array) -> dict[str, Array]:
        pos, _, _, q_ref, _ = self.reference(t)
        return {"reference_position": pos, "reference_quaternion": q_ref}

    def obs_names(self) -> list[str]:
        return list(POSE_STATE_NAMES) + list(REF_NAMES)

    def obs_bounds(self, max_speed: float, max_rate: float) -> tuple[Array, Array]:
        e = self.p["max_position_error"] * OBS_LIMIT_FACTOR
        vs, ws = max_speed * OBS_LIMIT_FACTOR, max_rate * OBS_LIMIT_FACTOR
        v, a = self.p["path_speed"], self.p["path_size"]
        ref_w = 4.0 * v / a + 1.0  # above the path's largest yaw rate
        ref_a = 8.0 * v * v / a + 1.0  # above its largest acceleration
        hi = np.r_[[e] * 3, [np.pi] * 3, [vs + v] * 3, [ws + ref_w] * 3, [v * 2] * 3,
                   [ref_w] * 3, [ref_a] * 3]
        return -hi, hi

    def linearization(self) -> tuple[Array, Array]:
        return pose_linearization()

    def state_weights_vector(self) -> Array:
        return self.weights

    def velocity_from_obs(self, obs: Any) -> Array:
        o = np.asarray(obs, dtype=np.float64)
        return np.concatenate([o[..., 6:9] + o[..., 12:15], o[..., 9:12] + o[..., 15:18]],
                              axis=-1)

    def physical_from_obs(self, obs: Any, t: Any = None) -> tuple[Array, Array]:
        """q = q*(t) ⊗ exp(θ), p = p*(t) + R(q) e, x = velocity_from_obs (needs t)."""
        if t is None:
            raise ValueError("AUVTrack's pose cannot be read from the observation without "
                             "the time (info['time'])")
        o = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        tt = np.broadcast_to(np.asarray(t, dtype=np.float64), (o.shape[0],))
        pos, _, _, q_ref, _ = self.reference(tt)
        q = quat_multiply(q_ref, quat_exp(o[:, 3:6]))
        p = pos + rotate(q, o[:, 0:3])
        return self.velocity_from_obs(o), np.concatenate([p, q], axis=1)

    def reference_acceleration(self, obs: Any) -> Array:
        """Feedforward body acceleration (..., 6) of the reference: (p̈* in body, 0)."""
        o = np.asarray(obs, dtype=np.float64)
        return np.concatenate([o[..., 18:21], np.zeros((*o.shape[:-1], 3))], axis=-1)


# ----- the envs ----------------------------------------------------------------------------
from auv_gym.envs.single import AUVEnv  # noqa: E402
from auv_gym.envs.vector import AUVVectorEnv  # noqa: E402


class AUVTrackEnv(AUVEnv):
    r"""Follow a reference trajectory in NED, with its heading.

    ## Description

    The vehicle of ``AUVStabilize-v0`` with its pose in the task must follow a reference
    path ``p*(t)``: a horizontal lemniscate of Gerono (default; half-width
    ``path_size`` = 10 m, peak speed ``path_speed`` = 0.5 m/s) or a climbing helix
    (radius ``path_size``, speed ``path_speed``, climb ``helix_climb``), with the level
    attitude ``q*`` heading along the path's tangent. The formulas are in
    :mod:`auv_gym.envs.tasks.track`. The reference is part of the observation.

    ## Action Space

    As ``AUVStationKeep-v0``: ``wrench`` (6), ``thrusters`` (8) or ``torpedo`` (4),
    normalized to [-1, 1].

    ## Observation Space

    ``obs_mode="state"``: ``Box((21,), float32)``, body frame.

    | Num    | Observation                                       | Unit  |
    |--------|---------------------------------------------------|-------|
    | 0–2    | position error ``R(q)ᵀ (p - p*)``                 | m     |
    | 3–5    | attitude error ``log(q*⁻¹ ⊗ q)``                  | rad   |
    | 6–8    | velocity error ``v - R(q)ᵀ ṗ*``                   | m/s   |
    | 9–11   | rate error ``ω - R(q)ᵀ ω*``, ``ω* = (0, 0, ψ̇*)`` | rad/s |
    | 12–14  | reference velocity ``R(q)ᵀ ṗ*``                   | m/s   |
    | 15–17  | reference rate ``R(q)ᵀ ω*``                       | rad/s |
    | 18–20  | reference acceleration ``R(q)ᵀ p̈*``               | m/s²  |

    Bounds: position ±2 ``max_position_error``, attitude ±π, the rest above what the path
    and the lost-control limits allow. ``obs_mode="sensors"``: ``Box((30,), float32)``,
    the 21 entries from the sensor readings (as ``AUVStationKeep-v0``) and 9 flags.

    ## Rewards

    *r = -( w_p |e|² + w_θ |θ|² + w_v |e_v|² + w_ω |e_ω|² + λ |a|² )*, defaults
    ``w_p = 1``, ``w_θ = 4``, ``w_v = w_ω = 1``, ``λ = 0.01``.

    The step on which an episode terminates (below) also pays ``failure_penalty`` once:
    by default the position cost at the failure distance held for the registered horizon,
    ``300 · w_p · max_position_error²`` (7500 = 300 · 1 · 5²). A terminated episode stops paying
    its per-step cost; without the penalty failing early could cost less than staying
    inside the limit, and the return would rank a controller that fails above one that
    holds on.

    ## Starting State

    On the path's start ``p*(0)`` within ±``init_position_high`` (0.5 m) per axis,
    attitude ``q*(0)`` perturbed by up to ±``init_attitude_high`` (0.2 rad), velocity the
    reference's plus uniform ±``init_state_high`` (0.1).

    ## Episode End

    1. Termination: lost control or ``|p - p*(t)| > max_position_error`` (5 m).
    2. Truncation: 300 steps (30 s) by ``TimeLimit``.

    ## Info

    As ``AUVStationKeep-v0``, plus ``reference_position`` (3,) and
    ``reference_quaternion`` (4,).

    ## Arguments

    Common keywords as ``AUVStationKeep-v0`` (default ``disturbance`` None). Task: path
    ("lemniscate", "helix"), path_speed, path_size, helix_climb, position_weight,
    attitude_weight, velocity_weight, rate_weight, init_position_high,
    init_attitude_high, init_state_high, max_position_error, failure_penalty. Make it with
    ``gymnasium.make("auv_gym:AUVTrack-v0")``.

    ## Version History

    * v0: Initial version; since 2026-12-15 (before any release) a terminating step pays
      ``failure_penalty``.
    """

    env_id: ClassVar[str] = "AUVTrack-v0"


class AUVTrackVectorEnv(AUVVectorEnv):
    """N rows of ``AUVTrack-v0`` (see :class:`~auv_gym.envs.vector.AUVVectorEnv`)."""

    env_id: ClassVar[str] = "AUVTrack-v0"
