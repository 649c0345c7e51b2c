"""Estimators of the benchmark (SPEC §6) and their metrics.

All estimators share one interface (:class:`Estimator`: ``reset``, ``predict_to``,
``update``, attributes ``x``, ``P``) and run on the same truth paths
(:func:`simulate_truth`) through :func:`run_estimator`; :func:`evaluate` turns the runs
into the metrics. :func:`make_estimator` builds any of them by name for a scenario.

==============  ==========================================================================
``predictor``   the paper's moment predictor, eq. 5a/5b, no observations
``ekf2``        continuous-discrete EKF, predict = eq. 5a/5b (second-order mean term)
``ekf1``        the same without the second-order mean term
``ukf``         filterpy UKF, batched sigma-point flow, Van Loan Q
``enkf``        filterpy EnKF with members propagated as SDE sample paths (reference)
==============  ==========================================================================
"""

from __future__ import annotations

from typing import Any

from auv_gym.estimators.base import Estimator, Innovation, innovation_stats
from auv_gym.estimators.ekf import ContinuousDiscreteEKF
from auv_gym.estimators.ensemble import SDEEnsembleKF
from auv_gym.estimators.metrics import (
    ConsistencyStats,
    EstimatorMetrics,
    PredictorCheck,
    chi2_bounds,
    consistency,
    evaluate,
    nees,
    predictor_vs_mc,
    rmse,
)
from auv_gym.estimators.predictor import MomentPredictor
from auv_gym.estimators.runner import EstimatorRuns, FilterRun, run_estimator, run_filter
from auv_gym.estimators.safety import repair_psd
from auv_gym.estimators.truth import SCENARIOS, Scenario, TruthSet, scenario, simulate_truth
from auv_gym.estimators.ukf import BatchedUKF, van_loan

#: Estimator names accepted by :func:`make_estimator`, in report order.
ESTIMATORS = ("predictor", "ekf2", "ekf1", "ukf", "enkf")


def make_estimator(name: str, sc: Scenario, **options: Any) -> Estimator:
    """Build the estimator ``name`` (one of :data:`ESTIMATORS`) for scenario ``sc``.

    The estimator is told the scenario's true model (vehicle, noise, tau); ``options``
    go to its constructor (e.g. ``n_members``, ``seed`` for ``enkf``).
    """
    args = (sc.params, sc.noise, sc.tau_array)
    if name == "predictor":
        return MomentPredictor(*args, **options)
    if name == "ekf2":
        return ContinuousDiscreteEKF(*args, second_order=True, **options)
    if name == "ekf1":
        return ContinuousDiscreteEKF(*args, second_order=False, **options)
    if name == "ukf":
        return BatchedUKF(*args, **options)
    if name == "enkf":
        return SDEEnsembleKF(*args, **options)
    raise ValueError(f"unknown estimator {name!r}; known: {', '.join(ESTIMATORS)}")


__all__ = [
    "ESTIMATORS",
    "SCENARIOS",
    "BatchedUKF",
    "ConsistencyStats",
    "ContinuousDiscreteEKF",
    "Estimator",
    "EstimatorMetrics",
    "EstimatorRuns",
    "FilterRun",
    "Innovation",
    "MomentPredictor",
    "PredictorCheck",
    "SDEEnsembleKF",
    "Scenario",
    "TruthSet",
    "chi2_bounds",
    "consistency",
    "evaluate",
    "innovation_stats",
    "make_estimator",
    "nees",
    "predictor_vs_mc",
    "repair_psd",
    "rmse",
    "run_estimator",
    "run_filter",
    "scenario",
    "simulate_truth",
    "van_loan",
]
