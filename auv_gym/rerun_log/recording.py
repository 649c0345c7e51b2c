"""A recording file: written under a temporary name, checked whole, renamed."""

from __future__ import annotations

import contextlib
import os
import threading
import uuid
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym.outputs import temporary_path
from auv_gym.rerun_log._base import (
    _FAILED_SINKS,
    APPLICATION_ID,
    DEAD_SINK_DISCONNECT_S,
    DISCONNECT_TIMEOUT_S,
    FLUSH_TIMEOUT_S,
    PARTIAL_SUFFIX,
    WORLD,
    RecordingWriteError,
    _rr,
)
from auv_gym.rerun_log.blueprints import BlueprintKind, default_blueprint

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------
class Recording:
    """One ``.rrd`` file being written; a context manager around ``rr.RecordingStream``.

    Data goes to a unique temporary file beside ``path``, ``.<name>.<random>.partial``
    (:attr:`partial_path`), and reaches it at least every ``flush_interval_s`` seconds;
    :meth:`close` (or leaving the ``with`` block normally) finalizes the file, checks that it
    is complete (every message and the footer) and renames it to ``path`` atomically. If the
    block raises, the file is finalized but keeps its temporary name (it is incomplete). If
    the process is killed, the temporary file holds everything flushed before the kill
    (:func:`partial_files` finds it): :func:`recover` it.

    Example::

        with Recording("out/episode-0.rrd", blueprint="episode") as rec:
            log_episode(rec, times, states, actions=actions, rewards=rewards)

    Args:
        path: Destination, ending in ``.rrd``; parent directories are created.
        application_id: Rerun application id (the viewer stores layouts per id).
        recording_name: Name shown in the viewer's recording list.
        blueprint: A ``rerun.blueprint.Blueprint``, or a kind for :func:`default_blueprint`
            (``"episode"``, ``"simulation"``, ``"estimation"``, ``"training"``), or None.
            It is sent as the active and default blueprint.
        recording_id: Rerun recording id (default: a fresh UUID).
        flush_interval_s: Rerun batcher tick: buffered data reaches the file this often.

    Raises:
        ValueError: ``path`` does not end in ``.rrd`` or ``flush_interval_s`` is not > 0.
        RuntimeError: Rerun is disabled (``RERUN=off`` in the environment).
        RecordingWriteError: the file cannot be created (here) or completely written
            (:meth:`flush`, :meth:`close`).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        application_id: str = APPLICATION_ID,
        recording_name: str | None = None,
        blueprint: rrb.Blueprint | BlueprintKind | None = None,
        recording_id: str | None = None,
        flush_interval_s: float = 0.2,
    ) -> None:
        rr = _rr()
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise ValueError(f"path: a Rerun recording must end in .rrd, got {str(path)!r}")
        if not (np.isfinite(flush_interval_s) and flush_interval_s > 0):
            raise ValueError(f"flush_interval_s: must be > 0, got {flush_interval_s}")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.partial_path = temporary_path(self.path, PARTIAL_SUFFIX)
        except OSError as e:
            raise RecordingWriteError(e.errno, f"cannot create a recording beside "
                                      f"{str(self.path)!r}: {e.strerror or e}") from None
        self.stream: rr.RecordingStream = rr.RecordingStream(
            application_id,
            recording_id=recording_id or uuid.uuid4().hex,
            batcher_config=rr.ChunkBatcherConfig(flush_tick=float(flush_interval_s)),
        )
        if not self.stream.is_enabled():
            raise RuntimeError("Rerun logging is disabled (RERUN=off in the environment); "
                               f"cannot write {self.path}")
        try:
            self.stream.save(self.partial_path)
        except RuntimeError as e:
            raise RecordingWriteError(f"cannot write {str(self.path)!r}: {e}") from None
        self.closed = False
        if isinstance(blueprint, str):
            blueprint = default_blueprint(blueprint)
        if blueprint is not None:
            self.stream.send_blueprint(blueprint, make_active=True, make_default=True)
        if recording_name is not None:
            self.stream.send_recording_name(str(recording_name))
        self.stream.log(WORLD, rr.ViewCoordinates.FRD, static=True, strict=True)

    def flush(self) -> None:
        """Block until everything logged so far is in the temporary file.

        Raises:
            RecordingWriteError: the data did not reach the file within
                :data:`FLUSH_TIMEOUT_S` (the writer failed, e.g. the disk is full).
        """
        if not self.closed:
            try:
                self._flush()
            except RuntimeError as e:
                _FAILED_SINKS.append(self.stream)
                raise self._failed(e) from None

    def _flush(self) -> None:
        """Flush, and give up (RuntimeError) when the file stops growing while data is
        still pending (a sink that failed, e.g. on a full disk, never drains) or after
        :data:`FLUSH_TIMEOUT_S`."""
        waited, still, size = 0.0, 0, -1
        while True:
            try:
                self.stream.flush(timeout_sec=0.5)
                return
            except RuntimeError:
                waited += 0.5
                try:
                    now = self.partial_path.stat().st_size
                except OSError:
                    now = -2
                still = still + 1 if now == size else 0
                size = now
                if still >= 4 or waited >= FLUSH_TIMEOUT_S:
                    raise RuntimeError(f"the data did not reach the file (it stopped "
                                       f"growing at {size} bytes)") from None

    def _failed(self, why: object) -> RecordingWriteError:
        return RecordingWriteError(
            f"writing {str(self.path)!r} failed ({why}); nothing was written under that "
            f"name; the incomplete data is in {str(self.partial_path)!r}")

    def _finalize(self) -> None:
        failure: Exception | None = None
        try:
            self._flush()
        except RuntimeError as e:  # a sink that failed never drains
            failure = e
        try:
            self._disconnect(DISCONNECT_TIMEOUT_S if failure is None else DEAD_SINK_DISCONNECT_S)
        except RuntimeError as e:
            failure = failure or e
        self.closed = True
        if failure is not None:
            _FAILED_SINKS.append(self.stream)  # never dropped: its drop would flush it
            raise self._failed(failure)

    def _disconnect(self, timeout: float = DISCONNECT_TIMEOUT_S) -> None:
        """Drop the file sink (writes the footer, closes the file). A sink whose writes
        failed (a full disk) can block Rerun's disconnect for ever: wait at most
        ``timeout`` s (:data:`DISCONNECT_TIMEOUT_S`; :data:`DEAD_SINK_DISCONNECT_S` once a
        flush has failed), then give up (RuntimeError) and leave it behind."""
        errors: list[BaseException] = []

        def run() -> None:
            try:
                self.stream.disconnect()
            except BaseException as e:  # re-raised in the caller's thread
                errors.append(e)

        th = threading.Thread(target=run, name="rerun-disconnect", daemon=True)
        th.start()
        th.join(timeout)
        if th.is_alive():
            raise RuntimeError(f"Rerun did not close the file within {timeout:g} s")
        if errors:
            raise errors[0]

    def _check_complete(self) -> None:
        """Raise RecordingWriteError unless the file reads back whole, footer included."""
        rr = _rr()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                rr.chunk.RrdReader(self.partial_path).recordings()
        except (RuntimeError, OSError) as e:
            raise self._failed(f"the file does not read back: {str(e)[:200]}") from None
        if any("footer" in str(w.message) for w in caught):
            raise self._failed("its footer is missing or torn")

    def close(self) -> Path:
        """Finalize the file, check it is complete and rename it to :attr:`path`.
        Idempotent. Returns the path.

        Raises:
            RecordingWriteError: the file could not be written completely; nothing is
                left under :attr:`path` (an older file there is kept).
        """
        if not self.closed:
            self._finalize()
            self._check_complete()
            os.replace(self.partial_path, self.path)
        return self.path

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        elif not self.closed:
            with contextlib.suppress(RecordingWriteError):  # the body's error comes first
                self._finalize()  # incomplete: keep the temporary name

    def __repr__(self) -> str:
        state = "closed" if self.closed else "open"
        return f"Recording({str(self.path)!r}, {state})"



def _stream(rec: Recording | rr.RecordingStream) -> rr.RecordingStream:
    """The RecordingStream behind ``rec`` (a :class:`Recording` or a stream itself)."""
    return rec.stream if isinstance(rec, Recording) else rec
