"""The native batched env of every task (Gymnasium ``VectorEnv``) over a :class:`BatchedVehicle`.

``gymnasium.make_vec("auv_gym:AUVStabilize-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` builds :class:`AUVStabilizeVectorEnv` (and
likewise ``AUVStationKeepVectorEnv``, ``AUVTrackVectorEnv``). Its rows are N independent
copies of the task of the single env (same configuration keywords, same batched vehicle
core :mod:`auv_gym.envs.core` and kernel, same reward and termination), advanced together
in one compiled loop (:func:`~auv_gym.envs.kernel.advance_streams`; optionally in
parallel threads).

Randomness: ``reset(seed=...)`` seeds ``self.np_random``, which draws the initial states,
the disturbance's start, the sensors' first noise and, at every ``reset()``, one
xoshiro256++ stream per row (:mod:`auv_gym.envs.rng`); each row's SDE, OU and sensor
normals come from its own stream (which continues across autoresets), so results do not
depend on the thread schedule. Rows are statistically, not bitwise, equal to single envs
(which draw from their own ``np_random``): the same seed gives different episodes in the
native mode and in Gymnasium's ``"sync"`` mode (N single envs, each with its own
generator seeded ``seed + i``), because the two draw their normals from different
generators in a different order; both are correct samples of the same process.
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit

from auv_gym.dynamics import Array
from auv_gym.envs.config import EnvConfig, parse_x0
from auv_gym.envs.core import BatchedVehicle, check_real
from auv_gym.envs.recording import (
    ADVERTISED_RENDER_MODES,
    DEFAULT_RERUN_DIR,
    DEFAULT_RERUN_FLUSH_EVERY,
    check_render_args,
)
from auv_gym.envs.rng import seed_streams
from auv_gym.envs.single import action_space, make_recorder, observation_space

#: Autoreset modes of the native vector env (``autoreset_mode``).
AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)


@njit(cache=True)
def _stabilize_outputs(x, a, weights, action_weight, max_speed2, max_rate2, reward,
                       terminated):  # pragma: no cover - compiled
    """AUVStabilize's reward -(Σ w x² + λ|a|²) and lost control per row; False if any
    state is not finite."""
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
        for j in range(a.shape[1]):
            act += a[i, j] * a[i, j]
        reward[i] = -(cost + action_weight * act)
    return finite


class AUVVectorEnv(VectorEnv):
    """N rows of a task of the suite stepped as one batch, with Gymnasium 1.x autoreset.

    Autoreset follows ``AutoresetMode.NEXT_STEP`` by default (as ``CartPoleVectorEnv``):
    the step in which row i terminates or truncates returns its last observation with
    ``terminated[i]`` / ``truncated[i]`` set; the *next* ``step`` ignores ``actions[i]``,
    resets row i (and only it) and returns its initial observation with reward 0 and both
    flags False. ``autoreset_mode="same-step"`` (``AutoresetMode.SAME_STEP``) resets a
    finished row in the step that ends it: ``obs[i]`` is already the new episode's first
    observation, the last one is ``info["final_obs"][i]`` and the finished step's batched
    info is ``info["final_info"]`` (masks ``_final_obs`` / ``_final_info`` mark the rows),
    as Gymnasium's ``SyncVectorEnv`` does. The mode is the ``autoreset_mode`` attribute and
    ``metadata["autoreset_mode"]``. ``get_attr`` / ``set_attr`` / ``call`` follow
    Gymnasium's vector API: the rows share one configuration, so every row reports the
    batch's value. Truncation is internal, at ``max_episode_steps`` steps (default 300, which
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
        autoreset_mode: ``"next-step"`` (default) or ``"same-step"``.
        render_mode: None, ``"rerun"`` (row 0 recorded), or ``"rgb_array"`` / ``"human"``
            (accepted so that clients that pass them, e.g. SB3's ``make_vec_env``, work;
            the native env renders no frames: ``render()`` returns None).
        parallel: step the rows in parallel threads (``NUMBA_NUM_THREADS`` of them); the
            results are identical. Off by default: it pays only on otherwise idle cores.
        rerun_dir: folder of the ``"rerun"`` recordings.
        rerun_flush_every: steps between two flushes of row 0's open episode.
        **kwargs: the configuration of the single env (see its docstring).
    """

    env_id: ClassVar[str] = "AUVStabilize-v0"
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": list(ADVERTISED_RENDER_MODES),
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = 300,
                 render_mode: str | None = None, parallel: bool = False, *,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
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
        alias = {"next-step": AutoresetMode.NEXT_STEP, "same-step": AutoresetMode.SAME_STEP}
        try:
            mode = alias.get(autoreset_mode) if isinstance(autoreset_mode, str) else None
            mode = mode or AutoresetMode(autoreset_mode)
        except ValueError:
            mode = None
        if mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode must be 'next-step' or 'same-step' (or an "
                             f"AutoresetMode of those), got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.render_mode = render_mode
        self.parallel = parallel
        self.num_envs = n = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.config = cfg = EnvConfig.from_kwargs(self.env_id, **kwargs)
        self.task = cfg.task
        self._recorder = (make_recorder(cfg, rerun_dir, rerun_flush_every)
                          if render_mode == "rerun" else None)
        self.single_observation_space = observation_space(cfg)
        self.single_action_space = action_space(cfg)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.core = BatchedVehicle(cfg, n, parallel=parallel)
        self._fast = cfg.task.name == "stabilize"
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
        self.core.streams[mask] = seed_streams(self.np_random, int(mask.sum()))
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
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            return self._step_same(actions)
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

    def _step_same(
        self, actions: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """``AutoresetMode.SAME_STEP``: finished rows are reset in the step that ends them."""
        reward, terminated, truncated = self.advance(actions)
        done = terminated | truncated
        obs, info = self._obs(), self._info()
        if self._recorder is not None:
            self._record(obs, info, float(reward[0]))
            if done[0]:
                self._recorder.end()
        if done.any():
            final_obs, final_info = obs, info
            self.reset_rows(done)
            obs, info = self._obs(), self._info()
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
            if self._recorder is not None and done[0]:
                self._record(obs, info, None)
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
            rec.step(action=self.core.clipped[0].copy(), reward=reward, tau=info["tau"][0],
                     **points)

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

    # ----- Gymnasium's attribute API (as SyncVectorEnv; the rows share one configuration) --
    def get_attr(self, name: str) -> tuple[Any, ...]:
        """The attribute ``name`` of every row: the batch's value, once per row."""
        value = getattr(self, name)
        return tuple(value for _ in range(self.num_envs))

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        """Set ``name`` on the batch; a list or tuple must hold one equal value per row."""
        if isinstance(values, list | tuple):
            if len(values) != self.num_envs:
                raise ValueError(f"values must have {self.num_envs} entries, got "
                                 f"{len(values)}")
            first = values[0]
            if any(v is not first and v != first for v in values[1:]):
                raise ValueError("the rows share one configuration: set_attr needs the "
                                 "same value for every row")
            values = first
        setattr(self, name, values)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call the method ``name`` once on the batch (or read an attribute); one result
        per row."""
        attr = getattr(self, name)
        result = attr(*args, **kwargs) if callable(attr) else attr
        return tuple(result for _ in range(self.num_envs))

    # ----- building blocks (also used by the SB3 adapter) --------------------------------
    def reset_rows(self, mask: npt.NDArray[np.bool_], x0: Array | None = None) -> None:
        """Start new episodes in the rows where mask is True (x0 (6,) or (rows, 6) fixes them).

        Draws, from ``self.np_random``: the initial states (the task's law), then the
        disturbance's stationary start (if on), then the sensors' initial noise.
        """
        rows = np.flatnonzero(mask)
        self.core.reset_rows(rows, self.np_random, x0)
        self._lost[rows] = False

    def advance(
        self, actions: npt.ArrayLike, skip: npt.NDArray[np.bool_] | None = None
    ) -> tuple[Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """One control step of every row, no autoreset: (reward, terminated, truncated).

        Rows where ``skip`` is True are advanced too (they are about to be reset) but their
        actions are not validated. Raises TypeError for actions that are not real numbers,
        ValueError on NaN/inf actions (nothing changes) and FloatingPointError if a state
        became non-finite.
        """
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        cfg = self.config
        core = self.core
        a = check_real("actions", actions)
        m = cfg.actuation.dim
        if a.shape != (self.num_envs, m):
            raise ValueError(f"actions must have shape ({self.num_envs}, {m}), got {a.shape}")
        bad = core.set_actions(np.ascontiguousarray(a), skip)
        if bad >= 0:
            raise ValueError(f"actions must be finite (no NaN or inf); row {bad} is "
                             f"{a[bad].tolist()}")
        core.advance_streams()
        if self._fast:
            reward = np.empty(self.num_envs)
            terminated = np.empty(self.num_envs, dtype=bool)
            finite = _stabilize_outputs(core.x, core.clipped, cfg.array("weights"),
                                        cfg.action_weight, cfg.max_speed**2,
                                        cfg.max_angular_rate**2, reward, terminated)
            lost = terminated
        else:
            reward, terminated, lost, finite = core.outputs(core.clipped)
        if not finite:
            self._ready = False
            raise FloatingPointError(
                "a state became non-finite in one control step; the configuration "
                "(control_dt, substeps, tau_max, noise) is too coarse or too strong"
            )
        self._lost = lost.copy()
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = core.steps >= self.max_episode_steps
        return reward, terminated, truncated

    def observations(self) -> np.ndarray:
        """The current observations (N, obs_dim), float32 (a new array)."""
        return self._obs()

    # ----- helpers -----------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return self.core.observe()

    def _info(self) -> dict[str, Any]:
        n = self.num_envs
        info = self.core.info(self._lost)
        if "sensors" in info:
            for key in list(info["sensors"]):
                info["sensors"][f"_{key}"] = np.ones(n, dtype=bool)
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
        return self.core.x.copy()


class AUVStabilizeVectorEnv(AUVVectorEnv):
    """N rows of ``AUVStabilize-v0`` (see :class:`AUVVectorEnv`)."""

    env_id: ClassVar[str] = "AUVStabilize-v0"
