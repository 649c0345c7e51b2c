"""Column helpers shared by every writer (arrays checked, timelines, series styles, one
``send_columns`` per entity) and :func:`log_scalars` (one scalar series, e.g. a learning curve)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym.rerun_log._base import (
    TIMELINE_STEP,
    TIMELINE_TIME,
    _check_name,
    _rr,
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
