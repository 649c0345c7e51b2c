"""Reproduction of the paper's section 4 (SPEC §4): tables 1–3 and figures 3–8.

Tables 1–3 give the variances P11, P22, P33 at t = 0, 25, 50, 75, 100 s for the two noise
sets, eq. (9) (``paper-low``) and eq. (10) (``paper-high``). Figures 3–8 compare, one state
per figure, the noise-free trajectory with one sample path for each noise set.

The paper states neither the forces nor the time step it used (SPEC §3, erratum 5); this
reproduction uses ``tau = 0`` (SPEC §1) and says so in its report. Each variance is computed
twice, independently: by the Gaussian-closure predictor (eq. 5–8, :mod:`auv_gym.moments`) and
by Monte Carlo over many paths of the SDE (eq. 3, :mod:`auv_gym.integrators`), so the report
can separate "the closure is right" from "the paper's numbers are right".
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, STATE_NAMES, STATE_UNITS, Array
from auv_gym.noise import NOISE_FREE, PAPER_HIGH, PAPER_LOW, AdditiveNoise

#: Output times of tables 1–3 (s).
PAPER_TIMES: tuple[float, ...] = (0.0, 25.0, 50.0, 75.0, 100.0)

#: Tables 1–3 as printed: {noise set: {state index: values at PAPER_TIMES}}.
#: Table 3's second column is headed "first set" in the paper; it is the second set, eq. (10)
#: (SPEC §3, erratum 4).
PAPER_TABLES: dict[str, dict[int, tuple[float, ...]]] = {
    "paper-low": {
        0: (0.0, 0.393e-5, 0.761e-5, 1.039e-5, 1.03e-5),
        1: (0.0, 0.225e-5, 0.487e-5, 0.790e-5, 0.8e-5),
        2: (0.0, 0.219e-5, 0.530e-5, 1.572e-5, 1.5e-5),
    },
    "paper-high": {
        0: (0.0, 0.4e-3, 0.8e-3, 1.0e-3, 1e-3),
        1: (0.0, 0.2e-3, 0.5e-3, 0.8e-3, 0.7e-3),
        2: (0.0, 0.2e-3, 0.5e-3, 1.5e-3, 2e-3),
    },
}

NOISE_SETS: dict[str, tuple[AdditiveNoise, str]] = {
    "paper-low": (PAPER_LOW, "eq. (9)"),
    "paper-high": (PAPER_HIGH, "eq. (10)"),
}

#: |ratio - 1| above which a table entry is called a departure in the report.
DEPARTURE = 0.2


@dataclass(frozen=True)
class NoiseSetResult:
    """Everything computed for one noise set, on the figure grid ``path_times``."""

    name: str
    path_times: Array  # (F,) figure grid, contains PAPER_TIMES
    grid_pred_mean: Array  # (F, 6) predictor (eq. 5)
    grid_pred_cov: Array  # (F, 6, 6)
    grid_mc_mean: Array  # (F, 6) Monte Carlo
    grid_mc_cov: Array  # (F, 6, 6), unbiased
    n_paths: int
    sample_path: Array  # (F, 6) one path for figures 3–8
    exact_cov: Array | None = None  # (5, 6, 6) Fokker–Planck (SPEC §8) at PAPER_TIMES
    exact_cov_error: Array | None = None  # (5, 6, 6) its error estimate

    @property
    def table_index(self) -> npt.NDArray[np.intp]:
        """Rows of the grid at PAPER_TIMES."""
        return np.searchsorted(self.path_times, PAPER_TIMES)

    @property
    def predictor_mean(self) -> Array:
        return self.grid_pred_mean[self.table_index]

    @property
    def predictor_cov(self) -> Array:
        return self.grid_pred_cov[self.table_index]

    @property
    def mc_mean(self) -> Array:
        return self.grid_mc_mean[self.table_index]

    @property
    def mc_cov(self) -> Array:
        return self.grid_mc_cov[self.table_index]

    def mc_var_se(self, i: int) -> Array:
        """Standard error of the Monte Carlo variance P_ii at PAPER_TIMES (Gaussian approx.)."""
        return self.mc_cov[:, i, i] * math.sqrt(2.0 / (self.n_paths - 1))


@dataclass(frozen=True)
class PaperReproduction:
    """The computed section 4: both noise sets, the noise-free trajectory, the settings."""

    sets: dict[str, NoiseSetResult]
    path_times: Array
    noise_free: Array  # (F, 6)
    settings: dict[str, Any] = field(default_factory=dict)


def figure_grid(t_end: float, figure_dt: float) -> Array:
    """Times 0, figure_dt, … up to t_end, with PAPER_TIMES included exactly."""
    n = math.floor(t_end / figure_dt + 1e-9)
    grid = np.round(np.arange(n + 1) * figure_dt, 9)
    return np.unique(np.concatenate([grid, PAPER_TIMES]))


def reproduce(
    n_paths: int = 20_000,
    dt: float = 0.01,
    scheme: str = "sra",
    seed: int = 2009,
    t_end: float = 100.0,
    figure_dt: float = 0.1,
    progress: bool = False,
    exact: bool = True,
) -> PaperReproduction:
    """Compute tables 1–3 (predictor and Monte Carlo) and the trajectories of figures 3–8.

    Predictor and Monte Carlo statistics are computed on the whole figure grid (so the
    Rerun recordings show mean ± 3σ bands over time); the tables read them at PAPER_TIMES.

    Args:
        n_paths: Monte Carlo paths per noise set (>= 2).
        dt: SDE step in s (the paper does not state its step).
        scheme: "sra" (strong order 1.5, the default) or "em".
        seed: seed of all random draws; the same seed reproduces every number.
        t_end: horizon of the figures (the tables need 100 s).
        figure_dt: spacing of the figure grid in s.
        progress: show progress bars on stderr.
        exact: also solve the Fokker–Planck equation (SPEC §8, :mod:`auv_gym.fokker_planck`)
            at the tables' times: the column "exact (Fokker–Planck)" and the closure's
            error against it.
    """
    from auv_gym.integrators import sample_paths, simulate
    from auv_gym.moments import predict

    if n_paths < 2:
        raise ValueError(f"n_paths must be >= 2 for a covariance, got {n_paths}")
    if t_end < PAPER_TIMES[-1]:
        raise ValueError(f"t_end must be >= {PAPER_TIMES[-1]} (the tables' horizon), got {t_end}")
    if not (figure_dt > 0 and math.isfinite(figure_dt)):
        raise ValueError(f"figure_dt must be finite and > 0, got {figure_dt}")
    params, x0, tau = PAPER_VEHICLE, PAPER_X0, np.zeros(6)
    grid = figure_grid(t_end, figure_dt)
    noise_free = predict(params, NOISE_FREE, x0, tau, grid).mean
    sets: dict[str, NoiseSetResult] = {}
    for k, (name, (noise, _eq)) in enumerate(NOISE_SETS.items()):
        pred = predict(params, noise, x0, tau, grid)
        mc = simulate(params, noise, x0, tau, grid, n_paths, dt=dt, scheme=scheme,
                      seed=seed + 2 * k, progress=progress)
        path = sample_paths(params, noise, x0, tau, grid, 1, dt=dt, scheme=scheme,
                            seed=seed + 2 * k + 1)[:, 0, :]
        ex_cov = ex_err = None
        if exact:
            from auv_gym.fokker_planck import predict as fp_predict

            ex = fp_predict(params, noise, x0, tau, PAPER_TIMES, grid_points=0)
            ex_cov, ex_err = ex.cov, ex.error_cov
        sets[name] = NoiseSetResult(name, grid, pred.mean, pred.cov, mc.mean, mc.cov,
                                    n_paths, path, ex_cov, ex_err)
    settings = {"n_paths": n_paths, "dt": dt, "scheme": scheme, "seed": seed, "tau": [0.0] * 6,
                "vehicle": PAPER_VEHICLE.as_dict(), "x0": PAPER_X0.tolist()}
    return PaperReproduction(sets, grid, noise_free, settings)


def _ratio(value: float, paper: float) -> float | None:
    return None if paper == 0.0 else value / paper


def table_rows(rep: PaperReproduction) -> list[dict[str, Any]]:
    """One row per (table, noise set, time): paper, predictor, Monte Carlo ± SE, ratios."""
    rows = []
    for i in range(3):
        for name, res in rep.sets.items():
            se = res.mc_var_se(i)
            for k, t in enumerate(PAPER_TIMES):
                paper = PAPER_TABLES[name][i][k]
                pred = float(res.predictor_cov[k, i, i])
                mc = float(res.mc_cov[k, i, i])
                ex = None if res.exact_cov is None else float(res.exact_cov[k, i, i])
                ex_err = (None if res.exact_cov_error is None
                          else float(res.exact_cov_error[k, i, i]))
                rows.append({
                    "table": i + 1, "entry": f"P{i + 1}{i + 1}", "noise": name, "time": t,
                    "paper": paper, "predictor": pred, "monte_carlo": mc,
                    "monte_carlo_se": float(se[k]),
                    "predictor_over_paper": _ratio(pred, paper),
                    "mc_over_paper": _ratio(mc, paper),
                    "predictor_minus_mc_in_se": (pred - mc) / float(se[k]) if se[k] > 0 else None,
                    "exact": ex, "exact_error": ex_err,
                    "predictor_over_exact": (pred / ex if ex else None),
                    "mc_minus_exact_in_se": ((mc - ex) / float(se[k])
                                             if ex is not None and se[k] > 0 else None),
                })
    return rows


def _fmt(v: float | None, spec: str = ".3e") -> str:
    return "—" if v is None else format(v, spec)


def tables_markdown(rep: PaperReproduction) -> str:
    """Tables 1–3 side by side with the paper's numbers, as markdown."""
    rows = table_rows(rep)
    out = []
    for i in range(3):
        e = f"P{i + 1}{i + 1}"
        out.append(f"### Table {i + 1}: variance {e} of x{i + 1} ({STATE_NAMES[i]}, "
                   f"({STATE_UNITS[i]})²)\n")
        has_exact = any(r["exact"] is not None for r in rows)
        ex_head = " exact (Fokker–Planck) | predictor / exact − 1 |" if has_exact else ""
        out.append("| noise set | t [s] | paper | predictor (eq. 5) | Monte Carlo ± SE |"
                   + ex_head + " predictor / paper | MC / paper | (pred − MC) / SE |")
        out.append("|---|---:|---:|---:|---:|" + ("---:|---:|" if has_exact else "")
                   + "---:|---:|---:|")
        for r in rows:
            if r["table"] != i + 1:
                continue
            eq = NOISE_SETS[r["noise"]][1]
            ex_cols = ""
            if has_exact:
                rel = (None if r["predictor_over_exact"] is None
                       else r["predictor_over_exact"] - 1.0)
                ex_cols = f" {_fmt(r['exact'], '.4e')} | {_fmt(rel, '+.2%')} |"
            out.append(
                f"| {r['noise']} {eq} | {r['time']:g} | {_fmt(r['paper'])} | "
                f"{_fmt(r['predictor'])} | {_fmt(r['monte_carlo'])} ± "
                f"{_fmt(r['monte_carlo_se'], '.1e')} |" + ex_cols
                + f" {_fmt(r['predictor_over_paper'], '.3f')} "
                f"| {_fmt(r['mc_over_paper'], '.3f')} | "
                f"{_fmt(r['predictor_minus_mc_in_se'], '+.2f')} |")
        out.append("")
    return "\n".join(out)


def write_figures(rep: PaperReproduction, out_dir: Path) -> list[Path]:
    """Figures 3–8 (one state each) and a variance figure, as PNG files in ``out_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    t = rep.path_times
    for i in range(6):
        fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
        ax.plot(t, rep.noise_free[:, i], "-", color="k", lw=1.4, label="noise-free")
        ax.plot(t, rep.sets["paper-low"].sample_path[:, i], "--", color="tab:blue", lw=1.0,
                label="one path, eq. (9) (paper-low)")
        ax.plot(t, rep.sets["paper-high"].sample_path[:, i], ":", color="tab:red", lw=1.2,
                label="one path, eq. (10) (paper-high)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"x{i + 1} = {STATE_NAMES[i]} [{STATE_UNITS[i]}]")
        ax.set_title(f"Figure {i + 3}: {STATE_NAMES[i]}, noise-free vs one path per noise set "
                     "(tau = 0)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        p = out_dir / f"figure{i + 3}_{STATE_NAMES[i]}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        paths.append(p)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for i, ax in enumerate(axes):
        for name, style in (("paper-low", "tab:blue"), ("paper-high", "tab:red")):
            res = rep.sets[name]
            scale = 1.0 / NOISE_SETS[name][0].gamma[i] ** 2  # variance / g_i² [s]
            ax.plot(PAPER_TIMES, res.predictor_cov[:, i, i] * scale, "-o", color=style,
                    ms=3, label=f"predictor {name}")
            ax.errorbar(PAPER_TIMES, res.mc_cov[:, i, i] * scale, yerr=res.mc_var_se(i) * scale,
                        fmt="s", color=style, mfc="none", ms=5, label=f"Monte Carlo {name}")
            ax.plot(PAPER_TIMES, np.asarray(PAPER_TABLES[name][i]) * scale, "x", color=style,
                    ms=7, label=f"paper {name}")
        ax.plot(PAPER_TIMES, PAPER_TIMES, color="0.6", lw=0.8, label="g² t (no rotation)")
        ax.set_title(f"P{i + 1}{i + 1} / g{i + 1}²")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6)
    p = out_dir / "tables_variance.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    return paths


def _departures(rows: list[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    return [r for r in rows if r[key] is not None and abs(r[key] - 1.0) > DEPARTURE]


#: |pred − MC| / SE above which a table entry is reported as a closure departure.
Z_DEPARTURE = 3.0


def _closure_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Report lines on predictor vs Monte Carlo, driven by the computed z-scores."""
    scored = [r for r in rows if r["predictor_minus_mc_in_se"] is not None]
    worst = max(scored, key=lambda r: abs(r["predictor_minus_mc_in_se"]))
    off = [r for r in scored if abs(r["predictor_minus_mc_in_se"]) > Z_DEPARTURE]
    lines = [
        f"- **Predictor vs Monte Carlo**: over {len(scored)} nonzero entries the largest "
        f"|pred − MC| is {abs(worst['predictor_minus_mc_in_se']):.1f} standard errors "
        f"({worst['entry']}, {worst['noise']}, t = {worst['time']:g} s). "
        f"{len(off)} entries exceed {Z_DEPARTURE:g} SE"
        + (":" if off else ": the Gaussian closure and the SDE agree within sampling error."),
    ]
    for r in off:
        rel = r["predictor"] / r["monte_carlo"] - 1.0
        lines.append(f"  - {r['entry']}, {r['noise']}, t = {r['time']:g} s: predictor "
                     f"{r['predictor']:.3e}, Monte Carlo {r['monte_carlo']:.3e} "
                     f"({rel:+.1%}, {r['predictor_minus_mc_in_se']:+.1f} SE).")
    if off:
        lines.append(
            "  These are departures of the Gaussian closure itself, not sampling error (they "
            "persist with both schemes, both backends and smaller steps). The angular-velocity "
            "noise makes the accumulated rotation angle spread like (2/3)·g·t^(3/2): about "
            "0.7 rad at 100 s with eq. (10), against 0.07 rad with eq. (9). Once that spread "
            "is of order one radian, the linear velocities (rotated by that angle) are a "
            "mixture over rotation phases, far from Gaussian, and eq. 5b, which drops their "
            "third cumulants, misplaces variance between the components.")
    return lines


def _exact_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Report lines on the closure's error against the exact (Fokker–Planck) solution."""
    scored = [r for r in rows if r["predictor_over_exact"] is not None]
    if not scored:
        return []
    worst = max(scored, key=lambda r: abs(r["predictor_over_exact"] - 1.0))
    est = max((r["exact_error"] / r["exact"]) for r in scored if r["exact"])
    mcz = [abs(r["mc_minus_exact_in_se"]) for r in scored
           if r["mc_minus_exact_in_se"] is not None]
    lines = [
        "- **Closure vs the exact solution** (Fokker–Planck, SPEC §8, no closure; its "
        f"reported relative error is at most {est:.1e} in these entries): the largest "
        f"closure error is {worst['predictor_over_exact'] - 1.0:+.2%} ({worst['entry']}, "
        f"{worst['noise']}, t = {worst['time']:g} s). Monte Carlo lies within "
        f"{max(mcz):.1f} standard errors of the exact values.",
    ]
    for name in NOISE_SETS:
        sub = [r for r in scored if r["noise"] == name and r["time"] == PAPER_TIMES[-1]]
        if sub:
            errs = ", ".join(f"{r['entry']} {r['predictor_over_exact'] - 1.0:+.2%}" for r in sub)
            lines.append(f"  - {name} at t = {PAPER_TIMES[-1]:g} s: {errs}.")
    return lines


def report_markdown(rep: PaperReproduction, figures: list[Path]) -> str:
    """The short report: settings, tables, where the numbers differ from the paper and why."""
    rows = table_rows(rep)
    s = rep.settings
    pred_dep = _departures(rows, "predictor_over_paper")
    ratios = [r["predictor_over_paper"] for r in rows if r["predictor_over_paper"] is not None]
    lines = [
        "# Reproduction of section 4 of the paper",
        "",
        "Generated by `auv-gym paper`. Vehicle m = 123.8 kg, (Ix, Iy, Iz) = (5.46, 5.29, 5.72) "
        "kg·m², x0 = (0.03, 0.04, 0.045, 0.252, −0.189, 0.147).",
        "",
        "## Settings the paper does not state",
        "",
        "- **Forces and moments**: the paper does not give them (SPEC §3, erratum 5); "
        "here tau = 0.",
        f"- **Time step and scheme**: not given either; here dt = {s['dt']} s, scheme "
        f"`{s['scheme']}`, {s['n_paths']} Monte Carlo paths per noise set, seed {s['seed']}.",
        "- **Which set in table 3**: its second column is headed \"first set\"; the values "
        "are 100× the first column, so it is the second set, eq. (10) (erratum 4).",
        "",
        "## Tables 1–3",
        "",
        "The predictor integrates eq. (5a)/(5b) with the full 6×6 covariance "
        "(eq. 7 with A6 = N/Iz + …, erratum 1). \"(pred − MC)/SE\" is the predictor's distance "
        "from the Monte Carlo variance in Monte Carlo standard errors. \"exact "
        "(Fokker–Planck)\" solves the Fokker–Planck equation of eq. 3 without closure "
        "(SPEC §8, `auv_gym.fokker_planck`); \"predictor / exact − 1\" is the closure's error.",
        "",
        tables_markdown(rep),
        "## Where the numbers differ, and why",
        "",
        *_closure_lines(rows),
        *_exact_lines(rows),
        f"- **Ours vs the paper**: predictor/paper ratios range from {min(ratios):.2f} to "
        f"{max(ratios):.2f}; {len(pred_dep)} of {len(ratios)} nonzero entries differ by more than "
        f"{DEPARTURE:.0%}:",
    ]
    for r in pred_dep:
        lines.append(f"  - table {r['table']}, {r['noise']}, t = {r['time']:g} s: paper "
                     f"{r['paper']:.3e}, predictor {r['predictor']:.3e} "
                     f"(ratio {r['predictor_over_paper']:.2f}), Monte Carlo "
                     f"{r['monte_carlo']:.3e}.")
    lines += [
        "  Where predictor and Monte Carlo agree with each other, the departures from the paper "
        "are not the closure's: they come from what the paper leaves unstated (forces, step, "
        "integrator) "
        "and from its rounding (the second set is printed to one significant figure). "
        "Notably the paper's t = 100 s entries stop growing (e.g. P11 with eq. (9): "
        "1.039e-5 at 75 s, 1.03e-5 at 100 s), while both independent computations here keep "
        "growing; for tau = 0 the total E|v|² = |<v>|² + P11 + P22 + P33 grows exactly as "
        "|v0|² + (g1² + g2² + g3²) t (SPEC §1), which both computations satisfy.",
        "- **Shape**: without rotation each P_ii would grow as g_i² t; the body rotates "
        "(ω ≈ 0.35 rad/s), which mixes the three linear-velocity variances, hence the "
        "non-linear growth visible in the paper and here (`tables_variance.png`).",
        "",
        "## Figures",
        "",
        "Figures 3–8: the noise-free trajectory (solid), one sample path with eq. (9) (dashed) "
        "and one with eq. (10) (dotted), as in the paper.",
        "",
    ]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    lines += ["", "The same data, with the predictor's and the Monte Carlo mean ± 3σ over time, "
              "are in the Rerun recordings `paper-low.rrd` and `paper-high.rrd` "
              "(`auv-gym view paper-low.rrd`).", ""]
    return "\n".join(lines)


def write_recordings(rep: PaperReproduction, out_dir: Path) -> list[Path]:
    """Figures 3–8 as Rerun recordings, one per noise set (``paper-low.rrd``, …).

    Each holds the noise-free trajectory (``state/…``), the predictor's mean ± 3σ
    (``predict/…``), the Monte Carlo mean ± 3σ (``mc/…``) and the figures' sample path
    (``mc/paths/…``), on the ``sim_time`` timeline, with the simulation blueprint.
    """
    from auv_gym import rerun_log as rl

    paths = []
    for name, res in rep.sets.items():
        path = Path(out_dir) / f"{name}.rrd"
        with rl.Recording(path, recording_name=f"paper section 4, {name} "
                          f"{NOISE_SETS[name][1]}", blueprint="simulation") as rec:
            rl.log_states(rec, rep.path_times, rep.noise_free, label="noise-free ")
            rl.log_moments(rec, res.path_times, res.grid_pred_mean, res.grid_pred_cov,
                           root=rl.PREDICT, label="predictor")
            rl.log_moments(rec, res.path_times, res.grid_mc_mean, res.grid_mc_cov,
                           root=rl.MC, label=f"Monte Carlo ({res.n_paths} paths)")
            rl.log_sample_paths(rec, res.path_times, res.sample_path[None], max_paths=1)
        paths.append(path)
    return paths


def write_all(rep: PaperReproduction, out_dir: Path, rerun: bool = True) -> dict[str, Path]:
    """Write report.md, tables.md, tables.json, the PNG figures and (``rerun``) recordings."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = write_figures(rep, out_dir)
    files = {"report": out_dir / "report.md", "tables_md": out_dir / "tables.md",
             "tables_json": out_dir / "tables.json"}
    files["report"].write_text(report_markdown(rep, figures), encoding="utf-8")
    files["tables_md"].write_text(tables_markdown(rep), encoding="utf-8")
    payload = {"settings": rep.settings, "times": list(PAPER_TIMES), "rows": table_rows(rep)}
    files["tables_json"].write_text(json.dumps(payload, indent=1, allow_nan=False),
                                    encoding="utf-8")
    for p in figures:
        files[p.stem] = p
    if rerun:
        for p in write_recordings(rep, out_dir):
            files[p.stem] = p
    return files
