"""The pose tasks' state filter for LQG: a multiplicative (error-state) EKF of the pose,
the body velocities and the current.

The LQR of AUVStationKeep / AUVTrack feeds back the whole error state ``s = (e, θ, v, ω)``
(:mod:`auv_gym.control`), so the LQG's filter must estimate the pose as well as the
velocities. The state is the nominal ``(p, q, x, d)``: NED position p, attitude quaternion
q (body → NED), body velocities ``x = (v, ω)`` and, when the env has one, the OU current
d (N, N·m; :mod:`auv_gym.envs.disturbances`); the belief is Gaussian in the error state

    δ = (δp, δθ, δx, δd),   p = p̂ + δp,   q = q̂ ⊗ exp(δθ) (body-frame attitude error),

of dimension 12 (18 with the current). Models (SPEC §1, paper eq. 2 and 5a/5b):

- velocities: ``ẋ = a(x, τ + d) + b ξ`` (eq. 2), the mean with eq. 5a's second-order term
  ``½ Σ_pq P_pq ∂²a/∂x_p∂x_q``, ``b bᵀ`` from :func:`auv_gym.noise.diffusion_cov`;
- current: ``ḋ = -d/T + σ √(2/T) ξ`` (the env's OU law);
- pose: ``ṗ = R(q) v``, ``q̇ = ½ q ⊗ ω``, integrated with the env's own substep formula
  (:func:`auv_gym.envs.kinematics.pose_substep`);
- error dynamics (linearized at the nominal): ``δṗ = R̂ δv - R̂ [v̂×] δθ``,
  ``δθ̇ = -[ω̂×] δθ + δω``, ``δẋ = J(x̂) δx + diag(1/m, …, 1/I_z) δd``, ``δḋ = -δd/T``;
  over each substep ``h`` the covariance goes ``P ← Φ P Φᵀ + Q_d`` with ``Φ = e^{F h}``
  and ``Q_d = ∫₀ʰ e^{F s} Q_c e^{Fᵀ s} ds`` (eq. 5b over the substep with F held at its
  start), both as their power series to order 8.

Updates, multi-rate, with each sensor's reading as it arrives (the fresh flags of the
sensor observation; :mod:`auv_gym.envs.sensing` states the rates and noise): DVL on v and
gyro on ω (``auv_gym.sensors``' σ), the position fix on north/east, the depth sensor on
down, the AHRS on the attitude through the residual ``log(q̂* ⊗ q_m) ≈ δθ + σ ξ``. All the
readings fresh at one instant form one stacked linear update in the Joseph form; the
correction is injected into the nominal (``q̂ ← q̂ ⊗ exp(δθ̂)``) and the covariance reset
by ``G = I - ½ [δθ̂×]`` on the attitude block (the standard multiplicative-EKF reset).

The filter starts from the first readings with the sensors' variances (and the current
at its stationary law, mean 0): the posterior of one reading of each sensor under a flat
prior.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, drift, hessian, jacobian
from auv_gym.envs.kinematics import quat_exp
from auv_gym.envs.tasks.base import quat_conj, quat_log
from auv_gym.noise import diffusion_cov

#: Order of the power series of e^{Fh} and of Q_d over a prediction step.
SERIES_ORDER = 8
#: Error-state slices: position, attitude, velocities (v, ω), current.
P_IDX, TH_IDX, X_IDX, D_IDX = slice(0, 3), slice(3, 6), slice(6, 12), slice(12, 18)


def symmetrize(P: Array) -> Array:
    """½ (P + Pᵀ)."""
    return 0.5 * (P + P.T)


def _qmul(a: Array, b: Array) -> Array:
    """a ⊗ b of two scalar-first quaternions (4,)
    (:func:`auv_gym.envs.kinematics.quat_multiply`, unbatched)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _rotmat(q: Array) -> Array:
    """R(q) (3, 3) of one unit quaternion (:func:`auv_gym.envs.kinematics.rotation_matrix`,
    unbatched)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def skew(u: npt.ArrayLike) -> Array:
    """[u×] (3, 3): ``skew(u) @ w == np.cross(u, w)``."""
    x, y, z = np.asarray(u, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class PoseFilter:
    """Multiplicative EKF of (p, q, v, ω[, d]) for one episode (see the module docstring).

    Args:
        cfg: the env configuration (vehicle, noise, disturbance, sensors, pose sensors,
            control step).
        substeps: prediction substeps per control step (h = control_dt / substeps).

    Attributes:
        p (3,), q (4,), x (6,), d (6,): the nominal state (d is zeros without a current).
        P (n, n): covariance of the error state δ, n = 12, or 18 with the current.
    """

    def __init__(self, cfg: Any, substeps: int = 1) -> None:
        if not cfg.pose_sensor_mode:
            raise ValueError("the pose filter needs a pose task with obs_mode='sensors'")
        self.cfg = cfg
        self.params = cfg.vehicle
        self.noise = cfg.noise
        self.dist = cfg.disturbance
        self.n = 18 if self.dist is not None else 12
        self.h = cfg.control_dt / int(substeps)
        self.substeps = int(substeps)
        self.H2 = hessian(self.params)
        self.scale = np.asarray(self.params.input_scale, dtype=np.float64)
        if self.dist is not None:
            self.inv_T = 1.0 / self.dist.time
            self.q_dist = 2.0 * self.dist.sigma**2 / self.dist.time
        ps = cfg.pose_sensors
        self.fix_var, self.depth_var, self.ahrs_var = (
            ps.fix_sigma**2, ps.depth_sigma**2, ps.ahrs_sigma**2)
        self.vel_sensors = [(list(s.indices), np.asarray(s.sigma) ** 2)
                            for s in cfg.sensors.sensors]
        self.p = np.zeros(3)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.x = np.zeros(STATE_DIM)
        self.d = np.zeros(STATE_DIM)
        self.P = np.eye(self.n)

    # ----- belief ------------------------------------------------------------------------
    def reset(self, x: Array, position: Array, quaternion: Array) -> None:
        """Start at the first readings (x (6,), p (3,), q (4,)) with the sensors' variances."""
        self.x = np.array(x, dtype=np.float64)
        self.p = np.array(position, dtype=np.float64)
        self.q = np.array(quaternion, dtype=np.float64)
        self.d = np.zeros(STATE_DIM)
        var = np.ones(self.n)
        var[0:2], var[2], var[TH_IDX] = self.fix_var, self.depth_var, self.ahrs_var
        vx = np.ones(STATE_DIM)  # a switched-off sensor: 1 (m/s)², (rad/s)² a priori
        for idx, v in self.vel_sensors:
            vx[idx] = v
        var[X_IDX] = vx
        if self.dist is not None:
            var[D_IDX] = self.dist.sigma**2
        self.P = np.diag(var)

    def pose(self) -> Array:
        """The nominal pose (7,) = (p, q)."""
        return np.concatenate([self.p, self.q])

    def error(self, x: Array, position: Array, quaternion: Array,
              d: Array | None = None) -> Array:
        """The error state δ (n,) of a true state (for consistency checks: NEES)."""
        e = np.zeros(self.n)
        e[P_IDX] = np.asarray(position) - self.p
        e[TH_IDX] = quat_log(_qmul(quat_conj(self.q), np.asarray(quaternion, dtype=np.float64)))
        e[X_IDX] = np.asarray(x) - self.x
        if self.dist is not None and d is not None:
            e[D_IDX] = np.asarray(d) - self.d
        return e

    # ----- predict -----------------------------------------------------------------------
    def _accel(self, x: Array, d: Array, tau: Array, Pxx: Array) -> Array:
        # eq. 5a: a(<x>) + ½ Σ_pq P_pq ∂²a/∂x_p∂x_q  (the current adds to the forces)
        return drift(x, tau + d, self.params) + 0.5 * np.einsum("ipq,pq->i", self.H2, Pxx)

    def predict(self, tau: npt.ArrayLike) -> None:
        """Advance the belief over one control step under the applied wrench tau (6,)."""
        tau = np.asarray(tau, dtype=np.float64)
        h, n = self.h, self.n
        Qc = np.zeros((n, n))
        Qc[X_IDX, X_IDX] = diffusion_cov(self.noise, tau, self.params)
        if self.dist is not None:
            Qc[D_IDX, D_IDX] = np.diag(self.q_dist)
        for _ in range(self.substeps):
            x0, d0 = self.x, self.d
            Pxx = self.P[X_IDX, X_IDX]
            # continuous error dynamics F at the substep's start
            F = np.zeros((n, n))
            R = _rotmat(self.q)
            F[P_IDX, TH_IDX] = -R @ skew(x0[:3])
            F[P_IDX, 6:9] = R
            F[TH_IDX, TH_IDX] = -skew(x0[3:])
            F[TH_IDX, 9:12] = np.eye(3)
            F[X_IDX, X_IDX] = jacobian(x0, self.params)
            if self.dist is not None:
                F[X_IDX, D_IDX] = np.diag(self.scale)
                F[D_IDX, D_IDX] = -np.diag(self.inv_T)
            # nominal: RK4 on (x, d); the pose by the env's substep formula
            def rhs(x: Array, d: Array, Pxx: Array = Pxx) -> tuple[Array, Array]:
                dd = -d * self.inv_T if self.dist is not None else np.zeros(STATE_DIM)
                return self._accel(x, d, tau, Pxx), dd

            k1 = rhs(x0, d0)
            k2 = rhs(x0 + 0.5 * h * k1[0], d0 + 0.5 * h * k1[1])
            k3 = rhs(x0 + 0.5 * h * k2[0], d0 + 0.5 * h * k2[1])
            k4 = rhs(x0 + h * k3[0], d0 + h * k3[1])
            x1 = x0 + h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            d1 = d0 + h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            # the env's pose substep (auv_gym.envs.kinematics.pose_substep): exact
            # exponential of the midpoint rate, trapezoidal position
            q1 = _qmul(self.q, quat_exp(0.5 * h * (x0[3:] + x1[3:])))
            q1 /= np.linalg.norm(q1)
            self.p = self.p + 0.5 * h * (R @ x0[:3] + _rotmat(q1) @ x1[:3])
            self.q = q1
            self.x, self.d = x1, d1
            # eq. 5b over the substep with F held at its start: Φ = e^{Fh} and
            # Qd = ∫₀ʰ e^{Fs} Qc e^{Fᵀs} ds = Σ_k h^k/k! M_k (M_1 = Qc, M_{k+1} = F M_k +
            # M_k Fᵀ), both summed to the order SERIES_ORDER (|F h| ~ 0.1 here: the
            # remainder is ~1e-9 of the sum)
            Phi, term = np.eye(n), np.eye(n)
            M, Qd, c = Qc, Qc * h, h
            for k in range(1, SERIES_ORDER + 1):
                term = term @ F * (h / k)
                Phi = Phi + term
                if k < SERIES_ORDER:
                    M = F @ M + M @ F.T
                    c *= h / (k + 1)
                    Qd = Qd + c * M
            self.P = symmetrize(Phi @ self.P @ Phi.T + Qd)

    # ----- update ------------------------------------------------------------------------
    def update(self, x_read: Array, fresh_x: npt.ArrayLike, position: Array,
               quaternion: Array, fresh_pose: npt.ArrayLike) -> None:
        """Condition on the readings that are fresh now (one stacked update).

        Args:
            x_read: (6,) held DVL/gyro readings; fresh_x: (6,) bool per component.
            position: (3,) held position (north, east from the fix; down from depth).
            quaternion: (4,) held AHRS attitude.
            fresh_pose: (3,) bool: position fix, depth sensor, AHRS fresh.
        """
        fresh_x = np.asarray(fresh_x, dtype=bool)
        fix, depth, ahrs = (bool(f) for f in np.asarray(fresh_pose, dtype=bool))
        rows: list[int] = []  # error-state index measured by each residual component
        res: list[Array] = []
        var: list[Array] = []
        for idx, v in self.vel_sensors:
            if fresh_x[idx].all():
                rows += [6 + i for i in idx]
                res.append(np.asarray(x_read)[idx] - self.x[idx])
                var.append(v)
        if fix:
            rows += [0, 1]
            res.append(np.asarray(position[:2]) - self.p[:2])
            var.append(np.full(2, self.fix_var))
        if depth:
            rows.append(2)
            res.append(np.asarray(position[2:3]) - self.p[2:3])
            var.append(np.full(1, self.depth_var))
        if ahrs:
            rows += [3, 4, 5]
            res.append(quat_log(_qmul(quat_conj(self.q), np.asarray(quaternion, dtype=np.float64))))
            var.append(np.full(3, self.ahrs_var))
        if not rows:
            return
        y = np.concatenate(res)
        Rm = np.diag(np.concatenate(var))
        m = len(rows)
        H = np.zeros((m, self.n))
        H[np.arange(m), rows] = 1.0
        PHt = self.P[:, rows]
        S = self.P[np.ix_(rows, rows)] + Rm
        K = np.linalg.solve(S, PHt.T).T
        dx = K @ y
        IKH = np.eye(self.n) - K @ H
        P = IKH @ self.P @ IKH.T + K @ Rm @ K.T  # Joseph form
        # inject the correction into the nominal, then reset the attitude error
        self.p = self.p + dx[P_IDX]
        dth = dx[TH_IDX]
        q = _qmul(self.q, quat_exp(dth))
        self.q = q / np.linalg.norm(q)
        self.x = self.x + dx[X_IDX]
        if self.dist is not None:
            self.d = self.d + dx[D_IDX]
        G = np.eye(self.n)
        G[TH_IDX, TH_IDX] -= 0.5 * skew(dth)
        self.P = symmetrize(G @ P @ G.T)
