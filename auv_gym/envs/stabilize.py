"""``AUVStabilize-v0``: bring the tumbling, noise-driven vehicle of the paper to rest (SPEC §7).

The env is :class:`~auv_gym.envs.single.AUVEnv` over the task
:class:`~auv_gym.envs.tasks.stabilize.StabilizeTask`; this module keeps its historical
name (and re-exports the helpers that used to live here).
"""

from __future__ import annotations

from typing import ClassVar

from auv_gym.envs.recording import (  # noqa: F401  (re-exported)
    DEFAULT_RERUN_DIR,
    DEFAULT_RERUN_FLUSH_EVERY,
    RENDER_MODES,
    check_render_args,
)
from auv_gym.envs.single import (  # noqa: F401  (re-exported)
    AUVEnv,
    FastStabilizeOutputs,
    action_space,
    check_action,
    make_recorder,
    obs_names,
    observation_bounds,
    observation_space,
)
from auv_gym.envs.tasks.base import OBS_LIMIT_FACTOR  # noqa: F401  (re-exported)


class AUVStabilizeEnv(FastStabilizeOutputs, AUVEnv):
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

    With the default ``actuation="wrench"``: ``Box(-1, 1, (6,), float32)``, normalized; the
    applied forces are ``tau = a ⊙ tau_max``. ``actuation="thrusters"`` (8 thruster
    commands, each saturated) and ``"torpedo"`` (4: X, K, M, N) are described in
    :mod:`auv_gym.envs.actuation`.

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
    the env unchanged; a wrong shape raises ``ValueError``; an action that is not real
    numbers (None, bool, complex, strings) raises ``TypeError``.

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

    All are ``gymnasium.make("auv_gym:AUVStabilize-v0", **kwargs)`` keyword arguments,
    validated at ``make`` (``ValueError`` naming the argument; an unknown keyword raises
    ``TypeError``, "got an unexpected keyword argument"):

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
    | init_state_high    | (0.5,) * 6              | half-widths of the uniform x0 (its corners|
    |                    |                         | must lie within the lost-control limits)  |
    | x0                 | None                    | fixed initial state (6,) for every reset  |
    | max_speed          | 5.0                     | lost-control limit on |v| (m/s)           |
    | max_angular_rate   | 5.0                     | lost-control limit on |ω| (rad/s)         |
    | obs_mode           | "state"                 | "state" or "sensors"                      |
    | sensors            | SensorSuite()           | auv_gym.sensors.SensorSuite               |
    | disturbance        | None                    | OUDisturbance or {"std", "correlation_time"}|
    | actuation          | "wrench"                | "wrench", "thrusters", "torpedo"          |
    | thruster_max       | 7.07                    | per-thruster limit (N), "thrusters"       |
    | render_mode        | None                    | None, "rerun", "rgb_array", "human"       |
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
    written. While it runs, the file is a temporary ``.episode-<k>.rrd.<random>.partial``
    beside the final name (:func:`auv_gym.rerun_log.partial_files`): every
    ``rerun_flush_every`` steps, and at every ``render()``, the new steps are sent as
    columns and flushed to disk, so a killed process leaves a readable prefix
    (``auv-gym view`` recovers it). ``render()`` returns None in both modes. With
    ``render_mode=None`` nothing is recorded, no buffer exists and Rerun is not imported;
    ``rerun_dir`` and ``rerun_flush_every`` are then only validated. Replay with
    ``auv-gym view runs/rerun/episode-0.rrd``. A write failure becomes one logged
    ``RecordingDisabledWarning`` and stops recording (the run goes on); recordings still
    open at interpreter exit are finished then. ``render_mode="rgb_array"`` / ``"human"``
    draw frames with :mod:`auv_gym.rendering` (imported when the first frame is needed).

    ## Version History

    * v0: Initial version (SPEC §7). ``render_mode="rerun"`` (with ``rerun_dir`` and
      ``rerun_flush_every``), ``actuation`` and the frame render modes added without a
      version bump: with the defaults the dynamics, spaces, rewards and info are unchanged
      (bitwise: checked against the env before the core/task split, same seeds).
    """

    env_id: ClassVar[str] = "AUVStabilize-v0"
