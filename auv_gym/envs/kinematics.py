"""Pose kinematics of the vehicle, for visualization (Fossen 2011, ch. 2).

The 6-D dynamics of the paper (eq. 1–3) live in the body frame and do not depend on where
the vehicle is or how it is oriented; the pose is integrated *from* the body velocities and
never feeds back. With ``p_n`` the NED position (m) and ``q = (w, x, y, z)`` the unit
attitude quaternion (scalar first) that rotates body-frame vectors into NED:

    ṗ_n = R(q) v_b,        q̇ = ½ q ⊗ (0, ω_b)

One substep of length ``h`` holds ω at the substep's midpoint value ``ω̄ = (ω_k + ω_{k+1})/2``
and applies the exact quaternion exponential, ``q_{k+1} = q_k ⊗ exp(½ ω̄ h)``, then
renormalises; the position uses the trapezoidal rule
``p_{k+1} = p_k + ½ h (R(q_k) v_k + R(q_{k+1}) v_{k+1})``. Both are exact for a constant
rotation about a fixed axis and for a constant velocity without rotation, and second order
otherwise.

These numpy functions are the readable reference; the env's numba kernel
(:mod:`auv_gym.envs.kernel`) inlines the same formulas and is tested against them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import Array

#: The identity attitude (body axes aligned with north, east, down).
IDENTITY_QUATERNION = np.array([1.0, 0.0, 0.0, 0.0])


def quat_multiply(q: npt.ArrayLike, r: npt.ArrayLike) -> Array:
    """Hamilton product q ⊗ r of scalar-first quaternions, batch-first (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    w1, x1, y1, z1 = np.moveaxis(q, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(r, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


def quat_exp(rotvec: npt.ArrayLike) -> Array:
    """exp(½ θ) for a rotation vector θ (rad), i.e. the unit quaternion of rotation θ."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(θ/2)/θ → 1/2 as θ → 0
    safe = np.where(angle > 0, angle, 1.0)
    k = np.where(angle > 0, np.sin(half) / safe, 0.5)
    return np.concatenate([np.cos(half), k * rotvec], axis=-1)


def rotate(q: npt.ArrayLike, v: npt.ArrayLike) -> Array:
    """R(q) v: rotate body-frame vectors v (..., 3) into NED by unit quaternions q (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotation_matrix(q: npt.ArrayLike) -> Array:
    """R(q), shape (..., 3, 3), the body-to-NED rotation matrix of unit quaternions q."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def pose_substep(
    position: npt.ArrayLike,
    quaternion: npt.ArrayLike,
    x_old: npt.ArrayLike,
    x_new: npt.ArrayLike,
    h: float,
) -> tuple[Array, Array]:
    """Advance the pose over one substep from the body velocities at its two ends.

    Args:
        position: NED position p_n (m), shape (..., 3).
        quaternion: attitude q, scalar first, shape (..., 4).
        x_old: state (v, ω) at the start of the substep, shape (..., 6).
        x_new: state at its end, shape (..., 6).
        h: substep length (s).

    Returns:
        (position, quaternion) at the end of the substep; the quaternion renormalised.
    """
    x_old = np.asarray(x_old, dtype=np.float64)
    x_new = np.asarray(x_new, dtype=np.float64)
    q_old = np.asarray(quaternion, dtype=np.float64)
    w_mid = 0.5 * (x_old[..., 3:] + x_new[..., 3:])
    q_new = quat_multiply(q_old, quat_exp(w_mid * h))
    q_new = q_new / np.linalg.norm(q_new, axis=-1, keepdims=True)
    p_new = np.asarray(position, dtype=np.float64) + 0.5 * h * (
        rotate(q_old, x_old[..., :3]) + rotate(q_new, x_new[..., :3])
    )
    return p_new, q_new


def yaw_pitch_roll(q: npt.ArrayLike) -> Array:
    """ZYX Euler angles (ψ, θ, φ) in rad of unit quaternions q, shape (..., 3)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    return np.stack([yaw, pitch, roll], axis=-1)
