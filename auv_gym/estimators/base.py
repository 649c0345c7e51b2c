"""The interface every estimator of the benchmark implements (SPEC §6).

An estimator holds a Gaussian belief ``(x, P)`` about the state at time ``t``:

* :meth:`Estimator.reset` starts it at ``N(x0, P0)`` at ``t0``;
* :meth:`Estimator.predict_to` advances the belief under the model (constant ``tau``);
* :meth:`Estimator.update` conditions it on one sensor reading and returns the
  innovation statistics (NIS, log-likelihood) of that reading under the prior.

``x`` (shape (6,)) and ``P`` (shape (6, 6)) are plain attributes, as in filterpy, so the
filterpy-based estimators keep filterpy's own ``x``/``P``. After every step the base class
checks the belief: a covariance that lost positive definiteness is repaired
(:func:`~auv_gym.estimators.safety.repair_psd`) and counted in ``repairs``; a step that
fails numerically (non-finite numbers, a failed factorization) restores the last good
belief, inflates it by the process noise over the step and is counted in ``failures``.
Neither ever raises in the middle of a benchmark.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.safety import (
    _repair_finite,
    is_positive_definite,
    repair_psd,
    symmetrize,
)
from auv_gym.noise import NoiseModel, diffusion_cov
from auv_gym.sensors import Sensor

_LOG_2PI = math.log(2.0 * math.pi)
#: Times closer than this (s) are the same instant.
TIME_TOL = 1e-9

# Numerical failures a step may raise; anything else is a bug and propagates.
_NUMERICAL_ERRORS = (np.linalg.LinAlgError, RuntimeError, FloatingPointError)


@dataclass(frozen=True)
class Innovation:
    """Statistics of one measurement update under the prior belief.

    Attributes:
        sensor: the sensor's name.
        t: the time of the reading, s.
        dim: the measurement dimension.
        nis: normalized innovation squared yᵀ S⁻¹ y (chi-square with ``dim`` degrees of
            freedom for a consistent filter).
        log_likelihood: log N(y; 0, S), the predictive log-density of the reading.
    """

    sensor: str
    t: float
    dim: int
    nis: float
    log_likelihood: float


def innovation_stats(y: Array, S: Array) -> tuple[float, float]:
    """(NIS, log-likelihood) of an innovation ``y`` with covariance ``S``.

    ``nis = yᵀ S⁻¹ y`` and ``log N(y; 0, S) = -½ (nis + log det S + d log 2π)``, both from one
    Cholesky factor of S. Raises ``numpy.linalg.LinAlgError`` if S is not positive definite.
    """
    L = np.linalg.cholesky(S)
    w = np.linalg.solve(L, y)
    nis = float(w @ w)
    logdet = 2.0 * float(np.sum(np.log(np.diag(L))))
    return nis, -0.5 * (nis + logdet + y.size * _LOG_2PI)


def check_belief(x0: npt.ArrayLike, P0: npt.ArrayLike) -> tuple[Array, Array]:
    """Validate an initial belief: x0 finite (6,), P0 finite symmetric PSD (6, 6)."""
    x0 = np.asarray(x0, dtype=np.float64)
    if x0.shape != (STATE_DIM,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be 6 finite numbers, got shape {x0.shape}")
    P0 = np.asarray(P0, dtype=np.float64)
    if P0.shape != (STATE_DIM, STATE_DIM) or not np.all(np.isfinite(P0)):
        raise ValueError(f"P0 must be a finite 6×6 matrix, got shape {P0.shape}")
    scale = max(1.0, float(np.max(np.abs(P0))))
    if float(np.max(np.abs(P0 - P0.T))) > 1e-12 * scale:
        raise ValueError("P0 must be symmetric")
    P0 = symmetrize(P0)
    if float(np.min(np.linalg.eigvalsh(P0))) < -1e-12 * scale:
        raise ValueError("P0 must be positive semi-definite")
    return x0.copy(), P0


class Estimator(abc.ABC):
    """Base class: a Gaussian belief (``x``, ``P``) at time ``t`` over the paper's model.

    Subclasses implement :meth:`_reset`, :meth:`_predict` and :meth:`_update`; the base
    class validates arguments, keeps time, guards the belief and counts repairs.

    Attributes:
        name: a short label used in reports ("ekf2", "ukf", …).
        params, noise, tau: the model the estimator assumes (tau constant).
        t: the time of the current belief, s.
        repairs: covariances repaired since the last reset.
        failures: steps that failed numerically and were rolled back since the last reset.
    """

    name: str = "estimator"
    x: Array
    P: Array

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike) -> None:
        if not isinstance(params, VehicleParams):
            raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
        tau_arr = np.asarray(tau, dtype=np.float64)
        if tau_arr.shape != (STATE_DIM,) or not np.all(np.isfinite(tau_arr)):
            raise ValueError(f"tau must be 6 finite numbers, got {tau!r}")
        self.params = params
        self.noise = noise
        self.tau = tau_arr
        #: b bᵀ for this tau (constant: b does not depend on the state).
        self.Qc = diffusion_cov(noise, tau_arr, params)
        self.t = 0.0
        self.repairs = 0
        self.failures = 0
        self._good: tuple[Array, Array] = (np.zeros(STATE_DIM), np.eye(STATE_DIM))
        self._checked: tuple[object, object] = (None, None)

    # -- public interface --------------------------------------------------------------
    def reset(self, x0: npt.ArrayLike, P0: npt.ArrayLike, t0: float = 0.0) -> None:
        """Start from the belief N(x0, P0) at time t0; clears the counters.

        P0 must be symmetric positive semi-definite; a singular P0 (e.g. 0: a known initial
        state, as in the paper) is lifted to the eigenvalue floor of
        :func:`~auv_gym.estimators.safety.repair_psd` (not counted as a repair).
        """
        x0, P0 = check_belief(x0, P0)
        P0, _ = repair_psd(P0)
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be finite, got {t0}")
        self.t = t0
        self.repairs = 0
        self.failures = 0
        self._reset(x0, P0)
        self._good = (np.array(self.x, dtype=np.float64).copy(), np.array(self.P).copy())
        self._checked = (self.x, self.P)

    def predict_to(self, t: float) -> None:
        """Advance the belief to time ``t`` (>= the current time) under the model."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t}")
        if t < self.t - TIME_TOL:
            raise ValueError(f"t = {t} is before the estimator's time {self.t}")
        dt = t - self.t
        if dt > TIME_TOL:
            self._check_current()
            try:
                with np.errstate(over="raise", invalid="raise"):
                    self._predict(dt)
                ok = True
            except _NUMERICAL_ERRORS:
                ok = False
            self._guard(ok, dt)
        self.t = max(self.t, t)

    def update(self, sensor: Sensor, z: npt.ArrayLike) -> Innovation:
        """Condition on reading ``z`` of ``sensor`` taken at the current time.

        Returns the innovation statistics under the prior (before conditioning).
        """
        if not isinstance(sensor, Sensor):
            raise ValueError(f"sensor must be a Sensor, got {type(sensor).__name__}")
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (sensor.dim,) or not np.all(np.isfinite(z)):
            raise ValueError(f"z must be {sensor.dim} finite numbers for sensor "
                             f"{sensor.name!r}, got shape {z.shape}")
        self._check_current()
        nis, ll = math.nan, math.nan
        try:
            with np.errstate(over="raise", invalid="raise"):
                y, S = self._update(sensor, z)
                nis, ll = innovation_stats(y, S)
            ok = True
        except _NUMERICAL_ERRORS:
            ok = False
        self._guard(ok, 0.0)
        return Innovation(sensor.name, self.t, sensor.dim, nis, ll)

    # -- subclass hooks ----------------------------------------------------------------
    @abc.abstractmethod
    def _reset(self, x0: Array, P0: Array) -> None:
        """Set the belief (and any internal state) to N(x0, P0)."""

    @abc.abstractmethod
    def _predict(self, dt: float) -> None:
        """Advance ``x``, ``P`` by ``dt`` > 0 seconds."""

    @abc.abstractmethod
    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        """Condition on ``z``; return the prior innovation (y, S)."""

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        """Store the checked belief; ``changed`` if it was repaired or rolled back.

        Subclasses with more internal state than (x, P) (an ensemble) extend this.
        """
        self.x = x
        self.P = P

    # -- safety ------------------------------------------------------------------------
    def _check_current(self) -> None:
        """Before a step: a belief corrupted from outside is rolled back (a failure).

        The belief the last guard accepted is trusted as long as ``x`` and ``P`` are the
        same objects (in-place edits from outside are not detected).
        """
        if self.x is self._checked[0] and self.P is self._checked[1]:
            return
        x = np.asarray(self.x, dtype=np.float64)
        P = np.asarray(self.P, dtype=np.float64)
        if x.size != STATE_DIM or P.shape != (STATE_DIM, STATE_DIM) or not (
                np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            self._guard(False, 0.0)
        elif not np.array_equal(P, P.T) or not is_positive_definite(P):
            self._guard(True, 0.0)  # repair it (counted) before stepping

    def _guard(self, ok: bool, dt: float) -> None:
        x = np.asarray(self.x, dtype=np.float64).reshape(-1)
        P = np.asarray(self.P, dtype=np.float64)
        if ok and (x.shape != (STATE_DIM,) or P.shape != (STATE_DIM, STATE_DIM)
                   or not (np.isfinite(x).all() and np.isfinite(P).all())):
            ok = False
        if not ok:
            self.failures += 1
            gx, gP = self._good
            self._set_belief(gx.copy(), gP + self.Qc * dt, True)
            self._checked = (self.x, self.P)
            return
        P_fixed, repaired = _repair_finite(P)
        if repaired:
            self.repairs += 1
        self._set_belief(x, P_fixed, repaired)
        self._good = (x.copy(), P_fixed.copy())
        self._checked = (self.x, self.P)
