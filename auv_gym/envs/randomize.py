"""Domain randomization: every episode on a freshly drawn vehicle, noise and current.

:class:`DomainRandomizedEnv` is a ``gymnasium.Env`` over one task of the suite (any id of
:data:`auv_gym.envs.tasks.TASKS`). At each ``reset`` it draws an env configuration from
:class:`Ranges` and builds the task's single env with it (the physics of SPEC §1–§3 are
the env's own; only their parameters change):

- **noise**: a preset drawn uniformly from ``noise_presets`` (the additive sets of
  eq. 9/10 and rough sea, or force-proportional noise) with its intensities multiplied by
  a log-uniform factor in ``noise_scale`` (additive: ``gamma = s·γ_preset``; force-
  proportional: ``noise_rel = s·0.05``);
- **the current**: with probability ``current_probability`` an Ornstein–Uhlenbeck force
  and moment disturbance (:class:`~auv_gym.envs.disturbances.OUDisturbance`) whose
  stationary std is a uniform fraction in ``current_std`` of ``tau_max`` (the same fraction
  on every axis) and whose correlation time is log-uniform in ``current_time`` (s);
- **the vehicle**: mass and each principal inertia multiplied by independent uniform
  factors in ``mass_scale`` / ``inertia_scale`` (±20 % by default; the triangle
  inequality of a rigid body is checked by :class:`~auv_gym.dynamics.VehicleParams`, and a
  draw that breaks it is drawn again);
- **the initial state**: the task's ``init_state_high`` times a uniform factor in
  ``init_scale``.

Randomness: ``reset(seed=s)`` seeds the wrapper's own generator (``self.np_random``);
the draw and the inner env's reset seed both come from it, so a seed fixes the whole
sequence of episodes. The draw of the current episode is :attr:`DomainRandomizedEnv.draw`
(and ``info["randomization"]`` at reset). Observation and action spaces are those of the
task with ``base`` keywords (they do not depend on the drawn parameters).

Keys the wrapper draws (``noise``, ``gamma``, ``noise_rel``, ``disturbance``, ``vehicle``,
``init_state_high``) cannot also be fixed in ``base``: that is a ``ValueError`` naming
the key.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from auv_gym import validation as V
from auv_gym.dynamics import VehicleParams, vehicle_preset
from auv_gym.envs.config import DEFAULT_NOISE_REL, DEFAULT_TAU_MAX
from auv_gym.noise import NOISE_PRESETS, noise_preset

#: make keywords the wrapper sets itself (not allowed in ``base``).
DRAWN_KEYS = ("noise", "gamma", "noise_rel", "disturbance", "vehicle", "init_state_high")
#: Noise choices of :class:`Ranges` (additive presets, or force-proportional).
NOISE_CHOICES = (*NOISE_PRESETS, "force-proportional")


def _interval(name: str, value: Any, *, lower: float, upper: float = math.inf,
              positive: bool = False) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"{name} must be finite with low <= high, got {value!r}")
    if lo < lower or hi > upper or (positive and lo <= 0):
        rel = ">" if positive else ">="
        raise ValueError(f"{name} must lie in [{lower}, {upper}] (low {rel} {lower}), "
                         f"got {value!r}")
    return lo, hi


@dataclass(frozen=True)
class Ranges:
    """What :class:`DomainRandomizedEnv` draws, and from where (module docstring).

    Attributes:
        noise_presets: noise choices (names of :data:`NOISE_CHOICES`), drawn uniformly.
        noise_scale: (low, high) of the log-uniform factor on the noise intensities.
        current_probability: probability that an episode has an OU current.
        current_std: (low, high), uniform, of the current's std as a fraction of tau_max.
        current_time: (low, high) of the log-uniform correlation time in s.
        mass_scale: (low, high), uniform, of the factor on the mass.
        inertia_scale: (low, high), uniform, of the factors on Ix, Iy, Iz (independent).
        init_scale: (low, high), uniform, of the factor on the task's ``init_state_high``.
        vehicle: the nominal vehicle (preset name or :class:`VehicleParams`).
    """

    noise_presets: tuple[str, ...] = ("paper-low", "paper-high", "rough-sea",
                                      "force-proportional")
    noise_scale: tuple[float, float] = (0.7, 1.4)
    current_probability: float = 0.5
    current_std: tuple[float, float] = (0.0, 0.15)
    current_time: tuple[float, float] = (0.5, 5.0)
    mass_scale: tuple[float, float] = (0.8, 1.2)
    inertia_scale: tuple[float, float] = (0.8, 1.2)
    init_scale: tuple[float, float] = (0.5, 1.5)
    vehicle: Any = "paper"

    def __post_init__(self) -> None:
        presets = tuple(self.noise_presets)
        if not presets:
            raise ValueError("noise_presets must name at least one noise")
        for p in presets:
            V.choice("noise_presets", p, NOISE_CHOICES)
        object.__setattr__(self, "noise_presets", presets)
        object.__setattr__(self, "noise_scale",
                           _interval("noise_scale", self.noise_scale, lower=0.0, positive=True))
        prob = V.real("current_probability", self.current_probability)
        if not 0.0 <= prob <= 1.0:
            raise ValueError(f"current_probability must be in [0, 1], got {prob}")
        object.__setattr__(self, "current_std",
                           _interval("current_std", self.current_std, lower=0.0, upper=1.0))
        object.__setattr__(self, "current_time", _interval(
            "current_time", self.current_time, lower=0.0, positive=True))
        for key in ("mass_scale", "inertia_scale", "init_scale"):
            object.__setattr__(self, key, _interval(key, getattr(self, key), lower=0.0,
                                                    positive=True))
        veh = self.vehicle
        if isinstance(veh, str):
            veh = vehicle_preset(veh)
        if not isinstance(veh, VehicleParams):
            raise ValueError(f"vehicle must be a preset name or a VehicleParams, "
                             f"got {type(self.vehicle).__name__}")
        object.__setattr__(self, "vehicle", veh)

    def sample(self, rng: np.random.Generator, init_state_high: Any,
               tau_max: Any = DEFAULT_TAU_MAX) -> dict[str, Any]:
        """One draw: the make keywords of an episode (module docstring).

        Args:
            rng: the generator drawn from.
            init_state_high: the task's nominal ``init_state_high`` (scalar or 6 numbers).
            tau_max: the env's actuator limits (the current's std is a fraction of them).
        """
        preset = self.noise_presets[int(rng.integers(len(self.noise_presets)))]
        lo, hi = self.noise_scale
        scale = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        out: dict[str, Any] = {}
        if preset == "force-proportional":
            out["noise"] = "force-proportional"
            out["noise_rel"] = tuple(scale * r for r in DEFAULT_NOISE_REL)
        else:
            out["noise"] = "additive"
            out["gamma"] = tuple(scale * g for g in noise_preset(preset).gamma)
        if rng.uniform() < self.current_probability:
            frac = float(rng.uniform(*self.current_std))
            tlo, thi = self.current_time
            corr = float(math.exp(rng.uniform(math.log(tlo), math.log(thi))))
            out["disturbance"] = {"std": tuple(frac * t for t in np.broadcast_to(
                np.asarray(tau_max, dtype=float), (6,))), "correlation_time": corr}
        else:
            out["disturbance"] = None
        v = self.vehicle
        while True:  # rejection keeps the law uniform on the admissible box
            m = v.mass * rng.uniform(*self.mass_scale)
            ix, iy, iz = (i * rng.uniform(*self.inertia_scale) for i in (v.Ix, v.Iy, v.Iz))
            try:
                out["vehicle"] = VehicleParams(mass=m, Ix=ix, Iy=iy, Iz=iz)
                break
            except ValueError:
                continue
        f = float(rng.uniform(*self.init_scale))
        out["init_state_high"] = tuple(
            f * h for h in np.broadcast_to(np.asarray(init_state_high, dtype=float), (6,)))
        out["_preset"], out["_scale"] = preset, scale
        return out


def describe(draw: dict[str, Any]) -> dict[str, Any]:
    """A JSON-ready summary of a draw (what ``info["randomization"]`` holds)."""
    d = draw.get("disturbance")
    return {
        "noise": draw["_preset"], "noise_scale": draw["_scale"],
        "current_std_fraction": None if d is None else d["std"][0] / DEFAULT_TAU_MAX[0],
        "current_correlation_time": None if d is None else d["correlation_time"],
        "vehicle": asdict(draw["vehicle"]),
        "init_state_high": list(draw["init_state_high"]),
    }


class DomainRandomizedEnv(gym.Env[np.ndarray, np.ndarray]):
    """A task of the suite whose physics parameters are drawn anew at every reset.

    Args:
        env_id: the task (a key of :data:`auv_gym.envs.tasks.TASKS`).
        ranges: what is drawn (:class:`Ranges`; default ±20 % vehicle, noise presets ×
            [0.7, 1.4], a current half the time, initial box × [0.5, 1.5]).
        **base: other make keywords of the task, fixed (``actuation``, ``obs_mode``, ...);
            none of :data:`DRAWN_KEYS`.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self, env_id: str = "AUVStabilize-v0", ranges: Ranges | None = None,
                 **base: Any) -> None:
        from auv_gym.envs.tasks import TASKS, _load

        if env_id not in TASKS:
            raise ValueError(f"unknown task {env_id!r}; known: {', '.join(TASKS)}")
        fixed = sorted(set(base) & set(DRAWN_KEYS))
        if fixed:
            raise ValueError(f"{fixed[0]} is drawn by the domain randomization; it cannot "
                             "also be given as a fixed keyword")
        self.ranges = Ranges() if ranges is None else ranges
        if not isinstance(self.ranges, Ranges):
            raise ValueError(f"ranges must be an auv_gym.envs.randomize.Ranges, "
                             f"got {type(ranges).__name__}")
        self.env_id, self.base = env_id, dict(base)
        self._cls = _load(TASKS[env_id][1])
        self.max_episode_steps = TASKS[env_id][3]
        nominal = self._cls(**self.base, vehicle=self.ranges.vehicle)
        self._init_high = tuple(float(v) for v in nominal.config.task.init_high)
        self._tau_max = nominal.config.tau_max
        self.observation_space = nominal.observation_space
        self.action_space = nominal.action_space
        self.env: Any = nominal
        self.draw: dict[str, Any] | None = None
        self._t = 0

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        draw = self.ranges.sample(rng, self._init_high, self._tau_max)
        kwargs = {k: v for k, v in draw.items() if not k.startswith("_")}
        self.env.close()
        self.env = self._cls(**self.base, **kwargs)
        self.draw = draw
        self._t = 0
        obs, info = self.env.reset(seed=int(rng.integers(2**63 - 1)), options=options)
        info["randomization"] = describe(draw)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1
        if self.max_episode_steps is not None and self._t >= self.max_episode_steps:
            truncated = True
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        self.env.close()
