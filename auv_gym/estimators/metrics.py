"""Metrics of the estimation benchmark (SPEC §6).

Per scenario and estimator: RMSE per state and in total; ANEES (NEES averaged over the N
runs at each time) with its two-sided 95% chi-square bounds ``chi2.ppf([0.025, 0.975],
n N) / N`` (n = 6 states) and the fraction of time steps inside them; ANIS likewise per
sensor (n = that sensor's measurement dimension); the total log-likelihood of the
readings; median wall time per predict and per update. For the moment predictor against
Monte Carlo (:func:`predictor_vs_mc`): the mean error over its standard error, the
relative covariance error and the NEES of the Monte Carlo samples against the predicted
Gaussian.

Why the bounds: for a consistent estimator the error e = x - x̂ at a time is N(0, P), so
NEES = eᵀ P⁻¹ e ~ χ²(n), and the sum over N independent runs is χ²(nN); ANEES = that sum
over N. The test at each time has level 95%, so a consistent filter has about 95% of its
time steps inside (fewer if the runs are few and the times strongly correlated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, Array

__all__ = [
    "ConsistencyStats",
    "EstimatorMetrics",
    "PredictorCheck",
    "chi2_bounds",
    "consistency",
    "evaluate",
    "nees",
    "predictor_vs_mc",
    "rmse",
]


def chi2_bounds(dim: int, n_runs: int | npt.ArrayLike, level: float = 0.95
                ) -> tuple[Any, Any]:
    """Two-sided bounds of an average of ``n_runs`` independent χ²(dim) values.

    ``chi2.ppf([(1 - level)/2, (1 + level)/2], dim · n_runs) / n_runs`` (SPEC §6);
    ``n_runs`` may be an array (one count per time step).
    """
    if dim < 1:
        raise ValueError(f"dim must be >= 1, got {dim}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = np.asarray(n_runs, dtype=np.float64)
    if np.any(n < 1):
        raise ValueError(f"n_runs must be >= 1, got {n_runs}")
    a = (1.0 - level) / 2.0
    lo = stats.chi2.ppf(a, dim * n) / n
    hi = stats.chi2.ppf(1.0 - a, dim * n) / n
    if n.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


def rmse(x_est: npt.ArrayLike, x_true: npt.ArrayLike) -> tuple[Array, float]:
    """Root-mean-square error over all leading axes (runs, times).

    Returns:
        (per state, shape (6,); total = sqrt of the mean squared error norm, i.e.
        sqrt(Σ_i rmse_i²); it mixes m/s and rad/s, read it per state for physics).
    """
    e = np.asarray(x_est, dtype=np.float64) - np.asarray(x_true, dtype=np.float64)
    if e.shape[-1] != STATE_DIM:
        raise ValueError(f"states must have last axis 6, got shape {e.shape}")
    mse = np.mean(e.reshape(-1, STATE_DIM) ** 2, axis=0)
    return np.sqrt(mse), float(np.sqrt(np.sum(mse)))


def nees(x_est: npt.ArrayLike, P: npt.ArrayLike, x_true: npt.ArrayLike) -> Array:
    """Normalized estimation error squared (x - x̂)ᵀ P⁻¹ (x - x̂), batched.

    Args:
        x_est: estimates (..., n).
        P: covariances (..., n, n), positive definite.
        x_true: true states (..., n).

    Returns:
        NEES values, shape (...).

    Raises:
        ValueError: a covariance is not positive definite.
    """
    e = np.asarray(x_true, dtype=np.float64) - np.asarray(x_est, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    if P.shape != (*e.shape, e.shape[-1]):
        raise ValueError(f"P must have shape {(*e.shape, e.shape[-1])}, got {P.shape}")
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise ValueError("P must be positive definite for NEES") from None
    w = np.linalg.solve(L, e[..., None])[..., 0]
    return np.sum(w * w, axis=-1)


@dataclass(frozen=True)
class ConsistencyStats:
    """Averaged normalized errors against their χ² bounds.

    Attributes:
        dim: degrees of freedom of one value (states or measurement dimension).
        n_runs: runs averaged per step (N), or the smallest count if some were missing.
        average: the average over runs at each step (ANEES or ANIS), shape (K,).
        lower, upper: the two-sided bounds at each step, shape (K,).
        mean: the average over steps of ``average``.
        fraction_inside: share of steps with lower ≤ average ≤ upper.
        missing: values left out because they were not finite (failed updates).
    """

    dim: int
    n_runs: int
    average: Array
    lower: Array
    upper: Array
    mean: float
    fraction_inside: float
    missing: int

    def as_dict(self, full: bool = False) -> dict[str, Any]:
        out: dict[str, Any] = {
            "dim": self.dim, "n_runs": self.n_runs, "mean": self.mean,
            "bounds": [float(self.lower.min()), float(self.upper.max())]
            if self.lower.size else [],
            "fraction_inside": self.fraction_inside, "missing": self.missing,
        }
        if full:
            out["average"] = self.average.tolist()
        return out


def consistency(values: npt.ArrayLike, dim: int, level: float = 0.95) -> ConsistencyStats:
    """ANEES/ANIS of normalized squared errors ``values`` (N runs, K steps).

    Non-finite entries (a failed update has NaN NIS) are left out and counted; the bounds
    at each step use the number of finite values there.
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2:
        raise ValueError(f"values must have shape (runs, steps), got {v.shape}")
    finite = np.isfinite(v)
    count = finite.sum(axis=0)
    if v.shape[1] == 0:
        empty = np.zeros(0)
        return ConsistencyStats(dim, v.shape[0], empty, empty, empty, math.nan, math.nan, 0)
    if np.any(count == 0):
        raise ValueError("a step has no finite value in any run")
    avg = np.where(finite, v, 0.0).sum(axis=0) / count
    lo, hi = chi2_bounds(dim, count, level)
    inside = (avg >= lo) & (avg <= hi)
    return ConsistencyStats(dim=dim, n_runs=int(count.min()), average=avg, lower=lo,
                            upper=hi, mean=float(avg.mean()),
                            fraction_inside=float(inside.mean()),
                            missing=int(v.size - finite.sum()))


@dataclass(frozen=True)
class EstimatorMetrics:
    """The metrics of one estimator on one truth set (SPEC §6).

    Attributes:
        name: estimator label.
        rmse: per state (6,), over runs and evaluation times.
        rmse_total: sqrt(Σ rmse_i²).
        nees: ANEES statistics over the evaluation times (dim 6).
        nis: per sensor, ANIS statistics over that sensor's updates.
        log_likelihood: total log-likelihood of all readings, averaged over runs.
        predict_wall_median, update_wall_median: median wall time of one step, s
            (None if there was none).
        repairs, failures: totals over the runs.
    """

    name: str
    rmse: Array
    rmse_total: float
    nees: ConsistencyStats
    nis: dict[str, ConsistencyStats]
    log_likelihood: float
    predict_wall_median: float | None
    update_wall_median: float | None
    repairs: int
    failures: int

    def as_dict(self, full: bool = False) -> dict[str, Any]:
        """Plain-Python summary (JSON-ready; ``full`` adds the per-step averages)."""
        return {
            "name": self.name,
            "rmse": dict(zip(STATE_NAMES, (float(v) for v in self.rmse))),
            "rmse_total": self.rmse_total,
            "anees": self.nees.as_dict(full),
            "anis": {k: v.as_dict(full) for k, v in self.nis.items()},
            "log_likelihood": self.log_likelihood,
            "predict_wall_median_s": self.predict_wall_median,
            "update_wall_median_s": self.update_wall_median,
            "repairs": self.repairs,
            "failures": self.failures,
        }


def evaluate(runs: Any, truth: Any, level: float = 0.95, t_min: float = 0.0
             ) -> EstimatorMetrics:
    """Metrics of an :class:`~auv_gym.estimators.runner.EstimatorRuns` on its truth set.

    Args:
        runs: the estimator's runs (x, P at the truth's evaluation times).
        truth: the :class:`~auv_gym.estimators.truth.TruthSet` they ran on.
        level: the two-sided level of the χ² bounds (0.95 in SPEC §6).
        t_min: score RMSE and NEES only at evaluation times >= t_min (e.g. to leave out
            the transient from the prior); NIS, log-likelihood and timings use all steps.
            Failed updates (NaN NIS) are left out of ANIS and counted there; their
            log-likelihood counts as 0 and the failures are reported.
    """
    if runs.x.shape != truth.states.shape:
        raise ValueError(f"runs ({runs.x.shape}) and truth ({truth.states.shape}) differ "
                         "in shape")
    keep = np.asarray(runs.times) >= float(t_min) - 1e-9
    if not np.any(keep):
        raise ValueError(f"t_min = {t_min} leaves no evaluation time")
    x, P, xt = runs.x[:, keep], runs.P[:, keep], truth.states[:, keep]
    per_state, total = rmse(x, xt)
    ne = consistency(nees(x, P, xt), STATE_DIM, level)
    nis = {k: consistency(v, runs.sensor_dims[k], level) for k, v in runs.nis.items()}
    if runs.log_likelihood:
        ll_all = np.concatenate([v for v in runs.log_likelihood.values()], axis=1)
        ll = float(np.mean(np.sum(np.where(np.isfinite(ll_all), ll_all, 0.0), axis=1)))
    else:
        ll = 0.0

    def med(a: Array) -> float | None:
        return float(np.median(a)) if a.size else None

    return EstimatorMetrics(
        name=runs.name, rmse=per_state, rmse_total=total, nees=ne, nis=nis,
        log_likelihood=ll, predict_wall_median=med(runs.predict_wall),
        update_wall_median=med(runs.update_wall), repairs=int(runs.repairs.sum()),
        failures=int(runs.failures.sum()),
    )


@dataclass(frozen=True)
class PredictorCheck:
    """A predicted Gaussian N(m(t), P(t)) against Monte Carlo samples at the same times.

    Attributes:
        mean_z: (x̄_MC - m) / (s_MC / √M) per time and state, (T, 6): ~N(0, 1) if right.
        rel_cov_error: ‖C_MC - P‖_F / ‖P‖_F per time, (T,); its sampling floor is about
            sqrt((tr P)² + ‖P‖_F²)/(‖P‖_F √M).
        nees: average NEES of the samples against N(m, P) per time, (T,): n if right.
        nees_lower, nees_upper: its 95% χ² bounds (dim 6, M samples).
        n_samples: M.
        rel_var_error: (C_MC,ii - P_ii) / P_ii per time and state, (T, 6): where the
            closure's variances depart (sampling error about √(2/M)).
    """

    mean_z: Array
    rel_cov_error: Array
    nees: Array
    nees_lower: float
    nees_upper: float
    n_samples: int
    rel_var_error: Array | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "max_abs_mean_z": float(np.max(np.abs(self.mean_z))),
            "max_rel_cov_error": float(np.max(self.rel_cov_error)),
            "nees": self.nees.tolist(),
            "nees_bounds": [self.nees_lower, self.nees_upper],
            "n_samples": self.n_samples,
            **({} if self.rel_var_error is None else
               {"max_abs_rel_var_error": float(np.max(np.abs(self.rel_var_error)))}),
        }


def predictor_vs_mc(mean: npt.ArrayLike, cov: npt.ArrayLike, samples: npt.ArrayLike,
                    level: float = 0.95) -> PredictorCheck:
    """Compare predicted moments with Monte Carlo samples.

    Args:
        mean: predicted means (T, 6).
        cov: predicted covariances (T, 6, 6), positive definite.
        samples: Monte Carlo states (M, T, 6), M >= 2 (batch-first: samples first).
        level: level of the NEES bounds.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    X = np.asarray(samples, dtype=np.float64)
    if X.ndim != 3 or X.shape[1:] != m.shape or m.shape[-1] != STATE_DIM:
        raise ValueError(f"samples must have shape (M, {m.shape[0]}, 6) to match mean "
                         f"{m.shape}, got {X.shape}")
    M = X.shape[0]
    if M < 2:
        raise ValueError(f"need at least 2 samples, got {M}")
    xbar = X.mean(axis=0)
    d = X - xbar
    C = np.einsum("mti,mtj->tij", d, d) / (M - 1)
    se = np.sqrt(np.diagonal(C, axis1=-2, axis2=-1) / M)
    if np.any(se <= 0):
        raise ValueError("samples have zero spread in some state; mean_z is undefined")
    mean_z = (xbar - m) / se
    rel = np.linalg.norm(C - P, axis=(-2, -1)) / np.linalg.norm(P, axis=(-2, -1))
    ne = nees(np.broadcast_to(m, X.shape), np.broadcast_to(P, (*X.shape, STATE_DIM)),
              X).mean(axis=0)
    lo, hi = chi2_bounds(STATE_DIM, M, level)
    var_p = np.diagonal(P, axis1=-2, axis2=-1)
    rel_var = (np.diagonal(C, axis1=-2, axis2=-1) - var_p) / var_p
    return PredictorCheck(mean_z=mean_z, rel_cov_error=rel, nees=ne, nees_lower=lo,
                          nees_upper=hi, n_samples=M, rel_var_error=rel_var)
