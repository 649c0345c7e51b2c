"""Configuration of the ``AUVStabilize`` task, shared by the single and the vector env.

Every ``gymnasium.make`` / ``gymnasium.make_vec`` keyword argument of the env is validated
here, once, into a frozen :class:`StabilizeConfig`; a bad value raises ``ValueError`` naming
the argument, at ``make`` time.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, vehicle_preset
from auv_gym.envs.disturbances import OUDisturbance, as_disturbance
from auv_gym.envs.kernel import SCHEME_EM, SCHEME_SRA, normals_per_substep, vehicle_arrays
from auv_gym.noise import (
    NOISE_PRESETS,
    AdditiveNoise,
    ForceProportionalNoise,
    NoiseModel,
    noise_preset,
)
from auv_gym.sensors import SensorSuite

#: SPEC §7 actuator limits (N for X, Y, Z; N·m for K, M, N).
DEFAULT_TAU_MAX = (20.0, 20.0, 20.0, 1.0, 1.0, 1.0)
#: SPEC §7 half-widths of the uniform initial state (m/s, rad/s).
DEFAULT_INIT_HIGH = (0.5,) * STATE_DIM
#: Reward weights w_i = 1/s_i² with s_i the initial half-width: a component at the edge of
#: the start box costs 1, so linear (m/s) and angular (rad/s) errors weigh the same.
DEFAULT_STATE_WEIGHTS = tuple(1.0 / s**2 for s in DEFAULT_INIT_HIGH)
#: λ of the action penalty λ|a|² (a the normalized action); |a|² ≤ 6 so it is at most 0.06.
DEFAULT_ACTION_WEIGHT = 0.01
#: Relative coefficients (1/√Hz) of the force-proportional noise when none are given.
DEFAULT_NOISE_REL = (0.05,) * STATE_DIM
#: Default noise: the paper's second set, eq. (10).
DEFAULT_NOISE = "paper-high"

OBS_MODES = ("state", "sensors")
SCHEMES = {"em": SCHEME_EM, "sra": SCHEME_SRA}


def _vector(name: str, value: npt.ArrayLike, *, lower: float | None, strict: bool,
            allow_scalar: bool = True) -> tuple[float, ...]:
    """6 finite numbers (a scalar broadcast if allowed), bounded below; ValueError names it."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 6 numbers, got {value!r}") from None
    if arr.ndim == 0 and allow_scalar:
        arr = np.full(STATE_DIM, float(arr))
    if arr.shape != (STATE_DIM,):
        raise ValueError(f"{name} must be 6 numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if lower is not None:
        bad = arr <= lower if strict else arr < lower
        if np.any(bad):
            rel = ">" if strict else ">="
            raise ValueError(f"{name} must be {rel} {lower}, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _positive(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _vehicle(value: Any) -> VehicleParams:
    if isinstance(value, VehicleParams):
        return value
    if isinstance(value, str):
        return vehicle_preset(value)
    if isinstance(value, Mapping):
        try:
            return VehicleParams(**value)
        except TypeError as e:
            raise ValueError(f"vehicle: {e}") from None
    raise ValueError(
        f"vehicle must be a VehicleParams, a preset name or a dict, got {type(value).__name__}"
    )


def _noise(noise: Any, gamma: Any, noise_rel: Any) -> tuple[NoiseModel, str]:
    """Resolve (noise, gamma, noise_rel) into a noise model and a short description."""
    if isinstance(noise, AdditiveNoise | ForceProportionalNoise):
        if gamma is not None or noise_rel is not None:
            raise ValueError("gamma / noise_rel cannot be combined with a NoiseModel instance")
        return noise, noise.kind
    if noise is None:
        noise = "additive" if gamma is not None else DEFAULT_NOISE
    if not isinstance(noise, str):
        raise ValueError(f"noise must be a preset name, 'additive', 'force-proportional' or a "
                         f"NoiseModel, got {type(noise).__name__}")
    if noise != "force-proportional" and noise_rel is not None:
        raise ValueError("noise_rel applies only to noise='force-proportional'")
    if noise == "additive":
        if gamma is None:
            raise ValueError("noise='additive' needs gamma (6 intensities g1..g6)")
        return AdditiveNoise(_vector("gamma", gamma, lower=0.0, strict=False,
                                     allow_scalar=False)), "additive"
    if gamma is not None:
        raise ValueError(f"gamma applies only to additive noise (noise='additive'), "
                         f"not noise={noise!r}")
    if noise == "force-proportional":
        rel = DEFAULT_NOISE_REL if noise_rel is None else noise_rel
        return ForceProportionalNoise(_vector("noise_rel", rel, lower=0.0, strict=False)), noise
    if noise not in NOISE_PRESETS:
        raise ValueError(f"unknown noise {noise!r}; known: {', '.join(NOISE_PRESETS)}, "
                         "'additive' (with gamma), 'force-proportional'")
    return noise_preset(noise), noise


@dataclass(frozen=True)
class StabilizeConfig:
    """Validated configuration of AUVStabilize (see the env's docstring for the meaning).

    Build it with :meth:`from_kwargs` from the make keyword arguments.
    """

    vehicle: VehicleParams
    noise: NoiseModel
    noise_name: str
    scheme: str
    control_dt: float
    substeps: int
    tau_max: tuple[float, ...]
    state_weights: tuple[float, ...]
    action_weight: float
    init_state_high: tuple[float, ...]
    x0: tuple[float, ...] | None
    max_speed: float
    max_angular_rate: float
    obs_mode: str
    sensors: SensorSuite
    disturbance: OUDisturbance | None
    # derived arrays (not arguments)
    _arrays: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> StabilizeConfig:
        """Validate the env's keyword arguments; ValueError names the bad (or unknown) one."""
        known = [p for p in inspect.signature(cls._build).parameters if p != "cls"]
        unknown = sorted(set(kwargs) - set(known))
        if unknown:
            raise ValueError(f"unknown AUVStabilize argument(s) {unknown}; known: "
                             f"{', '.join(known)} (the horizon is make's / make_vec's "
                             "max_episode_steps)")
        return cls._build(**kwargs)

    @classmethod
    def _build(
        cls,
        *,
        vehicle: Any = "paper",
        noise: Any = None,
        gamma: Any = None,
        noise_rel: Any = None,
        scheme: str = "sra",
        control_dt: float = 0.1,
        substeps: int = 10,
        tau_max: Any = DEFAULT_TAU_MAX,
        state_weights: Any = DEFAULT_STATE_WEIGHTS,
        action_weight: float = DEFAULT_ACTION_WEIGHT,
        init_state_high: Any = DEFAULT_INIT_HIGH,
        x0: Any = None,
        max_speed: float = 5.0,
        max_angular_rate: float = 5.0,
        obs_mode: str = "state",
        sensors: SensorSuite | None = None,
        disturbance: Any = None,
    ) -> StabilizeConfig:
        veh = _vehicle(vehicle)
        model, noise_name = _noise(noise, gamma, noise_rel)
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {sorted(SCHEMES)}, got {scheme!r}")
        dt = _positive("control_dt", control_dt)
        if isinstance(substeps, bool) or not isinstance(substeps, int | np.integer):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        tmax = _vector("tau_max", tau_max, lower=0.0, strict=True)
        weights = _vector("state_weights", state_weights, lower=0.0, strict=False)
        try:
            lam = float(action_weight)
        except (TypeError, ValueError):
            lam = math.nan
        if not (math.isfinite(lam) and lam >= 0):
            raise ValueError(f"action_weight must be finite and >= 0, got {action_weight!r}")
        high = _vector("init_state_high", init_state_high, lower=0.0, strict=False)
        x0_t = None if x0 is None else _vector("x0", x0, lower=None, strict=False,
                                               allow_scalar=False)
        vmax = _positive("max_speed", max_speed)
        wmax = _positive("max_angular_rate", max_angular_rate)
        if x0_t is not None:
            check_inside("x0", np.asarray(x0_t), vmax, wmax)
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
        suite = SensorSuite() if sensors is None else sensors
        if not isinstance(suite, SensorSuite):
            raise ValueError(f"sensors must be an auv_gym.sensors.SensorSuite, "
                             f"got {type(sensors).__name__}")
        return cls(
            vehicle=veh, noise=model, noise_name=noise_name, scheme=scheme, control_dt=dt,
            substeps=int(substeps), tau_max=tmax, state_weights=weights, action_weight=lam,
            init_state_high=high, x0=x0_t, max_speed=vmax, max_angular_rate=wmax,
            obs_mode=obs_mode, sensors=suite, disturbance=as_disturbance(disturbance),
        )

    # ----- derived quantities -------------------------------------------------------------
    @property
    def h(self) -> float:
        """SDE substep length (s)."""
        return self.control_dt / self.substeps

    def array(self, name: str) -> Array:
        """Cached float64 arrays the kernel and the envs use (do not modify them)."""
        arrs = self._arrays
        if not arrs:
            inv_scale, c = vehicle_arrays(self.vehicle)
            zeros = np.zeros(STATE_DIM)
            if isinstance(self.noise, AdditiveNoise):
                g_add, g_rel = np.asarray(self.noise.gamma, dtype=np.float64), zeros.copy()
            else:
                g_add, g_rel = zeros.copy(), np.asarray(self.noise.rel, dtype=np.float64)
            if self.disturbance is not None:
                ou_a, ou_b = self.disturbance.coefficients(self.h)
            else:
                ou_a, ou_b = np.ones(STATE_DIM), zeros.copy()
            arrs.update(
                inv_scale=inv_scale, c=c, g_add=g_add, g_rel=g_rel,
                ou_a=np.ascontiguousarray(ou_a), ou_b=np.ascontiguousarray(ou_b),
                tau_max=np.asarray(self.tau_max), weights=np.asarray(self.state_weights),
                init_high=np.asarray(self.init_state_high),
            )
        return arrs[name]

    @property
    def scheme_id(self) -> int:
        return SCHEMES[self.scheme]

    @property
    def has_noise(self) -> bool:
        return bool(np.any(self.array("g_add") > 0) or np.any(self.array("g_rel") > 0))

    @property
    def has_disturbance(self) -> bool:
        return self.disturbance is not None

    @property
    def normals_per_substep(self) -> int:
        return normals_per_substep(self.has_noise, self.scheme_id, self.has_disturbance)

    @property
    def obs_dim(self) -> int:
        return 2 * STATE_DIM if self.obs_mode == "sensors" else STATE_DIM


def check_inside(name: str, x0: Array, max_speed: float, max_rate: float) -> None:
    """Raise if an initial state would already count as lost control."""
    x0 = np.asarray(x0)
    if np.any(np.linalg.norm(x0[..., :3], axis=-1) > max_speed) or np.any(
        np.linalg.norm(x0[..., 3:], axis=-1) > max_rate
    ):
        raise ValueError(f"{name} is already beyond the lost-control limits "
                         f"(|v| <= {max_speed} m/s, |ω| <= {max_rate} rad/s): {x0.tolist()}")


def parse_x0(value: Any, max_speed: float, max_rate: float, rows: int | None = None) -> Array:
    """Validate an ``options["x0"]``: 6 finite numbers, or (rows, 6) for a vector env."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"options['x0'] must be 6 numbers, got {value!r}") from None
    ok = arr.shape == (STATE_DIM,) or (rows is not None and arr.shape == (rows, STATE_DIM))
    if not ok:
        want = "(6,)" if rows is None else f"(6,) or ({rows}, 6)"
        raise ValueError(f"options['x0'] must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"options['x0'] must be finite, got {arr.tolist()}")
    check_inside("options['x0']", arr, max_speed, max_rate)
    return arr
