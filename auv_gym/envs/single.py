"""The single env of every task: a ``gymnasium.Env`` over a :class:`BatchedVehicle` of one row.

:class:`AUVEnv` is generic over the task (its class attribute ``env_id`` picks the entry
of :data:`auv_gym.envs.tasks.TASKS`); each task's env is a subclass with the task's
CartPole-style docstring (``AUVStabilizeEnv``, ``AUVStationKeepEnv``, ``AUVTrackEnv``).
Every random draw comes from ``self.np_random``: at reset the task's initial law, the
disturbance's start and the sensors' first noise (:meth:`BatchedVehicle.reset_rows`), at
each step all the step's standard normals in one ``standard_normal`` call.
"""

from __future__ import annotations

import math
import os
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, Array
from auv_gym.envs.config import EnvConfig, parse_x0
from auv_gym.envs.core import BatchedVehicle, check_real
from auv_gym.envs.recording import (
    ADVERTISED_RENDER_MODES,
    DEFAULT_RERUN_DIR,
    DEFAULT_RERUN_FLUSH_EVERY,
    FrameRenderer,
    SafeRecorder,
    check_render_args,
)
from auv_gym.envs.sensing import POSE_FLAGS
from auv_gym.envs.tasks.base import Task


def obs_names(cfg: EnvConfig) -> list[str]:
    """Names of the observation components (entities ``obs/<name>`` of a recording)."""
    names = cfg.task.obs_names()
    if cfg.obs_mode == "sensors":
        names = [f"{n}_reading" for n in names] + [f"{n}_fresh" for n in STATE_NAMES]
        if cfg.task.uses_pose:
            names += list(POSE_FLAGS)
    return names


def observation_bounds(cfg: EnvConfig) -> tuple[Array, Array]:
    """(low, high) float32 bounds of the observation (see the env docstrings).

    The task's components are bounded by twice their limits (velocities: twice the
    lost-control limits); an episode ends before they are reached, so the clip binds only
    in a pathological terminal step. Freshness flags lie in [0, 1].
    """
    low, high = cfg.task.obs_bounds(cfg.max_speed, cfg.max_angular_rate)
    if cfg.obs_mode == "sensors":
        nf = STATE_DIM + (len(POSE_FLAGS) if cfg.task.uses_pose else 0)
        low, high = np.r_[low, np.zeros(nf)], np.r_[high, np.ones(nf)]
    return low.astype(np.float32), high.astype(np.float32)


def observation_space(cfg: EnvConfig) -> spaces.Box:
    """The single-env observation space of a configuration."""
    low, high = observation_bounds(cfg)
    return spaces.Box(low, high, dtype=np.float32)


def action_space(cfg: EnvConfig | None = None) -> spaces.Box:
    """``Box(-1, 1, (m,), float32)``, m the actuation's channels (6 without a config)."""
    m = STATE_DIM if cfg is None else cfg.actuation.dim
    return spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)


def make_recorder(cfg: EnvConfig, rerun_dir: str | os.PathLike[str],
                  flush_every: int) -> SafeRecorder:
    """The per-episode Rerun recorder of ``render_mode="rerun"`` (imports no Rerun yet)."""
    return SafeRecorder(rerun_dir, flush_every, obs_names(cfg), list(cfg.actuation.channels))


def check_action(action: npt.ArrayLike, shape: tuple[int, ...]) -> Array:
    """Validate a normalized action: TypeError if not real numbers (None, bool, complex,
    strings), ValueError for a wrong shape or NaN/inf. Returns float64 (not yet clipped)."""
    a = check_real("action", action)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite (no NaN or inf), got {a.tolist()}")
    return a


class AUVEnv(gym.Env[np.ndarray, np.ndarray]):
    """One row of a task of the suite (see the subclasses' docstrings)."""

    env_id: ClassVar[str] = "AUVStabilize-v0"
    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": list(ADVERTISED_RENDER_MODES),
        "render_fps": 10,
    }

    def __init__(self, render_mode: str | None = None, *,
                 rerun_dir: str | os.PathLike[str] = DEFAULT_RERUN_DIR,
                 rerun_flush_every: int = DEFAULT_RERUN_FLUSH_EVERY, **kwargs: Any) -> None:
        check_render_args(render_mode, rerun_dir, rerun_flush_every)
        self.render_mode = render_mode
        self.config = cfg = EnvConfig.from_kwargs(self.env_id, **kwargs)
        self.task = cfg.task
        self._recorder = (make_recorder(cfg, rerun_dir, rerun_flush_every)
                          if render_mode == "rerun" else None)
        self._frames = (FrameRenderer(render_mode) if render_mode in ("rgb_array", "human")
                        else None)
        self.observation_space = observation_space(cfg)
        self.action_space = action_space(cfg)
        self.core = core = BatchedVehicle(cfg, 1)
        self._a_shape = (cfg.actuation.dim,)
        self._n_draw = core.n_kernel + core.n_sensor
        self._rows = np.array([0])
        # the task's extra info entries, if it has any (skipped per step otherwise)
        self._task_info = None if type(cfg.task).info is Task.info else cfg.task.info
        self._lost = False
        self._ready = False

    # ----- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cfg = self.config
        x0 = None
        if options:
            unknown = set(options) - {"x0"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}; known: ['x0']")
            if options.get("x0") is not None:
                x0 = parse_x0(options["x0"], cfg.max_speed, cfg.max_angular_rate)
        self.core.reset_rows(self._rows, self.np_random, x0)
        self._lost = False
        self._ready = True
        obs, info = self._obs(), self._info()
        if self._recorder is not None:  # ends (writes) an episode cut short first
            self._recorder.begin(time=info["time"], state=info["state"], obs=obs,
                                 position_ned=info["position_ned"],
                                 quaternion=info["quaternion"],
                                 reference_position=info.get("reference_position"))
        if self._frames is not None:
            self._frames.reset()
            self._frames.add(info["state"], info["position_ned"], info["quaternion"],
                             info["tau"], info["time"])
        return obs, info

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = check_action(action, self._a_shape)
        core = self.core
        core.set_actions(a.reshape(1, -1))
        core.advance_z(self.np_random.standard_normal(self._n_draw))
        reward, terminated, lost = self._outputs(core.clipped[0])
        self._lost = lost
        obs, info = self._obs(), self._info()
        if self._recorder is not None:
            self._recorder.step(action=core.clipped[0].copy(), reward=reward, tau=info["tau"],
                                time=info["time"], state=info["state"], obs=obs,
                                position_ned=info["position_ned"],
                                quaternion=info["quaternion"],
                                reference_position=info.get("reference_position"))
            if terminated:
                self._recorder.end()
        if self._frames is not None:
            self._frames.add(info["state"], info["position_ned"], info["quaternion"],
                             info["tau"], info["time"])
        return obs, reward, terminated, False, info

    def _outputs(self, a: Array) -> tuple[float, bool, bool]:
        """(reward, terminated, lost control) of the step just taken (the task's formulas)."""
        reward, terminated, lost, finite = self.core.outputs(a.reshape(1, -1))
        if not finite:
            self._non_finite()
        return float(reward[0]), bool(terminated[0]), bool(lost[0])

    def _non_finite(self) -> None:
        self._ready = False
        raise FloatingPointError(
            "the state became non-finite in one control step; the configuration "
            "(control_dt, substeps, tau_max, noise) is too coarse or too strong"
        )

    def render(self) -> np.ndarray | None:
        """``"rerun"``: flush the open episode to its file (returns None); ``"rgb_array"``:
        the current frame (H, W, 3) uint8; ``"human"``: show it (None); else None."""
        if self._recorder is not None:
            self._recorder.flush()
        if self._frames is not None:
            return self._frames.frame()
        return None

    def close(self) -> None:
        """Finish the open episode's recording (``render_mode="rerun"``), if any."""
        if self._recorder is not None:
            self._recorder.close()
        if self._frames is not None:
            self._frames.close()
        super().close()

    @property
    def recordings(self) -> list[Any]:
        """Paths of the finished episode recordings (``render_mode="rerun"``; else empty)."""
        return [] if self._recorder is None else list(self._recorder.paths)

    # ----- helpers -----------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return self.core.observe()[0]

    def _info(self) -> dict[str, Any]:
        core = self.core
        pose = core.pose[0]
        info: dict[str, Any] = {
            "state": core.x[0].copy(),
            "time": int(core.steps[0]) * self.config.control_dt,
            "tau": core.tau[0].copy(),
            "position_ned": pose[:3].copy(),
            "quaternion": pose[3:].copy(),
            "lost_control": self._lost,
        }
        if core.cfg.has_disturbance:
            info["disturbance"] = core.dist_mean[0].copy()
        if core.sensors is not None:
            sens = {"readings": core.sensors.readings[0].copy(),
                    "fresh": core.sensors.fresh[0].copy()}
            if core.pose_sensors is not None:
                ps = core.pose_sensors
                sens.update(position=ps.position[0].copy(), quaternion=ps.quaternion[0].copy(),
                            pose_fresh=ps.fresh[0].copy())
            info["sensors"] = sens
        if self._task_info is not None:
            for key, val in self._task_info(core.x, core.pose, core.time).items():
                info[key] = val[0]
        return info

    @property
    def state(self) -> Array:
        """The true body velocity state (a copy), float64 (6,)."""
        return self.core.x[0].copy()


class FastStabilizeOutputs:
    """Mixin: AUVStabilize's reward and termination in scalar Python (one row, fast)."""

    config: EnvConfig
    core: BatchedVehicle

    def _outputs(self, a: Array) -> tuple[float, bool, bool]:
        x = self.core.x[0]
        v0, v1, v2, w0, w1, w2 = x.tolist()
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        rate = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if not (math.isfinite(speed) and math.isfinite(rate)):
            self._non_finite()  # type: ignore[attr-defined]
        cfg = self.config
        lost = speed > cfg.max_speed or rate > cfg.max_angular_rate
        reward = -(float(self.task.weights @ (x * x))  # type: ignore[attr-defined]
                   + cfg.action_weight * float(a @ a))
        return reward, lost, lost
