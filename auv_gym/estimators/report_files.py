"""The estimation benchmark's files: per scenario two PNGs (:func:`plot_scenario`), a Rerun
recording of run 0 (:func:`write_recording`), and the whole output folder
(:func:`write_report`: table.md, results.json, PNGs, .rrd, staged)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.estimators.metrics import chi2_bounds
from auv_gym.estimators.report_data import ClosureReport, ExampleRun, ScenarioReport
from auv_gym.estimators.report_tables import markdown_report, results_document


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
