"""The paper's moment predictor as an estimator: eq. 5a/5b, no observations (SPEC §6).

The paper predicts the state with "valueless observations" only. As a member of the
benchmark the predictor never conditions on a reading; it still *scores* each reading
against its predictive distribution N(H x, H P Hᵀ + R), so its NIS and log-likelihood are
comparable with the filters'.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.moments import propagate_moments
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


class MomentPredictor(Estimator):
    """Gaussian-closure predictor (eq. 5a/5b) that ignores every measurement.

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        second_order: keep eq. 5a's mean correction (the paper's predictor: True).
        max_step: largest RK4 step of :func:`auv_gym.moments.propagate_moments`, s.
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 second_order: bool = True, max_step: float = 0.1,
                 name: str = "predictor") -> None:
        super().__init__(params, noise, tau)
        self.second_order = bool(second_order)
        self.max_step = float(max_step)
        self.name = name
        self.x = np.zeros(6)
        self.P = np.eye(6)

    def _reset(self, x0: Array, P0: Array) -> None:
        self.x, self.P = x0, P0

    def _predict(self, dt: float) -> None:
        self.x, self.P = propagate_moments(self.x, self.P, self.tau, dt, self.params,
                                           self.noise, second_order=self.second_order,
                                           max_step=self.max_step)

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        idx = list(sensor.indices)
        return z - self.x[idx], self.P[np.ix_(idx, idx)] + sensor.R
