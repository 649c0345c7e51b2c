"""Metrics of the estimation benchmark (SPEC §6).

Per scenario and estimator: RMSE per state, of the linear velocity (m/s) and of the angular
velocity (rad/s), reported apart (never summed across units); ANEES (NEES averaged over the N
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
    "ReferenceScore",
    "chi2_bounds",
    "consistency",
    "evaluate",
    "nees",
    "predictor_vs_mc",
    "rmse",
    "versus_reference",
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


def rmse(x_est: npt.ArrayLike, x_true: npt.ArrayLike) -> tuple[Array, float, float]:
    """Root-mean-square error over all leading axes (runs, times).

    Returns:
        (per state, shape (6,); linear = sqrt(E|v - v̂|²) in m/s; angular =
        sqrt(E|ω - ω̂|²) in rad/s). The two are kept apart: a sum would add m/s to rad/s.
    """
    e = np.asarray(x_est, dtype=np.float64) - np.asarray(x_true, dtype=np.float64)
    if e.shape[-1] != STATE_DIM:
        raise ValueError(f"states must have last axis 6, got shape {e.shape}")
    mse = np.mean(e.reshape(-1, STATE_DIM) ** 2, axis=0)
    return np.sqrt(mse), float(np.sqrt(np.sum(mse[:3]))), float(np.sqrt(np.sum(mse[3:])))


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
        rmse_linear: sqrt(E|v - v̂|²), m/s.
        rmse_angular: sqrt(E|ω - ω̂|²), rad/s.
        t_min: the start of the scoring window of RMSE and NEES, s.
        nees: ANEES statistics over the evaluation times (dim 6).
        nis: per sensor, ANIS statistics over that sensor's updates.
        log_likelihood: total log-likelihood of all readings, averaged over runs.
        predict_wall_median, update_wall_median: median wall time of one step, s
            (None if there was none).
        repairs, failures: totals over the runs.
        per_run: per run (N,), over the scored times: ``mse_linear`` (mean |v - v̂|²),
            ``mse_angular`` (mean |ω - ω̂|²) and ``nees`` (mean NEES); the samples of the
            paired comparisons (:mod:`auv_gym.estimators.paired`).
    """

    name: str
    rmse: Array
    rmse_linear: float
    rmse_angular: float
    nees: ConsistencyStats
    nis: dict[str, ConsistencyStats]
    log_likelihood: float
    predict_wall_median: float | None
    update_wall_median: float | None
    repairs: int
    failures: int
    t_min: float = 0.0
    per_run: dict[str, Array] | None = None

    def as_dict(self, full: bool = False) -> dict[str, Any]:
        """Plain-Python summary (JSON-ready; ``full`` adds the per-step averages)."""
        return {
            "name": self.name,
            "rmse": dict(zip(STATE_NAMES, (float(v) for v in self.rmse))),
            "rmse_linear": self.rmse_linear,
            "rmse_angular": self.rmse_angular,
            "t_min": self.t_min,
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
        t_min: score RMSE and NEES only at evaluation times >= t_min (the benchmark
            starts after the first full set of readings,
            :func:`~auv_gym.estimators.truth.default_t_min`, so the prior draw at t = 0
            does not dominate); NIS, log-likelihood and timings use all steps.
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
    per_state, lin, ang = rmse(x, xt)
    ne_all = nees(x, P, xt)
    ne = consistency(ne_all, STATE_DIM, level)
    e2 = (x - xt) ** 2
    per_run = {"mse_linear": np.mean(np.sum(e2[..., :3], axis=-1), axis=1),
               "mse_angular": np.mean(np.sum(e2[..., 3:], axis=-1), axis=1),
               "nees": np.mean(ne_all, axis=1)}
    nis = {k: consistency(v, runs.sensor_dims[k], level) for k, v in runs.nis.items()}
    if runs.log_likelihood:
        ll_all = np.concatenate([v for v in runs.log_likelihood.values()], axis=1)
        ll = float(np.mean(np.sum(np.where(np.isfinite(ll_all), ll_all, 0.0), axis=1)))
    else:
        ll = 0.0

    def med(a: Array) -> float | None:
        return float(np.median(a)) if a.size else None

    return EstimatorMetrics(
        name=runs.name, rmse=per_state, rmse_linear=lin, rmse_angular=ang, nees=ne, nis=nis,
        log_likelihood=ll, predict_wall_median=med(runs.predict_wall),
        update_wall_median=med(runs.update_wall), repairs=int(runs.repairs.sum()),
        failures=int(runs.failures.sum()), t_min=float(t_min), per_run=per_run,
    )


@dataclass(frozen=True)
class ReferenceScore:
    """An estimator's belief against the reference posterior N(x_ref, P_ref) on the same
    runs (the RBPF with many particles: exact as they grow), not against the truth.

    Attributes:
        mean_sigma: mean over runs and scored times of
            sqrt((x - x_ref)ᵀ P_ref⁻¹ (x - x_ref)): how far the estimate is from the
            posterior mean, in posterior standard deviations (multivariate; 0 = same).
        max_sigma: the largest such distance.
        cov_ratio: mean of tr(P_ref⁻¹ P) / 6 (1 = same size; > 1 wider than the
            posterior, < 1 overconfident relative to it).
        cov_ratio_linear, cov_ratio_angular: the same for the v and ω blocks alone
            (tr(P_ref,vv⁻¹ P_vv) / 3, …).
    """

    mean_sigma: float
    max_sigma: float
    cov_ratio: float
    cov_ratio_linear: float
    cov_ratio_angular: float

    def as_dict(self) -> dict[str, Any]:
        return {"mean_sigma": self.mean_sigma, "max_sigma": self.max_sigma,
                "cov_ratio": self.cov_ratio, "cov_ratio_linear": self.cov_ratio_linear,
                "cov_ratio_angular": self.cov_ratio_angular}


def _trace_ratio(P: Array, P_ref: Array) -> float:
    n = P.shape[-1]
    X = np.linalg.solve(P_ref, P)
    return float(np.mean(np.trace(X, axis1=-2, axis2=-1)) / n)


def versus_reference(runs: Any, ref: Any, t_min: float = 0.0) -> ReferenceScore:
    """Score ``runs`` (an EstimatorRuns) against the reference posterior ``ref`` (the
    same truth runs and times) from ``t_min`` on (:class:`ReferenceScore`)."""
    if runs.x.shape != ref.x.shape:
        raise ValueError(f"runs ({runs.x.shape}) and reference ({ref.x.shape}) differ in shape")
    keep = np.asarray(runs.times) >= float(t_min) - 1e-9
    if not np.any(keep):
        raise ValueError(f"t_min = {t_min} leaves no evaluation time")
    x, P = runs.x[:, keep], runs.P[:, keep]
    xr, Pr = ref.x[:, keep], ref.P[:, keep]
    d = np.sqrt(nees(xr, Pr, x))
    return ReferenceScore(
        mean_sigma=float(np.mean(d)), max_sigma=float(np.max(d)),
        cov_ratio=_trace_ratio(P, Pr),
        cov_ratio_linear=_trace_ratio(P[..., :3, :3], Pr[..., :3, :3]),
        cov_ratio_angular=_trace_ratio(P[..., 3:, 3:], Pr[..., 3:, 3:]))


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
