"""Writers: whole episodes, moments, sample paths, estimates and curves as columns."""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_style as style_
from auv_gym.dynamics import INPUT_NAMES, INPUT_UNITS, STATE_NAMES
from auv_gym.rerun_log._base import (
    ACTION,
    AUV,
    AUV_ANGULAR_VELOCITY,
    AUV_AXES,
    AUV_BODY,
    AUV_VELOCITY,
    BODY_HALF_SIZES,
    MC_PATHS,
    NEES,
    NIS,
    OBS,
    PREDICT,
    REWARD,
    STATE,
    TIMELINE_STEP,
    TIMELINE_TIME,
    TRAIL,
    WORLD,
    _check_name,
    _component_color,
    _join,
    _rr,
    estimate_root,
    state_entity,
    tau_entity,
)
from auv_gym.rerun_log.recording import Recording, _stream

if TYPE_CHECKING:
    import rerun as rr

Array = npt.NDArray[np.float64]


def _as_1d(name: str, values: npt.ArrayLike) -> Array:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: values must be finite")
    return a


def _as_2d(name: str, values: npt.ArrayLike, rows: int | None, cols: int | None) -> Array:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1 and cols is None:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D array (steps, components), got shape {a.shape}")
    if rows is not None and a.shape[0] != rows:
        raise ValueError(f"{name}: expected {rows} rows, got {a.shape[0]}")
    if cols is not None and a.shape[1] != cols:
        raise ValueError(f"{name}: expected {cols} columns, got {a.shape[1]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: values must be finite")
    return a


def _ns(times: Array) -> npt.NDArray[np.timedelta64]:
    """Seconds → integer nanoseconds (rounded, not truncated as ``t * 1e9`` would be)."""
    return np.rint(times * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _indexes(times: Array | None, steps: npt.NDArray[np.int64] | None) -> list[Any]:
    rr = _rr()
    idx = []
    if times is not None:
        idx.append(rr.TimeColumn(TIMELINE_TIME, duration=_ns(times)))
    if steps is not None:
        idx.append(rr.TimeColumn(TIMELINE_STEP, sequence=steps))
    if not idx:
        raise ValueError("times: need times or steps to place the data on a timeline")
    return idx


def _series_style(stream: Any, entity: str, name: str, color: Sequence[int] | None,
                  width: float | None = None, points: bool = False,
                  marker: str | None = None, marker_size: float = 3.0) -> None:
    rr = _rr()
    kw: dict[str, Any] = {"names": name}
    if color is not None:
        kw["colors"] = [tuple(color)]
    if points:
        if marker is not None:
            kw["markers"] = marker
        stream.log(entity, rr.SeriesPoints(**kw, marker_sizes=marker_size), static=True,
                   strict=True)
    else:
        if width is not None:
            kw["widths"] = width
        stream.log(entity, rr.SeriesLines(**kw), static=True, strict=True)


def _send_scalar(stream: Any, entity: str, indexes: list[Any], values: Array) -> None:
    rr = _rr()
    stream.send_columns(entity, indexes=indexes, columns=rr.Scalars.columns(scalars=values),
                        strict=True)


def _times_steps(
    n: int, times: npt.ArrayLike | None, steps: npt.ArrayLike | None, step_offset: int,
) -> tuple[Array | None, npt.NDArray[np.int64]]:
    t = None
    if times is not None:
        t = _as_1d("times", times)
        if t.shape[0] != n:
            raise ValueError(f"times: expected {n} values, got {t.shape[0]}")
    if steps is None:
        s = int(step_offset) + np.arange(n, dtype=np.int64)
    else:
        s = np.asarray(steps)
        if s.shape != (n,) or not np.issubdtype(s.dtype, np.integer):
            raise ValueError(f"steps: expected {n} integers, got shape {s.shape} ({s.dtype})")
        s = s.astype(np.int64) + int(step_offset)
    return t, s


def _quat_xyzw(q_wxyz: Array) -> Array:
    norm = np.linalg.norm(q_wxyz, axis=1, keepdims=True)
    if np.any(norm < 1e-9):
        raise ValueError("quaternions: zero quaternion")
    q = q_wxyz / norm
    return q[:, [1, 2, 3, 0]]  # Rerun stores (x, y, z, w)


def _trail_strips(pos: Array, max_points: int, start: int = 0) -> list[Array]:
    """For each step k >= start, the path 0..k (at most ``max_points`` points, last exact)."""
    strips = []
    for k in range(start, pos.shape[0]):
        if k + 1 <= max_points:
            strips.append(pos[: k + 1])
        else:
            idx = np.unique(np.rint(np.linspace(0, k, max_points)).astype(np.int64))
            strips.append(pos[idx])
    return strips


def log_static_geometry(rec: Recording | rr.RecordingStream, *, prefix: str = "",
                        body_half_sizes: Sequence[float] = BODY_HALF_SIZES) -> None:
    """Static parts of the 3-D scene: NED view coordinates, hull ellipsoid, body axes."""
    rr = _rr()
    stream = _stream(rec)
    hs = np.asarray(body_half_sizes, dtype=np.float64)
    if hs.shape != (3,) or not np.all(hs > 0):
        raise ValueError(f"body_half_sizes: expected 3 positive numbers, got {body_half_sizes}")
    stream.log(_join(prefix, WORLD), rr.ViewCoordinates.FRD, static=True, strict=True)
    stream.log(_join(prefix, AUV_BODY),
               rr.Ellipsoids3D(half_sizes=[hs], colors=[(235, 200, 40)], fill_mode="solid"),
               static=True, strict=True)
    length = 1.5 * hs[0]
    stream.log(_join(prefix, AUV_AXES),
               rr.Arrows3D(vectors=[[length, 0, 0], [0, 0.5 * length, 0], [0, 0, 0.5 * length]],
                           colors=[(230, 60, 60), (60, 200, 60), (60, 100, 240)],
                           labels=["x fwd", "y stbd", "z down"]),
               static=True, strict=True)


def log_states(
    rec: Recording | rr.RecordingStream,
    times: npt.ArrayLike | None,
    states: npt.ArrayLike,
    *,
    root: str = STATE,
    steps: npt.ArrayLike | None = None,
    step_offset: int = 0,
    prefix: str = "",
    label: str = "",
    style: bool = True,
) -> None:
    """Log a state trajectory (T, 6) as six scalar series ``<root>/v/vx`` … ``<root>/omega/r``.

    ``style=False`` leaves out the static series names and colours (already sent by an
    earlier call for the same entities).
    """
    stream = _stream(rec)
    x = _as_2d("states", states, None, len(STATE_NAMES))
    t, s = _times_steps(x.shape[0], times, steps, step_offset)
    idx = _indexes(t, s)
    for i, name in enumerate(STATE_NAMES):
        ent = _join(prefix, state_entity(i, root))
        if style:
            _series_style(stream, ent, f"{label}{name}", style_.quantity_color(i))
        _send_scalar(stream, ent, idx, x[:, i])


def log_episode(
    rec: Recording | rr.RecordingStream,
    times: npt.ArrayLike | None = None,
    states: npt.ArrayLike | None = None,
    *,
    actions: npt.ArrayLike | None = None,
    tau: npt.ArrayLike | None = None,
    rewards: npt.ArrayLike | None = None,
    observations: npt.ArrayLike | None = None,
    positions_ned: npt.ArrayLike | None = None,
    quaternions: npt.ArrayLike | None = None,
    steps: npt.ArrayLike | None = None,
    step_offset: int = 0,
    prefix: str = "",
    action_names: Sequence[str] | None = None,
    obs_names: Sequence[str] | None = None,
    velocity_scale: float = 2.0,
    trail_max_points: int = 500,
    first_point: int = 0,
) -> None:
    """Log one episode (or trajectory) as columns: one ``send_columns`` per entity.

    Point quantities have one row per time point ``t_0 … t_T`` (T+1 rows: the reset and
    every step): ``times``, ``states``, ``observations``, ``positions_ned``, ``quaternions``.
    Transition quantities have one row per step (T rows): ``actions[i]`` and ``tau[i]`` are
    held over ``[t_i, t_{i+1})`` and logged at ``t_i``; ``rewards[i]`` is the reward of that
    transition, logged at ``t_{i+1}`` (when it is received).

    Args:
        rec: A :class:`Recording` or a ``rr.RecordingStream``.
        times: (T+1,) simulated time in seconds (``sim_time``); None logs ``step`` only.
        states: (T+1, 6) body velocities ``(vx, vy, vz, p, q, r)`` → ``state/…``.
        actions: (T, m) → ``action/<name>``.
        tau: (T, 6) applied forces and moments → ``tau/force/…``, ``tau/moment/…``.
        rewards: (T,) → ``reward``.
        observations: (T+1, d) → ``obs/<name>``.
        positions_ned: (T+1, 3) position in the NED frame (m) → ``world/auv`` translation and
            ``world/trail``.
        quaternions: (T+1, 4) attitude body→NED, scalar first ``(w, x, y, z)`` (the env's
            convention; reordered to Rerun's ``(x, y, z, w)`` here).
        steps: (T+1,) integer step of each point (default ``0 … T``).
        step_offset: Added to ``steps`` (several episodes in one recording).
        prefix: Entity prefix for the whole tree (e.g. ``"episode/3"``).
        action_names: Names of the action components (default: the env's force names when
            m = 6, else ``a0 …``).
        obs_names: Names of the observation components (default ``o0 …``).
        velocity_scale: Length in metres of the velocity arrow per m/s (and per rad/s).
        trail_max_points: Points per trail strip (older points are thinned beyond this).
        first_point: Points ``0 … first_point - 1`` (and the transitions between them) were
            logged before, by an earlier call with the same episode's arrays cut at
            ``first_point`` (an episode sent in segments while it runs): only the rest is
            sent, i.e. points from ``first_point`` and transitions from ``first_point - 1``
            (the one that ends at it); the trail still starts at point 0, and the static
            styling is not sent again. 0 (default) sends everything.

    Raises:
        ValueError: Inconsistent lengths or shapes, non-finite values (naming the argument).
    """
    rr = _rr()
    stream = _stream(rec)
    point_arrays = {"times": times, "states": states, "observations": observations,
                    "positions_ned": positions_ned, "quaternions": quaternions}
    n = None
    for a in point_arrays.values():
        if a is not None:
            n = int(np.shape(a)[0])
            break
    if n is None:
        raise ValueError("times: need at least one of times, states, observations, "
                         "positions_ned, quaternions")
    t, s = _times_steps(n, times, steps, step_offset)
    p0 = int(first_point)
    if not 0 <= p0 < n:
        raise ValueError(f"first_point: must be in 0..{n - 1} (the points given), got "
                         f"{first_point}")
    q0 = max(p0 - 1, 0)  # first transition to send
    style = p0 == 0
    idx = _indexes(None if t is None else t[p0:], s[p0:])
    if n >= 2:
        idx_from = _indexes(None if t is None else t[q0:-1], s[q0:-1])  # transitions, at t_i
        idx_to = _indexes(None if t is None else t[q0 + 1:], s[q0 + 1:])  # rewards, t_{i+1}
    send_transitions = n >= 2 and n - 1 > q0
    if int(trail_max_points) < 2:
        raise ValueError(f"trail_max_points: must be >= 2, got {trail_max_points}")
    if not (np.isfinite(velocity_scale) and velocity_scale > 0):
        raise ValueError(f"velocity_scale: must be > 0, got {velocity_scale}")

    x = None
    if states is not None:
        x = _as_2d("states", states, n, len(STATE_NAMES))
        log_states(stream, None if t is None else t[p0:], x[p0:], steps=s[p0:], prefix=prefix,
                   style=style)
    if observations is not None:
        o = _as_2d("observations", observations, n, None)
        names = list(obs_names) if obs_names is not None else [f"o{j}" for j in range(o.shape[1])]
        if len(names) != o.shape[1]:
            raise ValueError(f"obs_names: expected {o.shape[1]} names, got {len(names)}")
        for j, nm in enumerate(names):
            ent = _join(prefix, f"{OBS}/{_check_name('obs_names', nm)}")
            if style:
                _series_style(stream, ent, nm, _component_color(nm, j))
            _send_scalar(stream, ent, idx, o[p0:, j])
    transitions = {"actions": actions, "tau": tau, "rewards": rewards}
    for name, a in transitions.items():
        if a is not None and int(np.shape(a)[0]) != n - 1:
            raise ValueError(f"{name}: expected {n - 1} rows (one per step between the "
                             f"{n} time points), got {np.shape(a)[0]}")
    if actions is not None and n >= 2:
        a = _as_2d("actions", actions, n - 1, None)
        if action_names is not None:
            names = list(action_names)
        elif a.shape[1] == len(INPUT_NAMES):
            names = list(INPUT_NAMES)
        else:
            names = [f"a{j}" for j in range(a.shape[1])]
        if len(names) != a.shape[1]:
            raise ValueError(f"action_names: expected {a.shape[1]} names, got {len(names)}")
        for j, nm in enumerate(names):
            ent = _join(prefix, f"{ACTION}/{_check_name('action_names', nm)}")
            if style:
                _series_style(stream, ent, nm, _component_color(nm, j))
            if send_transitions:
                _send_scalar(stream, ent, idx_from, a[q0:, j])
    if tau is not None and n >= 2:
        f = _as_2d("tau", tau, n - 1, len(INPUT_NAMES))
        for j, nm in enumerate(INPUT_NAMES):
            ent = _join(prefix, tau_entity(j))
            if style:
                _series_style(stream, ent, f"{nm} [{INPUT_UNITS[j]}]", style_.quantity_color(j))
            if send_transitions:
                _send_scalar(stream, ent, idx_from, f[q0:, j])
    if rewards is not None and n >= 2:
        r = _as_1d("rewards", rewards)
        ent = _join(prefix, REWARD)
        if style:
            _series_style(stream, ent, "reward", (230, 170, 30))
        if send_transitions:
            _send_scalar(stream, ent, idx_to, r[q0:])

    if positions_ned is None and quaternions is None:
        return
    if style:
        log_static_geometry(stream, prefix=prefix)
    pos = (_as_2d("positions_ned", positions_ned, n, 3) if positions_ned is not None
           else np.zeros((n, 3)))
    cols: dict[str, Any] = {"translation": pos[p0:]}
    if quaternions is not None:
        q = _quat_xyzw(_as_2d("quaternions", quaternions, n, 4)[p0:])
        cols["quaternion"] = q
    stream.send_columns(_join(prefix, AUV), indexes=idx,
                        columns=rr.Transform3D.columns(**cols), strict=True)
    if positions_ned is not None:
        strips = _trail_strips(pos, int(trail_max_points), start=p0)
        if style:
            stream.log(_join(prefix, TRAIL), rr.LineStrips3D.from_fields(
                colors=[(90, 200, 250)], radii=[-1.5]), static=True, strict=True)
        stream.send_columns(_join(prefix, TRAIL), indexes=idx,
                            columns=rr.LineStrips3D.columns(strips=strips), strict=True)
    if x is not None:
        if style:
            stream.log(_join(prefix, AUV_VELOCITY), rr.Arrows3D.from_fields(
                colors=[(250, 120, 30)], labels=["v"]), static=True, strict=True)
            stream.log(_join(prefix, AUV_ANGULAR_VELOCITY), rr.Arrows3D.from_fields(
                colors=[(200, 80, 220)], labels=["ω"]), static=True, strict=True)
        stream.send_columns(_join(prefix, AUV_VELOCITY), indexes=idx,
                            columns=rr.Arrows3D.columns(vectors=velocity_scale * x[p0:, :3]),
                            strict=True)
        stream.send_columns(_join(prefix, AUV_ANGULAR_VELOCITY), indexes=idx,
                            columns=rr.Arrows3D.columns(vectors=velocity_scale * x[p0:, 3:]),
                            strict=True)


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


def log_scalars(
    rec: Recording | rr.RecordingStream,
    entity: str,
    index: npt.ArrayLike,
    values: npt.ArrayLike,
    *,
    timeline: str = TIMELINE_STEP,
    name: str | None = None,
    color: Sequence[int] | None = None,
    points: bool = False,
) -> None:
    """Log one scalar series in one ``send_columns`` call, e.g. a learning curve.

    Args:
        entity: Entity path, e.g. ``"train/episode_return"`` (see :data:`TRAIN`).
        index: (N,) positions on ``timeline``: integers for a sequence timeline (``"step"``,
            or e.g. ``"timestep"`` for environment steps in training), seconds for
            ``"sim_time"``.
        values: (N,) values.
        timeline: Timeline name; ``"sim_time"`` is a duration, any other a sequence.
        name: Legend name (default: last part of ``entity``).
        color: RGB(A) colour of the series.
        points: Draw points (``SeriesPoints``) instead of a line.
    """
    rr = _rr()
    stream = _stream(rec)
    v = _as_1d("values", values)
    if timeline == TIMELINE_TIME:
        t = _as_1d("index", index)
        idx = [rr.TimeColumn(TIMELINE_TIME, duration=_ns(t))]
    else:
        i = np.asarray(index)
        if i.ndim != 1 or not np.issubdtype(i.dtype, np.integer):
            raise ValueError(f"index: expected 1-D integers for sequence timeline {timeline!r}")
        t = i
        idx = [rr.TimeColumn(_check_name("timeline", timeline), sequence=i.astype(np.int64))]
    if t.shape != v.shape:
        raise ValueError(f"values: expected {t.shape[0]} values (one per index), got {v.shape[0]}")
    entity = entity.strip("/")
    if not entity:
        raise ValueError("entity: must be a non-empty entity path")
    _series_style(stream, entity, name or entity.rsplit("/", 1)[-1], color, points=points)
    _send_scalar(stream, entity, idx, v)
