"""The estimation benchmark report (``auv-gym bench estimators``): runs, rows, tables,
plots and Rerun recordings.

One :func:`run_scenario` per scenario draws the truth runs once
(:func:`~auv_gym.estimators.truth.simulate_truth`: SDE eq. 3 at a fine step, each sensor
sampled from the paths) and runs every estimator on those same runs; the moment predictor,
whose belief ignores the readings, runs once (:func:`~auv_gym.estimators.runner.run_open_loop`).
It keeps the metrics (:class:`~auv_gym.estimators.bench.BenchmarkResult`), the RMSE and ANEES
at every evaluation time (for the plots) and run 0 of every estimator (for the Rerun
recording). :func:`run_closure` compares the predictor with Monte Carlo over the paper's long
horizon from a known initial state (the paper's section 4: x0 given, P0 = 0, tau = 0),
where the Gaussian closure of eq. 5 departs at high noise.

Scenarios: :mod:`auv_gym.estimators.scenarios` (:data:`BENCH_SCENARIOS`,
:func:`bench_scenario`, re-exported here): the easy ones, where methods agree, and the hard
ones chosen to separate them. With the same seed the sensor subsets ``dvl-only`` and
``gyro-only`` have exactly the ``paper-high`` truth paths and readings (independent random
streams per sensor).

Everything returned is plain data (:mod:`auv_gym.estimators.report_data`); rows, JSON and
Markdown are in :mod:`auv_gym.estimators.report_tables` (:func:`results_document` is the JSON
of the command), plots, recordings and the output folder in
:mod:`auv_gym.estimators.report_files`; all are re-exported here.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.estimators.bench import (
    BenchmarkResult,
    predictor_check,
    prepare_truth,
    reference_runs,
    run_rows,
)
from auv_gym.estimators.metrics import (
    EstimatorMetrics,
    PredictorCheck,
    ReferenceScore,
    evaluate,
    nees,
    versus_reference,
)
from auv_gym.estimators.registry import default_names, resolve_all
from auv_gym.estimators.report_data import (
    CLOSURE_SCENARIOS,
    CLOSURE_TIMES,
    EXACT_RESOLVED,
    OPEN_LOOP,
    ROW_KEYS,
    ClosureReport,
    ExactComparison,
    ExampleRun,
    ScenarioReport,
)
from auv_gym.estimators.report_files import (
    plot_scenario,
    recording_nis,
    write_recording,
    write_report,
)
from auv_gym.estimators.report_tables import (
    benchmark_table,
    check_table,
    exact_table,
    markdown_report,
    paired_rows,
    paired_table,
    results_document,
    row,
    rows,
)
from auv_gym.estimators.runner import EstimatorRuns
from auv_gym.estimators.scenarios import (
    BENCH_SCENARIOS,
    HARD_SCENARIOS,
    RENAMED_SCENARIOS,
    bench_scenario,
)
from auv_gym.estimators.truth import Scenario, TruthSet, default_t_min


def check_times_for(t_end: float) -> Array:
    """Times of the per-scenario predictor check: a quarter, half and all of the horizon."""
    return np.array([0.25, 0.5, 1.0]) * float(t_end)


def _example(runs: EstimatorRuns, truth: TruthSet, run: int) -> dict[str, Any]:
    x, P = runs.x[run], runs.P[run]
    return {"x": x, "P": P, "nees": nees(x, P, truth.states[run]),
            "nis": {k: v[run] for k, v in runs.nis.items()}}


def run_scenario(sc: Scenario, estimators: Sequence[Any] | None = None,
                 n_runs: int = 10, seed: int | None = 0,
                 options: Mapping[str, Mapping[str, Any]] | None = None,
                 check_times: npt.ArrayLike | None = None, mc_paths: int = 4000,
                 mc_dt: float = 0.01, truth: TruthSet | None = None,
                 on_run: Callable[[], object] | None = None, t_min: float | None = None,
                 reference_particles: int = 0, executor: object = "local",
                 ) -> ScenarioReport:
    """Run the estimators on the same ``n_runs`` truth runs of ``sc`` and keep what the
    report needs.

    Args:
        sc: the scenario.
        estimators: names, plug-ins, instances or factories
            (:func:`~auv_gym.estimators.registry.resolve`).
        n_runs: truth runs N (ignored when ``truth`` is given).
        seed: truth seed; the Monte Carlo check and stochastic estimators use their own
            streams derived from it.
        options: per estimator label, constructor options.
        check_times: times of the predictor-vs-Monte-Carlo check (None: no check).
        mc_paths, mc_dt: its sample paths and SDE step.
        truth: already drawn truth runs of ``sc``.
        on_run: called after every estimator run (a progress bar).
        t_min: start of the scoring window (default: after the first full set of
            readings, :func:`~auv_gym.estimators.truth.default_t_min`).
        reference_particles: > 0: run the reference posterior (RBPF with this many
            particles) and score every estimator against it.
        executor: where the estimators' rows run
            (:func:`~auv_gym.estimators.bench.run_rows`); the same numbers.

    Returns:
        The :class:`ScenarioReport` (its ``result`` is what
        :func:`~auv_gym.estimators.bench.benchmark` returns for the same truth).
    """
    if estimators is None:
        estimators = default_names()
    resolved = resolve_all(estimators)
    truth = prepare_truth(sc, estimators, n_runs, seed, truth)
    if t_min is None:
        t_min = default_t_min(sc.sensors)
    opts = options or {}
    metrics: dict[str, EstimatorMetrics] = {}
    rmse_t: dict[str, Array] = {}
    ex: dict[str, dict[str, Any]] = {}
    all_runs: dict[str, EstimatorRuns] = {}
    t0 = time.perf_counter()
    for res, runs in zip(resolved, run_rows(resolved, sc, truth, dict(opts), seed,
                                            on_run=on_run, executor=executor), strict=True):
        all_runs[res.name] = runs
        metrics[res.name] = evaluate(runs, truth, t_min=t_min)
        rmse_t[res.name] = np.sqrt(np.mean((runs.x - truth.states) ** 2, axis=0))
        ex[res.name] = _example(runs, truth, 0)
    ref: dict[str, ReferenceScore] = {}
    if reference_particles > 0:
        r = reference_runs(sc, truth, reference_particles, seed)
        ref = {k: versus_reference(v, r, t_min=t_min) for k, v in all_runs.items()}
    wall = time.perf_counter() - t0
    check = None
    ct = np.zeros(0)
    if check_times is not None:
        ct = np.asarray(check_times, dtype=np.float64)
        check = predictor_check(sc, ct, n_paths=mc_paths, seed=seed, dt=mc_dt,
                                backend="numba", purpose="predictor-check")
    example = ExampleRun(
        run=0, times=truth.times, truth=truth.states[0],
        x={k: v["x"] for k, v in ex.items()}, P={k: v["P"] for k, v in ex.items()},
        nees={k: v["nees"] for k, v in ex.items()}, nis={k: v["nis"] for k, v in ex.items()},
        sensor_times=dict(truth.sensor_times),
        sensor_dims={s.name: s.dim for s in sc.sensors.sensors})
    result = BenchmarkResult(scenario=sc, n_runs=truth.n_runs, seed=truth.seed,
                             metrics=metrics, reference=ref, t_min=float(t_min))
    return ScenarioReport(result=result, times=truth.times, rmse_t=rmse_t, example=example,
                          check=check, check_times=ct, wall_s=wall)


def run_closure(sc: Scenario, times: npt.ArrayLike = CLOSURE_TIMES, n_paths: int = 4000,
                dt: float = 0.01, seed: int | None = 0, exact: bool = True) -> ClosureReport:
    """The predictor (eq. 5) against Monte Carlo from the paper's known initial state, and
    (``exact``) both against the exact Fokker–Planck moments (:func:`exact_comparison`).

    The scenario's model and mean m0 (the paper's x0) with P0 = 0, as in the paper's
    section 4; ``n_paths`` sample paths at step ``dt`` (numba backend).
    """
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or np.any(t <= 0) or not np.all(np.isfinite(t)):
        raise ValueError(f"times must be finite and > 0 (P0 = 0 at t = 0), got {times!r}")
    chk = predictor_check(sc, t, n_paths=n_paths, seed=seed, dt=dt,
                          P0=np.zeros((STATE_DIM, STATE_DIM)), backend="numba",
                          purpose="closure-check")
    return ClosureReport(scenario=sc, times=t, check=chk, dt=float(dt),
                         exact=exact_comparison(sc, t, chk) if exact else None)


def exact_comparison(sc: Scenario, times: Array, chk: PredictorCheck) -> ExactComparison:
    """The closure and the Monte Carlo of ``chk`` against the exact moments (point start)."""
    from auv_gym import fokker_planck
    from auv_gym.moments import ClosureWarning, predict

    m0 = np.asarray(sc.x0_mean, dtype=np.float64)
    ex = fokker_planck.predict(sc.params, sc.noise, m0, sc.tau_array, times, grid_points=0,
                               partial=True)
    k = ex.times.size
    var_x = np.diagonal(ex.cov, axis1=1, axis2=2)
    with warnings.catch_warnings():  # the closure's error is what is measured here
        warnings.simplefilter("ignore", ClosureWarning)
        var_c = np.diagonal(predict(sc.params, sc.noise, m0, sc.tau_array, times).cov,
                            axis1=1, axis2=2)[:k]
    assert chk.rel_var_error is not None
    var_mc = var_c * (1.0 + chk.rel_var_error[:k])
    se = var_x * math.sqrt(2.0 / (chk.n_samples - 1))
    rel_err = np.diagonal(ex.error_cov, axis1=1, axis2=2) / var_x
    return ExactComparison(times=ex.times, closure_rel_var=var_c / var_x - 1.0,
                           mc_var_z=(var_mc - var_x) / se, exact_rel_error=rel_err,
                           resolved=np.all(rel_err < EXACT_RESOLVED, axis=1),
                           failure=ex.failure)


__all__ = [
    "BENCH_SCENARIOS",
    "CLOSURE_SCENARIOS",
    "CLOSURE_TIMES",
    "EXACT_RESOLVED",
    "HARD_SCENARIOS",
    "OPEN_LOOP",
    "RENAMED_SCENARIOS",
    "ROW_KEYS",
    "ClosureReport",
    "ExactComparison",
    "ExampleRun",
    "ScenarioReport",
    "bench_scenario",
    "benchmark_table",
    "check_table",
    "check_times_for",
    "exact_comparison",
    "exact_table",
    "markdown_report",
    "paired_rows",
    "paired_table",
    "plot_scenario",
    "recording_nis",
    "results_document",
    "row",
    "rows",
    "run_closure",
    "run_scenario",
    "write_recording",
    "write_report",
]
