"""The data of the estimation benchmark report: what a run of one scenario keeps
(:class:`ScenarioReport`, :class:`ExampleRun`), the long-horizon closure check
(:class:`ClosureReport`, :class:`ExactComparison`) and the report's constants.

Produced by :mod:`auv_gym.estimators.report`; turned into rows, JSON and Markdown by
:mod:`auv_gym.estimators.report_tables` and into plots and recordings by
:mod:`auv_gym.estimators.report_files`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import Array
from auv_gym.estimators.bench import ESTIMATORS, BenchmarkResult
from auv_gym.estimators.metrics import EstimatorMetrics, PredictorCheck
from auv_gym.estimators.truth import Scenario

#: Estimators run open-loop (once, readings scored against the one belief): the registry's
#: open-loop entries (a new predictor is one registry line with ``open_loop=True``).
OPEN_LOOP = tuple(k for k, v in ESTIMATORS.items() if v.open_loop)
#: The keys every row of :func:`rows` has (the issue's list first).
ROW_KEYS = ("scenario", "estimator", "rmse", "rmse_linear", "rmse_angular", "anees",
            "anees_bounds", "frac_in_bounds", "anis", "us_per_predict", "us_per_update",
            "n_runs", "t_min", "anis_bounds", "anis_frac_in_bounds", "log_likelihood",
            "repairs", "failures", "vs_reference")
#: Default times of the long-horizon closure check (the paper's tables 1-3).
CLOSURE_TIMES = (25.0, 50.0, 75.0, 100.0)
#: Scenarios with the paper's section-4 setting (additive noise, tau = 0) that the closure
#: check is run for.
CLOSURE_SCENARIOS = ("paper-low", "paper-high", "rough-sea")


@dataclass(frozen=True)
class ExampleRun:
    """One run (index ``run``) of every estimator, for the Rerun recording.

    Attributes:
        run: the run's index in the truth set.
        times: evaluation times (T,).
        truth: true states (T, 6).
        x, P: per estimator, the belief at ``times``, (T, 6) and (T, 6, 6).
        nees: per estimator, NEES of this run at ``times``, (T,).
        nis: per estimator and sensor, NIS of this run's updates, (K,).
        sensor_times: per sensor, its update instants (K,).
        sensor_dims: per sensor, its measurement dimension.
    """

    run: int
    times: Array
    truth: Array
    x: dict[str, Array]
    P: dict[str, Array]
    nees: dict[str, Array]
    nis: dict[str, dict[str, Array]]
    sensor_times: dict[str, Array]
    sensor_dims: dict[str, int]


@dataclass(frozen=True)
class ScenarioReport:
    """Everything the benchmark reports about one scenario.

    Attributes:
        result: the metrics per estimator (same truth runs).
        times: evaluation times (T,).
        rmse_t: per estimator, the RMSE over runs at each time, per state, (T, 6).
        example: run 0 of every estimator.
        check: the predictor against Monte Carlo from the scenario's prior at
            ``check_times`` (None if not asked).
        check_times: its times.
        wall_s: seconds spent on this scenario's estimators.
    """

    result: BenchmarkResult
    times: Array
    rmse_t: dict[str, Array]
    example: ExampleRun
    check: PredictorCheck | None
    check_times: Array
    wall_s: float

    @property
    def scenario(self) -> Scenario:
        return self.result.scenario

    @property
    def metrics(self) -> dict[str, EstimatorMetrics]:
        return self.result.metrics


@dataclass(frozen=True)
class ExactComparison:
    """The closure (eq. 5) and Monte Carlo against the exact moments (SPEC §8).

    Per output time the exact solver reached (``times``) and state: ``closure_rel_var``
    = P_closure,ii / P_exact,ii - 1 (the closure's own error, free of sampling noise),
    ``mc_var_z`` = (C_MC,ii - P_exact,ii) / SE with SE = P_exact,ii √(2/(M-1)) (≈ N(0,1)
    if the Monte Carlo is right), ``exact_rel_error`` the solver's own error estimate
    relative to the variance, and ``resolved`` where it is below 0.1% on every variance
    (elsewhere the exact column is not to be trusted). ``failure`` says why the solver
    stopped before the last time, if it did.
    """

    times: Array
    closure_rel_var: Array
    mc_var_z: Array
    exact_rel_error: Array
    resolved: npt.NDArray[np.bool_]
    failure: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"times": self.times.tolist(), "closure_rel_var": self.closure_rel_var.tolist(),
                "mc_var_z": self.mc_var_z.tolist(),
                "exact_rel_error": self.exact_rel_error.tolist(),
                "resolved": self.resolved.tolist(), "failure": self.failure}


#: Largest relative error estimate of the exact solver for its column to count as resolved.
EXACT_RESOLVED = 1e-3


@dataclass(frozen=True)
class ClosureReport:
    """The predictor against Monte Carlo from a known initial state over a long horizon,
    and both against the exact Fokker–Planck moments (``exact``; None if not computed)."""

    scenario: Scenario
    times: Array
    check: PredictorCheck
    dt: float
    exact: ExactComparison | None = None
