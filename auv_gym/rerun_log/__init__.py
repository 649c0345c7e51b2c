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

from auv_gym.dynamics import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS  # noqa: F401
from auv_gym.rerun_log._base import (  # noqa: F401
    _FAILED_SINKS,
    _NAME_RE,
    _PALETTE,
    _PARTIAL_RE,
    ACTION,
    APPLICATION_ID,
    AUV,
    AUV_ANGULAR_VELOCITY,
    AUV_AXES,
    AUV_BODY,
    AUV_VELOCITY,
    BAND_PARTS,
    BODY_HALF_SIZES,
    DEAD_SINK_DISCONNECT_S,
    DISCONNECT_TIMEOUT_S,
    ESTIMATE,
    FLUSH_TIMEOUT_S,
    MC,
    MC_PATHS,
    NEES,
    NIS,
    OBS,
    PARTIAL_SUFFIX,
    PREDICT,
    RERUN_VERSION,
    REWARD,
    STATE,
    STATE_GROUPS,
    TAU,
    TAU_GROUPS,
    TIMELINE_STEP,
    TIMELINE_TIME,
    TRAIL,
    TRAIN,
    WORLD,
    Array,
    RecordingWriteError,
    _check_name,
    _component_color,
    _join,
    _rr,
    _rrb,
    estimate_root,
    final_name,
    glob_escape,
    partial_files,
    sink_failed,
    state_entity,
    tau_entity,
)
from auv_gym.rerun_log.blueprints import (  # noqa: F401
    EYE_POSITION,
    LEGEND_CORNER,
    BlueprintKind,
    _obs_groups,
    default_blueprint,
    time_series_view,
    whole_run_axis,
)
from auv_gym.rerun_log.episodes import (  # noqa: F401
    EpisodeBuffer,
    EpisodeRecorder,
    _named_blueprint,
    write_episode,
)
from auv_gym.rerun_log.files import (  # noqa: F401
    _RRD_END,
    _RRD_FRAME_HEADER,
    _RRD_MAGIC,
    _RRD_STREAM_HEADER,
    _run_cli,
    recover,
    rerun_executable,
    verify,
    whole_frames_length,
)
from auv_gym.rerun_log.reader import (  # noqa: F401
    RecordingReader,
    _load_store,
    _rows,
    read_scalars,
)
from auv_gym.rerun_log.recording import (  # noqa: F401
    Recording,
    _stream,
)
from auv_gym.rerun_log.writers import (  # noqa: F401
    _BOUNDS_LOGGED,
    BOUNDS,
    FEW_TIMES,
    _as_1d,
    _as_2d,
    _indexes,
    _log_bands,
    _log_with_bounds,
    _ns,
    _quat_xyzw,
    _send_scalar,
    _series_style,
    _sigma,
    _source_name,
    _times_steps,
    _trail_strips,
    log_episode,
    log_estimate,
    log_moments,
    log_sample_paths,
    log_scalars,
    log_states,
    log_static_geometry,
)
