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

Everything returned is plain data; :func:`results_document` is the JSON of the command.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, STATE_UNITS, Array
from auv_gym.estimators.bench import (
    ESTIMATORS,
    BenchmarkResult,
    predictor_check,
    prepare_truth,
    reference_runs,
    run_resolved,
)
from auv_gym.estimators.metrics import (
    EstimatorMetrics,
    PredictorCheck,
    ReferenceScore,
    chi2_bounds,
    evaluate,
    nees,
    versus_reference,
)
from auv_gym.estimators.paired import compare_to, significant
from auv_gym.estimators.registry import default_names, resolve_all
from auv_gym.estimators.runner import EstimatorRuns
from auv_gym.estimators.scenarios import (
    BENCH_SCENARIOS,
    HARD_SCENARIOS,
    RENAMED_SCENARIOS,
    bench_scenario,
)
from auv_gym.estimators.truth import Scenario, TruthSet, default_t_min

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
                 reference_particles: int = 0) -> ScenarioReport:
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
    for res in resolved:
        runs = run_resolved(res, sc, truth, dict(opts.get(res.name, {})), seed,
                            on_run=on_run)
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


# ---------------------------------------------------------------------------------------
# Plain data: rows and the JSON document
# ---------------------------------------------------------------------------------------
def _num(v: float | None) -> float | None:
    """A JSON number, or None for a value that does not exist (e.g. no update at all)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _us(v: float | None) -> float | None:
    return None if v is None else float(v) * 1e6


def row(report: ScenarioReport, name: str) -> dict[str, Any]:
    """One row of the benchmark table (keys :data:`ROW_KEYS`; JSON-ready)."""
    m = report.metrics[name]
    lo, hi = chi2_bounds(STATE_DIM, m.nees.n_runs)
    return {
        "scenario": report.scenario.name,
        "estimator": name,
        "rmse": {s: float(v) for s, v in zip(STATE_NAMES, m.rmse)},
        "rmse_linear": float(m.rmse_linear),
        "rmse_angular": float(m.rmse_angular),
        "anees": float(m.nees.mean),
        "anees_bounds": [lo, hi],
        "frac_in_bounds": float(m.nees.fraction_inside),
        "anis": {k: _num(c.mean) for k, c in m.nis.items()},
        "us_per_predict": _us(m.predict_wall_median),
        "us_per_update": _us(m.update_wall_median),
        "n_runs": report.result.n_runs,
        "t_min": report.result.t_min,
        "anis_bounds": {k: list(chi2_bounds(c.dim, max(c.n_runs, 1))) for k, c in m.nis.items()},
        "anis_frac_in_bounds": {k: _num(c.fraction_inside) for k, c in m.nis.items()},
        "log_likelihood": _num(m.log_likelihood),
        "repairs": int(m.repairs),
        "failures": int(m.failures),
        "vs_reference": (report.result.reference[name].as_dict()
                         if name in report.result.reference else None),
    }


def rows(reports: Sequence[ScenarioReport]) -> list[dict[str, Any]]:
    """All rows, scenario by scenario, estimators in run order."""
    return [row(r, name) for r in reports for name in r.metrics]


def _check_dict(chk: PredictorCheck, times: Array) -> dict[str, Any]:
    rv = chk.rel_var_error
    assert rv is not None
    return {
        "times": times.tolist(),
        "n_samples": chk.n_samples,
        "max_abs_mean_z": np.max(np.abs(chk.mean_z), axis=1).tolist(),
        "mean_z": chk.mean_z.tolist(),
        "rel_cov_error": chk.rel_cov_error.tolist(),
        "rel_var_error": rv.tolist(),
        "nees": chk.nees.tolist(),
        "nees_bounds": [chk.nees_lower, chk.nees_upper],
    }


def predictor_check_rows(reports: Sequence[ScenarioReport]) -> list[dict[str, Any]]:
    """The per-scenario predictor-vs-Monte-Carlo checks (from the scenario's prior)."""
    return [{"scenario": r.scenario.name, "P0": "scenario prior",
             **_check_dict(r.check, r.check_times)} for r in reports if r.check is not None]


def closure_rows(closures: Sequence[ClosureReport]) -> list[dict[str, Any]]:
    """The long-horizon closure checks (P0 = 0)."""
    return [{"scenario": c.scenario.name, "P0": "0 (known x0, the paper's section 4)",
             "dt": c.dt, **_check_dict(c.check, c.times),
             "exact": None if c.exact is None else c.exact.as_dict()} for c in closures]


def paired_baseline(report: ScenarioReport) -> str | None:
    """The estimator the others are compared with: ``ekf2`` when it ran, else the first
    closed-loop one (None when fewer than two closed-loop estimators ran)."""
    closed = [k for k in report.metrics if k not in OPEN_LOOP]
    if len(closed) < 2:
        return None
    return "ekf2" if "ekf2" in closed else closed[0]


def paired_rows(report: ScenarioReport) -> list[dict[str, Any]]:
    """The paired comparisons of every closed-loop estimator with :func:`paired_baseline`
    on the same runs (:mod:`auv_gym.estimators.paired`; ``significant`` after Bonferroni
    over the scenario's tests)."""
    base = paired_baseline(report)
    if base is None:
        return []
    others = [k for k in report.metrics if k not in OPEN_LOOP]
    diffs = compare_to(report.metrics, base, others)
    return [{"scenario": report.scenario.name, **d.as_dict(), "significant": sig}
            for d, sig in zip(diffs, significant(diffs))]


def results_document(reports: Sequence[ScenarioReport], closures: Sequence[ClosureReport],
                     speed: Mapping[str, Any] | None, settings: Mapping[str, Any],
                     ) -> dict[str, Any]:
    """The command's JSON: ``rows``, ``paired``, ``per_run``, ``predictor_check``,
    ``closure_check``, ``ukf_speedup``, ``settings``."""
    return {"rows": rows(reports),
            "paired": [d for r in reports for d in paired_rows(r)],
            "per_run": [{"scenario": r.scenario.name, "estimator": k,
                         **{s: v.tolist() for s, v in (m.per_run or {}).items()}}
                        for r in reports for k, m in r.metrics.items()],
            "predictor_check": predictor_check_rows(reports),
            "closure_check": closure_rows(closures),
            "ukf_speedup": None if speed is None else dict(speed),
            "settings": dict(settings)}


# ---------------------------------------------------------------------------------------
# Markdown
# ---------------------------------------------------------------------------------------
def _f(v: float | None, fmt: str) -> str:
    return "–" if v is None or not math.isfinite(v) else format(v, fmt)


def benchmark_table(reports: Sequence[ScenarioReport]) -> str:
    """One Markdown table, a row per scenario and estimator."""
    sensors: list[str] = []
    for r in reports:
        for s in r.scenario.sensors.names:
            if s not in sensors:
                sensors.append(s)
    head = (["scenario", "estimator"]
            + [f"RMSE {n} [{u}]" for n, u in zip(STATE_NAMES, STATE_UNITS)]
            + ["RMSE v [m/s]", "RMSE ω [rad/s]", "ANEES", "95% bounds", "in bounds"]
            + [f"ANIS {s} (in)" for s in sensors]
            + ["vs ref: mean σ", "vs ref: cov ratio", "log-lik", "µs/predict",
               "µs/update"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in rows(reports):
        lo, hi = d["anees_bounds"]
        anis = []
        for s in sensors:
            if s in d["anis"] and d["anis"][s] is not None:
                anis.append(f"{d['anis'][s]:.2f} ({100 * d['anis_frac_in_bounds'][s]:.0f}%)")
            else:
                anis.append("–")
        cells = ([d["scenario"], d["estimator"]]
                 + [f"{d['rmse'][n]:.2e}" for n in STATE_NAMES]
                 + [f"{d['rmse_linear']:.2e}", f"{d['rmse_angular']:.2e}",
                    f"{d['anees']:.2f}", f"{lo:.2f}–{hi:.2f}",
                    f"{100 * d['frac_in_bounds']:.0f}%"]
                 + anis
                 + ([f"{ref['mean_sigma']:.2f}", f"{ref['cov_ratio']:.2f}"]
                    if (ref := d["vs_reference"]) else ["–", "–"])
                 + [_f(d["log_likelihood"], ".1f"), _f(d["us_per_predict"], ".0f"),
                    _f(d["us_per_update"], ".0f")])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _p(p: float) -> str:
    return "–" if not math.isfinite(p) else (f"{p:.0e}" if p < 1e-3 else f"{p:.3f}")


def paired_table(reports: Sequence[ScenarioReport]) -> str:
    """Markdown: per scenario, each closed-loop estimator against the baseline on the same
    runs (ratio or difference, paired t-test p; **bold** = significant, Bonferroni)."""
    head = ["scenario", "estimator", "vs", "RMSE v ratio (p)", "RMSE ω ratio (p)",
            "ΔANEES ± SE (p)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in reports:
        by: dict[str, dict[str, dict[str, Any]]] = {}
        for d in paired_rows(r):
            by.setdefault(d["a"], {})[d["score"]] = d
        for name, sc in by.items():
            def cell(d: dict[str, Any], text: str) -> str:
                t = f"{text} ({_p(d['p_value'])})"
                return f"**{t}**" if d["significant"] else t
            lin, ang, ne = sc["mse_linear"], sc["mse_angular"], sc["nees"]
            lines.append("| " + " | ".join([
                r.scenario.name, name, lin["b"], cell(lin, f"{lin['ratio']:.3f}"),
                cell(ang, f"{ang['ratio']:.3f}"),
                cell(ne, f"{ne['diff']:+.2f} ± {ne['se']:.2f}")]) + " |")
    return "\n".join(lines)


def check_table(entries: Sequence[tuple[str, Array, PredictorCheck]]) -> str:
    """Markdown table of predictor-vs-Monte-Carlo checks, a row per scenario and time."""
    head = (["scenario", "t [s]", "max \\|mean err\\| / SE = / σ (state)", "rel. cov. error"]
            + [f"ΔP{i + 1}{i + 1}/P{i + 1}{i + 1}" for i in range(STATE_DIM)]
            + ["NEES of MC (95% bounds)"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, times, chk in entries:
        rv = chk.rel_var_error
        assert rv is not None
        for k, t in enumerate(times):
            z = np.abs(chk.mean_z[k])
            j = int(np.argmax(z))
            sig = z[j] / math.sqrt(chk.n_samples)
            cells = ([name, f"{t:g}", f"{z[j]:.1f} = {sig:.3f} ({STATE_NAMES[j]})",
                      f"{100 * chk.rel_cov_error[k]:.1f}%"]
                     + [f"{100 * v:+.1f}%" for v in rv[k]]
                     + [f"{chk.nees[k]:.2f} ({chk.nees_lower:.2f}–{chk.nees_upper:.2f})"])
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def exact_table(closures: Sequence[ClosureReport]) -> str:
    """Markdown table of :class:`ExactComparison` rows, a row per scenario and time."""
    head = (["scenario", "t [s]"] + [f"closure P{i + 1}{i + 1}" for i in range(STATE_DIM)]
            + ["max \\|MC − exact\\| / SE (state)", "exact solver's error"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in closures:
        ex = c.exact
        assert ex is not None
        for k, t in enumerate(ex.times):
            z = np.abs(ex.mc_var_z[k])
            j = int(np.argmax(z))
            cells = ([c.scenario.name, f"{t:g}"]
                     + [f"{100 * v:+.2f}%" for v in ex.closure_rel_var[k]]
                     + [f"{z[j]:.1f} ({STATE_NAMES[j]})",
                        f"{100 * np.max(ex.exact_rel_error[k]):.1e}%"
                        + ("" if ex.resolved[k] else " (not resolved)")])
            lines.append("| " + " | ".join(cells) + " |")
        for t in c.times[ex.times.size:]:
            lines.append("| " + " | ".join([c.scenario.name, f"{t:g}"] + ["–"] * STATE_DIM
                                           + ["–", f"not reached ({ex.failure})"]) + " |")
    return "\n".join(lines)


def _speed_line(speed: Mapping[str, Any]) -> str:
    return (f"UKF predict on the {speed['scenario']} model ({speed['sigma_points']} sigma "
            f"points, {speed['dt_s']} s interval, {speed['clock']} clock, median of "
            f"{speed['repeats']} × {speed['steps']} predicts, measured in this run): "
            f"filterpy's stock per-sigma-point loop {speed['stock_loop_us_per_predict']:.0f} µs, "
            f"batched {speed['batched_us_per_predict']:.0f} µs: **{speed['speedup']:.1f}×** "
            f"(process model alone {speed['process_model_speedup']:.1f}×; same prior to "
            f"max |Δx| = {speed['max_abs_diff_x']:.1e}, max |ΔP| = {speed['max_abs_diff_P']:.1e}).")


def markdown_report(reports: Sequence[ScenarioReport], closures: Sequence[ClosureReport],
                    speed: Mapping[str, Any] | None, settings: Mapping[str, Any]) -> str:
    """The whole report as Markdown: benchmark table, predictor checks, closure check and
    the UKF speed ratio, with the command and settings that produced them."""
    out = ["## Estimation benchmark", ""]
    if settings.get("command"):
        out += [f"`{settings['command']}`", ""]
    n = sorted({r.result.n_runs for r in reports})
    t_end = sorted({r.scenario.t_end for r in reports})
    anis_b = ", ".join(f"χ²(3N)/N = {lo:.2f}–{hi:.2f} for N = {k}"
                       for k in n for lo, hi in [chi2_bounds(3, k)])
    t_min = ", ".join(f"{r.scenario.name} {r.result.t_min:g} s" for r in reports)
    out.append(
        f"N = {', '.join(map(str, n))} truth runs per scenario (seed {settings.get('seed')}), "
        f"horizon {', '.join(f'{t:g}' for t in t_end)} s; truth paths by the SDE (eq. 3, "
        "Rößler SRA1, dt = 0.01 s) from x0 ~ N(m0, P0), the filters start from N(m0, P0); "
        "sensors sampled from the paths; every estimator on the same runs. RMSE and NEES "
        f"scored from t_min ({t_min}: after the first full set of readings unless set). "
        "RMSE v / ω: sqrt(E|v - v̂|²) in m/s, sqrt(E|ω - ω̂|²) in rad/s. "
        "ANEES: time average of the NEES averaged over the N runs; 95% bounds "
        "χ²(6N)/N two-sided; 'in bounds' = share of scored times whose ANEES lies inside; "
        f"ANIS likewise per sensor ({anis_b}). vs ref: distance of the mean from the "
        "reference posterior's (an RBPF with many particles) in its σ, and tr(P_ref⁻¹ P)/6. "
        "log-lik: total log-likelihood of the readings per run. µs: median wall time per "
        "predict / update step.")
    out += ["", benchmark_table(reports), ""]
    if any(paired_rows(r) for r in reports):
        out += ["### Paired differences (same truth runs)", "",
                "Each closed-loop estimator against the scenario's baseline (ekf2 when it "
                "ran) on the same runs: RMSE ratio sqrt(mean MSE / mean MSE of the "
                "baseline), ANEES difference with its standard error; p of the paired "
                "t-test on the N per-run scores (scipy.stats.ttest_rel). **Bold**: "
                "significant at 5% after Bonferroni over the scenario's tests.", "",
                paired_table(reports), ""]
    entries = [(r.scenario.name, r.check_times, r.check) for r in reports if r.check is not None]
    if entries:
        m = entries[0][2].n_samples
        out += ["### Moment predictor vs Monte Carlo (from the scenario's prior)", "",
                f"{m} SDE paths from x0 ~ N(m0, P0). Mean error over its standard error "
                "(≈ N(0,1) if right), relative covariance error ‖C_MC − P‖_F/‖P‖_F, relative "
                f"variance errors (sampling error ≈ {100 * math.sqrt(2 / m):.1f}%), and the "
                "NEES of the Monte Carlo samples against the predicted Gaussian (6 if right). "
                "One check per distinct model and prior (dvl-only and gyro-only have "
                "paper-high's).",
                "", check_table(entries), ""]
    if closures:
        m = closures[0].check.n_samples
        out += ["### Where the Gaussian closure departs (paper's x0, P0 = 0, tau = 0)", "",
                f"The paper's section 4 setting over its 100 s horizon: {m} SDE paths "
                f"(dt = {closures[0].dt:g} s) against eq. 5. The closure is exact for the "
                "mean and covariance only while the law stays Gaussian; at high noise the "
                "quadratic drift makes it skewed, and the table shows where mean errors "
                "(in standard errors) and variance errors outgrow the sampling error "
                f"(≈ {100 * math.sqrt(2 / m):.1f}% on a variance).", "",
                check_table([(c.scenario.name, c.times, c.check) for c in closures]), ""]
        exact = [c for c in closures if c.exact is not None]
        if exact:
            out += ["Against the exact moments of the Fokker–Planck equation (SPEC §8, "
                    "`auv_gym.fokker_planck`; no sampling error): the closure's own "
                    "variance error P_closure/P_exact − 1, and the Monte Carlo variance's "
                    "distance from the exact one in standard errors (≈ N(0,1) if the "
                    "Monte Carlo is right). \"not resolved\": the exact solver's own error "
                    f"estimate passes {100 * EXACT_RESOLVED:g}% there.", "",
                    exact_table(exact), ""]
    if speed is not None:
        out += ["### UKF predict speed", "", _speed_line(speed), ""]
    return "\n".join(out).rstrip() + "\n"


# ---------------------------------------------------------------------------------------
# Plots
# ---------------------------------------------------------------------------------------
def plot_scenario(report: ScenarioReport, out_dir: str | Path) -> list[Path]:
    """Two PNGs: ``<scenario>-rmse.png`` (RMSE over the runs vs time per estimator, linear
    and angular velocity) and ``<scenario>-anees.png`` (ANEES vs time with the two-sided 95%
    χ² band). Returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = report.scenario.name
    t = report.times
    paths = []
    styles = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for k, (est, r) in enumerate(report.rmse_t.items()):
        ls = styles[k % len(styles)]
        axes[0].plot(t, np.sqrt(np.sum(r[:, :3] ** 2, axis=1)), label=est, lw=1.2, ls=ls)
        axes[1].plot(t, np.sqrt(np.sum(r[:, 3:] ** 2, axis=1)), label=est, lw=1.2, ls=ls)
    axes[0].set_ylabel("RMSE of (vx, vy, vz) [m/s]")
    axes[1].set_ylabel("RMSE of (p, q, r) [rad/s]")
    for ax in axes:
        ax.set_xlabel("t [s]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{name}: RMSE over {report.result.n_runs} runs")
    fig.tight_layout()
    p = out / f"{name}-rmse.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)

    fig, ax = plt.subplots(figsize=(8, 4))
    first = next(iter(report.metrics.values())).nees
    t = t[t >= report.result.t_min - 1e-9]  # the scored times
    ax.fill_between(t, first.lower, first.upper, color="0.85",
                    label=f"95% χ²(6N)/N band, N = {first.n_runs}")
    ax.axhline(STATE_DIM, color="0.5", lw=0.8, ls="--")
    for k, (est, m) in enumerate(report.metrics.items()):
        ax.plot(t, m.nees.average, label=f"{est} (mean {m.nees.mean:.2f})", lw=1.1,
                ls=styles[k % len(styles)])
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("ANEES")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"{name}: ANEES over {report.result.n_runs} runs, "
                 f"t ≥ {report.result.t_min:g} s")
    fig.tight_layout()
    p = out / f"{name}-anees.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths


# ---------------------------------------------------------------------------------------
# Rerun
# ---------------------------------------------------------------------------------------
def recording_nis(example: ExampleRun, name: str) -> tuple[Array, Array, int] | None:
    """The NIS series logged for estimator ``name``: (times, values, dim).

    The sensors' updates merged in time order when they share a dimension (DVL and gyro
    are both 3-D; then one χ²(dim) band fits all), else the sensor with the most updates.
    None without updates.
    """
    nis = example.nis.get(name, {})
    dims = {example.sensor_dims[s] for s in nis}
    if not nis:
        return None
    if len(dims) == 1:
        ts = np.concatenate([example.sensor_times[s] for s in nis])
        vs = np.concatenate([nis[s] for s in nis])
        order = np.argsort(ts, kind="stable")
        return ts[order], vs[order], dims.pop()
    s = max(nis, key=lambda k: nis[k].size)
    return example.sensor_times[s], nis[s], example.sensor_dims[s]


def write_recording(report: ScenarioReport, path: str | Path) -> Path:
    """A Rerun recording of run 0 of the scenario: the truth (``state/…``), each estimate
    ± 3σ (``estimate/<name>/…``), its NEES over time with the χ²(6) 95% bounds of a single
    run (``nees/<name>``) and its NIS at the updates (``nis/<name>``), under the
    ``estimation`` blueprint."""
    from auv_gym import rerun_log as rl

    ex = report.example
    names = list(ex.x)
    nees_b = chi2_bounds(STATE_DIM, 1)
    with rl.Recording(path, recording_name=f"estimation {report.scenario.name} run {ex.run}",
                      blueprint=rl.default_blueprint("estimation", estimators=names)) as rec:
        rl.log_states(rec, ex.times, ex.truth, label="truth ")
        for name in names:
            kw: dict[str, Any] = {}
            nis = recording_nis(ex, name)
            if nis is not None:
                tn, vn, dim = nis
                finite = np.isfinite(vn)
                kw = {"nis": vn[finite], "nis_times": tn[finite],
                      "nis_bounds": chi2_bounds(dim, 1)}
            rl.log_estimate(rec, name, ex.times, ex.x[name], ex.P[name], k=3.0,
                            nees=ex.nees[name], nees_bounds=nees_b, **kw)
    return Path(path)


def write_report(out_dir: str | Path, reports: Sequence[ScenarioReport],
                 closures: Sequence[ClosureReport] = (), speed: Mapping[str, Any] | None = None,
                 settings: Mapping[str, Any] | None = None) -> Path:
    """Write what ``auv-gym bench estimators --out DIR`` writes: ``table.md``,
    ``results.json``, ``<scenario>-rmse.png``, ``<scenario>-anees.png`` and
    ``<scenario>.rrd``, through :func:`auv_gym.outputs.staged_dir` (the folder is replaced
    whole on success; a crash leaves the previous results untouched).

    Raises:
        auv_gym.outputs.OutputError: the folder may not be written (e.g. a non-empty folder
            that auv_gym did not write).
    """
    import json

    from auv_gym.outputs import staged_dir

    st = dict(settings or {})
    md = markdown_report(reports, closures, speed, st)
    doc = results_document(reports, closures, speed, st)
    with staged_dir(out_dir, info={"command": st.get("command")}) as stage:
        (stage / "table.md").write_text(md)
        (stage / "results.json").write_text(json.dumps(doc, allow_nan=False, indent=1) + "\n")
        for rep in reports:
            plot_scenario(rep, stage)
            write_recording(rep, stage / f"{rep.scenario.name}.rrd")
    return Path(out_dir)


__all__ = [
    "BENCH_SCENARIOS",
    "CLOSURE_SCENARIOS",
    "CLOSURE_TIMES",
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
    "markdown_report",
    "plot_scenario",
    "results_document",
    "row",
    "rows",
    "run_closure",
    "run_scenario",
    "write_recording",
    "write_report",
]
