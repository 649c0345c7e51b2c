"""Everything Rerun: the project's entity tree, default blueprints, writers and readers.

Rerun (rerun-sdk, pinned to :data:`RERUN_VERSION`; ``.rrd`` files do not carry across
versions) records everything the project computes over time into one ``.rrd`` file that
the Rerun viewer replays later (``auv-gym view FILE``).

Design:

* **One entity tree** for the whole project, spelled out below and built by the
  ``*_entity`` helpers; two timelines, ``sim_time`` (a duration, seconds) and ``step``
  (a sequence)::

      world                          ViewCoordinates FRD: the NED frame (x north, y east, z down)
      world/auv                      Transform3D per step: position (NED) and attitude (body→NED)
      world/auv/body                 Ellipsoids3D, static: the hull (body x forward)
      world/auv/axes                 Arrows3D, static: body axes x fwd, y starboard, z down
      world/auv/velocity             Arrows3D per step: body-frame linear velocity (x1..x3)
      world/auv/angular_velocity     Arrows3D per step: body-frame angular velocity (x4..x6)
      world/trail                    LineStrips3D per step: the path travelled so far
      state/v/{vx,vy,vz}             Scalars: linear velocity, m/s
      state/omega/{p,q,r}            Scalars: angular velocity, rad/s
      action/<name>                  Scalars: the agent's action (held over the step)
      tau/force/{X,Y,Z}              Scalars: applied forces, N
      tau/moment/{K,M,N}             Scalars: applied moments, N·m
      obs/<name>                     Scalars: observations (generic envs)
      reward                         Scalars: reward of each transition
      predict/<v|omega>/<s>/{mean,lower,upper}     moment predictor (eq. 5), mean ± kσ
      mc/<v|omega>/<s>/{mean,lower,upper}          Monte Carlo mean ± kσ
      mc/paths/<v|omega>/<s>/<i>                   a few Monte Carlo sample paths
      estimate/<name>/<v|omega>/<s>/{mean,lower,upper}   an estimator's mean ± kσ
      nees/<name>/value                            (A)NEES of an estimator
      nees/bounds/{lower,upper}                    its chi-square bounds, logged once
      nis/<name>/value                             (A)NIS (points at update times)
      nis/bounds/{lower,upper}                     its bounds, logged once
      train/<curve>                  Scalars: learning curves (e.g. return vs timestep)

* **Whole episodes are sent as columns** (``send_columns``): one call per entity, never one
  call per sample; styling (series names, colours) is logged once, ``static=True``.
* **A default blueprint goes with every recording** (:func:`default_blueprint`), sent as the
  active one, so the viewer opens on a useful layout.
* **Files are written under a unique temporary name** beside the destination,
  ``.<name>.<random>.partial`` (:func:`auv_gym.outputs.temporary_path`; two writers of one
  destination never share it), checked complete (footer included) and renamed to
  ``<path>`` atomically when the recording is closed, so a finished ``.rrd`` is never
  half-written and the last complete writer wins. A failed write (disk full, even while the
  footer is written) raises :class:`RecordingWriteError` and leaves nothing under the final
  name. Data reaches the temporary file every ``flush_interval_s`` seconds (Rerun's batcher
  tick) and at every :meth:`Recording.flush`; if the writer is killed, that file is what
  remains (:func:`partial_files` finds it) and :func:`recover` turns its flushed prefix into
  a clean ``.rrd`` (``auv-gym view`` and :class:`RecordingReader` do that on their own).
* **Logging that is off costs nothing**: importing this module does not import Rerun (every
  function imports it lazily), and :class:`EpisodeBuffer` (numpy only) is what an env appends
  to per step; an env with logging off holds no buffer at all.

Reading back goes through Rerun's own reading API (``rerun.chunk.RrdReader`` →
chunks → Arrow record batches), wrapped by :class:`RecordingReader`; :func:`verify` runs the
bundled ``rerun rrd verify``.
"""

from __future__ import annotations

import contextlib
import os
import re
import struct
import subprocess
import sys
import tempfile
import threading
import uuid
import warnings
import weakref
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_style as style_
from auv_gym.dynamics import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS
from auv_gym.outputs import temporary_path

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

Array = npt.NDArray[np.float64]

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


def _stream(rec: Recording | rr.RecordingStream) -> rr.RecordingStream:
    """The RecordingStream behind ``rec`` (a :class:`Recording` or a stream itself)."""
    return rec.stream if isinstance(rec, Recording) else rec


# ---------------------------------------------------------------------------------------
# Blueprints
# ---------------------------------------------------------------------------------------
BlueprintKind = Literal["episode", "simulation", "estimation", "training"]

#: Where the legends sit (top right: the runs here start at their largest excursions on
#: the left more often than not); the state panels of a grid show one legend, in the first.
LEGEND_CORNER = "RightTop"
#: Camera of the 3-D view at the start, relative to the vehicle it tracks (NED, m): behind
#: (south-west of) and above it, far enough that the 1.6 m hull fills about a fifth of the view.
EYE_POSITION = (-6.0, -6.0, -4.0)


def whole_run_axis() -> Any:
    """``TimeAxis`` showing the whole run: both ends of the view range unbounded, not linked
    to other views (Rerun's default follows the time cursor with a window of ~30 s)."""
    rrb = _rrb()
    from rerun.encodings import TimeRange, TimeRangeBoundary

    return rrb.TimeAxis(view_range=TimeRange(start=TimeRangeBoundary.infinite(),
                                             end=TimeRangeBoundary.infinite()),
                        link="Independent")


def time_series_view(name: str, *, origin: str = "/", contents: Any = None,
                     legend: bool = True, overrides: Mapping[str, Any] | None = None) -> Any:
    """The project's ``TimeSeriesView``: the whole run on the x axis (:func:`whole_run_axis`),
    the legend in :data:`LEGEND_CORNER` (or hidden), optional per-entity style overrides."""
    rrb = _rrb()
    kw: dict[str, Any] = {"origin": origin, "name": name, "axis_x": whole_run_axis(),
                          "plot_legend": rrb.PlotLegend(corner=LEGEND_CORNER, visible=legend)}
    if contents is not None:
        kw["contents"] = contents
    if overrides:
        kw["overrides"] = dict(overrides)
    return rrb.TimeSeriesView(**kw)


def _obs_groups(names: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Observation names grouped by unit: ``(title, names)``, linear before angular."""
    groups: dict[str, list[str]] = {}
    for nm in names:
        base = nm.removesuffix("_reading")
        if nm.endswith("_fresh"):
            title = "Observation: sensor freshness [0/1]"
        elif base in STATE_NAMES:
            unit = STATE_UNITS[STATE_NAMES.index(base)]
            kind = "linear velocity" if unit == "m/s" else "angular velocity"
            title = f"Observation: {kind} [{unit}]"
        else:
            title = "Observation"
        groups.setdefault(title, []).append(nm)
    order = ["linear", "angular", "freshness"]
    return sorted(groups.items(), key=lambda kv: next(
        (k for k, w in enumerate(order) if w in kv[0]), len(order)))


def default_blueprint(
    kind: BlueprintKind = "episode",
    *,
    estimators: Sequence[str] = (),
    prefix: str = "",
    with_3d: bool | None = None,
    action_names: Sequence[str] | None = None,
    obs_names: Sequence[str] | None = None,
) -> rrb.Blueprint:
    """The layout shipped with every recording, so that it reads well from the first second.

    Every plot shows the whole run (:func:`whole_run_axis`), with its legend in a corner; in
    the state grids only the first panel has one (the others use the same colours). Colours
    follow :mod:`auv_gym.rerun_style`: one per quantity in the episode panels, one per source
    (estimator, predictor, Monte Carlo) in the comparison panels, the truth (``state/…``)
    black there.

    Args:
        kind: ``"episode"`` (the 3-D vehicle beside linear and angular velocity, actions and
            applied forces, observations grouped by unit, reward), ``"simulation"`` (one
            panel per state: predictor and Monte Carlo mean ± kσ, sample paths, the logged
            state), ``"estimation"`` (one panel per state: truth and each estimator's mean ±
            kσ; NEES and NIS with their bounds) or ``"training"`` (curves under ``train/``).
        estimators: Names logged with :func:`log_estimate`; with ``kind="episode"`` or
            ``"simulation"`` they add an "Estimation" tab.
        prefix: Entity prefix the data was logged under (see :func:`log_episode`).
        with_3d: Add the 3-D vehicle view (default: only for ``"episode"``).
        action_names: Names of the action components (default: the env's ``X … N``, shown
            as a force and a moment panel like the applied forces).
        obs_names: Names of the observation components (default: the env's state
            observation ``vx … r``), grouped into one panel per unit.

    Returns:
        A ``rerun.blueprint.Blueprint``.
    """
    rr = _rr()
    rrb = _rrb()
    kinds = ("episode", "simulation", "estimation", "training")
    if kind not in kinds:
        raise ValueError(f"kind: expected one of {kinds}, got {kind!r}")
    estimators = [_check_name("estimators", e) for e in estimators]
    actions = list(INPUT_NAMES if action_names is None else action_names)
    observations = list(STATE_NAMES if obs_names is None else obs_names)
    for nm in (*actions, *observations):
        _check_name("action_names/obs_names", nm)
    p = lambda path: _join(prefix, path)  # noqa: E731

    def vehicle() -> Any:
        return rrb.Spatial3DView(
            origin=p(WORLD), name="Vehicle (NED)",
            eye_controls=rrb.EyeControls3D(kind="Orbital", position=EYE_POSITION,
                                           look_target=(0.0, 0.0, 0.0), eye_up=(0.0, 0.0, -1.0),
                                           tracking_entity="/" + p(AUV)))

    def state_panels(extra: Sequence[str]) -> Any:
        views = []
        for i, (name, unit) in enumerate(zip(STATE_NAMES, STATE_UNITS)):
            sub = state_entity(i, "")[1:]
            truth = p(state_entity(i))
            contents = [truth] + [p(f"{root}/{sub}/**") for root in extra]
            black = rr.SeriesLines.from_fields(colors=[style_.TRUTH_COLOR], widths=[2.0])
            views.append(time_series_view(f"{name} [{unit}]", contents=contents,
                                          legend=i == 0, overrides={"/" + truth: black}))
        return rrb.Grid(*views, grid_columns=3)

    def estimation() -> Any:
        roots = [estimate_root(e) for e in estimators]
        return rrb.Vertical(
            state_panels(roots),
            rrb.Horizontal(time_series_view("NEES", origin=p(NEES)),
                           time_series_view("NIS", origin=p(NIS))),
            row_shares=[2, 1], name="Estimation")  # room for a legend per estimator

    def by_names(root: str, names: Sequence[str], title: str) -> Any:
        return time_series_view(title, origin=p(root),
                                contents=[f"$origin/{nm}" for nm in names])

    def action_panel() -> Any:
        if actions == list(INPUT_NAMES):  # forces and moments apart, like the applied ones
            return rrb.Vertical(by_names(ACTION, INPUT_NAMES[:3], "Action: force X Y Z [-1, 1]"),
                                by_names(ACTION, INPUT_NAMES[3:], "Action: moment K M N "
                                                                  "[-1, 1]"),
                                name="Action")
        return time_series_view("Action", origin=p(ACTION))

    def observation_panel() -> Any:
        views = [by_names(OBS, names, title) for title, names in _obs_groups(observations)]
        return views[0] if len(views) == 1 else rrb.Vertical(*views, name="Observation")

    if kind == "episode":
        series = rrb.Vertical(
            time_series_view("Linear velocity [m/s]", origin=p(f"{STATE}/v")),
            time_series_view("Angular velocity [rad/s]", origin=p(f"{STATE}/omega")),
            rrb.Tabs(action_panel(),
                     time_series_view("Force [N]", origin=p(f"{TAU}/force")),
                     time_series_view("Moment [N·m]", origin=p(f"{TAU}/moment")),
                     observation_panel(),
                     active_tab=0),
            time_series_view("Reward", origin=p(REWARD)),
            row_shares=[1, 1, 1.3, 0.8],
        )
        main: Any = (rrb.Horizontal(vehicle(), series, column_shares=[1, 1], name="Episode")
                     if with_3d is not False else series)
        timeline = TIMELINE_TIME
    elif kind == "simulation":
        main = state_panels([PREDICT, MC, MC_PATHS])
        if with_3d:
            main = rrb.Horizontal(vehicle(), main, column_shares=[1, 2], name="Simulation")
        timeline = TIMELINE_TIME
    elif kind == "estimation":
        main = estimation()
        if with_3d:
            main = rrb.Horizontal(vehicle(), main, column_shares=[1, 2])
        timeline = TIMELINE_TIME
    else:
        # returns and episode lengths have different units: two plots
        main = rrb.Vertical(
            time_series_view("Learning curves: return", origin=p(TRAIN),
                             contents=["+ $origin/**", "- $origin/episode_length"]),
            time_series_view("Episode length [steps]", origin=p(TRAIN),
                             contents=["+ $origin/episode_length"]),
            row_shares=[3, 1], name="Training")
        if with_3d:
            main = rrb.Horizontal(vehicle(), main)
        timeline = TIMELINE_STEP
    if estimators and kind in ("episode", "simulation"):
        main = rrb.Tabs(main, estimation(), active_tab=0)
    return rrb.Blueprint(
        main,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="expanded", timeline=timeline),
    )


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
            self._disconnect()
        except RuntimeError as e:
            failure = failure or e
        self.closed = True
        if failure is not None:
            _FAILED_SINKS.append(self.stream)  # never dropped: its drop would flush it
            raise self._failed(failure)

    def _disconnect(self) -> None:
        """Drop the file sink (writes the footer, closes the file). A sink whose writes
        failed (a full disk) can block Rerun's disconnect for ever: wait at most
        :data:`DISCONNECT_TIMEOUT_S`, then give up (RuntimeError) and leave it behind."""
        errors: list[BaseException] = []

        def run() -> None:
            try:
                self.stream.disconnect()
            except BaseException as e:  # re-raised in the caller's thread
                errors.append(e)

        th = threading.Thread(target=run, name="rerun-disconnect", daemon=True)
        th.start()
        th.join(DISCONNECT_TIMEOUT_S)
        if th.is_alive():
            raise RuntimeError(f"Rerun did not close the file within "
                               f"{DISCONNECT_TIMEOUT_S:g} s")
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


# ---------------------------------------------------------------------------------------
# Per-step buffer (what an env appends to; no Rerun calls per step)
# ---------------------------------------------------------------------------------------
class EpisodeBuffer:
    """Preallocated numpy storage for one episode, flushed as columns at its end.

    Per step it only copies a few numbers into arrays (no Rerun import, no Rerun call);
    arrays are allocated when a key is first seen and grow by doubling.

    Point keys (one row at :meth:`start` and one per :meth:`step`): ``time``, ``state``,
    ``obs``, ``position_ned``, ``quaternion`` (w, x, y, z). Transition keys (one row per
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

    POINT_KEYS = ("time", "state", "obs", "position_ned", "quaternion")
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


# ---------------------------------------------------------------------------------------
# The rerun CLI, verification, recovery of killed recordings
# ---------------------------------------------------------------------------------------
def rerun_executable() -> Path:
    """The ``rerun`` binary that ships with the installed rerun-sdk (``RERUN_CLI_PATH`` wins)."""
    env = os.environ.get("RERUN_CLI_PATH")
    if env:
        return Path(env)
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise RuntimeError(
            f"the rerun CLI is not installed (pip install rerun-sdk=={RERUN_VERSION})")
    exe = Path(spec.origin).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.exists():
        raise RuntimeError(f"the rerun CLI binary is missing at {exe}")
    return exe


def _run_cli(args: Sequence[str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(rerun_executable()), *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def verify(path: str | os.PathLike[str], *, check_footers: bool = True) -> tuple[bool, str]:
    """Run ``rerun rrd verify`` on ``path``. Returns ``(ok, output)``.

    ``check_footers=False`` accepts a file without the footer that :meth:`Recording.close`
    writes (a ``.partial`` left by a killed writer, before :func:`recover`).
    """
    args = ["rrd", "verify", str(path)]
    if not check_footers:
        args[2:2] = ["--check-footers", "false"]
    res = _run_cli(args)
    return res.returncode == 0, (res.stdout + res.stderr).strip()


_RRD_MAGIC = b"RRF2"
_RRD_STREAM_HEADER = 12  # magic (4) + version (4) + encoding options (4)
_RRD_FRAME_HEADER = 16  # message kind (u64 LE) + payload length (u64 LE)
_RRD_END = 0


def whole_frames_length(path: str | os.PathLike[str]) -> tuple[int, bool]:
    """Length of the longest prefix of ``path`` made of whole messages, and whether it ends.

    An ``.rrd`` stream (0.41) is a 12-byte header (``RRF2``, version, options) followed by
    messages, each a 16-byte header (kind, payload length; little-endian u64) and its
    payload; a finished file ends with an ``End`` message (kind 0) and a footer. A writer
    killed mid-message leaves a torn last message, which Rerun's reader rejects as a whole.

    Returns:
        ``(n_bytes, finished)``: ``finished`` is True when the ``End`` message was reached.

    Raises:
        ValueError: ``path`` is not an RRD stream.
    """
    data = Path(path).read_bytes()
    if len(data) < _RRD_STREAM_HEADER or data[:4] != _RRD_MAGIC:
        raise ValueError(f"path: {path} is not a Rerun .rrd stream (no {_RRD_MAGIC!r} header)")
    off = _RRD_STREAM_HEADER
    while off + _RRD_FRAME_HEADER <= len(data):
        kind, length = struct.unpack_from("<QQ", data, off)
        end = off + _RRD_FRAME_HEADER + length
        if end > len(data):
            break
        if kind == _RRD_END:
            return len(data), True
        off = end
    return off, False


def recover(path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None) -> Path:
    """Turn what a killed writer left (:func:`partial_files`) into a clean, verified ``.rrd``.

    Keeps the longest prefix of whole messages (everything flushed before the kill), then
    lets ``rerun rrd optimize`` rewrite it with a footer. The result passes
    ``rerun rrd verify``. A finished file is copied the same way.

    Args:
        path: The partial (or any) recording.
        out: Destination (default: ``<name>.recovered.rrd`` beside ``path``).

    Returns:
        The path of the recovered recording.
    """
    src = Path(path)
    if not src.is_file():
        raise ValueError(f"path: no such file: {src}")
    if out is None:
        stem = final_name(src).removesuffix(".rrd")
        out = src.with_name(f"{stem}.recovered.rrd")
    dst = Path(out)
    n, _ = whole_frames_length(src)
    dst.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(suffix=".rrd", dir=dst.parent)
    tmp_out = temporary_path(dst, PARTIAL_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as f, src.open("rb") as g:
            f.write(g.read(n))
        res = _run_cli(["rrd", "optimize", tmp_name, "-o", str(tmp_out)])
        if res.returncode != 0:
            raise RuntimeError(f"rerun rrd optimize failed on the prefix of {src}: "
                               f"{(res.stdout + res.stderr).strip()[-500:]}")
        os.replace(tmp_out, dst)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_out)
    return dst


# ---------------------------------------------------------------------------------------
# Reading back (Rerun's own reader: rerun.chunk.RrdReader)
# ---------------------------------------------------------------------------------------
def _load_store(path: Path, store: str) -> list[Any]:
    rr = _rr()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*no footer.*")
        reader = rr.chunk.RrdReader(path)
        entries = reader.recordings() if store == "recording" else reader.blueprints()
        if not entries:
            return []
        return list(reader.stream(store=entries[0]).collect().stream())


def _rows(col: Any) -> list[Any]:
    return col.to_pylist()


class RecordingReader:
    """Read a recording back through Rerun's reading API (``rerun.chunk.RrdReader``).

    A file whose last message is torn (a writer killed mid-write) is read up to its last
    whole message when ``salvage`` is True (:attr:`salvaged` says so).

    Args:
        path: A ``.rrd`` (or ``.rrd.partial``) file.
        salvage: Read the whole-message prefix of a torn file instead of failing.

    Attributes:
        application_id, recording_id: Of the (first) recording store.
        salvaged: Whether the file had to be cut to its whole messages.
    """

    def __init__(self, path: str | os.PathLike[str], *, salvage: bool = True) -> None:
        rr = _rr()
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"path: no such file: {self.path}")
        self.salvaged = False
        source = self.path
        tmp: str | None = None
        try:
            try:
                self._chunks = _load_store(source, "recording")
            except RuntimeError:
                if not salvage:
                    raise
                n, _ = whole_frames_length(self.path)
                fd, tmp = tempfile.mkstemp(suffix=".rrd")
                with os.fdopen(fd, "wb") as f, self.path.open("rb") as g:
                    f.write(g.read(n))
                source = Path(tmp)
                self._chunks = _load_store(source, "recording")
                self.salvaged = True
            self._blueprint_chunks = _load_store(source, "blueprint")
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*no footer.*")
                recs = rr.chunk.RrdReader(source).recordings()
        finally:
            if tmp is not None:
                os.unlink(tmp)
        self.application_id = recs[0].application_id if recs else None
        self.recording_id = recs[0].recording_id if recs else None
        self._by_entity: dict[str, list[Any]] = {}
        for ch in self._chunks:
            self._by_entity.setdefault(ch.entity_path.lstrip("/"), []).append(ch)

    def entity_paths(self) -> set[str]:
        """Entities holding data (no leading ``/``; Rerun's ``__properties`` left out)."""
        return {e for e in self._by_entity if not e.startswith("__")}

    def _temporal(self, entity: str, component: str, timeline: str) -> tuple[np.ndarray, list]:
        chunks = self._by_entity.get(entity.strip("/"))
        if not chunks:
            raise KeyError(f"entity {entity!r} is not in {self.path}")
        idx: list[Any] = []
        vals: list[Any] = []
        for ch in chunks:
            if ch.is_static:
                continue
            rb = ch.to_record_batch()
            names = rb.schema.names
            if component not in names or timeline not in names:
                continue
            col = rb.column(timeline)
            if str(col.type).startswith("duration"):
                t = np.asarray(col.cast("int64").to_numpy(zero_copy_only=False)) * 1e-9
            else:
                t = np.asarray(col.to_numpy(zero_copy_only=False))
            rows = _rows(rb.column(component))
            keep = [j for j, r in enumerate(rows) if r is not None]
            idx.extend(t[keep].tolist())
            vals.extend(rows[j] for j in keep)
        if not idx:
            raise KeyError(f"entity {entity!r} has no {component!r} on timeline {timeline!r}")
        order = np.argsort(np.asarray(idx), kind="stable")
        return np.asarray(idx)[order], [vals[j] for j in order]

    def component(self, entity: str, component: str, timeline: str = TIMELINE_STEP,
                  ) -> tuple[np.ndarray, list[Any]]:
        """Rows of ``component`` (e.g. ``"Transform3D:translation"``) of ``entity``.

        Returns:
            ``(index, rows)``, sorted by index: seconds for ``sim_time``, integers for a
            sequence timeline; each row is the list of instances logged at that time.
        """
        return self._temporal(entity, component, timeline)

    def scalars(self, entity: str, timeline: str = TIMELINE_STEP) -> tuple[np.ndarray, Array]:
        """The scalar series of ``entity``: ``(index, values)``, values (N,) or (N, k)."""
        t, rows = self._temporal(entity, "Scalars:scalars", timeline)
        v = np.asarray(rows, dtype=np.float64)
        return t, (v[:, 0] if v.ndim == 2 and v.shape[1] == 1 else v)

    def static(self, entity: str, component: str) -> list[Any]:
        """The static value of ``component`` of ``entity`` (last one logged)."""
        for ch in reversed(self._by_entity.get(entity.strip("/"), [])):
            if ch.is_static:
                rb = ch.to_record_batch()
                if component in rb.schema.names:
                    return _rows(rb.column(component))[-1]
        raise KeyError(f"entity {entity!r} has no static {component!r}")

    def num_rows(self, entity: str, timeline: str = TIMELINE_STEP) -> int:
        """Number of temporal rows of ``entity`` on ``timeline``."""
        n = 0
        for ch in self._by_entity.get(entity.strip("/"), []):
            if not ch.is_static and timeline in ch.timeline_names:
                n += ch.num_rows
        return n

    @property
    def recording_name(self) -> str | None:
        """The recording's name (``RecordingInfo:name``), if it was given."""
        try:
            name = self.static("__properties", "RecordingInfo:name")
        except KeyError:
            return None
        return name[0] if isinstance(name, list) else name

    def views(self) -> list[dict[str, Any]]:
        """The blueprint's views: ``{"kind", "name", "origin", "contents", "properties",
        "overrides"}`` each.

        ``properties`` maps ``"<Archetype>:<field>"`` (e.g. ``"TimeAxis:view_range"``,
        ``"PlotLegend:corner"``, ``"EyeControls3D:position"``) to its value as logged;
        ``overrides`` maps an entity path (no leading ``/``) to its overridden components.
        """
        views: dict[str, dict[str, Any]] = {}
        for ch in self._blueprint_chunks:
            path = ch.entity_path.lstrip("/")
            if not path.startswith("view/"):
                continue
            parts = path.split("/")
            rb = ch.to_record_batch()
            view = views.setdefault(parts[1], {"kind": None, "name": None, "origin": None,
                                               "contents": [], "properties": {},
                                               "overrides": {}})
            cols = rb.schema.names
            if "ViewBlueprint:class_identifier" in cols:
                view["kind"] = _rows(rb.column("ViewBlueprint:class_identifier"))[-1][0]
            if "ViewBlueprint:display_name" in cols:
                view["name"] = _rows(rb.column("ViewBlueprint:display_name"))[-1][0]
            if "ViewBlueprint:space_origin" in cols:
                view["origin"] = _rows(rb.column("ViewBlueprint:space_origin"))[-1][0]
            if len(parts) == 3 and parts[2] == "ViewContents" and "ViewContents:query" in cols:
                view["contents"] = list(_rows(rb.column("ViewContents:query"))[-1])
            elif len(parts) == 3:
                for c in cols:
                    if c.startswith(parts[2] + ":"):
                        view["properties"][c] = _rows(rb.column(c))[-1]
            elif len(parts) > 4 and parts[2:4] == ["ViewContents", "overrides"]:
                ent = "/".join(parts[4:parts.index("visualizers")] if "visualizers" in parts
                               else parts[4:])
                for c in cols:
                    if ":" in c and not c.startswith(("ActiveVisualizers", "Visualizer")):
                        view["overrides"].setdefault(ent, {})[c] = _rows(rb.column(c))[-1]
        return list(views.values())


def read_scalars(path: str | os.PathLike[str], entity: str,
                 timeline: str = TIMELINE_STEP) -> tuple[np.ndarray, Array]:
    """``(index, values)`` of the scalar series ``entity`` in the recording at ``path``."""
    return RecordingReader(path).scalars(entity, timeline)
