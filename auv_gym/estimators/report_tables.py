"""The estimation benchmark report as plain data and Markdown: one row per scenario and
estimator (:func:`row`, keys :data:`~auv_gym.estimators.report_data.ROW_KEYS`), the paired
comparisons on the same runs (:func:`paired_rows`), the command's JSON
(:func:`results_document`) and the Markdown tables (:func:`markdown_report`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, STATE_UNITS, Array
from auv_gym.estimators.metrics import PredictorCheck, chi2_bounds
from auv_gym.estimators.paired import compare_to, significant
from auv_gym.estimators.report_data import (
    EXACT_RESOLVED,
    OPEN_LOOP,
    ClosureReport,
    ScenarioReport,
)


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
