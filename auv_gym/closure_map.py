"""Where the Gaussian closure holds: its error against the exact solution (SPEC §8).

For the paper's vehicle and initial state (tau = 0), over horizon (10–300 s) × noise scale
(0.1× … 10× eq. 10), the relative error of the closure's (eq. 5a/5b) variances P_ii and
of its mean (``max_i |Δ<x_i>| / σ_i``, in exact standard deviations) against the exact
moments of :func:`auv_gym.fokker_planck.predict`. A cell counts as *resolved* when, for
every quantity, the exact solver's own error estimate is below a tenth of the closure's
error or below 0.1% (the accuracy that makes the 1% line meaningful); cells where the
solver gave up or its estimate is larger are marked "unresolved" rather than guessed.

:func:`compute` returns a :class:`ClosureMap`; :func:`write` puts ``closure_map.png``,
``closure_map.md`` and ``closure_map.json`` in a folder via
:func:`auv_gym.outputs.staged_dir`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, STATE_NAMES, Array
from auv_gym.noise import PAPER_HIGH

HORIZONS: tuple[float, ...] = (10.0, 25.0, 50.0, 100.0, 150.0, 200.0, 300.0)
SCALES: tuple[float, ...] = (0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0)
#: The lines drawn on the map.
LEVELS = (0.01, 0.10)
#: Quantities of the map: the six variances and the mean.
QUANTITIES = (*(f"P{i + 1}{i + 1} ({n})" for i, n in enumerate(STATE_NAMES)), "mean")


@dataclass(frozen=True)
class ClosureMap:
    """Closure error per (noise scale, horizon, quantity); NaN where unresolved."""

    scales: Array  # (S,)
    horizons: Array  # (H,)
    error: Array  # (S, H, 7): |closure/exact - 1| for P11..P66, then the mean in σ
    solver_error: Array  # (S, H, 7): the exact solver's estimate of the same quantities
    resolved: Array  # (S, H) bool
    notes: dict[str, str] = field(default_factory=dict)  # scale -> why unresolved


def compute(scales: Sequence[float] = SCALES, horizons: Sequence[float] = HORIZONS,
            degree: int = 10, progress: Callable[[str], None] | None = None,
            max_nfev: int = 40_000) -> ClosureMap:
    """Solve closure and exact moments for each noise scale (one solve per scale)."""
    from auv_gym.fokker_planck import predict as exact
    from auv_gym.moments import predict as closure

    sc = np.asarray(scales, dtype=np.float64)
    hz = np.asarray(horizons, dtype=np.float64)
    err = np.full((sc.size, hz.size, 7), np.nan)
    serr = np.full((sc.size, hz.size, 7), np.nan)
    notes: dict[str, str] = {}
    tau = np.zeros(6)
    for a, s in enumerate(sc):
        noise = PAPER_HIGH.scaled(float(s))
        cl = closure(PAPER_VEHICLE, noise, PAPER_X0, tau, hz)
        try:
            sol = exact(PAPER_VEHICLE, noise, PAPER_X0, tau, hz, degree=degree,
                        grid_points=0, max_nfev=max_nfev, partial=True)
        except RuntimeError as e:  # failed before the first horizon
            notes[f"{s:g}"] = str(e)
            sol = None
        upto = 0 if sol is None else sol.times.size
        if sol is not None and sol.failure:
            notes[f"{s:g}"] = f"solved up to {hz[upto - 1]:g} s only: {sol.failure}"
        if progress:
            progress(f"noise {s:g}x eq. (10): exact solved up to "
                     f"{hz[upto - 1] if upto else 0:g} s")
        if sol is None:
            continue
        var_e = np.diagonal(sol.cov, axis1=1, axis2=2)
        var_c = np.diagonal(cl.cov[:upto], axis1=1, axis2=2)
        sd = np.sqrt(var_e)
        err[a, :upto, :6] = np.abs(var_c / var_e - 1.0)
        serr[a, :upto, :6] = np.diagonal(sol.error_cov, axis1=1, axis2=2) / var_e
        err[a, :upto, 6] = np.max(np.abs(cl.mean[:upto] - sol.mean) / sd, axis=1)
        serr[a, :upto, 6] = np.max(sol.error_mean / sd, axis=1)
    return ClosureMap(sc, hz, err, serr, resolved_cells(err, serr), notes)


#: An entry is resolved when the exact solver's estimate is below a tenth of the
#: closure's error, or below this (the 0.1% that makes the 1% line meaningful).
RESOLVED_FLOOR = 1e-3


def resolved_cells(err: Array, serr: Array) -> Array:
    """(S, H) bool: every quantity of the cell resolved (see :data:`RESOLVED_FLOOR`), and
    every earlier horizon of its noise scale too (a solve that lost the density once
    is not trusted later, even where its twin runs happen to agree again)."""
    ok = np.isfinite(err) & np.isfinite(serr)
    with np.errstate(invalid="ignore"):
        ok &= serr <= np.maximum(0.1 * np.where(ok, err, 0.0), RESOLVED_FLOOR)
    return np.logical_and.accumulate(np.all(ok, axis=2), axis=1)


def merge(maps: Sequence[ClosureMap]) -> ClosureMap:
    """Maps over disjoint noise scales (same horizons) as one, sorted by scale: each scale
    is an independent solve, so this equals one run over all the scales."""
    hz = maps[0].horizons
    if any(m.horizons.shape != hz.shape or np.any(m.horizons != hz) for m in maps):
        raise ValueError("maps: the horizons must be the same")
    sc = np.concatenate([m.scales for m in maps])
    order = np.argsort(sc)
    notes: dict[str, str] = {}
    for m in maps:
        notes.update(m.notes)
    cat = lambda name: np.concatenate([getattr(m, name) for m in maps])[order]  # noqa: E731
    return ClosureMap(sc[order], hz, cat("error"), cat("solver_error"), cat("resolved"),
                      notes)


def from_json(doc: dict[str, Any]) -> ClosureMap:
    """Inverse of :func:`to_json` (None entries back to NaN)."""
    def arr(x: Any) -> Array:
        return np.array([[[math.nan if v is None else v for v in row] for row in plane]
                         for plane in x], dtype=np.float64)

    return ClosureMap(np.asarray(doc["scales"], dtype=np.float64),
                      np.asarray(doc["horizons"], dtype=np.float64), arr(doc["error"]),
                      arr(doc["solver_error"]), np.asarray(doc["resolved"], dtype=bool),
                      dict(doc["notes"]))


def table_markdown(cm: ClosureMap) -> str:
    """One table per quantity: rows noise scale, columns horizon; '—' where unresolved."""
    out = ["# Closure-error map: Gaussian closure (eq. 5) against the exact solution "
           "(SPEC §8)", "",
           "Paper's vehicle and x0, tau = 0, noise = scale × eq. (10). Entries: "
           "|closure / exact − 1| for the variances, max_i |Δ<x_i>| / σ_i for the mean; "
           "'—': unresolved (the exact solver's estimate is neither below a tenth of the "
           "entry nor below 0.1%).", ""]
    for q, name in enumerate(QUANTITIES):
        out.append(f"## {name}\n")
        out.append("| scale × eq. (10) | " + " | ".join(f"{h:g} s" for h in cm.horizons) + " |")
        out.append("|---:|" + "---:|" * cm.horizons.size)
        for a, s in enumerate(cm.scales):
            cells = [(f"{cm.error[a, b, q]:.2%}" if cm.resolved[a, b] else "—")
                     for b in range(cm.horizons.size)]
            out.append(f"| {s:g} | " + " | ".join(cells) + " |")
        out.append("")
    if cm.notes:
        out.append("## Unresolved\n")
        out += [f"- scale {k}: {v}" for k, v in cm.notes.items()]
        out.append("")
    out.append(first_crossings_markdown(cm))
    return "\n".join(out)


def first_crossings(cm: ClosureMap, level: float) -> dict[float, float | None]:
    """Per noise scale, the first horizon where the worst quantity's error passes level."""
    # unresolved cells never count as a crossing
    worst = np.max(np.where(cm.resolved[..., None] & np.isfinite(cm.error), cm.error,
                            -np.inf), axis=2)
    out: dict[float, float | None] = {}
    for a, s in enumerate(cm.scales):
        over = np.nonzero(worst[a] > level)[0]
        out[float(s)] = float(cm.horizons[over[0]]) if over.size else None
    return out


def first_crossings_markdown(cm: ClosureMap) -> str:
    lines = ["## Where the closure's worst error passes 1% and 10%", "",
             "| scale × eq. (10) | passes 1% at | passes 10% at |", "|---:|---:|---:|"]
    c1, c10 = first_crossings(cm, LEVELS[0]), first_crossings(cm, LEVELS[1])
    for s in cm.scales:
        f = lambda v: "—" if v is None else f"{v:g} s"  # noqa: E731
        lines.append(f"| {s:g} | {f(c1[float(s)])} | {f(c10[float(s)])} |")
    return "\n".join(lines) + "\n"


def _log_edges(v: Array) -> Array:
    """Cell edges around log-spaced centres (geometric midpoints, ends mirrored)."""
    lv = np.log(np.asarray(v, dtype=np.float64))
    if lv.size == 1:
        return np.exp(np.array([lv[0] - 0.5, lv[0] + 0.5]))
    mid = 0.5 * (lv[1:] + lv[:-1])
    return np.exp(np.concatenate([[2 * lv[0] - mid[0]], mid, [2 * lv[-1] - mid[-1]]]))


def figure(cm: ClosureMap, path: Path) -> Path:
    """Heat maps (log colour) per quantity, with the 1% and 10% contour lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(2, 4, figsize=(15, 7), constrained_layout=True)
    X, Y = np.meshgrid(cm.horizons, cm.scales)
    norm = LogNorm(1e-4, 1.0)
    im = None
    for q, ax in enumerate(axes.flat):
        if q >= len(QUANTITIES):
            ax.axis("off")
            continue
        Z = np.where(cm.resolved, cm.error[..., q], np.nan)
        im = ax.pcolormesh(_log_edges(cm.horizons), _log_edges(cm.scales),
                           np.clip(Z, 1e-4, 1.0), norm=norm, cmap="magma_r", shading="flat")
        if np.sum(np.isfinite(Z)) >= 4:
            cs = ax.contour(X, Y, np.ma.masked_invalid(Z), levels=list(LEVELS),
                            colors=["tab:blue", "tab:green"], linewidths=1.8)
            ax.clabel(cs, fmt={LEVELS[0]: "1%", LEVELS[1]: "10%"}, fontsize=8)
        bad = ~cm.resolved
        if bad.any():
            ax.scatter(X[bad], Y[bad], marker="x", color="0.5", s=30, label="unresolved")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks(cm.horizons, [f"{h:g}" for h in cm.horizons], fontsize=7)
        ax.set_yticks(cm.scales, [f"{v:g}" for v in cm.scales], fontsize=7)
        ax.minorticks_off()
        ax.set_xlabel("horizon [s]")
        ax.set_ylabel("noise scale × eq. (10)")
        ax.set_title(QUANTITIES[q] if q < 6 else "mean (max |Δ| / σ)")
        ax.axhline(1.0, color="0.4", lw=0.6, ls=":")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="closure error against exact")
    fig.suptitle("Gaussian closure (eq. 5) vs exact Fokker–Planck moments (SPEC §8), paper "
                 "vehicle, tau = 0; lines: 1% (blue), 10% (green); x: unresolved")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def to_json(cm: ClosureMap) -> dict[str, Any]:
    def clean(a: Array) -> list[Any]:
        return [[[None if not math.isfinite(v) else float(v) for v in row] for row in plane]
                for plane in a]

    return {"scales": cm.scales.tolist(), "horizons": cm.horizons.tolist(),
            "quantities": list(QUANTITIES), "error": clean(cm.error),
            "solver_error": clean(cm.solver_error), "resolved": cm.resolved.tolist(),
            "notes": cm.notes,
            "first_crossing_1pct": {str(k): v for k, v in first_crossings(cm, 0.01).items()},
            "first_crossing_10pct": {str(k): v for k, v in first_crossings(cm, 0.1).items()}}


def write(cm: ClosureMap, out: Path) -> dict[str, Path]:
    """closure_map.{png,md,json} into ``out`` (staged: switched in whole on success)."""
    from auv_gym.outputs import staged_dir

    final = Path(out)
    with staged_dir(final) as tmp:
        tmp = Path(tmp)
        figure(cm, tmp / "closure_map.png")
        (tmp / "closure_map.md").write_text(table_markdown(cm), encoding="utf-8")
        (tmp / "closure_map.json").write_text(json.dumps(to_json(cm), indent=1,
                                                         allow_nan=False), encoding="utf-8")
    return {k: final / f"closure_map.{k}" for k in ("png", "md", "json")}
