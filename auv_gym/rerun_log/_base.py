"""Names shared by the Rerun modules: versions, the entity tree, temporary files, lazy imports."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_style as style_
from auv_gym.dynamics import INPUT_NAMES, STATE_NAMES

Array = npt.NDArray[np.float64]

if TYPE_CHECKING:
    pass




#: The pinned rerun-sdk version (pyproject.toml); ``.rrd`` files are tied to it.
RERUN_VERSION = "0.41.0"
#: Application id of every recording the project writes (the viewer keys blueprints by it).
APPLICATION_ID = "auv_gym"
#: Suffix of a recording that is still being written (or whose writer was killed).
PARTIAL_SUFFIX = ".partial"
#: Seconds a flush may wait for the file before the write counts as failed (a sink that
#: failed, e.g. on a full disk, never drains).
FLUSH_TIMEOUT_S = 120.0
#: Longest wait for Rerun to write a file's footer and close it (see Recording._disconnect).
DISCONNECT_TIMEOUT_S = 60.0
#: The same wait once a flush has already failed: the footer can only go to a dead sink
#: (seen on CI: the close of a sink a full disk had stopped blocked its whole 60 s).
DEAD_SINK_DISCONNECT_S = 2.0
#: Streams whose file sink failed (flush or close gave up). Rerun's at-exit shutdown
#: flushes every sink and can block for ever on one of these (seen on CI after a full
#: disk), so they are kept alive here and :func:`sink_failed` tells a process to end
#: without that shutdown (the command line does: ``auv_gym.cli``).
_FAILED_SINKS: list[Any] = []
_PARTIAL_RE = re.compile(r"^\.(?P<name>.+)\.[a-z0-9_]{8}" + re.escape(PARTIAL_SUFFIX) + "$")


def sink_failed() -> bool:
    """Whether a recording of this process had its file sink fail (disk full, I/O
    error). Such a sink can make Rerun's at-exit shutdown block for ever: a process that
    sees ``True`` should end with :func:`os._exit` once its outputs are flushed."""
    return bool(_FAILED_SINKS)


class RecordingWriteError(OSError):
    """A recording could not be written completely (disk full, I/O error, a dead sink).

    Nothing is left under the final name; the message says where the incomplete
    temporary file is (readable up to its last whole message: :func:`recover`)."""


def partial_files(path: str | os.PathLike[str]) -> list[Path]:
    """The temporary files of writers of ``path`` that did not finish (killed, or still
    running), oldest first: ``.<name>.<random>.partial`` beside it (and the
    ``<name>.partial`` of older versions)."""
    path = Path(path)
    found = [p for p in path.parent.glob(f".{glob_escape(path.name)}.*{PARTIAL_SUFFIX}")
             if _PARTIAL_RE.match(p.name)]
    legacy = path.with_name(path.name + PARTIAL_SUFFIX)
    if legacy.is_file():
        found.append(legacy)
    return sorted(found, key=lambda p: p.stat().st_mtime)


def glob_escape(name: str) -> str:
    """``name`` with glob metacharacters escaped."""
    return re.sub(r"([*?\[])", r"[\1]", name)


def final_name(partial: str | os.PathLike[str]) -> str:
    """The destination name a temporary recording file was written for."""
    name = Path(partial).name
    m = _PARTIAL_RE.match(name)
    if m:
        return m.group("name")
    return name.removesuffix(PARTIAL_SUFFIX)

#: Timeline of simulated time (a duration, logged in seconds).
TIMELINE_TIME = "sim_time"
#: Timeline of control/integration steps (a sequence).
TIMELINE_STEP = "step"

# ---------------------------------------------------------------------------------------
# The entity tree
# ---------------------------------------------------------------------------------------
WORLD = "world"
AUV = "world/auv"
AUV_BODY = "world/auv/body"
AUV_AXES = "world/auv/axes"
AUV_VELOCITY = "world/auv/velocity"
AUV_ANGULAR_VELOCITY = "world/auv/angular_velocity"
TRAIL = "world/trail"
REFERENCE = "world/reference"
REFERENCE_PATH = "world/reference_path"
STATE = "state"
ACTION = "action"
TAU = "tau"
OBS = "obs"
REWARD = "reward"
PREDICT = "predict"
MC = "mc"
MC_PATHS = "mc/paths"
ESTIMATE = "estimate"
NEES = "nees"
NIS = "nis"
TRAIN = "train"

#: The group of each state component: linear (``v``) and angular (``omega``) velocity.
STATE_GROUPS = ("v", "v", "v", "omega", "omega", "omega")
#: The group of each input component: forces and moments.
TAU_GROUPS = ("force", "force", "force", "moment", "moment", "moment")
#: Band members logged under every moment/estimate entity.
BAND_PARTS = ("mean", "lower", "upper")

#: Hull of the drawn vehicle: half-lengths along body x, y, z in metres (a torpedo of
#: 1.6 m by 0.32 m, about the displacement of the paper's 123.8 kg vehicle).
BODY_HALF_SIZES = (0.8, 0.16, 0.16)

_PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207))


def _component_color(name: str, j: int) -> tuple[int, ...]:
    """A series' colour: the quantity's (``X``, ``vx``, ``vx_reading``, ``vx_fresh``: one
    colour per quantity, :func:`auv_gym.rerun_style.quantity_color`), else the palette's."""
    base = name.removesuffix("_reading").removesuffix("_fresh")
    if base in STATE_NAMES or base in INPUT_NAMES:
        return style_.quantity_color(base)
    return _PALETTE[j % len(_PALETTE)]
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")


def _join(prefix: str, path: str) -> str:
    prefix = prefix.strip("/")
    return f"{prefix}/{path}" if prefix else path


def state_entity(i: int, root: str = STATE) -> str:
    """Entity of state component ``i`` (0..5) under ``root``: ``state/v/vx`` … ``state/omega/r``.

    The same sub-path names the component everywhere: ``predict/v/vx/mean``,
    ``estimate/ekf/omega/q/upper``, ``mc/paths/v/vz/0``.
    """
    if not 0 <= int(i) < len(STATE_NAMES):
        raise ValueError(f"i: state index must be in 0..5, got {i}")
    return f"{root}/{STATE_GROUPS[i]}/{STATE_NAMES[i]}"


def tau_entity(i: int) -> str:
    """Entity of input component ``i`` (0..5): ``tau/force/X`` … ``tau/moment/N``."""
    if not 0 <= int(i) < len(INPUT_NAMES):
        raise ValueError(f"i: input index must be in 0..5, got {i}")
    return f"{TAU}/{TAU_GROUPS[i]}/{INPUT_NAMES[i]}"


def estimate_root(name: str) -> str:
    """Root entity of estimator ``name``: ``estimate/<name>``."""
    return f"{ESTIMATE}/{_check_name('name', name)}"


def _check_name(option: str, name: str) -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ValueError(f"{option}: must be a non-empty name of letters, digits, '_', '-', '.', "
                         f"got {name!r}")
    return name


# ---------------------------------------------------------------------------------------
# Lazy Rerun import
# ---------------------------------------------------------------------------------------
def _rr() -> Any:
    import rerun

    return rerun


def _rrb() -> Any:
    import rerun.blueprint

    return rerun.blueprint
