"""A natively batched ``AUVStabilize`` (Gymnasium ``VectorEnv``), sharing the single env's kernel.

``gymnasium.make_vec("AUVStabilize-v0", num_envs=N, vectorization_mode="vector_entry_point")``
builds :class:`AUVStabilizeVectorEnv`. Its rows are N independent copies of the task of
:class:`~auv_gym.envs.stabilize.AUVStabilizeEnv` (same configuration keywords, same
per-row dynamics kernel of :mod:`auv_gym.envs.kernel`, same reward and termination),
advanced together in one compiled loop (:func:`~auv_gym.envs.kernel.advance_streams`;
optionally in parallel threads).

Randomness: ``reset(seed=...)`` seeds ``self.np_random``, which draws the initial states,
the disturbance's start, the sensors' first noise and, at every ``reset()``, one
xoshiro256** stream per row (:mod:`auv_gym.envs.rng`); each row's SDE, OU and sensor
normals come from its own stream (which continues across autoresets), so results do not
depend on the thread schedule. Rows are statistically, not bitwise, equal to single envs
(which draw from their own ``np_random``).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.envs.config import StabilizeConfig, parse_x0
from auv_gym.envs.kernel import advance_streams, advance_streams_parallel
from auv_gym.envs.kinematics import IDENTITY_QUATERNION
from auv_gym.envs.rng import fill_rows, seed_streams
from auv_gym.envs.sensing import HeldSensors
from auv_gym.envs.stabilize import (
    DEFAULT_RERUN_DIR,
    DEFAULT_RERUN_FLUSH_EVERY,
    RENDER_MODES,
    action_space,
    check_render_args,
    make_recorder,
    observation_bounds,
    observation_space,
)


@njit(cache=True)
def _prepare_actions(a, skip, tau_max, clipped, tau):  # pragma: no cover - compiled
    """Clip actions to [-1, 1] and scale by tau_max (rows in skip get 0); -1 if all finite,
    else the first row with a NaN or inf (then nothing is written)."""
    n = a.shape[0]
    for i in range(n):
        if not skip[i]:
            for j in range(6):
                if not math.isfinite(a[i, j]):
                    return i
    for i in range(n):
        for j in range(6):
            v = 0.0 if skip[i] else min(1.0, max(-1.0, a[i, j]))
            clipped[i, j] = v
            tau[i, j] = v * tau_max[j]
    return -1


@njit(cache=True)
def _task_outputs(x, a, weights, action_weight, max_speed2, max_rate2, reward,
                  terminated):  # pragma: no cover - compiled
    """Reward -(Σ w x² + λ|a|²) and lost control per row; False if any state is not finite."""
    finite = True
    for i in range(x.shape[0]):
        speed2 = x[i, 0] * x[i, 0] + x[i, 1] * x[i, 1] + x[i, 2] * x[i, 2]
        rate2 = x[i, 3] * x[i, 3] + x[i, 4] * x[i, 4] + x[i, 5] * x[i, 5]
        if not (math.isfinite(speed2) and math.isfinite(rate2)):
            finite = False
        terminated[i] = speed2 > max_speed2 or rate2 > max_rate2
        cost = 0.0
        act = 0.0
        for j in range(6):
            cost += weights[j] * x[i, j] * x[i, j]
            act += a[i, j] * a[i, j]
        reward[i] = -(cost + action_weight * act)
    return finite


@njit(cache=True)
def _clipped_f32(v, low, high):  # pragma: no cover - compiled
    """``np.clip(v.astype(np.float32), low, high)`` for v (N, M) and float32 bounds (M,)
    (a new array; a NaN stays NaN, as with np.clip), in one pass."""
    out = np.empty(v.shape, dtype=np.float32)
    for i in range(v.shape[0]):
        for j in range(v.shape[1]):
            w = np.float32(v[i, j])
            if w < low[j]:
                w = low[j]
            elif w > high[j]:
                w = high[j]
            out[i, j] = w
    return out


@njit(cache=True)
def _split_pose(pose):  # pragma: no cover - compiled
    """(pose[:, :3].copy(), pose[:, 3:].copy()) of pose (N, 7), in one pass."""
    n = pose.shape[0]
    pos = np.empty((n, 3))
    quat = np.empty((n, 4))
    for i in range(n):
        for j in range(3):
            pos[i, j] = pose[i, j]
        for j in range(4):
            quat[i, j] = pose[i, 3 + j]
    return pos, quat


class AUVStabilizeVectorEnv(VectorEnv):
    """N rows of ``AUVStabilize-v0`` stepped as one batch, with Gymnasium 1.x autoreset.

    Autoreset follows ``AutoresetMode.NEXT_STEP`` (as ``CartPoleVectorEnv``): the step in
    which row i terminates or truncates returns its last observation with
    ``terminated[i]`` / ``truncated[i]`` set; the *next* ``step`` ignores ``actions[i]``,
    resets row i (and only it) and returns its initial observation with reward 0 and both
    flags False. Truncation is internal, at ``max_episode_steps`` steps (default 300, which
    ``make_vec`` passes from the registration); ``None`` disables it.

    ``info`` holds the single env's keys batched along axis 0 (``state`` (N, 6), ``time``
    (N,), ``tau`` (N, 6), ``position_ned`` (N, 3), ``quaternion`` (N, 4), ``lost_control``
    (N,), ``disturbance`` (N, 6) if on, ``sensors`` {``readings``, ``fresh``} (N, 6) in
    sensor mode), each with Gymnasium's ``_key`` mask (all True: every row reports).

    ``reset(seed=s, options=...)`` seeds the batch's generator ``self.np_random``, which then
    draws the reset rows' random streams and initial states; options: ``"x0"`` (6,) or
    (N, 6) initial states, ``"reset_mask"`` (N,) bool to reset only those rows (the others
    keep their state and stream; the seed, if given, reseeds the generator first).

    ``render_mode="rerun"`` records row 0 only, exactly as the single env records its
    episodes (``<rerun_dir>/episode-<k>.rrd``, flushed every ``rerun_flush_every`` steps
    and at ``render()``; see Rendering in
    :class:`~auv_gym.envs.stabilize.AUVStabilizeEnv`): an episode of row 0 begins at a
    ``reset`` that resets it and at its autoreset step, and ends in the step that
    terminates or truncates it, or at ``close``. One row is what a viewer replays usefully
    (the others are statistically the same); logging all N rows would cost N times as
    much. Only ``reset``/``step`` record: the SB3 adapter, which drives
    :meth:`reset_rows` and :meth:`advance` directly, records nothing.

    Args:
        num_envs: number of rows N >= 1.
        max_episode_steps: horizon in control steps, or None.
        render_mode: None or ``"rerun"`` (row 0 recorded).
        parallel: step the rows in parallel threads (``NUMBA_NUM_THREADS`` of them); the
            results are identical. Off by default: it pays only on otherwise idle cores.
        rerun_dir: folder of the ``"rerun"`` recordings.
        rerun_flush_every: steps between two flushes of row 0's open episode.
        **kwargs: the configuration of the single env (see its docstring).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": list(RENDER_MODES),
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 300,
                 render_mode: str | None = None, parallel: bool = False, *,
                 rerun_dir: str | os.PathLike[str] = DEFAULT_RERUN_DIR,
                 rerun_flush_every: int = DEFAULT_RERUN_FLUSH_EVERY,
                 **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int | np.integer) or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, "
                             f"got {max_episode_steps!r}")
        check_render_args(render_mode, rerun_dir, rerun_flush_every)
        if not isinstance(parallel, bool):
            raise ValueError(f"parallel must be True or False, got {parallel!r}")
        self.render_mode = render_mode
        self.parallel = parallel
        self._advance = advance_streams_parallel if parallel else advance_streams
        self.num_envs = n = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.config = cfg = StabilizeConfig.from_kwargs(**kwargs)
        self._recorder = (make_recorder(cfg, rerun_dir, rerun_flush_every)
                          if render_mode == "rerun" else None)

        self.single_observation_space = observation_space(cfg)
        self.single_action_space = action_space()
        self._obs_low, self._obs_high = observation_bounds(cfg)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)

        self._sensor_mode = cfg.obs_mode == "sensors"
        k = cfg.normals_per_substep
        self._z_shape = (n, cfg.substeps, k)
        self._z = np.empty(self._z_shape)
        self._a = np.zeros((n, STATE_DIM))
        self._no_skip = np.zeros(n, dtype=bool)
        self._inv_scale, self._c = cfg.array("inv_scale"), cfg.array("c")
        self._g_add, self._g_rel = cfg.array("g_add"), cfg.array("g_rel")
        self._ou_a, self._ou_b = cfg.array("ou_a"), cfg.array("ou_b")
        self._tau_max, self._weights = cfg.array("tau_max"), cfg.array("weights")
        self._scheme, self._has_noise = cfg.scheme_id, cfg.has_noise
        self._has_dist = cfg.has_disturbance
        self._z_sensor = np.empty((n, STATE_DIM))
        self._streams = np.zeros((n, 4), dtype=np.uint64)

        self._x = np.zeros((n, STATE_DIM))
        self._pose = np.zeros((n, 7))
        self._pose[:, 3] = 1.0
        self._dist = np.zeros((n, STATE_DIM))
        self._dist_mean = np.zeros((n, STATE_DIM))
        self._tau = np.zeros((n, STATE_DIM))
        self._traj = np.zeros((n, cfg.substeps + 1, STATE_DIM) if self._sensor_mode
                              else (1, 1, STATE_DIM))
        self._sensors = HeldSensors(cfg.sensors, n, cfg.control_dt, cfg.substeps)
        self._steps = np.zeros(n, dtype=np.int64)
        self._lost = np.zeros(n, dtype=bool)
        self._prev_done = np.zeros(n, dtype=bool)
        self._ready = False

    # ----- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"x0", "reset_mask"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; "
                             "known: ['reset_mask', 'x0']")
        mask = options.get("reset_mask")
        if mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},), got {mask.dtype} {mask.shape}")
            if not self._ready and not mask.all():
                raise ValueError("the first reset must reset every row (no reset_mask)")
        x0 = options.get("x0")
        if x0 is not None:
            cfg = self.config
            x0 = parse_x0(x0, cfg.max_speed, cfg.max_angular_rate, rows=self.num_envs)
            if x0.ndim == 2:
                x0 = x0[mask]
        self._streams[mask] = seed_streams(self.np_random, int(mask.sum()))
        self.reset_rows(mask, x0)
        self._prev_done[mask] = False
        self._ready = True
        obs, info = self._obs(), self._info()
        if self._recorder is not None and mask[0]:
            self._record(obs, info, None)
        return obs, info

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        reset = self._prev_done.copy()
        reward, terminated, truncated = self.advance(actions, skip=reset)
        if reset.any():
            self.reset_rows(reset)
            reward[reset] = 0.0
            terminated[reset] = False
            truncated[reset] = False
        self._prev_done = terminated | truncated
        obs, info = self._obs(), self._info()
        if self._recorder is not None:
            self._record(obs, info, None if reset[0] else float(reward[0]))
            if self._prev_done[0]:
                self._recorder.end()
        return obs, reward, terminated, truncated, info

    def _record(self, obs: np.ndarray, info: dict[str, Any], reward: float | None) -> None:
        """Row 0 to the recorder: a new episode (``reward`` None) or one more step."""
        rec = self._recorder
        assert rec is not None
        points = {"time": float(info["time"][0]), "state": info["state"][0], "obs": obs[0],
                  "position_ned": info["position_ned"][0], "quaternion": info["quaternion"][0]}
        if reward is None:
            rec.begin(**points)  # ends (writes) an episode cut short first
        else:
            rec.step(action=self._a[0], reward=reward, tau=info["tau"][0], **points)

    def render(self) -> None:
        """``"rerun"``: send row 0's open episode to its file and flush it; returns None."""
        if self._recorder is not None:
            self._recorder.flush()

    def close_extras(self, **kwargs: Any) -> None:
        """Finish row 0's open episode recording (``render_mode="rerun"``), if any."""
        if self._recorder is not None:
            self._recorder.close()

    @property
    def recordings(self) -> list[Any]:
        """Paths of row 0's finished episode recordings (``render_mode="rerun"``)."""
        return [] if self._recorder is None else list(self._recorder.paths)

    # ----- building blocks (also used by the SB3 adapter) --------------------------------
    def reset_rows(self, mask: npt.NDArray[np.bool_], x0: Array | None = None) -> None:
        """Start new episodes in the rows where mask is True (x0 (6,) or (rows, 6) fixes them).

        Draws, from ``self.np_random``: the initial states, then the disturbance's
        stationary start (if on), then the sensors' initial noise (sensor mode).
        """
        cfg = self.config
        rows = np.flatnonzero(mask)
        m = rows.size
        if m == 0:
            return
        rng = self.np_random
        if x0 is None and cfg.x0 is not None:
            x0 = np.asarray(cfg.x0)
        if x0 is None:
            high = cfg.array("init_high")
            x0 = rng.uniform(-high, high, size=(m, STATE_DIM))
        self._x[rows] = x0
        self._pose[rows, :3] = 0.0
        self._pose[rows, 3:] = IDENTITY_QUATERNION
        self._tau[rows] = 0.0
        if cfg.has_disturbance:
            self._dist[rows] = cfg.disturbance.stationary(rng.standard_normal((m, STATE_DIM)))
        self._dist_mean[rows] = self._dist[rows]
        if self._sensor_mode:
            self._sensors.reset_rows(rows, self._x[rows], rng.standard_normal((m, STATE_DIM)))
        self._steps[rows] = 0
        self._lost[rows] = False

    def advance(
        self, actions: npt.ArrayLike, skip: npt.NDArray[np.bool_] | None = None
    ) -> tuple[Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """One control step of every row, no autoreset: (reward, terminated, truncated).

        Rows where ``skip`` is True are advanced too (they are about to be reset) but their
        actions are not validated. Raises ValueError on NaN/inf actions (nothing changes)
        and FloatingPointError if a state became non-finite.
        """
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        cfg = self.config
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, STATE_DIM):
            raise ValueError(f"actions must have shape ({self.num_envs}, 6), got {a.shape}")
        skip_rows = self._no_skip if skip is None else skip
        clipped = self._a
        bad = _prepare_actions(a, skip_rows, self._tau_max, clipped, self._tau)
        if bad >= 0:
            raise ValueError(f"actions must be finite (no NaN or inf); row {bad} is "
                             f"{a[bad].tolist()}")
        self._advance(
            self._x, self._pose, self._dist, self._tau, self._z, cfg.h, cfg.substeps,
            self._inv_scale, self._c, self._g_add, self._g_rel, self._scheme, self._has_noise,
            self._ou_a, self._ou_b, self._has_dist, self._dist_mean, self._traj,
            self._sensor_mode, self._streams,
        )
        if self._sensor_mode:
            fill_rows(self._streams, self._z_sensor)
            self._sensors.update(self._steps, self._traj, self._z_sensor)
        self._steps += 1
        reward = np.empty(self.num_envs)
        terminated = np.empty(self.num_envs, dtype=bool)
        if not _task_outputs(self._x, clipped, self._weights, cfg.action_weight,
                             cfg.max_speed**2, cfg.max_angular_rate**2, reward, terminated):
            self._ready = False
            raise FloatingPointError(
                "a state became non-finite in one control step; the configuration "
                "(control_dt, substeps, tau_max, noise) is too coarse or too strong"
            )
        self._lost = terminated.copy()
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = self._steps >= self.max_episode_steps
        return reward, terminated, truncated

    def observations(self) -> np.ndarray:
        """The current observations (N, obs_dim), float32 (a new array)."""
        return self._obs()

    # ----- helpers -----------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        if self._sensor_mode:
            s = self._sensors
            return _clipped_f32(np.concatenate([s.readings, s.fresh], axis=1),
                                self._obs_low, self._obs_high)
        return _clipped_f32(self._x, self._obs_low, self._obs_high)

    def _info(self) -> dict[str, Any]:
        cfg = self.config
        n = self.num_envs
        pos, quat = _split_pose(self._pose)
        info: dict[str, Any] = {
            "state": self._x.copy(),
            "time": self._steps * cfg.control_dt,
            "tau": self._tau.copy(),
            "position_ned": pos,
            "quaternion": quat,
            "lost_control": self._lost.copy(),
        }
        if cfg.has_disturbance:
            info["disturbance"] = self._dist_mean.copy()
        if self._sensor_mode:
            info["sensors"] = {
                "readings": self._sensors.readings.copy(),
                "fresh": self._sensors.fresh.copy(),
                "_readings": np.ones(n, dtype=bool),
                "_fresh": np.ones(n, dtype=bool),
            }
        for key in list(info):
            info[f"_{key}"] = np.ones(n, dtype=bool)
        return info

    def batch_info(self) -> dict[str, Any]:
        """The current batched info dict (new arrays), as ``step`` returns it."""
        return self._info()

    @property
    def lost_control(self) -> npt.NDArray[np.bool_]:
        """(N,) bool: whether each row's last step lost control (a copy)."""
        return self._lost.copy()

    @property
    def states(self) -> Array:
        """The true states (a copy), float64 (N, 6)."""
        return self._x.copy()
