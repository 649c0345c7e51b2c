"""``AUVStabilize-v0``: bring the tumbling, noise-driven vehicle of the paper to rest (SPEC §7)."""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from auv_gym.dynamics import STATE_DIM, STATE_NAMES, Array
from auv_gym.envs.config import StabilizeConfig, parse_x0
from auv_gym.envs.kernel import advance
from auv_gym.envs.kinematics import IDENTITY_QUATERNION
from auv_gym.envs.sensing import HeldSensors

if TYPE_CHECKING:
    from auv_gym.rerun_log import EpisodeRecorder

#: Observation bounds are this factor times the lost-control limits.
OBS_LIMIT_FACTOR = 2.0

#: Render modes: ``"rerun"`` writes each episode to its own Rerun recording.
RENDER_MODES = ("rerun",)
#: Default folder of the ``render_mode="rerun"`` recordings (``rerun_dir``).
DEFAULT_RERUN_DIR = "runs/rerun"
#: Default number of steps between two flushes of the open episode (``rerun_flush_every``).
DEFAULT_RERUN_FLUSH_EVERY = 100


def observation_bounds(cfg: StabilizeConfig) -> tuple[Array, Array]:
    """(low, high) float32 bounds of the observation (see the env docstring).

    The state components are bounded by twice the lost-control limits (±10 m/s, ±10 rad/s
    by default); an episode ends before they are reached, so the clip to them binds only in
    a pathological terminal step. Freshness flags lie in [0, 1].
    """
    lim = np.array([cfg.max_speed] * 3 + [cfg.max_angular_rate] * 3) * OBS_LIMIT_FACTOR
    if cfg.obs_mode == "sensors":
        low = np.r_[-lim, np.zeros(STATE_DIM)]
        high = np.r_[lim, np.ones(STATE_DIM)]
    else:
        low, high = -lim, lim
    return low.astype(np.float32), high.astype(np.float32)


def observation_space(cfg: StabilizeConfig) -> spaces.Box:
    """The single-env observation space of a configuration (see the env docstring)."""
    low, high = observation_bounds(cfg)
    return spaces.Box(low, high, dtype=np.float32)


def obs_names(cfg: StabilizeConfig) -> list[str]:
    """Names of the observation components (entities ``obs/<name>`` of a recording)."""
    if cfg.obs_mode == "sensors":
        return [f"{n}_reading" for n in STATE_NAMES] + [f"{n}_fresh" for n in STATE_NAMES]
    return list(STATE_NAMES)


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


def make_recorder(cfg: StabilizeConfig, rerun_dir: str | os.PathLike[str],
                  flush_every: int) -> EpisodeRecorder:
    """The per-episode Rerun recorder of ``render_mode="rerun"`` (imports no Rerun yet)."""
    from auv_gym.rerun_log import EpisodeRecorder

    return EpisodeRecorder(rerun_dir, "episode", blueprint="episode",
                           flush_every=int(flush_every), obs_names=obs_names(cfg))


def action_space() -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(STATE_DIM,), dtype=np.float32)


def check_action(action: npt.ArrayLike, shape: tuple[int, ...]) -> Array:
    """Validate and clip a normalized action: NaN/inf raise ValueError, the rest is clipped."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite (no NaN or inf), got {a.tolist()}")
    return np.clip(a, -1.0, 1.0)


class AUVStabilizeEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""Stabilize the stochastic 6-DOF underwater vehicle of the paper at rest.

    ## Description

    The vehicle is the rigid body of the paper (eq. 1–3, SPEC §1): its body-frame linear
    velocity ``v = (vx, vy, vz)`` and angular velocity ``ω = (p, q, r)`` obey the Itô SDE
    ``dx = a(x, tau) dt + b dB`` with the Coriolis and gyroscopic couplings of eq. 2 and, by
    default, the paper's additive noise of eq. 10 (``paper-high``). It starts tumbling and
    drifting; the agent commands body forces and moments to bring ``x`` to ``x_ref = 0``.
    Each control step of ``control_dt = 0.1`` s holds the action and integrates the SDE over
    ``substeps = 10`` substeps of 0.01 s (Rößler's SRA1 by default, or Euler–Maruyama).
    Optionally a time-correlated (Ornstein–Uhlenbeck) force and moment disturbance is added
    (:mod:`auv_gym.envs.disturbances`). The pose (NED position, attitude quaternion) is
    integrated from the body velocities for visualization only (it does not affect the
    dynamics) and reported in ``info``.

    ## Action Space

    ``Box(-1, 1, (6,), float32)``, normalized; the applied forces are ``tau = a ⊙ tau_max``.

    | Num | Action           | Min | Max | Scaled by (default) | Unit |
    |-----|------------------|-----|-----|---------------------|------|
    | 0   | surge force X    | -1  | 1   | 20                  | N    |
    | 1   | sway force Y     | -1  | 1   | 20                  | N    |
    | 2   | heave force Z    | -1  | 1   | 20                  | N    |
    | 3   | roll moment K    | -1  | 1   | 1                   | N·m  |
    | 4   | pitch moment M   | -1  | 1   | 1                   | N·m  |
    | 5   | yaw moment N     | -1  | 1   | 1                   | N·m  |

    Out-of-range actions are clipped to [-1, 1] (the clipped action is also the one the
    reward penalizes); an action containing NaN or ±inf raises ``ValueError`` and leaves
    the env unchanged; a wrong shape raises ``ValueError``.

    ## Observation Space

    ``obs_mode="state"`` (default): the true state, ``Box((6,), float32)``.

    | Num | Observation            | Min  | Max | Unit  |
    |-----|------------------------|------|-----|-------|
    | 0   | surge velocity vx      | -10  | 10  | m/s   |
    | 1   | sway velocity vy       | -10  | 10  | m/s   |
    | 2   | heave velocity vz      | -10  | 10  | m/s   |
    | 3   | roll rate p            | -10  | 10  | rad/s |
    | 4   | pitch rate q           | -10  | 10  | rad/s |
    | 5   | yaw rate r             | -10  | 10  | rad/s |

    The bounds are twice the lost-control limits (``max_speed``, ``max_angular_rate``);
    the observation is clipped to them, which can bind only in the terminal step of an
    extreme configuration (an episode ends at half these values). ``info["state"]`` is
    never clipped.

    ``obs_mode="sensors"``: ``Box((12,), float32)``; entries 0–5 are the held sensor
    readings of the six components above (DVL for 0–2 at 5 Hz, σ = 0.01 m/s; gyro for 3–5
    at 50 Hz, σ = 1e-3 rad/s; SPEC §6, configurable through ``sensors``), entries 6–11 are
    freshness flags in {0, 1}: 1 where that component's sensor sampled during the last
    control step (see :mod:`auv_gym.envs.sensing` for the exact timing). The true state is
    always in ``info["state"]``.

    ## Rewards

    With the state ``x`` after the step and the (clipped) normalized action ``a``:

    *r = -( Σ_i w_i x_i² + λ |a|² )*,  ``x_ref = 0``,

    default ``w_i = 1 / 0.5² = 4`` for every component (the inverse square of the initial
    half-width, so a linear error of 0.5 m/s and an angular error of 0.5 rad/s cost the
    same, 1) and ``λ = 0.01`` (the action term is at most 0.06). The reward is ≤ 0; 0 only
    at rest with no action. Lost control ends the episode without an extra penalty: at
    the limits the state term alone is ≥ 100 per step, far worse than any stabilized run.

    ## Starting State

    ``x0`` uniform with ``|v_i| ≤ 0.5`` m/s and ``|ω_i| ≤ 0.5`` rad/s (``init_state_high``),
    or fixed by the ``x0`` argument or ``reset(options={"x0": [...]})`` (the option wins).
    The pose starts at the NED origin with identity attitude; the OU disturbance, if any,
    starts from its stationary law.

    ## Episode End

    1. Termination (lost control): ``|v| > 5`` m/s or ``|ω| > 5`` rad/s (Euclidean norms;
       ``max_speed``, ``max_angular_rate``). ``info["lost_control"]`` says so.
    2. Truncation: at 300 steps (30 s), by the ``TimeLimit`` that ``gymnasium.make`` adds
       (``max_episode_steps=300`` at registration; ``gymnasium.make(...,
       max_episode_steps=H)`` changes it). The env itself never truncates, so a horizon is
       counted once; the native vector env truncates internally at its
       ``max_episode_steps`` instead.

    ## Info

    A stable contract (fresh arrays on every call):

    | key              | value                                                         |
    |------------------|---------------------------------------------------------------|
    | ``state``        | true state, float64 (6,)                                      |
    | ``time``         | time since reset, s (float)                                   |
    | ``tau``          | commanded forces/moments ``a ⊙ tau_max``, float64 (6,), N/N·m |
    | ``disturbance``  | (only if a disturbance is on) OU disturbance, float64 (6,):   |
    |                  | its mean over the step's substeps (at reset: its value)       |
    | ``position_ned`` | NED position, float64 (3,), m                                 |
    | ``quaternion``   | attitude body→NED, scalar first (w, x, y, z), float64 (4,)    |
    | ``lost_control`` | bool, the termination condition                               |
    | ``sensors``      | (sensor mode only) ``{"readings": float64 (6,),``             |
    |                  | ``"fresh": bool (6,)}``                                       |

    ## Arguments

    All are ``gymnasium.make("AUVStabilize-v0", **kwargs)`` keyword arguments, validated at
    ``make`` (``ValueError`` naming the argument):

    | argument           | default                 | meaning                                   |
    |--------------------|-------------------------|-------------------------------------------|
    | vehicle            | "paper"                 | VehicleParams, preset name or dict        |
    | noise              | "paper-high"            | "paper-low", "paper-high", "rough-sea",   |
    |                    |                         | "none", "additive" (needs gamma),          |
    |                    |                         | "force-proportional", or a NoiseModel     |
    | gamma              | None                    | 6 additive intensities (implies additive) |
    | noise_rel          | 0.05 each               | force-proportional coefficients (√s)      |
    | scheme             | "sra"                   | "sra" (order 1.5) or "em" (Euler–Maruyama)|
    | control_dt         | 0.1                     | control step (s)                          |
    | substeps           | 10                      | SDE substeps per control step             |
    | tau_max            | (20, 20, 20, 1, 1, 1)   | actuator limits (N, N·m), > 0             |
    | state_weights      | (4,) * 6                | reward weights w_i >= 0                   |
    | action_weight      | 0.01                    | reward λ >= 0                             |
    | init_state_high    | (0.5,) * 6              | half-widths of the uniform x0             |
    | x0                 | None                    | fixed initial state (6,) for every reset  |
    | max_speed          | 5.0                     | lost-control limit on |v| (m/s)           |
    | max_angular_rate   | 5.0                     | lost-control limit on |ω| (rad/s)         |
    | obs_mode           | "state"                 | "state" or "sensors"                      |
    | sensors            | SensorSuite()           | auv_gym.sensors.SensorSuite               |
    | disturbance        | None                    | OUDisturbance or {"std", "correlation_time"}|
    | render_mode        | None                    | None or "rerun" (see Rendering)           |
    | rerun_dir          | "runs/rerun"            | folder of the "rerun" recordings          |
    | rerun_flush_every  | 100                     | steps between flushes of an open episode  |

    Force-proportional noise scales with the commanded forces (actuator noise): row i of b
    is ``rel_i |tau_i| / m`` (or ``/ I``), SPEC §1. ``reset(options=...)`` accepts
    ``{"x0": 6 numbers}``.

    ## Rendering

    ``render_mode="rerun"`` writes every episode to its own Rerun recording,
    ``<rerun_dir>/episode-<k>.rrd`` (k = 0, 1, … per env instance; an existing file of the
    same name is replaced), with the project's entity tree and "episode" blueprint
    (:mod:`auv_gym.rerun_log`): the 3-D vehicle (``world/auv`` from ``position_ned`` and
    ``quaternion``, its trail and velocity arrows), ``state/…`` (``info["state"]``),
    ``obs/…``, ``action/…`` (the clipped action), ``tau/…``, ``reward``, on the
    ``sim_time`` (``info["time"]``) and ``step`` timelines. An episode starts at
    ``reset`` and ends at termination, at the next ``reset`` (truncation by ``TimeLimit``
    happens outside the env) or at ``close``; only episodes with at least one step are
    written. While it runs, the file is ``episode-<k>.rrd.partial``: every
    ``rerun_flush_every`` steps, and at every ``render()``, the new steps are sent as
    columns and flushed to disk, so a killed process leaves a readable prefix
    (``auv-gym view`` recovers it). ``render()`` returns None in both modes. With
    ``render_mode=None`` nothing is recorded, no buffer exists and Rerun is not imported;
    ``rerun_dir`` and ``rerun_flush_every`` are then only validated. Replay with
    ``auv-gym view runs/rerun/episode-0.rrd``.

    ## Version History

    * v0: Initial version (SPEC §7). ``render_mode="rerun"`` (with ``rerun_dir`` and
      ``rerun_flush_every``) added without a version bump: the dynamics, spaces, rewards
      and info are unchanged.
    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES),  # noqa: RUF012
                                "render_fps": 10}

    def __init__(self, render_mode: str | None = None, *,
                 rerun_dir: str | os.PathLike[str] = DEFAULT_RERUN_DIR,
                 rerun_flush_every: int = DEFAULT_RERUN_FLUSH_EVERY, **kwargs: Any) -> None:
        check_render_args(render_mode, rerun_dir, rerun_flush_every)
        self.render_mode = render_mode
        self.config = cfg = StabilizeConfig.from_kwargs(**kwargs)
        self._recorder = (make_recorder(cfg, rerun_dir, rerun_flush_every)
                          if render_mode == "rerun" else None)
        self.observation_space = observation_space(cfg)
        self.action_space = action_space()
        self._obs_low, self._obs_high = observation_bounds(cfg)

        self._inv_scale = cfg.array("inv_scale")
        self._c = cfg.array("c")
        self._g_add = cfg.array("g_add")
        self._g_rel = cfg.array("g_rel")
        self._ou_a = cfg.array("ou_a")
        self._ou_b = cfg.array("ou_b")
        self._tau_max = cfg.array("tau_max")
        self._weights = cfg.array("weights")
        self._scheme = cfg.scheme_id
        self._has_noise = cfg.has_noise
        self._has_dist = cfg.has_disturbance
        self._sensor_mode = cfg.obs_mode == "sensors"
        self._h = cfg.h
        self._n_sub = cfg.substeps
        k = cfg.normals_per_substep
        self._n_kernel = cfg.substeps * k
        self._n_sensor = STATE_DIM if self._sensor_mode else 0
        self._z_shape = (1, cfg.substeps, k)

        self._x = np.zeros((1, STATE_DIM))
        self._pose = np.zeros((1, 7))
        self._dist = np.zeros((1, STATE_DIM))
        self._dist_mean = np.zeros((1, STATE_DIM))
        self._tau = np.zeros((1, STATE_DIM))
        self._traj = np.zeros((1, cfg.substeps + 1, STATE_DIM) if self._sensor_mode
                              else (1, 1, STATE_DIM))
        self._sensors = HeldSensors(cfg.sensors, 1, cfg.control_dt, cfg.substeps)
        self._steps = 0
        self._lost = False
        self._ready = False

    # ----- Gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cfg = self.config
        rng = self.np_random
        x0 = None
        if options:
            unknown = set(options) - {"x0"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}; known: ['x0']")
            if options.get("x0") is not None:
                x0 = parse_x0(options["x0"], cfg.max_speed, cfg.max_angular_rate)
        if x0 is None and cfg.x0 is not None:
            x0 = np.asarray(cfg.x0)
        if x0 is None:
            high = cfg.array("init_high")
            x0 = rng.uniform(-high, high)
        self._x[0] = x0
        self._pose[0, :3] = 0.0
        self._pose[0, 3:] = IDENTITY_QUATERNION
        self._tau[:] = 0.0
        if self._has_dist:
            self._dist[0] = cfg.disturbance.stationary(rng.standard_normal(STATE_DIM))
        self._dist_mean[:] = self._dist
        if self._sensor_mode:
            self._sensors.reset_rows(np.array([0]), self._x, rng.standard_normal((1, STATE_DIM)))
        self._steps = 0
        self._lost = False
        self._ready = True
        obs, info = self._obs(), self._info()
        if self._recorder is not None:  # ends (writes) an episode cut short first
            self._recorder.begin(time=info["time"], state=info["state"], obs=obs,
                                 position_ned=info["position_ned"],
                                 quaternion=info["quaternion"])
        return obs, info

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = check_action(action, (STATE_DIM,))
        tau = self._tau
        np.multiply(a, self._tau_max, out=tau[0])
        n_k = self._n_kernel
        z = self.np_random.standard_normal(n_k + self._n_sensor)
        advance(
            self._x, self._pose, self._dist, tau, z[:n_k].reshape(self._z_shape), self._h,
            self._n_sub, self._inv_scale, self._c, self._g_add, self._g_rel, self._scheme,
            self._has_noise, self._ou_a, self._ou_b, self._has_dist, self._dist_mean,
            self._traj, self._sensor_mode,
        )
        x = self._x[0]
        if self._sensor_mode:
            self._sensors.update(np.array([self._steps]), self._traj, z[n_k:].reshape(1, -1))
        self._steps += 1
        v0, v1, v2, w0, w1, w2 = x.tolist()
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        rate = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if not (math.isfinite(speed) and math.isfinite(rate)):
            self._ready = False
            raise FloatingPointError(
                "the state became non-finite in one control step; the configuration "
                "(control_dt, substeps, tau_max, noise) is too coarse or too strong"
            )
        cfg = self.config
        self._lost = terminated = speed > cfg.max_speed or rate > cfg.max_angular_rate
        reward = -(float(self._weights @ (x * x)) + cfg.action_weight * float(a @ a))
        obs, info = self._obs(), self._info()
        if self._recorder is not None:
            self._recorder.step(action=a, reward=reward, tau=info["tau"], time=info["time"],
                                state=info["state"], obs=obs,
                                position_ned=info["position_ned"],
                                quaternion=info["quaternion"])
            if terminated:
                self._recorder.end()
        return obs, reward, terminated, False, info

    def render(self) -> None:
        """``"rerun"``: send the open episode's new steps to its file and flush it; None.

        The recordings are written as the episodes run (see Rendering in the class
        docstring); ``render()`` only forces the open episode to disk now. With
        ``render_mode=None`` it does nothing. Returns None in both modes.
        """
        if self._recorder is not None:
            self._recorder.flush()

    def close(self) -> None:
        """Finish the open episode's recording (``render_mode="rerun"``), if any."""
        if self._recorder is not None:
            self._recorder.close()
        super().close()

    @property
    def recordings(self) -> list[Any]:
        """Paths of the finished episode recordings (``render_mode="rerun"``; else empty)."""
        return [] if self._recorder is None else list(self._recorder.paths)

    # ----- helpers -----------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        if self._sensor_mode:
            s = self._sensors
            obs = np.concatenate([s.readings[0], s.fresh[0]]).astype(np.float32)
        else:
            obs = self._x[0].astype(np.float32)
        return np.clip(obs, self._obs_low, self._obs_high, out=obs)

    def _info(self) -> dict[str, Any]:
        pose = self._pose[0]
        info: dict[str, Any] = {
            "state": self._x[0].copy(),
            "time": self._steps * self.config.control_dt,
            "tau": self._tau[0].copy(),
            "position_ned": pose[:3].copy(),
            "quaternion": pose[3:].copy(),
            "lost_control": self._lost,
        }
        if self._has_dist:
            info["disturbance"] = self._dist_mean[0].copy()
        if self._sensor_mode:
            info["sensors"] = {
                "readings": self._sensors.readings[0].copy(),
                "fresh": self._sensors.fresh[0].copy(),
            }
        return info

    @property
    def state(self) -> Array:
        """The true state (a copy), float64 (6,)."""
        return self._x[0].copy()
