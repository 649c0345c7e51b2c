"""One call per scenario for the estimation benchmark (the ``auv-gym bench estimators``
command is meant to be a thin layer over :func:`benchmark` and :func:`predictor_check`).

:func:`benchmark` draws the truth runs of a scenario once and runs every requested
estimator on the same runs; :func:`predictor_check` compares the moment predictor with
Monte Carlo samples of the SDE. Both return objects with ``as_dict()`` (JSON-ready) and
:func:`metrics_table` renders a Markdown table.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, STATE_NAMES
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.ekf import ContinuousDiscreteEKF
from auv_gym.estimators.ensemble import SDEEnsembleKF
from auv_gym.estimators.metrics import EstimatorMetrics, PredictorCheck, evaluate, predictor_vs_mc
from auv_gym.estimators.predictor import MomentPredictor
from auv_gym.estimators.runner import run_estimator
from auv_gym.estimators.truth import Scenario, TruthSet, simulate_truth
from auv_gym.estimators.ukf import BatchedUKF
from auv_gym.integrators import sample_paths
from auv_gym.moments import predict
from auv_gym.sensors import SensorSuite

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


@dataclass(frozen=True)
class BenchmarkResult:
    """Every estimator's metrics on one scenario's truth runs.

    Attributes:
        scenario: the scenario.
        n_runs: N.
        seed: the truth seed.
        metrics: per estimator name, its :class:`EstimatorMetrics`, in run order.
    """

    scenario: Scenario
    n_runs: int
    seed: int | None
    metrics: dict[str, EstimatorMetrics]

    def as_dict(self, full: bool = False) -> dict[str, Any]:
        return {
            "scenario": self.scenario.name,
            "n_runs": self.n_runs,
            "seed": self.seed,
            "t_end": self.scenario.t_end,
            "sensors": list(self.scenario.sensors.names),
            "estimators": {k: v.as_dict(full) for k, v in self.metrics.items()},
        }


def prepare_truth(sc: Scenario, estimators: Sequence[str], n_runs: int, seed: int,
                  truth: TruthSet | None) -> TruthSet:
    """Check the estimator names and return the truth runs to score them on: ``truth`` if
    given (it must belong to ``sc``), else ``n_runs`` fresh runs drawn with ``seed``."""
    unknown = [e for e in estimators if e not in ESTIMATORS]
    if unknown:
        raise ValueError(f"unknown estimator(s) {unknown}; known: {', '.join(ESTIMATORS)}")
    if truth is None:
        return simulate_truth(sc, n_runs, seed=seed)
    if truth.scenario != sc:
        raise ValueError("truth was drawn for another scenario")
    return truth


def benchmark(sc: Scenario, estimators: Sequence[str] = ESTIMATORS, n_runs: int = 20,
              seed: int | None = 0, options: dict[str, dict[str, Any]] | None = None,
              sensors: SensorSuite | None = None, truth: TruthSet | None = None,
              t_min: float = 0.0) -> BenchmarkResult:
    """Run the named estimators on the same ``n_runs`` truth runs of ``sc``.

    Args:
        sc: the scenario.
        estimators: names from :data:`ESTIMATORS`.
        n_runs: truth runs N (ignored if ``truth`` is given).
        seed: truth seed.
        options: per estimator name, constructor options.
        sensors: a sub-suite of the scenario's sensors to use (e.g. one switched off);
            default all.
        truth: reuse already drawn truth runs of ``sc``.
        t_min: score RMSE/NEES from this time on (see :func:`evaluate`).
    """
    truth = prepare_truth(sc, estimators, n_runs, seed, truth)
    opts = options or {}
    out: dict[str, EstimatorMetrics] = {}
    for name in estimators:
        est = make_estimator(name, sc, **opts.get(name, {}))
        out[name] = evaluate(run_estimator(est, truth, sensors=sensors), truth, t_min=t_min)
    return BenchmarkResult(scenario=sc, n_runs=truth.n_runs, seed=truth.seed, metrics=out)


def metrics_table(result: BenchmarkResult) -> str:
    """Markdown table: RMSE per state and total, ANEES (mean, share inside), ANIS per
    sensor, log-likelihood, median µs per predict / update, repairs."""
    sensors = list(result.scenario.sensors.names)
    head = (["estimator"] + [f"RMSE {n}" for n in STATE_NAMES] + ["RMSE total", "ANEES",
            "in 95%"] + [f"ANIS {s}" for s in sensors]
            + ["log-lik", "µs/predict", "µs/update", "repairs"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def us(v: float | None) -> str:
        return "–" if v is None else f"{v * 1e6:.0f}"

    for name, m in result.metrics.items():
        anis = [f"{m.nis[s].mean:.2f}" if s in m.nis and math.isfinite(m.nis[s].mean)
                else "–" for s in sensors]
        row = ([name] + [f"{v:.2e}" for v in m.rmse] + [f"{m.rmse_total:.2e}",
               f"{m.nees.mean:.2f}", f"{100 * m.nees.fraction_inside:.0f}%"] + anis
               + [f"{m.log_likelihood:.1f}", us(m.predict_wall_median),
                  us(m.update_wall_median), str(m.repairs)])
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def predictor_check(sc: Scenario, times: npt.ArrayLike, n_paths: int = 4000,
                    seed: int | None = 0, dt: float = 0.01, scheme: str = "sra",
                    second_order: bool = True, P0: npt.ArrayLike | None = None,
                    backend: str = "numpy") -> PredictorCheck:
    """The moment predictor (eq. 5, from N(m0, P0)) against Monte Carlo of the SDE.

    Initial states x0 ~ N(m0, P0) per path; paths by
    :func:`auv_gym.integrators.sample_paths`; metrics by
    :func:`~auv_gym.estimators.metrics.predictor_vs_mc` at ``times`` (all > 0 unless P0 is
    positive definite, which the scenarios' is).

    Args:
        P0: the initial covariance instead of the scenario's (positive semi-definite;
            0 is the paper's known initial state, section 4).
        backend: of :func:`~auv_gym.integrators.sample_paths` ("numpy" or "numba").
    """
    t = np.asarray(times, dtype=np.float64)
    P_init = sc.P0 if P0 is None else np.asarray(P0, dtype=np.float64)
    if P_init.shape != (STATE_DIM, STATE_DIM) or not np.all(np.isfinite(P_init)):
        raise ValueError(f"P0 must be a finite 6×6 matrix, got shape {P_init.shape}")
    try:
        root = np.linalg.cholesky(P_init)
    except np.linalg.LinAlgError:  # singular (e.g. 0): a symmetric square root
        lam, V = np.linalg.eigh(0.5 * (P_init + P_init.T))
        if lam.min() < -1e-12 * max(1.0, float(np.abs(lam).max())):
            raise ValueError("P0 must be positive semi-definite") from None
        root = V * np.sqrt(np.clip(lam, 0.0, None))
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    x0 = sc.m0 + rng.standard_normal((n_paths, STATE_DIM)) @ root.T
    path_seed = None if seed is None else int(seed) + 1
    paths = sample_paths(sc.params, sc.noise, x0, sc.tau_array, t, n_paths=n_paths, dt=dt,
                         scheme=scheme, seed=path_seed, backend=backend)
    ref = predict(sc.params, sc.noise, sc.m0, sc.tau_array, t, P0=P_init,
                  second_order=second_order)
    return predictor_vs_mc(ref.mean, ref.cov, np.swapaxes(paths, 0, 1))
