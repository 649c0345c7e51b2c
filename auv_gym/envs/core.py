"""The batched vehicle core: N rows of physics that the single env (N = 1) and the vector env share.

:class:`BatchedVehicle` holds, per row, the body velocity state ``x`` (N, 6), the pose
``(p_NED, q)`` (N, 7), the Ornstein–Uhlenbeck disturbance (N, 6), the commanded wrench
(N, 6), the sensors' held readings and the control-step count; it knows nothing of
rewards or spaces. :meth:`reset_rows` starts episodes (the task gives the initial law),
:meth:`set_actions` turns clipped actions into the wrench (the actuation model,
:mod:`auv_gym.envs.actuation`), :meth:`advance_z` / :meth:`advance_streams` integrate one
control step with the fused kernel of :mod:`auv_gym.envs.kernel` (the single env passes
its generator's normals; the vector env's rows draw from their own streams), and
:meth:`observe` asks the task for the observation of the true state or of the sensors'
readings. The kernel's parameters are packed once, at construction (:attr:`kernel_params`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.envs.config import EnvConfig
from auv_gym.envs.kernel import (
    advance,
    advance_streams,
    advance_streams_parallel,
    config_params,
)
from auv_gym.envs.kinematics import IDENTITY_QUATERNION
from auv_gym.envs.rng import fill_rows
from auv_gym.envs.sensing import HeldPoseSensors, HeldSensors


@njit(cache=True)
def prepare_actions(a, skip, matrix, scale, diagonal, clipped, tau):  # pragma: no cover
    """Clip actions (N, m) to [-1, 1] into ``clipped`` and set ``tau = clipped Mᵀ`` (rows in
    skip get 0). ``diagonal``: M is diag(scale) (``wrench``; then ``tau = a ⊙ scale``
    exactly, in one pass). Returns -1 if every checked row is finite, else the first row
    with a NaN or inf (then nothing is written)."""
    n, m = a.shape
    for i in range(n):
        if not skip[i]:
            for j in range(m):
                if not math.isfinite(a[i, j]):
                    return i
    if diagonal:
        for i in range(n):
            for j in range(m):
                v = 0.0 if skip[i] else min(1.0, max(-1.0, a[i, j]))
                clipped[i, j] = v
                tau[i, j] = v * scale[j]
        return -1
    for i in range(n):
        for j in range(m):
            clipped[i, j] = 0.0 if skip[i] else min(1.0, max(-1.0, a[i, j]))
        for j in range(6):
            s = 0.0
            for k in range(m):
                s += matrix[j, k] * clipped[i, k]
            tau[i, j] = s
    return -1


@njit(cache=True)
def clipped_f32(v, low, high):  # pragma: no cover - compiled
    """``np.clip(v.astype(np.float32), low, high)`` for v (N, M) and float32 bounds (M,)
    (a new array; a NaN stays NaN, as with np.clip), in one pass."""
    out = np.empty(v.shape, dtype=np.float32)
    for i in range(v.shape[0]):
        for j in range(v.shape[1]):
            w = np.float32(v[i, j])
            if w < low[j]:
                w = low[j]
            elif w > high[j]:
                w = high[j]
            out[i, j] = w
    return out


@njit(cache=True)
def split_pose(pose):  # pragma: no cover - compiled
    """(pose[:, :3].copy(), pose[:, 3:].copy()) of pose (N, 7), in one pass."""
    n = pose.shape[0]
    pos = np.empty((n, 3))
    quat = np.empty((n, 4))
    for i in range(n):
        for j in range(3):
            pos[i, j] = pose[i, j]
        for j in range(4):
            quat[i, j] = pose[i, 3 + j]
    return pos, quat


def check_real(name: str, value: npt.ArrayLike) -> np.ndarray:
    """``value`` as an array of real numbers; TypeError for None, bool, complex, strings."""
    if value is None:
        raise TypeError(f"{name} must be real numbers, got None")
    a = np.asarray(value)
    if a.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers (int or float), got dtype {a.dtype} "
                        f"({type(value).__name__})")
    return a.astype(np.float64, copy=False)


class BatchedVehicle:
    """N rows of the vehicle of one configuration (see the module docstring).

    Args:
        cfg: the validated configuration (physics, actuation, task).
        num_rows: N >= 1.
        parallel: advance stream rows in parallel threads (vector env; same bits).

    Attributes:
        x, pose, dist, dist_mean, tau: (N, 6), (N, 7), (N, 6), (N, 6), (N, 6) float64.
        steps: (N,) int64 control steps since each row's reset.
        clipped: (N, m) the last clipped normalized actions.
        sensors, pose_sensors: the held readings (sensor mode), else None.
    """

    def __init__(self, cfg: EnvConfig, num_rows: int, parallel: bool = False) -> None:
        self.cfg = cfg
        self.task = cfg.task
        self.n = n = int(num_rows)
        self.sensor_mode = cfg.sensor_mode
        self.pose_sensor_mode = cfg.pose_sensor_mode
        self.x = np.zeros((n, STATE_DIM))
        self.pose = np.zeros((n, 7))
        self.pose[:, 3] = 1.0
        self.dist = np.zeros((n, STATE_DIM))
        self.dist_mean = np.zeros((n, STATE_DIM))
        self.tau = np.zeros((n, STATE_DIM))
        self.clipped = np.zeros((n, cfg.actuation.dim))
        self.no_skip = np.zeros(n, dtype=bool)
        self.steps = np.zeros(n, dtype=np.int64)
        self.traj = np.zeros((n, cfg.substeps + 1, STATE_DIM) if self.sensor_mode
                             else (1, 1, STATE_DIM))
        self.sensors = (HeldSensors(cfg.sensors, n, cfg.control_dt, cfg.substeps)
                        if self.sensor_mode else None)
        self.pose_sensors = (HeldPoseSensors(cfg.pose_sensors, n, cfg.control_dt)
                             if self.pose_sensor_mode else None)
        k = cfg.normals_per_substep
        self.z_shape = (n, cfg.substeps, k)
        self.n_kernel = cfg.substeps * k
        self.n_sensor = cfg.sensor_normals
        self.z = np.empty(self.z_shape)
        self.z_sensor = np.empty((n, self.n_sensor))
        self.streams = np.zeros((n, 4), dtype=np.uint64)
        self._advance_streams = advance_streams_parallel if parallel else advance_streams
        #: the kernel's configuration, packed once into one float64 array
        #: (:func:`auv_gym.envs.kernel.pack_params`): 8 arguments per kernel call, not 19
        self.kernel_params = config_params(cfg, self.sensor_mode)
        self.act_matrix = cfg.array("act_matrix")
        self.act_diagonal = cfg.actuation.is_diagonal_wrench
        self.act_scale = np.ascontiguousarray(cfg.actuation.limits, dtype=np.float64)
        low, high = self.task.obs_bounds(cfg.max_speed, cfg.max_angular_rate)
        if self.sensor_mode:
            nf = STATE_DIM + (3 if self.pose_sensor_mode else 0)
            low, high = np.r_[low, np.zeros(nf)], np.r_[high, np.ones(nf)]
        self.obs_low = low.astype(np.float32)
        self.obs_high = high.astype(np.float32)

    # ----- episodes ---------------------------------------------------------------------------
    def reset_rows(self, rows: npt.NDArray[np.intp], rng: np.random.Generator,
                   x0: Array | None = None) -> None:
        """Start new episodes in ``rows`` (indices), drawing from ``rng`` in this order: the
        task's initial law (states, then pose), the disturbance's stationary start (if
        on), the velocity sensors' first noise, the pose sensors' first noise."""
        cfg = self.cfg
        m = rows.size
        if m == 0:
            return
        x, pose = self.task.initial(rng, m, x0)
        self.x[rows] = x
        if pose is None:
            self.pose[rows, :3] = 0.0
            self.pose[rows, 3:] = IDENTITY_QUATERNION
        else:
            self.pose[rows] = pose
        self.tau[rows] = 0.0
        if cfg.has_disturbance:
            self.dist[rows] = cfg.disturbance.stationary(rng.standard_normal((m, STATE_DIM)))
        self.dist_mean[rows] = self.dist[rows]
        if self.sensors is not None:
            self.sensors.reset_rows(rows, self.x[rows], rng.standard_normal((m, STATE_DIM)))
        if self.pose_sensors is not None:
            self.pose_sensors.reset_rows(rows, self.pose[rows], rng.standard_normal((m, 6)))
        self.steps[rows] = 0

    def set_actions(self, a: Array, skip: npt.NDArray[np.bool_] | None = None) -> int:
        """Clip actions (N, m) into :attr:`clipped` and set the wrench; -1 or a bad row."""
        return prepare_actions(a, self.no_skip if skip is None else skip, self.act_matrix,
                               self.act_scale, self.act_diagonal, self.clipped, self.tau)

    def advance_z(self, z: Array) -> None:
        """One control step of every row from the standard normals z (n_kernel + n_sensor
        per row, row-major (N, ...)), as the single env draws them."""
        nk = self.n_kernel
        if self.n == 1:  # the single env: z flat, kernel normals first
            zk = z[:nk].reshape(self.z_shape)
        else:
            z = z.reshape(self.n, -1)
            zk = z[:, :nk].reshape(self.z_shape)
        advance(self.x, self.pose, self.dist, self.tau, zk, self.kernel_params,
                self.dist_mean, self.traj)
        if self.sensor_mode:
            self._sense(z.reshape(self.n, -1)[:, nk:])
        self.steps += 1

    def advance_streams(self) -> None:
        """One control step of every row, each drawing from its own stream (:attr:`streams`)."""
        self._advance_streams(self.x, self.pose, self.dist, self.tau, self.z,
                              self.kernel_params, self.dist_mean, self.traj, self.streams)
        if self.sensor_mode:
            fill_rows(self.streams, self.z_sensor)
            self._sense(self.z_sensor)
        self.steps += 1

    def _sense(self, z: Array) -> None:
        assert self.sensors is not None
        self.sensors.update(self.steps, self.traj, z[:, :STATE_DIM])
        if self.pose_sensors is not None:
            self.pose_sensors.update(self.steps, self.pose, z[:, STATE_DIM:])

    # ----- what the task sees -----------------------------------------------------------------
    @property
    def time(self) -> Array:
        """(N,) time since each row's reset (s)."""
        return self.steps * self.cfg.control_dt

    def observe(self) -> np.ndarray:
        """Observations (N, obs_dim) float32, clipped to the observation box (a new array)."""
        t = self.time if self.task.uses_time else None
        if not self.sensor_mode:
            obs = self.task.observe(self.x, self.pose, t)
            return clipped_f32(np.ascontiguousarray(obs), self.obs_low, self.obs_high)
        s = self.sensors
        assert s is not None
        if self.pose_sensors is None:
            est_pose = self.pose
            flags: list[Array] = [s.fresh]
        else:
            ps = self.pose_sensors
            est_pose = np.concatenate([ps.position, ps.quaternion], axis=1)
            flags = [s.fresh, ps.fresh]
        obs = self.task.observe(s.readings, est_pose, t)
        return clipped_f32(np.concatenate([obs, *flags], axis=1), self.obs_low, self.obs_high)

    def outputs(self, a: Array) -> tuple[Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_],
                                         bool]:
        """(reward (N,), terminated (N,), lost control (N,), all finite) after a step.

        reward = -(task cost + λ |a|²) with a the clipped actions, less the task's
        ``failure_penalty`` on a terminating step; terminated = lost control
        (|v| > max_speed or |ω| > max_angular_rate) or the task's own failure.
        """
        cfg = self.cfg
        x = self.x
        speed2 = np.einsum("ij,ij->i", x[:, :3], x[:, :3])
        rate2 = np.einsum("ij,ij->i", x[:, 3:], x[:, 3:])
        finite = bool(np.all(np.isfinite(speed2)) and np.all(np.isfinite(rate2)))
        lost = (speed2 > cfg.max_speed**2) | (rate2 > cfg.max_angular_rate**2)
        if not finite:
            return np.zeros(self.n), lost, lost, False
        t = self.time
        reward = -(self.task.cost(x, self.pose, t)
                   + cfg.action_weight * np.einsum("ij,ij->i", a, a))
        terminated = lost | self.task.failed(x, self.pose, t)
        penalty = self.task.failure_penalty
        if penalty:
            reward = reward - penalty * terminated
        return reward, terminated, lost, finite

    def info(self, lost: npt.NDArray[np.bool_]) -> dict[str, Any]:
        """The batched info dict (new arrays; the keys of the env docstrings)."""
        pos, quat = split_pose(self.pose)
        info: dict[str, Any] = {
            "state": self.x.copy(),
            "time": self.time,
            "tau": self.tau.copy(),
            "position_ned": pos,
            "quaternion": quat,
            "lost_control": lost.copy(),
        }
        if self.cfg.has_disturbance:
            info["disturbance"] = self.dist_mean.copy()
        if self.sensors is not None:
            sens = {"readings": self.sensors.readings.copy(),
                    "fresh": self.sensors.fresh.copy()}
            if self.pose_sensors is not None:
                sens["position"] = self.pose_sensors.position.copy()
                sens["quaternion"] = self.pose_sensors.quaternion.copy()
                sens["pose_fresh"] = self.pose_sensors.fresh.copy()
            info["sensors"] = sens
        info.update(self.task.info(self.x, self.pose, self.time))
        return info
