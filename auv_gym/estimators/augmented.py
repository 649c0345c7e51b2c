"""Sensor biases estimated in an augmented state (the gyro-bias-drift scenario).

A biased sensor reads ``z = H x + b + v`` with a bias ``b`` that starts at
``N(0, bias_std²)`` and drifts as a random walk ``db = bias_walk dW``
(:class:`auv_gym.sensors.Sensor`). :class:`BiasAugmented` turns a 6-D Gaussian filter into
one on the joint state ``(x, b)`` (6 + 3 per biased sensor), Gaussian with mean
``(x̄, b̄)`` and covariance ``[[P, C], [Cᵀ, B]]``:

* **predict.** The vehicle part ``(x̄, P)`` is predicted by the wrapped filter's own rule
  (eq. 5a/5b for the EKFs, the sigma-point flow for the UKF/CKF). ``b`` does not enter the
  vehicle's dynamics and is a random walk, so ``b̄`` is kept, ``B += bias_walk² Δt I``, and
  the cross-covariance moves with the filter's linearization of the flow, ``C ← A C``:

  - EKF: ``dC/dt = J(x̄(t)) C`` (eq. 5b's ``J P`` term for the cross block; exact under the
    Gaussian closure, since ∂a/∂x is affine in x, Stein's lemma), integrated over steps of
    at most ``max_step`` as ``A = Π exp(J(x̄_mid) h)`` with the Jacobian at the step's
    midpoint mean;
  - UKF/CKF: ``A = Σᵢ Wcᵢ (f(χᵢ) - x̄')(χᵢ - x̄)ᵀ P⁻¹``, the statistical linear regression of
    the flow on the filter's own sigma points (the cross-covariance the joint sigma-point
    transform gives for a state component that the flow does not move).

* **update.** Every reading is linear in the joint state (``[H, E]``, ``E`` picking the
  sensor's bias, 0 for an unbiased sensor), so the update is the exact Kalman update in the
  joint space (Joseph form), which is what both the EKF and the UKF update reduce to for a
  linear measurement. The vehicle part is handed back to the wrapped filter.

``x``/``P`` stay the 6-D vehicle marginal, so the runner, the metrics and NEES are
unchanged; :attr:`BiasAugmented.bias` and :attr:`BiasAugmented.bias_cov` hold the bias
belief.
"""

from __future__ import annotations

import math

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array, jacobian
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.safety import is_positive_definite, repair_psd, symmetrize
from auv_gym.sensors import Sensor, SensorSuite


def supports_bias(est: Estimator) -> bool:
    """True if :class:`BiasAugmented` can wrap ``est`` (the EKFs, the UKF and the CKF)."""
    from auv_gym.estimators.ekf import ContinuousDiscreteEKF
    from auv_gym.estimators.ukf import BatchedUKF

    return isinstance(est, ContinuousDiscreteEKF | BatchedUKF)


def for_sensors(est: Estimator, sensors: SensorSuite, open_loop: bool = False) -> Estimator:
    """``est`` itself if no sensor of ``sensors`` is biased (or ``est`` ignores readings,
    or already estimates the biases), else ``est`` in a :class:`BiasAugmented`.

    Raises:
        ValueError: a sensor is biased and ``est`` cannot estimate the bias (naming both).
    """
    biased = [s for s in sensors.sensors if s.biased]
    if not biased or open_loop or getattr(est, "estimates_bias", False):
        return est
    if not supports_bias(est):
        raise ValueError(bias_refusal(est.name, sensors))
    return BiasAugmented(est, sensors)


def bias_refusal(name: str, sensors: SensorSuite) -> str:
    """The one-line reason an estimator ``name`` cannot run with these biased sensors."""
    biased = [s.name for s in sensors.sensors if s.biased]
    return (f"estimator {name!r} does not estimate sensor biases, and the "
            f"{', '.join(biased)} reading{'s are' if len(biased) > 1 else ' is'} biased "
            "here; use ekf2, ekf1, ukf or ckf (augmented state)")


class BiasAugmented(Estimator):
    """A 6-D Gaussian filter (EKF, UKF, CKF) with the biases of ``sensors`` in an
    augmented state (module docstring).

    Args:
        inner: the filter of the vehicle state (its ``name`` is kept).
        sensors: the suite; each biased sensor adds its bias components.
        max_step: longest step of the EKF's cross-covariance transition, s.
    """

    estimates_bias = True

    def __init__(self, inner: Estimator, sensors: SensorSuite, max_step: float = 0.02
                 ) -> None:
        if not supports_bias(inner):
            raise ValueError(f"cannot augment {type(inner).__name__}: an EKF, UKF or CKF "
                             "is needed")
        if not (math.isfinite(max_step) and max_step > 0):
            raise ValueError(f"max_step must be finite and > 0, got {max_step}")
        Estimator.__init__(self, inner.params, inner.noise, inner.tau)
        self.inner = inner
        self.name = inner.name
        self.max_step = float(max_step)
        self.biased = tuple(s for s in sensors.sensors if s.biased)
        self._slices: dict[str, slice] = {}
        k = 0
        for s in self.biased:
            self._slices[s.name] = slice(k, k + s.dim)
            k += s.dim
        self.n_bias = k
        self._walk = np.concatenate([np.full(s.dim, s.bias_walk**2) for s in self.biased])
        self._std0 = np.concatenate([np.full(s.dim, s.bias_std**2) for s in self.biased])
        from auv_gym.estimators.ukf import BatchedUKF

        self._sigma = isinstance(inner, BatchedUKF)
        self._zero6 = np.zeros((STATE_DIM, STATE_DIM))
        self._zero_bias()

    def _zero_bias(self) -> None:
        self.bias = np.zeros(self.n_bias)
        self.bias_cov = np.diag(self._std0)
        self.cross = np.zeros((STATE_DIM, self.n_bias))
        self._bias_good = (self.bias.copy(), self.bias_cov.copy(), self.cross.copy())

    # -- hooks ---------------------------------------------------------------------------
    def _reset(self, x0: Array, P0: Array) -> None:
        self.inner.reset(x0, P0, self.t)
        self.x, self.P = self.inner.x, self.inner.P
        self._zero_bias()

    def _flow_transition(self, dt: float) -> Array:
        """Predict the vehicle part by the inner filter; return A of the cross block."""
        inner = self.inner
        if self._sigma:
            chi = inner.points_fn.sigma_points(inner.x, inner.P)  # type: ignore[attr-defined]
            P_prior = np.array(inner.P, dtype=np.float64)
            m_prior = np.array(inner.x, dtype=np.float64)
            inner._predict(dt)
            images = inner.flow_points[1]  # type: ignore[attr-defined]
            Wc = np.asarray(inner.Wc)  # type: ignore[attr-defined]
            C = ((images - inner.x) * Wc[:, None]).T @ (chi - m_prior)
            return np.linalg.solve(P_prior.T, C.T).T  # C P⁻¹
        n = max(1, math.ceil(dt / self.max_step - 1e-12))
        h = dt / n
        from auv_gym.estimators.ukf import van_loan

        A = np.eye(STATE_DIM)
        for _ in range(n):
            m0 = np.array(inner.x, dtype=np.float64)
            inner._predict(h)
            J = jacobian(0.5 * (m0 + inner.x), self.params)
            A = van_loan(J, self._zero6, h)[0] @ A  # Φ = exp(J h), 6×6 series
        return A

    def _predict(self, dt: float) -> None:
        A = self._flow_transition(dt)
        cross = A @ self.cross
        bias_cov = self.bias_cov + np.diag(self._walk) * dt
        self.x, self.P = self.inner.x, self.inner.P
        self.cross, self.bias_cov = cross, bias_cov

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        n, d = STATE_DIM + self.n_bias, sensor.dim
        m = np.concatenate([np.asarray(self.x, dtype=np.float64), self.bias])
        Pj = np.block([[np.asarray(self.P, dtype=np.float64), self.cross],
                       [self.cross.T, self.bias_cov]])
        Hj = np.zeros((d, n))
        Hj[:, :STATE_DIM] = sensor.H
        if sensor.name in self._slices:
            sl = self._slices[sensor.name]
            Hj[np.arange(d), STATE_DIM + np.arange(sl.start, sl.stop)] = 1.0
        y = z - Hj @ m
        PHt = Pj @ Hj.T
        S = symmetrize(Hj @ PHt + sensor.R)
        K = np.linalg.solve(S, PHt.T).T
        m = m + K @ y
        IKH = np.eye(n) - K @ Hj
        Pj = symmetrize(IKH @ Pj @ IKH.T + K @ sensor.R @ K.T)  # Joseph form
        if not is_positive_definite(Pj):
            Pj, _ = repair_psd(Pj)
            self.repairs += 1
        self.x, self.P = m[:STATE_DIM], Pj[:STATE_DIM, :STATE_DIM]
        self.bias, self.cross, self.bias_cov = (m[STATE_DIM:], Pj[:STATE_DIM, STATE_DIM:],
                                                Pj[STATE_DIM:, STATE_DIM:])
        return y, S

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        super()._set_belief(x, P, changed)
        self.inner._set_belief(x, P, changed)
        if changed:  # P was repaired or rolled back: keep the joint matrix a covariance
            Pj = np.block([[P, self.cross], [self.cross.T, self.bias_cov]])
            if not is_positive_definite(Pj):
                self.cross = np.zeros_like(self.cross)

    def _guard(self, ok: bool, dt: float) -> None:
        before = self.failures
        super()._guard(ok, dt)
        if self.failures > before:  # rolled back: the bias belief goes back too
            b, B, C = self._bias_good
            self.bias, self.bias_cov = b.copy(), B + np.diag(self._walk) * dt
            self.cross = C.copy()
        self._bias_good = (self.bias.copy(), self.bias_cov.copy(), self.cross.copy())
