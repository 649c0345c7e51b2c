"""The filter's belief as the observation: partial observation made a state task.

With ``obs_mode="sensors"`` an AUVStabilize env observes held, noisy DVL and gyro
readings with freshness flags (SPEC §8). The LQG controller (:class:`auv_gym.control.
LQGController`) runs the project's continuous-discrete EKF on them (eq. 5a/5b predict
under the commanded wrench, a linear update at each fresh reading) and feeds the LQR its
mean. The wrappers here run the *same* filter, step by step, in front of an agent, so the
agent sees what LQG sees: the belief mean (and optionally its log-variances) instead of
the readings. Training on it is the state task with estimation noise; an agent trained on
the true state can also act on it directly (certainty equivalence, as LQG does).

The filter of one row (:class:`BeliefFilter`), exactly LQG's velocity filter:

- at the episode's first observation: ``x̂ = readings``, ``P = diag(σ²)`` (each sensor's
  variance on its components, 1 elsewhere), t = 0;
- at every later step k, with ``a`` the action the env applied (clipped to [-1, 1]) and
  ``tau = M a`` (the actuation, :meth:`auv_gym.envs.actuation.Actuation.wrench`):
  ``Qc = diffusion_cov(noise, tau)`` (eq. 10), predict to ``t = k Δ`` (eq. 5a/5b, second
  order), then the update of each sensor whose readings are all fresh.

Observation of the wrapped env (``BELIEF_OBS``): ``x̂`` (6, the body velocities in the
order and units of the state observation, whose box it keeps) and, with
``log_variances=True``, ``log P_ii - log σ²_i`` (6, the log-variance relative to the
sensor's variance, clipped to [-20, 20]; 0 at the episode's start; ``σ²_i = 1`` on
components no sensor measures). The relative form keeps the rest observation (x̂ = 0,
P = the sensor variances) at 0, which the zero-at-rest actor
(:class:`auv_gym.rl.sb3_policies.CenteredSACPolicy`) assumes. In AUVStabilize with fixed
sensor rates P follows an almost data-independent periodic pattern (it depends on the data
only through tau in ``Qc``), so the default is the mean alone: then the wrapped env has
the state task's observation space, and any state policy acts on it.

Two wrappers, one filter:

- :class:`BeliefObservation`, a ``gymnasium.Wrapper`` of one env (``auv-gym evaluate --obs
  belief``: :func:`auv_gym.evaluation.make_env` wraps the sensors env in it);
- :class:`VecBeliefObservation`, a stable-baselines3 ``VecEnvWrapper`` of a vector env
  with one filter per row (``auv-gym train --obs belief``), which also converts the
  ``terminal_observation`` of a finished row before restarting its filter.

Only tasks without pose (AUVStabilize-v0) and not under domain randomization (the filter
uses the nominal vehicle and noise); others raise ``ValueError`` saying so.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array

#: The observation value of ``auv-gym train/evaluate --obs`` that selects these wrappers.
BELIEF_OBS = "belief"
#: Bound of the relative log-variances.
LOG_VAR_BOUND = 20.0


def _check_config(cfg: Any) -> None:
    if cfg is None or not hasattr(cfg, "task"):
        raise ValueError("belief observation: the env has no auv_gym configuration")
    if cfg.obs_mode != "sensors":
        raise ValueError("belief observation needs an env with obs_mode='sensors' (got "
                         f"{cfg.obs_mode!r})")
    if cfg.task.uses_pose:
        raise ValueError(f"belief observation: only tasks without pose (AUVStabilize-v0); "
                         f"{cfg.task.env_id} "
                         "needs the pose filter, which is not wrapped yet")


class BeliefFilter:
    """LQG's velocity EKF for one row (module docstring); ``belief()`` is the observation."""

    def __init__(self, cfg: Any, log_variances: bool = False) -> None:
        from auv_gym.estimators import ContinuousDiscreteEKF

        _check_config(cfg)
        self.cfg = cfg
        self.log_variances = bool(log_variances)
        self.sensors = cfg.sensors.sensors
        var = np.ones(STATE_DIM)
        for s in self.sensors:
            var[list(s.indices)] = np.asarray(s.sigma, dtype=np.float64) ** 2
        self.var0 = var
        self.ekf = ContinuousDiscreteEKF(cfg.vehicle, cfg.noise, np.zeros(STATE_DIM))
        self.step_count = 0

    @property
    def dim(self) -> int:
        return 2 * STATE_DIM if self.log_variances else STATE_DIM

    def _split(self, obs: npt.ArrayLike) -> tuple[Array, Array]:
        o = np.asarray(obs, dtype=np.float64)
        cfg = self.cfg
        if o.shape != (cfg.obs_dim,):
            raise ValueError(f"belief observation: expected one sensor observation of shape "
                             f"({cfg.obs_dim},), got {o.shape}")
        readings = cfg.task.velocity_from_obs(o[:cfg.task_obs_dim])
        fresh = o[cfg.task_obs_dim:cfg.task_obs_dim + STATE_DIM] > 0.5
        return readings, fresh

    def reset(self, obs: npt.ArrayLike) -> np.ndarray:
        """Start the filter at an episode's first observation; returns the belief."""
        readings, _ = self._split(obs)
        self.step_count = 0
        self.ekf.reset(readings, np.diag(self.var0), t0=0.0)
        return self.belief()

    def step(self, action: npt.ArrayLike, obs: npt.ArrayLike) -> np.ndarray:
        """Predict under ``action`` (clipped to [-1, 1] as the env does) to the next step
        and update with ``obs``'s fresh readings; returns the belief."""
        from auv_gym.noise import diffusion_cov

        cfg = self.cfg
        readings, fresh = self._split(obs)
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        tau = cfg.actuation.wrench(a)
        self.step_count += 1
        ekf = self.ekf
        ekf.tau = tau
        ekf.Qc = diffusion_cov(cfg.noise, tau, cfg.vehicle)
        ekf.predict_to(self.step_count * cfg.control_dt)
        for s in self.sensors:
            idx = list(s.indices)
            if fresh[idx].all():
                ekf.update(s, readings[idx])
        return self.belief()

    def belief(self) -> np.ndarray:
        """The observation: x̂ (and the relative log-variances), float32."""
        x = np.asarray(self.ekf.x, dtype=np.float64)
        if not self.log_variances:
            return x.astype(np.float32)
        lv = np.log(np.maximum(np.diag(self.ekf.P), 1e-300)) - np.log(self.var0)
        return np.concatenate([x, np.clip(lv, -LOG_VAR_BOUND, LOG_VAR_BOUND)]
                              ).astype(np.float32)


def belief_space(cfg: Any, log_variances: bool = False) -> gym.spaces.Box:
    """The wrapped env's observation box: the state task's box for x̂ (twice the
    lost-control limits; the filter's mean is clipped into it), [-20, 20] for the relative
    log-variances."""
    low, high = cfg.task.obs_bounds(cfg.max_speed, cfg.max_angular_rate)
    low = np.asarray(low, dtype=np.float32)[:STATE_DIM]
    high = np.asarray(high, dtype=np.float32)[:STATE_DIM]
    if log_variances:
        low = np.concatenate([low, np.full(STATE_DIM, -LOG_VAR_BOUND, np.float32)])
        high = np.concatenate([high, np.full(STATE_DIM, LOG_VAR_BOUND, np.float32)])
    return gym.spaces.Box(low, high, dtype=np.float32)


def _clip_to(space: Any, b: np.ndarray) -> np.ndarray:
    return np.clip(b, space.low, space.high).astype(np.float32)


class BeliefObservation(gym.Wrapper):
    """One gymnasium env (``obs_mode="sensors"``) observing the filter's belief (module
    docstring). ``filter`` is the :class:`BeliefFilter`; ``info`` is the env's."""

    def __init__(self, env: Any, log_variances: bool = False) -> None:
        super().__init__(env)
        cfg = getattr(env.unwrapped, "config", None)
        self.filter = BeliefFilter(cfg, log_variances)
        self.observation_space = belief_space(cfg, log_variances)

    def reset(self, **kwargs: Any) -> Any:
        obs, info = self.env.reset(**kwargs)
        return _clip_to(self.observation_space, self.filter.reset(obs)), info

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        b = self.filter.step(action, obs)
        return _clip_to(self.observation_space, b), reward, terminated, truncated, info


def vec_config(venv: Any) -> Any:
    """The EnvConfig behind an SB3 vector env of the project (the native env's)."""
    inner = getattr(venv, "venv", None)
    cfg = getattr(inner, "config", None)
    if cfg is None:
        raise ValueError("belief observation: the vector env has no auv_gym configuration "
                         "(domain randomization draws a vehicle per episode: not supported)")
    return cfg


def wrap_vec_belief(venv: Any, log_variances: bool = False) -> Any:
    """An SB3 VecEnv (:class:`auv_gym.envs.sb3.AUVStabilizeSB3VecEnv`, sensors) observing
    one :class:`BeliefFilter` per row; returns a ``VecEnvWrapper``."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    cfg = vec_config(venv)
    _check_config(cfg)
    space = belief_space(cfg, log_variances)

    class VecBeliefObservation(VecEnvWrapper):
        def __init__(self, v: Any) -> None:
            super().__init__(v, observation_space=space)
            self.filters = [BeliefFilter(cfg, log_variances) for _ in range(v.num_envs)]
            self._actions: np.ndarray | None = None

        def reset(self) -> Any:
            obs = self.venv.reset()
            return np.stack([_clip_to(space, f.reset(o)) for f, o in zip(self.filters, obs)])

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = np.array(actions, dtype=np.float64, copy=True)
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            obs, reward, done, infos = self.venv.step_wait()
            acts, self._actions = self._actions, None
            if acts is None:
                raise RuntimeError("step_async() must be called before step_wait()")
            out = np.empty((len(obs), space.shape[0]), dtype=np.float32)
            for i, f in enumerate(self.filters):
                if done[i]:  # the last belief of the finished episode, then a new filter
                    term = infos[i].get("terminal_observation")
                    if term is not None:
                        infos[i]["terminal_observation"] = _clip_to(space,
                                                                    f.step(acts[i], term))
                    out[i] = _clip_to(space, f.reset(obs[i]))
                else:
                    out[i] = _clip_to(space, f.step(acts[i], obs[i]))
            return out, reward, done, infos

    return VecBeliefObservation(venv)
