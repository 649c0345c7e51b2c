"""Rauch–Tung–Striebel smoothers over a filter's track, scored like the filters.

A filter's belief at time t uses the readings up to t; the smoothed belief uses all of a
run's readings. Every sensor instant is an evaluation time, so between two consecutive
evaluation times there is no reading and the filter's step from one to the next is a pure
predict: the smoothers run backwards over the stored posteriors (x_k, P_k) at the
evaluation times, with the same model as the filter:

* :func:`rts_ukf`: the unscented RTS smoother (Särkkä 2008) with the UKF's own sigma
  points, batched RK4 flow of eq. 2 and per-step process noise Q_k by Van Loan at the
  posterior mean. (filterpy 2.0.0's ``UnscentedKalmanFilter.rts_smoother`` would do the
  same but ignores its ``Qs`` argument and uses one Q for every step, so the steps are
  written out here: sigma points χ of N(x_k, P_k) → flow f(χ) → x_{k+1|k}, P_{k+1|k} + Q_k,
  cross-covariance D = Σ Wc (χ - x_k)(f(χ) - x_{k+1|k})ᵀ, gain C = D P_{k+1|k}⁻¹.)
* :func:`rts_ekf`: the extended RTS smoother: predicted mean by eq. 5a/5b (as the EKF),
  gain C_k = P_k Φ_kᵀ P_{k+1|k}⁻¹ with Φ_k = e^{J(x_k) Δ} the linearized flow and
  P_{k+1|k} = Φ_k P_k Φ_kᵀ + Q_k, then x^s_k = x_k + C_k (x^s_{k+1} - x_{k+1|k}),
  P^s_k = P_k + C_k (P^s_{k+1} - P_{k+1|k}) C_kᵀ.

Registered as ``ekf2-rts`` and ``ukf-rts`` (:mod:`auv_gym.estimators.registry`); the row's
µs/update is the backward step's time.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from auv_gym.dynamics import Array, jacobian
from auv_gym.estimators.runner import EstimatorRuns
from auv_gym.estimators.truth import Scenario
from auv_gym.estimators.ukf import BatchedUKF, drift_rk4, process_noise, van_loan
from auv_gym.moments import propagate_moments
from auv_gym.noise import diffusion_cov


def _psd(P: Array) -> Array:
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    lam, V = np.linalg.eigh(P)
    return (V * np.maximum(lam, 1e-18)) @ np.swapaxes(V, -1, -2)


def _finish(runs: EstimatorRuns, xs: Array, Ps: Array, walls: list[float],
            suffix: str) -> EstimatorRuns:
    return dataclasses.replace(runs, name=f"{runs.name}{suffix}", x=xs, P=Ps,
                               nis={}, log_likelihood={}, sensor_dims={},
                               update_wall=np.asarray(walls))


#: One backward step's model: (x_k, P_k, Δ) -> (x_{k+1|k}, P_{k+1|k}, gain C_k).
Step = Callable[[Array, Array, float], tuple[Array, Array, Array]]


def _rts(runs: EstimatorRuns, step: Step) -> EstimatorRuns:
    """The RTS recursion over every run (module docstring), the model in ``step``:
    x^s_k = x_k + C_k (x^s_{k+1} - x_{k+1|k}), P^s_k = P_k + C_k (P^s_{k+1} - P_{k+1|k}) C_kᵀ."""
    dts = np.diff(runs.times)
    xs = runs.x.copy()
    Ps = runs.P.copy()
    walls: list[float] = []
    for i in range(runs.x.shape[0]):
        X, P = runs.x[i], runs.P[i]
        c = time.perf_counter()
        for k in range(dts.size - 1, -1, -1):
            xp, Pp, C = step(X[k], P[k], float(dts[k]))
            xs[i, k] = X[k] + C @ (xs[i, k + 1] - xp)
            Ps[i, k] = _psd(P[k] + C @ (Ps[i, k + 1] - Pp) @ C.T)
        walls.append((time.perf_counter() - c) / max(dts.size, 1))
    return _finish(runs, xs, Ps, walls, "-rts")


def rts_ukf(runs: EstimatorRuns, sc: Scenario) -> EstimatorRuns:
    """Unscented RTS smoothing of every run of a UKF track (module docstring)."""
    ukf = BatchedUKF(sc.params, sc.noise, sc.tau_array)
    pts = ukf.points_fn
    Wm, Wc = np.asarray(pts.Wm), np.asarray(pts.Wc)
    Qc = diffusion_cov(sc.noise, sc.tau_array, sc.params)

    def step(x: Array, P: Array, dt: float) -> tuple[Array, Array, Array]:
        chi = pts.sigma_points(x, P)
        f = drift_rk4(chi, sc.tau_array, sc.params, dt, ukf.max_step)
        xp = Wm @ f
        df = f - xp
        Pp = (df * Wc[:, None]).T @ df + process_noise(jacobian(x, sc.params), Qc, dt)
        D = ((chi - x) * Wc[:, None]).T @ df
        return xp, Pp, np.linalg.solve(Pp, D.T).T

    return _rts(runs, step)


def rts_ekf(runs: EstimatorRuns, sc: Scenario, second_order: bool = True) -> EstimatorRuns:
    """Extended RTS smoothing of every run of an EKF track (module docstring)."""
    Qc = diffusion_cov(sc.noise, sc.tau_array, sc.params)

    def step(x: Array, P: Array, dt: float) -> tuple[Array, Array, Array]:
        xp, _ = propagate_moments(x, P, sc.tau_array, dt, sc.params, sc.noise,
                                  second_order=second_order)
        Phi, Q = van_loan(jacobian(x, sc.params), Qc, dt)
        Pp = Phi @ P @ Phi.T + Q
        return xp, Pp, np.linalg.solve(Pp, Phi @ P).T  # C = P_k Φᵀ Pp⁻¹ (Pp symmetric)

    return _rts(runs, step)
