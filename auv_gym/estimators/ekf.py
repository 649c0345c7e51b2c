"""Continuous-discrete extended Kalman filter on the paper's moment equations (SPEC §6).

Between measurement instants the belief follows eq. 5a/5b, integrated by
:func:`auv_gym.moments.propagate_moments` (RK4 with an error-controlled step):

    d<x>/dt = a(<x>) + ½ Σ_pq P_pq ∂²a/∂x_p∂x_q      (eq. 5a; dropped term: first-order EKF)
    dP/dt   = J P + P Jᵀ + b bᵀ                     (eq. 5b)

At a measurement the standard EKF update of filterpy's ``ExtendedKalmanFilter.update``
runs with the sensor's linear model ``z = H x + v``; filterpy 2.0.0 already uses the Joseph
form ``P = (I - K H) P (I - K H)ᵀ + K R Kᵀ``. The base class symmetrizes the result and
repairs it if it lost positive definiteness. This is the paper's predictor extended with
measurement updates.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from filterpy.kalman import ExtendedKalmanFilter

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.moments import propagate_moments
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


class ContinuousDiscreteEKF(Estimator, ExtendedKalmanFilter):
    """Continuous-discrete EKF (subclass of filterpy's ``ExtendedKalmanFilter``).

    ``x`` is kept 1-D (shape (6,)); filterpy's update works with it unchanged. filterpy's
    discrete ``F``/``Q`` are unused: the predict step integrates eq. 5a/5b instead.

    Args:
        params: the vehicle.
        noise: the diffusion model (b bᵀ depends on tau only).
        tau: constant forces and moments, shape (6,).
        second_order: keep eq. 5a's second-order mean correction (True: "ekf2"); False
            gives the first-order EKF ("ekf1"), d<x>/dt = a(<x>).
        max_step: largest RK4 step, s.
        name: report label (default "ekf2" or "ekf1").
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 second_order: bool = True, max_step: float = 0.1,
                 name: str | None = None) -> None:
        Estimator.__init__(self, params, noise, tau)
        ExtendedKalmanFilter.__init__(self, dim_x=STATE_DIM, dim_z=3)
        self.second_order = bool(second_order)
        self.max_step = float(max_step)
        self.name = name or ("ekf2" if self.second_order else "ekf1")
        self.x = np.zeros(STATE_DIM)

    def _reset(self, x0: Array, P0: Array) -> None:
        self.x, self.P = x0, P0
        self.x_prior, self.P_prior = x0.copy(), P0.copy()
        self.x_post, self.P_post = x0.copy(), P0.copy()

    def _predict(self, dt: float) -> None:
        """Integrate eq. 5a/5b over ``dt`` (the continuous-time predict)."""
        self.x, self.P = propagate_moments(self.x, self.P, self.tau, dt, self.params,
                                           self.noise, second_order=self.second_order,
                                           max_step=self.max_step)
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        """filterpy's EKF update (Joseph form) with the sensor's linear H and R."""
        H = sensor.H
        idx = list(sensor.indices)
        self.dim_z = sensor.dim
        # Estimator.update (first in the MRO) is the public update(sensor, z); call
        # filterpy's update(z, HJacobian, Hx, R) explicitly.
        ExtendedKalmanFilter.update(self, z, HJacobian=lambda _x: H, Hx=lambda x: x[idx],
                                    R=sensor.R)
        return np.asarray(self.y, dtype=np.float64), np.asarray(self.S, dtype=np.float64)
