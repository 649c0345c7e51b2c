"""Render modes of the envs: Rerun recordings that never kill a run, and frame rendering.

``render_mode="rerun"`` goes through :class:`SafeRecorder`, a guard around
:class:`auv_gym.rerun_log.EpisodeRecorder`:

- a write failure (``OSError``, or Rerun's ``RuntimeError`` of a failed writer) out of
  ``reset``/``step``/``render``/``close`` becomes one logged warning (``logging`` and
  ``warnings.warn``, category :class:`RecordingDisabledWarning`) and switches recording
  off for that env; the episode data in flight is lost, the run goes on;
- recordings still open when the interpreter exits are finished by an ``atexit`` hook
  (registered after Rerun is imported, so it runs before Rerun's own shutdown): an env
  that is never closed leaves finished ``.rrd`` files, not ``.partial`` ones, and a later
  ``close`` from a finalizer at shutdown finds nothing left to do.

``render_mode="rgb_array"`` / ``"human"`` use :class:`auv_gym.rendering.Renderer`
(imported when the first frame is needed, so the envs build without it).
"""

from __future__ import annotations

import atexit
import importlib.util
import logging
import os
import threading
import warnings
import weakref
from typing import Any

import numpy as np

#: Render modes the envs accept: ``"rerun"`` (files), ``"rgb_array"`` (frames),
#: ``"human"`` (a window). Clients such as SB3's ``make_vec_env`` pass ``"rgb_array"``.
RENDER_MODES = ("rerun", "rgb_array", "human")


def _frames_available() -> bool:
    try:
        return importlib.util.find_spec("auv_gym.rendering") is not None
    except (ImportError, ValueError):
        return False


def _advertised() -> tuple[str, ...]:
    if not _frames_available():
        return ("rerun",)
    from auv_gym.rendering import has_display

    return RENDER_MODES if has_display() else ("rerun", "rgb_array")


#: The modes ``metadata["render_modes"]`` lists: ``"rgb_array"`` only where
#: :mod:`auv_gym.rendering` exists, ``"human"`` only where there is also a display (else
#: their ``render()`` raises: nothing to draw with, nowhere to show it).
ADVERTISED_RENDER_MODES = _advertised()
#: Default folder of the ``render_mode="rerun"`` recordings (``rerun_dir``).
DEFAULT_RERUN_DIR = "runs/rerun"
#: Default number of steps between two flushes of the open episode (``rerun_flush_every``).
DEFAULT_RERUN_FLUSH_EVERY = 100

_log = logging.getLogger("auv_gym.envs")
_OPEN: weakref.WeakSet[SafeRecorder] = weakref.WeakSet()
_HOOK = threading.Lock()
_hooked = False


class RecordingDisabledWarning(RuntimeWarning):
    """A Rerun recording of an env failed to write and was switched off."""


def _close_all() -> None:
    for rec in list(_OPEN):
        rec.close()


def _hook_exit() -> None:
    """Register :func:`_close_all` once, after Rerun's own exit handlers (it runs first)."""
    global _hooked
    with _HOOK:
        if not _hooked:
            import rerun  # noqa: F401  (its atexit handlers first, so ours runs before them)

            atexit.register(_close_all)
            _hooked = True


def check_render_args(render_mode: Any, rerun_dir: Any, rerun_flush_every: Any) -> None:
    """Validate ``render_mode``, ``rerun_dir`` and ``rerun_flush_every`` (ValueError names it)."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got "
                         f"{render_mode!r}")
    if not isinstance(rerun_dir, str | os.PathLike) or not str(rerun_dir):
        raise ValueError(f"rerun_dir must be a non-empty path, got {rerun_dir!r}")
    if isinstance(rerun_flush_every, bool) or not isinstance(rerun_flush_every, int | np.integer) \
            or rerun_flush_every < 1:
        raise ValueError(f"rerun_flush_every must be an integer >= 1, got "
                         f"{rerun_flush_every!r}")


class SafeRecorder:
    """An :class:`~auv_gym.rerun_log.EpisodeRecorder` whose failures disable it (see module)."""

    def __init__(self, directory: str | os.PathLike[str], flush_every: int,
                 obs_names: list[str], action_names: list[str]) -> None:
        from auv_gym.rerun_log import EpisodeRecorder

        kwargs: dict[str, Any] = {"obs_names": obs_names}
        if action_names != ["X", "Y", "Z", "K", "M", "N"]:
            kwargs["action_names"] = action_names
        self._rec: Any = EpisodeRecorder(directory, "episode", blueprint="episode",
                                         flush_every=int(flush_every), **kwargs)
        self.enabled = True
        self.error: BaseException | None = None

    def _call(self, method: str, **kwargs: Any) -> None:
        if not self.enabled:
            return
        try:
            getattr(self._rec, method)(**kwargs)
        except (OSError, RuntimeError) as e:
            self.enabled = False
            self.error = e
            _OPEN.discard(self)
            msg = (f"Rerun recording to {self._rec.directory} failed ({type(e).__name__}: "
                   f"{e}); recording is switched off for this env, the run goes on")
            _log.warning(msg)
            warnings.warn(msg, RecordingDisabledWarning, stacklevel=4)

    def begin(self, **points: Any) -> None:
        if self.enabled:
            _hook_exit()
            _OPEN.add(self)
        self._call("begin", **points)

    def step(self, **values: Any) -> None:
        self._call("step", **values)

    def end(self) -> None:
        self._call("end")

    def flush(self) -> None:
        self._call("flush")

    def close(self) -> None:
        self._call("close")
        _OPEN.discard(self)

    @property
    def paths(self) -> list[Any]:
        return list(self._rec.paths)


class FrameRenderer:
    """``rgb_array`` / ``human`` frames of one row through :mod:`auv_gym.rendering`."""

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self._r: Any = None
        self._missing = False

    def _renderer(self) -> Any:
        if self._r is None:
            try:
                from auv_gym.rendering import Renderer
            except ImportError as e:
                from gymnasium.error import DependencyNotInstalled

                raise DependencyNotInstalled(f"render_mode={self.mode!r} needs "
                                             f"auv_gym.rendering ({e})") from None
            self._r = Renderer(mode=self.mode)
        return self._r

    def reset(self) -> None:
        if self._available():
            self._renderer().reset()

    def add(self, state: Any, position_ned: Any, quaternion: Any, tau: Any, t: float) -> None:
        if self._available():
            self._renderer().add(state, position_ned, quaternion, tau, t)

    def _available(self) -> bool:
        """Whether :mod:`auv_gym.rendering` can be imported (tried once)."""
        if self._r is not None:
            return True
        if self._missing:
            return False
        try:
            import auv_gym.rendering  # noqa: F401
        except ImportError:
            self._missing = True
            return False
        return True

    def frame(self) -> Any:
        r = self._renderer()
        if self.mode == "human":
            r.show()
            return None
        return r.frame()

    def close(self) -> None:
        if self._r is not None:
            self._r.close()
            self._r = None
