"""Moment writers: predicted and Monte Carlo mean ± kσ bands, sample paths, and an
estimator's estimate with its NEES/NIS and their chi-square bounds."""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_style as style_
from auv_gym.dynamics import STATE_NAMES
from auv_gym.rerun_log._base import (
    MC_PATHS,
    NEES,
    NIS,
    PREDICT,
    _join,
    estimate_root,
    state_entity,
)
from auv_gym.rerun_log.recording import Recording, _stream
from auv_gym.rerun_log.writers.columns import (
    _as_1d,
    _as_2d,
    _indexes,
    _send_scalar,
    _series_style,
    _times_steps,
)

if TYPE_CHECKING:
    import rerun as rr

Array = npt.NDArray[np.float64]


def _sigma(name: str, cov: npt.ArrayLike, n: int) -> Array:
    """Standard deviations (T, 6) from covariances (T, 6, 6) or variances (T, 6)."""
    c = np.asarray(cov, dtype=np.float64)
    if c.ndim == 3 and c.shape[1:] == (6, 6):
        var = np.diagonal(c, axis1=1, axis2=2)
    elif c.ndim == 2 and c.shape[1] == 6:
        var = c
    else:
        raise ValueError(f"{name}: expected shape (T, 6, 6) or (T, 6), got {c.shape}")
    if var.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows, got {var.shape[0]}")
    if not np.all(np.isfinite(var)):
        raise ValueError(f"{name}: values must be finite")
    scale = np.maximum(np.max(np.abs(var), axis=0, keepdims=True), 1e-300)
    if np.any(var < -1e-12 * scale):
        raise ValueError(f"{name}: negative variance on the diagonal")
    return np.sqrt(np.clip(var, 0.0, None))


def _log_bands(stream: Any, root: str, idx: list[Any], mean: Array, sd: Array, k: float,
               label: str, prefix: str, color: Sequence[int], points: bool) -> None:
    """Mean ± kσ of each state in one colour (the source's); all three carry one legend name.

    ``points``: markers (mean ●, bounds ▼ ▲) instead of lines, for a few times (Monte Carlo
    moments at the requested output times, which lines would join into straight segments).
    """
    name = f"{label} (mean ±{k:g}σ)"
    for i in range(len(STATE_NAMES)):
        base = _join(prefix, state_entity(i, root))
        parts = {"mean": (mean[:, i], 2.0, "circle"),
                 "lower": (mean[:, i] - k * sd[:, i], 1.0, "down"),
                 "upper": (mean[:, i] + k * sd[:, i], 1.0, "up")}
        for part, (vals, width, marker) in parts.items():
            ent = f"{base}/{part}"
            c = color if part == "mean" else style_.with_alpha(color, style_.BAND_ALPHA)
            _series_style(stream, ent, name, c, width, points=points, marker=marker,
                          marker_size=4.0 if part == "mean" else 3.5)
            _send_scalar(stream, ent, idx, vals)


def _source_name(root: str) -> str:
    """The source a root logs: ``predict`` → ``predictor``, ``estimate/<name>`` → name."""
    last = root.strip("/").rsplit("/", 1)[-1]
    return "predictor" if last == PREDICT else last


#: Up to this many times, :func:`log_moments` draws points instead of lines by default.
FEW_TIMES = 20


def log_moments(
    rec: Recording | rr.RecordingStream,
    times: npt.ArrayLike,
    mean: npt.ArrayLike,
    cov: npt.ArrayLike,
    *,
    root: str = PREDICT,
    k: float = 3.0,
    label: str | None = None,
    steps: npt.ArrayLike | None = None,
    prefix: str = "",
    color: Sequence[int] | None = None,
    points: bool | None = None,
) -> None:
    """Log mean ± kσ per state: ``<root>/<v|omega>/<s>/{mean,lower,upper}``.

    For the moment predictor (eq. 5; ``root="predict"``) and Monte Carlo statistics
    (``root="mc"``).

    Args:
        times: (T,) seconds.
        mean: (T, 6) mean state.
        cov: (T, 6, 6) covariances (or (T, 6) variances).
        root: ``"predict"``, ``"mc"`` or another root of the entity tree.
        k: Band half-width in standard deviations.
        label: Name of the series in the legend (default: ``root``).
        color: RGB(A) colour of the mean (the bounds get it translucent); default the
            source's, :func:`auv_gym.rerun_style.estimator_color` of ``predictor``,
            ``mc`` or the estimator's name.
        points: Draw markers instead of lines; default: when there are at most
            :data:`FEW_TIMES` times (e.g. Monte Carlo moments at a few output times).
    """
    stream = _stream(rec)
    t = _as_1d("times", times)
    m = _as_2d("mean", mean, t.shape[0], 6)
    sd = _sigma("cov", cov, t.shape[0])
    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"k: must be > 0, got {k}")
    _, s = _times_steps(t.shape[0], t, steps, 0)
    c = style_.estimator_color(_source_name(root)) if color is None else tuple(color)
    pts = t.shape[0] <= FEW_TIMES if points is None else bool(points)
    _log_bands(stream, root, _indexes(t, s), m, sd, float(k),
               root if label is None else label, prefix, c, pts)


def log_sample_paths(
    rec: Recording | rr.RecordingStream,
    times: npt.ArrayLike,
    paths: npt.ArrayLike,
    *,
    root: str = MC_PATHS,
    max_paths: int = 5,
    steps: npt.ArrayLike | None = None,
    prefix: str = "",
) -> int:
    """Log the first ``max_paths`` sample paths (P, T, 6) as ``<root>/<v|omega>/<s>/<i>``.

    Drawn thin and grey (:data:`auv_gym.rerun_style.PATH_COLOR`), all under one legend
    name, ``sample paths``.

    Returns:
        The number of paths logged.
    """
    stream = _stream(rec)
    t = _as_1d("times", times)
    p = np.asarray(paths, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (t.shape[0], 6):
        raise ValueError(f"paths: expected shape (P, {t.shape[0]}, 6), got {p.shape}")
    if int(max_paths) < 0:
        raise ValueError(f"max_paths: must be >= 0, got {max_paths}")
    p = p[: int(max_paths)]
    if not np.all(np.isfinite(p)):
        raise ValueError("paths: values must be finite")
    _, s = _times_steps(t.shape[0], t, steps, 0)
    idx = _indexes(t, s)
    for j in range(p.shape[0]):
        for i in range(len(STATE_NAMES)):
            ent = _join(prefix, f"{state_entity(i, root)}/{j}")
            _series_style(stream, ent, "sample paths", style_.PATH_COLOR, style_.PATH_WIDTH)
            _send_scalar(stream, ent, idx, p[j, :, i])
    return int(p.shape[0])


#: Per stream, the bounds already logged: ``{entity root: (lower, upper)}``.
_BOUNDS_LOGGED: weakref.WeakKeyDictionary[Any, dict[str, tuple[float, float]]] = \
    weakref.WeakKeyDictionary()


#: Name under ``nees/`` and ``nis/`` of the bounds shared by every estimator.
BOUNDS = "bounds"


def _log_with_bounds(stream: Any, root: str, name: str, label: str, times: Array,
                     values: Array, bounds: tuple[float, float] | None, points: bool,
                     color: Sequence[int]) -> None:
    """``<root>/<name>/value`` in the estimator's colour, and the bounds **once** per
    recording at ``<root>/bounds/{lower,upper}`` (grey); an estimator whose bounds differ
    from those logged gets its own, ``<root>/<name>/{lower,upper}``."""
    _, s = _times_steps(times.shape[0], times, None, 0)
    idx = _indexes(times, s)
    base = f"{root}/{name}"
    _series_style(stream, f"{base}/value", label, color, 1.5, points=points)
    _send_scalar(stream, f"{base}/value", idx, values)
    if bounds is None:
        return
    lo, hi = (float(b) for b in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
        raise ValueError(f"bounds: expected finite (lower, upper), got {bounds}")
    logged = _BOUNDS_LOGGED.setdefault(stream, {})
    if root not in logged:
        logged[root] = (lo, hi)
        target, legend = f"{root}/{BOUNDS}", "95% bounds"
    elif logged[root] == (lo, hi):
        return
    else:
        target, legend = base, f"{label} 95% bounds"
    for part, val in (("lower", lo), ("upper", hi)):
        _series_style(stream, f"{target}/{part}", legend, style_.BOUNDS_COLOR, 1.0)
        _send_scalar(stream, f"{target}/{part}", idx, np.full(times.shape[0], val))


def log_estimate(
    rec: Recording | rr.RecordingStream,
    name: str,
    times: npt.ArrayLike,
    mean: npt.ArrayLike,
    cov: npt.ArrayLike,
    *,
    k: float = 3.0,
    nees: npt.ArrayLike | None = None,
    nees_bounds: tuple[float, float] | None = None,
    nis: npt.ArrayLike | None = None,
    nis_times: npt.ArrayLike | None = None,
    nis_bounds: tuple[float, float] | None = None,
    prefix: str = "",
) -> None:
    """Log an estimator's mean ± kσ per state, and optionally its NEES and NIS (SPEC §6).

    Entities: ``estimate/<name>/<v|omega>/<s>/{mean,lower,upper}``,
    ``nees/<name>/value``, ``nis/<name>/value`` (NIS as points, at the update times), all
    in the estimator's colour (:func:`auv_gym.rerun_style.estimator_color`); the bounds once
    per recording, ``nees/bounds/{lower,upper}`` and ``nis/bounds/{lower,upper}`` (an
    estimator with other bounds than the first gets its own ``nees/<name>/{lower,upper}``).
    Log the truth with :func:`log_states` (``state/…``) so the estimation panels show it
    (black) beside every estimator.

    Args:
        name: Estimator name (letters, digits, ``_-.``; not ``bounds``), e.g. ``"ekf"``.
        times: (T,) seconds.
        mean: (T, 6) estimated state.
        cov: (T, 6, 6) estimated covariance (or (T, 6) variances).
        k: Band half-width in standard deviations.
        nees: (T,) NEES (or ANEES over Monte Carlo runs) at ``times``.
        nees_bounds: Two-sided 95% bounds, e.g. ``chi2.ppf([0.025, 0.975], n*N) / N``.
        nis: (U,) NIS at the update times ``nis_times``.
        nis_times: (U,) seconds.
        nis_bounds: Two-sided 95% bounds of the NIS.
    """
    stream = _stream(rec)
    root = estimate_root(name)
    if name == BOUNDS:
        raise ValueError(f"name: {BOUNDS!r} is reserved (the shared NEES/NIS bounds)")
    color = style_.estimator_color(name)
    log_moments(stream, times, mean, cov, root=root, k=k, label=name, prefix=prefix,
                color=color, points=False)
    t = _as_1d("times", times)
    if nees is not None:
        v = _as_1d("nees", nees)
        if v.shape != t.shape:
            raise ValueError(f"nees: expected {t.shape[0]} values, got {v.shape[0]}")
        _log_with_bounds(stream, _join(prefix, NEES), name, f"{name} NEES", t, v,
                         nees_bounds, False, color)
    if nis is not None:
        if nis_times is None:
            raise ValueError("nis_times: required with nis")
        tn = _as_1d("nis_times", nis_times)
        v = _as_1d("nis", nis)
        if v.shape != tn.shape:
            raise ValueError(f"nis: expected {tn.shape[0]} values (one per nis_times), "
                             f"got {v.shape[0]}")
        _log_with_bounds(stream, _join(prefix, NIS), name, f"{name} NIS", tn, v,
                         nis_bounds, True, color)
