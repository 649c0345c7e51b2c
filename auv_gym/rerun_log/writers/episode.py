"""Episode writers: the vehicle's static geometry, and whole episodes (pose, velocities,
actions, rewards, observations) or bare state trajectories as columns."""

from __future__ import annotations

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
    OBS,
    REFERENCE,
    REFERENCE_PATH,
    REWARD,
    STATE,
    TRAIL,
    WORLD,
    _check_name,
    _component_color,
    _join,
    _rr,
    state_entity,
    tau_entity,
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
    reference_positions_ned: npt.ArrayLike | None = None,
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
        reference_positions_ned: (T+1, 3) the reference the vehicle follows (``AUVTrack-v0``'s
            ``info["reference_position"]``) → a marker ``world/reference`` per time point and
            the reference path so far as one static strip ``world/reference_path`` (sent
            again with each segment, so the finished file holds the whole path; thinned to
            ``trail_max_points`` points like the trail).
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
                    "positions_ned": positions_ned, "quaternions": quaternions,
                    "reference_positions_ned": reference_positions_ned}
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

    if reference_positions_ned is not None:
        ref = _as_2d("reference_positions_ned", reference_positions_ned, n, 3)
        if style:
            stream.log(_join(prefix, REFERENCE), rr.Points3D.from_fields(
                colors=[(120, 255, 90)], radii=[-7.0], labels=["reference"]),
                static=True, strict=True)
        stream.send_columns(_join(prefix, REFERENCE), indexes=idx,
                            columns=rr.Points3D.columns(positions=ref[p0:]), strict=True)
        # wider than the vehicle's trail and translucent, so the trail stays visible on it;
        # thinned as the trail's strips are (each segment re-sends it: bounded per segment)
        path = _trail_strips(ref, int(trail_max_points), start=n - 1)[0]
        stream.log(_join(prefix, REFERENCE_PATH), rr.LineStrips3D(
            [path], colors=[(120, 255, 90, 140)], radii=[-4.0]), static=True, strict=True)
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
