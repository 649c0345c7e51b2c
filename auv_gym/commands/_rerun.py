"""The ``--rerun FILE`` option shared by ``simulate``, ``predict`` and ``evaluate``.

The file is checked before any work is done (so a bad path fails at once, exit status 2
naming ``--rerun``), and the recording is written with :class:`auv_gym.rerun_log.Recording`
(under a unique temporary name beside FILE, renamed when complete; a failed write is one
line with exit status 1 and leaves nothing named FILE). Replay with ``auv-gym view FILE``.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from auv_gym.cli import UsageError, check_creatable

#: Points of the display grid on which ``simulate``/``predict`` log their curves.
DISPLAY_POINTS = 1000


def add_rerun_option(p: argparse.ArgumentParser | argparse._ArgumentGroup, what: str) -> None:
    """Add ``--rerun FILE`` (``what`` says what the recording holds)."""
    p.add_argument("--rerun", default=None, metavar="FILE.rrd",
                   help=f"also write a Rerun recording of {what} to FILE.rrd (replay: "
                        "auv-gym view FILE.rrd); folders are created")


def rerun_path(option: str, text: str | None) -> Path | None:
    """Validate the ``--rerun`` destination before any work is done (None: not asked).

    Raises:
        UsageError: not ``.rrd``, a folder, or in a folder that cannot be created or
            written.
    """
    if text is None:
        return None
    # Rerun's own log lines (e.g. a failed file sink) would break the one-line error
    # contract; a failed write is reported by auv_gym instead (RecordingWriteError).
    os.environ.setdefault("RUST_LOG", "off")
    path = Path(text)
    if path.suffix != ".rrd":
        raise UsageError(f"{option}: a Rerun recording must end in .rrd, got {text!r}")
    if path.is_dir():
        raise UsageError(f"{option}: {text!r} is a folder, expected a file name")
    check_creatable(option, text, path.parent)
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{option}: cannot overwrite {text!r} (not writable)")
    _probe(option, text, path)
    return path


def _probe(option: str, text: str, path: Path) -> None:
    """Create the folder and a temporary file beside ``path`` now (then remove the file),
    so a destination that only looks writable (a read-only mount, /proc, a full quota)
    is refused before any work, not after it."""
    import tempfile

    try:
        path.absolute().parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.absolute().parent,
                                         prefix=f".{path.name}.", suffix=".probe"):
            pass
    except OSError as err:
        raise UsageError(f"{option}: cannot write {text!r}: {err.strerror or err}") from None


def display_grid(times: npt.ArrayLike, dt: float, max_points: int = DISPLAY_POINTS,
                 ) -> npt.NDArray[np.float64]:
    """Times on which to draw curves: the requested ``times`` and about ``max_points``
    multiples of ``dt`` from 0 to their end (sorted, without near-duplicates)."""
    tt = np.unique(np.asarray(times, dtype=np.float64))
    t_end = float(tt[-1])
    if t_end <= 0:
        return tt
    stride = dt * max(1, math.ceil(t_end / dt / max_points))
    base = stride * np.arange(math.floor(t_end / stride + 1e-9) + 1)
    tol = 1e-9 * max(1.0, t_end)
    j = np.clip(np.searchsorted(tt, base), 1, len(tt) - 1) if len(tt) > 1 else np.zeros(
        len(base), dtype=np.int64)
    near = np.minimum(np.abs(base - tt[j]), np.abs(base - tt[np.maximum(j - 1, 0)])) <= tol
    return np.sort(np.concatenate([base[~near & (base <= t_end)], tt]))


def step_index(times: npt.ArrayLike, dt: float) -> npt.NDArray[np.int64]:
    """The ``step`` timeline of a time series: the integration step, ``round(t / dt)``."""
    return np.rint(np.asarray(times, dtype=np.float64) / dt).astype(np.int64)


def write_failed(option: str, path: Path, err: OSError) -> Exception:
    """The one-line error for a recording that could not be written: exit status 1
    (:class:`auv_gym.cli.WriteFailed`) when the write itself failed
    (:class:`auv_gym.rerun_log.RecordingWriteError`: disk full, I/O error), else exit 2."""
    from auv_gym.cli import WriteFailed
    from auv_gym.rerun_log import RecordingWriteError

    if isinstance(err, RecordingWriteError):
        return WriteFailed(f"{option}: {err}")
    return UsageError(f"{option}: cannot write {str(path)!r}: {err.strerror or err}")
