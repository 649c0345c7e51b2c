"""The per-step buffer an env appends to, and the episode recorder."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym.rerun_log._base import _NAME_RE
from auv_gym.rerun_log.blueprints import BlueprintKind, default_blueprint
from auv_gym.rerun_log.recording import Recording
from auv_gym.rerun_log.writers import log_episode

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# Per-step buffer (what an env appends to; no Rerun calls per step)
# ---------------------------------------------------------------------------------------
class EpisodeBuffer:
    """Preallocated numpy storage for one episode, flushed as columns at its end.

    Per step it only copies a few numbers into arrays (no Rerun import, no Rerun call);
    arrays are allocated when a key is first seen and grow by doubling.

    Point keys (one row at :meth:`start` and one per :meth:`step`): ``time``, ``state``,
    ``obs``, ``position_ned``, ``quaternion`` (w, x, y, z), ``reference_position`` (the
    tracking task's reference point in NED). Transition keys (one row per
    :meth:`step`): ``action``, ``reward``, ``tau``. A key given once must be given every time.

    Example (inside an env with ``render_mode="rerun"``)::

        self._rr_buffer = EpisodeBuffer()            # only when logging is on
        # reset:
        self._rr_buffer.start(time=0.0, state=x, position_ned=p, quaternion=q)
        # step:
        self._rr_buffer.step(action=a, reward=r, tau=tau, time=t, state=x, ...)
        # episode end:
        with Recording(path, blueprint="episode") as rec:
            self._rr_buffer.log(rec)
    """

    POINT_KEYS = ("time", "state", "obs", "position_ned", "quaternion", "reference_position")
    TRANSITION_KEYS = ("action", "reward", "tau")

    def __init__(self, capacity: int = 512) -> None:
        if int(capacity) < 1:
            raise ValueError(f"capacity: must be >= 1, got {capacity}")
        self._capacity = int(capacity)
        self._data: dict[str, Array] = {}
        self._n_points = 0
        self._n_steps = 0

    @property
    def n_points(self) -> int:
        """Number of time points (reset + steps)."""
        return self._n_points

    def __len__(self) -> int:
        """Number of steps (transitions) recorded."""
        return self._n_steps

    def clear(self) -> None:
        """Forget the episode."""
        self._data = {}
        self._n_points = 0
        self._n_steps = 0

    def _put(self, key: str, row: int, value: Any) -> None:
        arr = self._data.get(key)
        if arr is None:
            if row != 0:
                raise ValueError(f"{key}: given at row {row} but not from the start of the episode")
            shape = np.shape(value)
            arr = np.empty((self._capacity, *shape), dtype=np.float64)
            self._data[key] = arr
        elif row >= arr.shape[0]:
            new = np.empty((2 * arr.shape[0], *arr.shape[1:]), dtype=np.float64)
            new[: arr.shape[0]] = arr
            self._data[key] = arr = new
        arr[row] = value

    def _check_complete(self, keys: Iterable[str], given: Mapping[str, Any], row: int) -> None:
        if row == 0:
            return
        for key in keys:
            if key in self._data and given.get(key) is None:
                raise ValueError(f"{key}: missing at row {row} (given earlier in the episode)")

    def start(self, **points: Any) -> None:
        """Begin an episode with the reset point (``time=``, ``state=``, ``obs=``, …)."""
        unknown = set(points) - set(self.POINT_KEYS)
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: not a point key {self.POINT_KEYS}")
        self._n_points = 0
        self._n_steps = 0
        self._data = {}  # a new episode may log another set of keys
        for key, value in points.items():
            if value is not None:
                self._put(key, 0, value)
        self._n_points = 1

    def step(self, *, action: Any = None, reward: Any = None, tau: Any = None,
             **points: Any) -> None:
        """Record one transition and the point it leads to."""
        if self._n_points == 0:
            raise ValueError("step: call start() first (the reset point)")
        unknown = set(points) - set(self.POINT_KEYS)
        if unknown:
            raise ValueError(f"{sorted(unknown)[0]}: not a point key {self.POINT_KEYS}")
        trans = {"action": action, "reward": reward, "tau": tau}
        self._check_complete(self.TRANSITION_KEYS, trans, self._n_steps)
        self._check_complete(self.POINT_KEYS, points, self._n_points)
        for key, value in trans.items():
            if value is not None:
                self._put(key, self._n_steps, value)
        for key, value in points.items():
            if value is not None:
                self._put(key, self._n_points, value)
        self._n_steps += 1
        self._n_points += 1

    def arrays(self) -> dict[str, Array]:
        """Copies of the recorded arrays, trimmed to the episode (point keys: T+1 rows)."""
        out = {}
        for key, arr in self._data.items():
            n = self._n_points if key in self.POINT_KEYS else self._n_steps
            out[key] = arr[:n].copy()
        return out

    def log(self, rec: Recording | rr.RecordingStream, *, first_point: int = 0,
            **kwargs: Any) -> None:
        """Send the episode to ``rec`` with :func:`log_episode` (``kwargs`` pass through).

        ``first_point > 0`` sends only what came after an earlier ``log`` of the first
        ``first_point`` points (see :func:`log_episode`).
        """
        a = self.arrays()
        obs = a.get("obs")
        if obs is not None:
            obs = obs.reshape(obs.shape[0], -1)
        act = a.get("action")
        if act is not None:
            act = act.reshape(act.shape[0], -1)
        log_episode(rec, a.get("time"), a.get("state"), actions=act, tau=a.get("tau"),
                    rewards=a.get("reward"), observations=obs,
                    positions_ned=a.get("position_ned"), quaternions=a.get("quaternion"),
                    reference_positions_ned=a.get("reference_position"),
                    first_point=first_point, **kwargs)


def _named_blueprint(blueprint: Any, log_kwargs: Mapping[str, Any]) -> Any:
    """A blueprint kind built for the logged names (panels grouped by unit), else as is."""
    if isinstance(blueprint, str):
        return default_blueprint(blueprint, action_names=log_kwargs.get("action_names"),
                                 obs_names=log_kwargs.get("obs_names"),
                                 prefix=log_kwargs.get("prefix", ""))
    return blueprint


def write_episode(path: str | os.PathLike[str], buffer: EpisodeBuffer, *,
                  recording_name: str | None = None,
                  blueprint: rrb.Blueprint | BlueprintKind | None = "episode",
                  **kwargs: Any) -> Path:
    """Write ``buffer`` to its own ``.rrd`` at ``path`` (atomically); returns the path.

    A blueprint kind is built with the ``action_names`` / ``obs_names`` of ``kwargs``.
    """
    with Recording(path, recording_name=recording_name,
                   blueprint=_named_blueprint(blueprint, kwargs)) as rec:
        buffer.log(rec, **kwargs)
    return Path(path)


class EpisodeRecorder:
    """Each episode to its own file ``<directory>/<name_prefix>-<k>.rrd`` (k = 0, 1, …).

    What an env with ``render_mode="rerun"`` (or the :class:`~auv_gym.wrappers.RecordEpisodes`
    wrapper) holds: :meth:`begin` at reset, :meth:`step` per step (numpy copies only),
    :meth:`end` when the episode terminates or is truncated, :meth:`close` with the env. A
    :meth:`begin` while an episode is open writes that episode first (cut short by a reset);
    :meth:`close` writes a partial episode. Rerun is imported when the first file is opened.

    By default (``flush_every=None``) an episode lives in memory until it ends and is then
    written in one go, so a process killed mid-episode loses that episode. With
    ``flush_every=N`` the file (``<name>.rrd.partial`` until the episode ends) is opened
    when the episode reaches N steps, and every N steps (and at :meth:`flush`) the steps
    not yet sent are sent as columns and flushed to disk: a kill then loses at most the
    last N - 1 steps, and :func:`recover` (or :class:`RecordingReader`) reads the rest.
    Either way the finished file holds the same rows.

    Args:
        directory: Where the files go (created when the first one is written).
        name_prefix: File name prefix.
        blueprint: Blueprint kind or object of every file (default ``"episode"``).
        flush_every: Send and flush the episode every this many steps (>= 1), or None.
        log_kwargs: Passed on to :func:`log_episode` (e.g. ``action_names``).

    Attributes:
        paths: The files finished so far, in order.
    """

    def __init__(self, directory: str | os.PathLike[str], name_prefix: str = "episode", *,
                 blueprint: rrb.Blueprint | BlueprintKind | None = "episode",
                 flush_every: int | None = None, **log_kwargs: Any) -> None:
        if not isinstance(name_prefix, str) or not _NAME_RE.match(name_prefix):
            raise ValueError(f"name_prefix: must be a non-empty name of letters, digits, "
                             f"'_', '-', '.', got {name_prefix!r}")
        if flush_every is not None and (isinstance(flush_every, bool)
                                        or not isinstance(flush_every, int | np.integer)
                                        or flush_every < 1):
            raise ValueError(f"flush_every: must be an integer >= 1 or None, got "
                             f"{flush_every!r}")
        self.directory = Path(directory)
        self.name_prefix = name_prefix
        self.blueprint = blueprint
        self.flush_every = None if flush_every is None else int(flush_every)
        self.log_kwargs = log_kwargs
        self.buffer = EpisodeBuffer()
        self.paths: list[Path] = []
        self._open = False
        self._rec: Recording | None = None
        self._sent_points = 0  # points of the open episode already sent to self._rec
        self._sent_steps = 0

    @property
    def episode_index(self) -> int:
        """Index ``k`` of the next file to be written."""
        return len(self.paths)

    def _path(self) -> Path:
        return self.directory / f"{self.name_prefix}-{self.episode_index}.rrd"

    def begin(self, **points: Any) -> None:
        """Start an episode with its reset point (see :meth:`EpisodeBuffer.start`)."""
        self.end()
        self.buffer.start(**points)
        self._open = True

    def step(self, **values: Any) -> None:
        """Record one step (see :meth:`EpisodeBuffer.step`); ignored when no episode is open."""
        if self._open:
            self.buffer.step(**values)
            if self.flush_every is not None and \
                    len(self.buffer) - self._sent_steps >= self.flush_every:
                self.flush()

    def flush(self) -> None:
        """Send the open episode's new steps to its ``.partial`` file and flush it to disk.

        Opens the file on the first call of an episode; does nothing without a new step.
        """
        if not self._open or len(self.buffer) == self._sent_steps:
            return
        if self._rec is None:
            k = self.episode_index
            self._rec = Recording(self._path(), recording_name=f"{self.name_prefix} {k}",
                                  blueprint=_named_blueprint(self.blueprint, self.log_kwargs))
        self.buffer.log(self._rec, first_point=self._sent_points, **self.log_kwargs)
        self._rec.flush()
        self._sent_points = self.buffer.n_points
        self._sent_steps = len(self.buffer)

    def end(self) -> Path | None:
        """Write the open episode (if it has a step) to its file; returns the path or None."""
        path = None
        if self._open and len(self.buffer) > 0:
            if self.flush_every is None:
                k = self.episode_index
                path = write_episode(self._path(), self.buffer,
                                     recording_name=f"{self.name_prefix} {k}",
                                     blueprint=self.blueprint, **self.log_kwargs)
            else:
                self.flush()
                assert self._rec is not None
                path = self._rec.close()
            self.paths.append(path)
        self.buffer.clear()
        self._open = False
        self._rec = None
        self._sent_points = self._sent_steps = 0
        return path

    def close(self) -> None:
        """Write a partial episode, if one is open."""
        self.end()
