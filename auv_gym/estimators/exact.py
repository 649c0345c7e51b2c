"""The exact moments of the Fokker–Planck equation (SPEC §8) as an open-loop estimator.

The moment predictor (:mod:`auv_gym.estimators.predictor`) propagates the paper's
Gaussian-closure equations (eq. 5); this one propagates the prior N(m0, P0) through the
exact mean and covariance of the SDE, :func:`auv_gym.fokker_planck.predict` (no closure),
and, like the predictor, never conditions on a reading (it still scores each one: NIS,
log-likelihood). Side by side in the benchmark's open-loop rows they show what the
closure costs on each scenario's prior and horizon.

The exact solution cannot be restarted from a Gaussian at every step (that would be the
closure again), so at :meth:`~auv_gym.estimators.base.Estimator.reset` it is solved once
over ``[0, horizon]`` on a grid of ``step`` seconds; :meth:`predict_to` reads the belief
off that solution, linearly interpolated between grid times (exact at the sensor instants
when they are multiples of ``step``, as the benchmark's 5 Hz and 50 Hz readings are for
the default 0.01 s).

The solver's own error estimate is checked at reset: where a variance's estimated error
exceeds ``tolerance`` (relative) the expansion has not resolved the density (a wide ω
prior over a long horizon, e.g. the ``tumble`` scenario) and :class:`UnresolvedError`
says so, rather than offering an unconverged "exact" row.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


class UnresolvedError(ValueError):
    """The exact solver's error estimate exceeds the tolerance on this prior and horizon."""


class ExactPredictor(Estimator):
    """Open-loop exact moments from the Fokker–Planck equation (SPEC §8).

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        horizon: the longest time after reset the belief is asked for, s (> 0).
        step: grid of the solution, s (> 0).
        degree: Hermite degree of :func:`auv_gym.fokker_planck.predict`.
        tolerance: largest accepted relative error estimate of a variance.
        name: report label.

    Raises (at reset):
        ValueError: a prior whose angular block is singular but not zero (the exact
            solver needs ``P0_ωω > 0``, or P0 = 0 for the paper's point start), or a time
            past ``horizon``.
        UnresolvedError: the solution's estimated error exceeds ``tolerance``.
        RuntimeError: the exact solver gave up (its message says why).
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 horizon: float = 10.0, step: float = 0.01, degree: int | None = None,
                 tolerance: float = 0.01, name: str = "fokker-planck") -> None:
        super().__init__(params, noise, tau)
        if not (np.isfinite(horizon) and horizon > 0 and np.isfinite(step) and step > 0):
            raise ValueError(f"horizon and step must be finite and > 0, got {horizon}, {step}")
        self.horizon = float(horizon)
        self.step = float(step)
        self.degree = degree
        self.tolerance = float(tolerance)
        self.name = name
        #: largest relative error estimate of a variance over the solved horizon.
        self.max_rel_error = float("nan")
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self._t0 = 0.0
        self._grid = np.zeros(1)
        self._mean = np.zeros((1, 6))
        self._cov = np.zeros((1, 6, 6))

    def _reset(self, x0: Array, P0: Array) -> None:
        from auv_gym import fokker_planck

        n = int(np.ceil(self.horizon / self.step - 1e-9))
        grid = np.round(np.arange(n + 1) * self.step, 12)
        kw = {} if self.degree is None else {"degree": self.degree}
        # reset() lifts a zero P0 to a tiny floor; the exact solver's point start wants 0.
        point = float(np.max(np.abs(P0))) < 1e-9
        sol = fokker_planck.predict(self.params, self.noise, x0, self.tau, grid,
                                    P0=None if point else P0, grid_points=0, **kw)
        var = np.diagonal(sol.cov, axis1=1, axis2=2)
        err = np.diagonal(sol.error_cov, axis1=1, axis2=2)
        rel = err / np.maximum(var, 1e-300)
        self.max_rel_error = float(np.max(rel))
        if self.max_rel_error > self.tolerance:
            k, i = np.unravel_index(int(np.argmax(rel)), rel.shape)
            raise UnresolvedError(
                f"{self.name}: the exact solution is not resolved on this prior and horizon "
                f"(estimated error {100 * self.max_rel_error:.3g}% of the variance of state "
                f"{i + 1} at t = {sol.times[k]:g} s, tolerance {100 * self.tolerance:g}%)")
        self._t0 = self.t
        self._grid, self._mean, self._cov = sol.times, sol.mean, sol.cov
        self.x, self.P = sol.mean[0].copy(), sol.cov[0].copy()

    def _predict(self, dt: float) -> None:
        s = self.t + dt - self._t0
        if s > self._grid[-1] + 1e-9:
            raise ValueError(f"{self.name}: t = {s:g} s after reset is past the solved "
                             f"horizon {self._grid[-1]:g} s")
        k = int(np.clip(np.searchsorted(self._grid, s), 1, self._grid.size - 1))
        t0, t1 = self._grid[k - 1], self._grid[k]
        w = 0.0 if t1 == t0 else float(np.clip((s - t0) / (t1 - t0), 0.0, 1.0))
        self.x = (1 - w) * self._mean[k - 1] + w * self._mean[k]
        self.P = (1 - w) * self._cov[k - 1] + w * self._cov[k]

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        idx = list(sensor.indices)
        return z - self.x[idx], self.P[np.ix_(idx, idx)] + sensor.R
