"""Estimators of the benchmark (SPEC §6) and their metrics.

All estimators share one interface (:class:`Estimator`: ``reset``, ``predict_to``,
``update``, attributes ``x``, ``P``) and run on the same truth paths
(:func:`simulate_truth`) through :func:`run_estimator`; :func:`evaluate` turns the runs
into the metrics. :func:`make_estimator` builds any of them by name for a scenario (names
come from the registry :data:`ESTIMATORS`, :mod:`auv_gym.estimators.registry`, which also
resolves plug-ins); :func:`benchmark` does all of it for one scenario (what ``auv-gym bench
estimators`` calls), :func:`predictor_check` compares the predictor with Monte Carlo.
Scenarios, easy and hard, and scenario files: :mod:`auv_gym.estimators.scenarios`.
:mod:`auv_gym.estimators.report` builds that command's report (rows, Markdown, plots,
Rerun recordings) and :mod:`auv_gym.estimators.timing` its UKF speed ratio.

==============  ==========================================================================
``predictor``   the paper's moment predictor, eq. 5a/5b, no observations
``ekf2``        continuous-discrete EKF, predict = eq. 5a/5b (second-order mean term)
``ekf1``        the same without the second-order mean term
``ukf``         filterpy UKF, batched sigma-point flow, Van Loan Q
``enkf``        filterpy EnKF with members propagated as SDE sample paths, inflation
``pf``          particle filter, SDE-propagated particles, regularized rescue step
``rbpf``        Rao-Blackwellised PF (particles on ω, Kalman filters for v): the reference
                (where its own NEES is consistent; see :mod:`auv_gym.estimators.rbpf`)
==============  ==========================================================================
"""

from __future__ import annotations

from auv_gym.estimators.base import Estimator, Innovation, innovation_stats
from auv_gym.estimators.bench import (
    ESTIMATORS,
    BenchmarkResult,
    benchmark,
    make_estimator,
    metrics_table,
    predictor_check,
)
from auv_gym.estimators.ekf import ContinuousDiscreteEKF
from auv_gym.estimators.ensemble import SDEEnsembleKF
from auv_gym.estimators.metrics import (
    ConsistencyStats,
    EstimatorMetrics,
    PredictorCheck,
    ReferenceScore,
    chi2_bounds,
    consistency,
    evaluate,
    nees,
    predictor_vs_mc,
    rmse,
    versus_reference,
)
from auv_gym.estimators.particle import ParticleFilter
from auv_gym.estimators.predictor import MomentPredictor
from auv_gym.estimators.rbpf import RaoBlackwellizedPF
from auv_gym.estimators.runner import (
    EstimatorRuns,
    FilterRun,
    run_estimator,
    run_filter,
    run_open_loop,
)
from auv_gym.estimators.safety import repair_psd
from auv_gym.estimators.truth import SCENARIOS, Scenario, TruthSet, scenario, simulate_truth
from auv_gym.estimators.ukf import BatchedUKF, van_loan

__all__ = [
    "ESTIMATORS",
    "SCENARIOS",
    "BatchedUKF",
    "BenchmarkResult",
    "ConsistencyStats",
    "ContinuousDiscreteEKF",
    "Estimator",
    "EstimatorMetrics",
    "EstimatorRuns",
    "FilterRun",
    "Innovation",
    "MomentPredictor",
    "ParticleFilter",
    "PredictorCheck",
    "RaoBlackwellizedPF",
    "ReferenceScore",
    "SDEEnsembleKF",
    "Scenario",
    "TruthSet",
    "benchmark",
    "chi2_bounds",
    "consistency",
    "evaluate",
    "innovation_stats",
    "make_estimator",
    "metrics_table",
    "nees",
    "predictor_check",
    "predictor_vs_mc",
    "repair_psd",
    "rmse",
    "run_estimator",
    "run_filter",
    "run_open_loop",
    "scenario",
    "simulate_truth",
    "van_loan",
    "versus_reference",
]
