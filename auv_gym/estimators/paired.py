"""Paired comparisons of estimators on the same truth runs (which differences are real).

Every estimator of a scenario runs on the same N truth runs, so two estimators' per-run
scores are paired samples: the run-to-run variation of the truth (most of the spread)
cancels in their difference. Per pair (a, b) and per score of
:attr:`~auv_gym.estimators.metrics.EstimatorMetrics.per_run` (the run's mean |v - v̂|², mean
|ω - ω̂|², mean NEES over the scored times), the paired t-test of scipy
(``scipy.stats.ttest_rel``; the N per-run means are independent across runs, and at
N = 100 their mean is close to normal) gives the p-value of "no difference". The RMSE ratio
is sqrt(mean MSE_a / mean MSE_b) (the table's RMSE over the pooled runs and times).

A difference is called significant at level α after Bonferroni's correction for the
number of tests reported together (``alpha / n_tests``), so a table of many pairs does not
flag chance differences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from auv_gym.estimators.metrics import EstimatorMetrics

#: The per-run scores compared, in table order.
SCORES = ("mse_linear", "mse_angular", "nees")


@dataclass(frozen=True)
class PairedDifference:
    """One score of estimator ``a`` against ``b`` on the same runs.

    Attributes:
        a, b: estimator labels.
        score: a key of :data:`SCORES`.
        mean_a, mean_b: the score's mean over the runs.
        diff, se: mean of the per-run differences a - b and its standard error.
        p_value: two-sided p of the paired t-test (1.0 when every difference is 0).
        n_runs: N.
    """

    a: str
    b: str
    score: str
    mean_a: float
    mean_b: float
    diff: float
    se: float
    p_value: float
    n_runs: int

    @property
    def ratio(self) -> float:
        """RMSE ratio sqrt(mean_a / mean_b) for the MSE scores, ANEES ratio for NEES."""
        r = self.mean_a / self.mean_b if self.mean_b > 0 else math.inf
        return math.sqrt(r) if self.score.startswith("mse") else r

    def as_dict(self) -> dict[str, Any]:
        return {"a": self.a, "b": self.b, "score": self.score, "mean_a": self.mean_a,
                "mean_b": self.mean_b, "diff": self.diff, "se": self.se,
                "p_value": self.p_value, "ratio": self.ratio, "n_runs": self.n_runs}


def paired_difference(a: EstimatorMetrics, b: EstimatorMetrics, score: str
                      ) -> PairedDifference:
    """The paired comparison of one score of ``a`` and ``b`` (same truth runs)."""
    if score not in SCORES:
        raise ValueError(f"score must be one of {', '.join(SCORES)}, got {score!r}")
    if a.per_run is None or b.per_run is None:
        raise ValueError("per-run scores are missing (metrics not from evaluate())")
    xa = np.asarray(a.per_run[score], dtype=np.float64)
    xb = np.asarray(b.per_run[score], dtype=np.float64)
    if xa.shape != xb.shape or xa.ndim != 1 or xa.size < 2:
        raise ValueError(f"paired samples need the same N >= 2 runs, got {xa.shape} and "
                         f"{xb.shape}")
    d = xa - xb
    n = d.size
    se = float(np.std(d, ddof=1) / math.sqrt(n))
    if not np.all(np.isfinite(d)):
        p = math.nan
    elif se == 0.0:
        p = 1.0 if np.all(d == 0) else 0.0
    else:
        p = float(stats.ttest_rel(xa, xb).pvalue)
    return PairedDifference(a=a.name, b=b.name, score=score, mean_a=float(xa.mean()),
                            mean_b=float(xb.mean()), diff=float(d.mean()), se=se,
                            p_value=p, n_runs=n)


def compare_to(metrics: Mapping[str, EstimatorMetrics], baseline: str,
               others: Sequence[str] | None = None) -> list[PairedDifference]:
    """Every score of every other estimator against ``baseline``."""
    if baseline not in metrics:
        raise ValueError(f"baseline {baseline!r} is not among {', '.join(metrics)}")
    names = [k for k in (others if others is not None else metrics) if k != baseline]
    return [paired_difference(metrics[k], metrics[baseline], s) for k in names
            for s in SCORES]


def significant(diffs: Sequence[PairedDifference], alpha: float = 0.05) -> list[bool]:
    """Which differences are significant at ``alpha`` after Bonferroni over ``diffs``."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    k = max(1, len(diffs))
    return [bool(d.p_value < alpha / k) for d in diffs]
