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
Rerun recordings) and :mod:`auv_gym.estimators.timing` its UKF speed ratio. Where a
sensor is biased (the ``gyro-bias`` scenario), :func:`make_estimator` wraps the EKFs, the
UKF and the CKF in :class:`~auv_gym.estimators.augmented.BiasAugmented`, which estimates
the bias in an augmented state.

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

from typing import Any

#: Every public name, imported from its module on first use (the modules load numba,
#: filterpy and scipy): ``auv-gym --help`` and ``predict`` stay light.
_LAZY = {
    "BatchedUKF": "auv_gym.estimators.ukf",
    "BiasAugmented": "auv_gym.estimators.augmented",
    "BenchmarkResult": "auv_gym.estimators.bench",
    "ConsistencyStats": "auv_gym.estimators.metrics",
    "ContinuousDiscreteEKF": "auv_gym.estimators.ekf",
    "ESTIMATORS": "auv_gym.estimators.bench",
    "Estimator": "auv_gym.estimators.base",
    "EstimatorMetrics": "auv_gym.estimators.metrics",
    "EstimatorRuns": "auv_gym.estimators.runner",
    "FilterRun": "auv_gym.estimators.runner",
    "Innovation": "auv_gym.estimators.base",
    "MomentPredictor": "auv_gym.estimators.predictor",
    "ParticleFilter": "auv_gym.estimators.particle",
    "PredictorCheck": "auv_gym.estimators.metrics",
    "RaoBlackwellizedPF": "auv_gym.estimators.rbpf",
    "ReferenceScore": "auv_gym.estimators.metrics",
    "SCENARIOS": "auv_gym.estimators.truth",
    "SDEEnsembleKF": "auv_gym.estimators.ensemble",
    "Scenario": "auv_gym.estimators.truth",
    "TruthSet": "auv_gym.estimators.truth",
    "benchmark": "auv_gym.estimators.bench",
    "chi2_bounds": "auv_gym.estimators.metrics",
    "consistency": "auv_gym.estimators.metrics",
    "evaluate": "auv_gym.estimators.metrics",
    "innovation_stats": "auv_gym.estimators.base",
    "make_estimator": "auv_gym.estimators.bench",
    "metrics_table": "auv_gym.estimators.bench",
    "nees": "auv_gym.estimators.metrics",
    "predictor_check": "auv_gym.estimators.bench",
    "predictor_vs_mc": "auv_gym.estimators.metrics",
    "repair_psd": "auv_gym.estimators.safety",
    "rmse": "auv_gym.estimators.metrics",
    "run_estimator": "auv_gym.estimators.runner",
    "run_filter": "auv_gym.estimators.runner",
    "run_open_loop": "auv_gym.estimators.runner",
    "scenario": "auv_gym.estimators.truth",
    "simulate_truth": "auv_gym.estimators.truth",
    "van_loan": "auv_gym.estimators.ukf",
    "versus_reference": "auv_gym.estimators.metrics",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ESTIMATORS",
    "SCENARIOS",
    "BatchedUKF",
    "BenchmarkResult",
    "BiasAugmented",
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
