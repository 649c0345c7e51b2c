"""Statistics for RL results over training seeds: the rliable method, on numpy.

Agarwal et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice"
(NeurIPS 2021) recommend, for a handful of training seeds per task:

* the **interquartile mean** (IQM) of the normalized scores of all runs on all tasks
  pooled: the mean of the middle 50%, robust to outlier runs yet more efficient than the
  median;
* **stratified bootstrap** confidence intervals: each resample draws, for every task
  separately, as many runs as that task has, with replacement; the statistic of the
  pooled resample gives one bootstrap value; the 95% interval is the percentile interval
  of those values;
* **performance profiles**: the fraction of runs whose score exceeds τ, averaged over
  tasks, as a function of τ, with the same bootstrap band;
* the **optimality gap** (mean shortfall below a target score γ = 1) and the
  **probability of improvement** P(X > Y) of one method over another.

Their library, ``rliable``, pulls in ``arch`` for the bootstrap and has seen little
maintenance; the method is a few lines of numpy, written out here (the percentile
interval is rliable's default).

Scores are *normalized*: :func:`normalized_score` turns episode returns (negative
costs, the env's reward is ``-cost``) into the best classical controller's mean cost
divided by the agent's cost, so 1 means "as good as the best classical controller" and
higher is better. Scores of one task are an array of shape ``(n_seeds,)`` (one score
per training seed) or ``(n_seeds, n_episodes)`` (then each seed's score is its mean over
episodes); tasks may have different numbers of seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Scores = Mapping[str, npt.ArrayLike]
Statistic = Callable[[Sequence[Array]], Array]

#: Default number of bootstrap resamples (rliable's default is 50,000; 2,000 gives the
#: ends of a 95% interval to about ±0.01 of the interval's width).
REPS = 2000
#: Target score of the optimality gap: the best classical controller.
GAMMA = 1.0


def _per_task(scores: Scores) -> list[Array]:
    """Each task's per-seed scores as a 1-D float array (episodes averaged)."""
    if not isinstance(scores, Mapping) or not scores:
        raise ValueError("scores: expected a non-empty mapping task -> per-seed scores")
    out = []
    for task, s in scores.items():
        a = np.asarray(s, dtype=np.float64)
        if a.ndim == 2:
            a = a.mean(axis=1)
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"scores[{task!r}]: expected shape (n_seeds,) or "
                             f"(n_seeds, n_episodes) with n_seeds >= 1, got {np.shape(s)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"scores[{task!r}]: scores must be finite")
        out.append(a)
    return out


def _trimmed_mean(a: Array) -> Array:
    """Mean of the middle 50% along the last axis (scipy.stats.trim_mean's cut: int(n/4)
    entries off each end), vectorized over the leading axes."""
    n = a.shape[-1]
    cut = int(0.25 * n)
    if cut == 0:
        return a.mean(axis=-1)
    part = np.partition(a, (cut, n - cut - 1), axis=-1)
    return part[..., cut:n - cut].mean(axis=-1)


def iqm(x: npt.ArrayLike) -> float:
    """Interquartile mean: the mean of the middle 50% of ``x`` (all its entries pooled)."""
    a = np.asarray(x, dtype=np.float64).ravel()
    if a.size == 0:
        raise ValueError("iqm: no scores")
    return float(_trimmed_mean(a))


# Aggregates take the per-task runs, each of shape (..., n_task), and return shape (...):
# vectorized over bootstrap resamples.
def aggregate_iqm(tasks: Sequence[Array]) -> Array:
    """IQM of all runs of all tasks pooled."""
    return _trimmed_mean(np.concatenate(tasks, axis=-1))


def aggregate_mean(tasks: Sequence[Array]) -> Array:
    """Mean over tasks of each task's mean score."""
    return np.mean([t.mean(axis=-1) for t in tasks], axis=0)


def aggregate_median(tasks: Sequence[Array]) -> Array:
    """Median over tasks of each task's mean score."""
    return np.median([t.mean(axis=-1) for t in tasks], axis=0)


def aggregate_optimality_gap(tasks: Sequence[Array], gamma: float = GAMMA) -> Array:
    """Mean shortfall below ``gamma`` of all runs pooled: ``mean(max(γ - x, 0))``."""
    return np.mean(np.maximum(gamma - np.concatenate(tasks, axis=-1), 0.0), axis=-1)


def _resamples(tasks: Sequence[Array], reps: int, seed: int) -> list[Array]:
    """Stratified bootstrap indices: for each task, ``(reps, n_task)`` draws of its runs."""
    rng = np.random.default_rng(seed)
    return [t[rng.integers(0, t.size, size=(reps, t.size))] for t in tasks]


def _check_ci_args(reps: int, alpha: float) -> None:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 100:
        raise ValueError(f"reps: expected an integer >= 100, got {reps!r}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha: expected 0 < alpha < 1, got {alpha!r}")


def stratified_bootstrap_ci(scores: Scores, statistic: Statistic = aggregate_iqm, *,
                            reps: int = REPS, alpha: float = 0.05,
                            seed: int = 0) -> tuple[float, float, float]:
    """The statistic of ``scores`` and its ``1 - alpha`` stratified-bootstrap percentile
    interval: ``(point, lo, hi)``. Deterministic for a given ``seed``.

    ``statistic`` maps the per-task runs, each of shape ``(..., n_task)``, to shape
    ``(...)`` (all resamples are evaluated in one call): one of the ``aggregate_*``
    functions of this module or one written the same way."""
    _check_ci_args(reps, alpha)
    tasks = _per_task(scores)
    point = statistic(tasks)
    values = statistic(_resamples(tasks, reps, seed))  # (reps,)
    lo, hi = np.quantile(values, [alpha / 2, 1 - alpha / 2])
    return float(point), float(lo), float(hi)


def performance_profile(scores: Scores, taus: npt.ArrayLike, *, reps: int = REPS,
                        alpha: float = 0.05, seed: int = 0) -> tuple[Array, Array, Array]:
    """Run-score distribution: for each τ, the fraction of runs with score > τ, averaged
    over tasks (each task weighs the same), with its stratified-bootstrap band.
    Returns ``(fraction, lo, hi)``, each of the shape of ``taus``."""
    _check_ci_args(reps, alpha)
    tasks = _per_task(scores)
    tau = np.asarray(taus, dtype=np.float64)
    if tau.ndim != 1 or tau.size == 0 or not np.all(np.isfinite(tau)):
        raise ValueError("taus: expected a non-empty 1-D array of finite thresholds")

    def profile(ts: Sequence[Array]) -> Array:  # ts[k]: (..., n_k) -> (..., len(tau))
        return np.mean([np.mean(t[..., None] > tau, axis=-2) for t in ts], axis=0)

    point = profile(tasks)
    boot = profile(_resamples(tasks, reps, seed))  # (reps, len(tau))
    lo, hi = np.quantile(boot, [alpha / 2, 1 - alpha / 2], axis=0)
    return point, lo, hi


def probability_of_improvement(x: Scores, y: Scores, *, reps: int = REPS,
                               alpha: float = 0.05,
                               seed: int = 0) -> tuple[float, float, float]:
    """P(X > Y): the probability that a run of method X beats a run of method Y on a
    task drawn at random (ties count half: the Mann–Whitney U statistic over
    ``n_x · n_y``, averaged over the tasks both have), with its stratified-bootstrap
    interval (both methods resampled per task). Returns ``(point, lo, hi)``."""
    _check_ci_args(reps, alpha)
    if not isinstance(x, Mapping) or not isinstance(y, Mapping) or set(x) != set(y):
        raise ValueError("probability_of_improvement: x and y must score the same tasks")
    names = sorted(x)
    xs = _per_task({k: x[k] for k in names})
    ys = _per_task({k: y[k] for k in names})

    def p(a: Array, b: Array) -> float:  # Mann-Whitney U / (n_a n_b), by sorting
        b = np.sort(b)
        below = np.searchsorted(b, a, side="left")
        ties = np.searchsorted(b, a, side="right") - below
        return float(np.mean(below + 0.5 * ties) / b.size)

    point = float(np.mean([p(a, b) for a, b in zip(xs, ys, strict=True)]))
    bx, by = _resamples(xs, reps, seed), _resamples(ys, reps, seed + 1)
    boot = np.array([np.mean([p(a[r], b[r]) for a, b in zip(bx, by, strict=True)])
                     for r in range(reps)])
    lo, hi = np.quantile(boot, [alpha / 2, 1 - alpha / 2])
    return point, float(lo), float(hi)


def normalized_score(returns: npt.ArrayLike, reference_returns: npt.ArrayLike) -> Array:
    """Scores of episode ``returns`` against a reference's (the best classical
    controller's): the reference's mean cost divided by each episode's cost, where cost
    = -return. 1 = as good as the reference, 2 = half its cost, 0.5 = twice its cost.

    Raises:
        ValueError: a return is not finite or not negative (a cost must be > 0).
    """
    r = np.asarray(returns, dtype=np.float64)
    ref = np.asarray(reference_returns, dtype=np.float64).ravel()
    for name, a in (("returns", r), ("reference_returns", ref)):
        if a.size == 0 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: expected a non-empty array of finite returns")
        if np.any(a >= 0):
            raise ValueError(f"{name}: returns must be negative (reward = -cost); got "
                             f"max {float(a.max()):g}")
    return -ref.mean() / -r


def summarize(scores_by_method: Mapping[str, Scores], *, taus: npt.ArrayLike | None = None,
              reps: int = REPS, alpha: float = 0.05, seed: int = 0) -> dict[str, Any]:
    """The rliable summary of several methods, JSON-ready.

    ``scores_by_method[method][task]`` are normalized scores (see the module docstring).
    Per method: the number of runs per task, IQM, median, mean and optimality gap, each
    as ``{"value", "lo", "hi"}`` (the ``1 - alpha`` stratified-bootstrap interval), and the
    performance profile on ``taus`` (default: 51 points from 0.5 to 1.5). Every method
    uses the same bootstrap seed, so intervals are comparable and reproducible."""
    if not isinstance(scores_by_method, Mapping) or not scores_by_method:
        raise ValueError("scores_by_method: expected a non-empty mapping method -> scores")
    tau = np.linspace(0.5, 1.5, 51) if taus is None else np.asarray(taus, dtype=np.float64)
    aggregates: dict[str, Statistic] = {"iqm": aggregate_iqm, "median": aggregate_median,
                                        "mean": aggregate_mean,
                                        "optimality_gap": aggregate_optimality_gap}
    out: dict[str, Any] = {"method": "rliable (stratified bootstrap, percentile interval)",
                           "confidence": 1 - alpha, "reps": reps, "seed": seed,
                           "taus": tau.tolist(), "methods": {}}
    for name, scores in scores_by_method.items():
        entry: dict[str, Any] = {"runs": {k: int(np.shape(v)[0]) for k, v in scores.items()}}
        for key, fn in aggregates.items():
            v, lo, hi = stratified_bootstrap_ci(scores, fn, reps=reps, alpha=alpha, seed=seed)
            entry[key] = {"value": v, "lo": lo, "hi": hi}
        frac, lo, hi = performance_profile(scores, tau, reps=reps, alpha=alpha, seed=seed)
        entry["profile"] = {"fraction": frac.tolist(), "lo": lo.tolist(), "hi": hi.tolist()}
        out["methods"][name] = entry
    return out
