"""Configuration of the suite's envs (physics, actuation, task), shared by single and vector envs.

Every ``gymnasium.make`` / ``gymnasium.make_vec`` keyword argument of an env is validated
here, once, into a frozen :class:`EnvConfig` (the physics and actuation keywords common to
every task, and the task's own, :meth:`auv_gym.envs.tasks.base.Task.build`), at ``make``
time: a bad value raises ``ValueError`` naming the argument, an unknown keyword
``TypeError`` ("got an unexpected keyword argument", as Python does).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym import validation as V
from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, vehicle_preset
from auv_gym.envs.actuation import DEFAULT_THRUSTER_MAX, Actuation, make_actuation
from auv_gym.envs.disturbances import OUDisturbance, as_disturbance
from auv_gym.envs.kernel import SCHEME_EM, SCHEME_SRA, normals_per_substep, vehicle_arrays
from auv_gym.envs.sensing import POSE_FLAGS, POSE_SENSOR_NORMALS, PoseSensorSuite
from auv_gym.envs.tasks.base import Task
from auv_gym.envs.tasks.stabilize import DEFAULT_INIT_HIGH, DEFAULT_STATE_WEIGHTS  # noqa: F401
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
    """6 finite numbers (a scalar broadcast if allowed), bounded below; the shared checks of
    :mod:`auv_gym.validation` (non-real input is an ``InputTypeError``), naming ``name``."""
    if allow_scalar and np.ndim(value) == 0:
        value = np.full(STATE_DIM, V.real(name, value))
    arr = V.array(name, value, (STATE_DIM,))
    if lower is not None:
        bad = arr <= lower if strict else arr < lower
        if np.any(bad):
            rel = ">" if strict else ">="
            raise ValueError(f"{name} must be {rel} {lower}, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _positive(name: str, value: Any) -> float:
    return V.positive(name, value)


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


#: Make keywords every task takes (besides its own, :meth:`Task.build`, and the render ones).
COMMON_KWARGS = ("vehicle", "noise", "gamma", "noise_rel", "scheme", "control_dt", "substeps",
                 "tau_max", "actuation", "thruster_max", "action_weight", "max_speed",
                 "max_angular_rate", "obs_mode", "sensors", "pose_sensors", "disturbance")


@dataclass(frozen=True)
class EnvConfig:
    """Validated configuration of one env of the suite (physics, actuation, task).

    Build it with :meth:`from_kwargs` from the make keyword arguments. Attributes the task
    defines (e.g. ``state_weights``, ``init_state_high``, ``x0`` of AUVStabilize) are read
    through to :attr:`task`.
    """

    vehicle: VehicleParams
    noise: NoiseModel
    noise_name: str
    scheme: str
    control_dt: float
    substeps: int
    tau_max: tuple[float, ...]
    thruster_max: float
    actuation: Actuation
    action_weight: float
    max_speed: float
    max_angular_rate: float
    obs_mode: str
    sensors: SensorSuite
    pose_sensors: PoseSensorSuite
    disturbance: OUDisturbance | None
    task: Task
    env_id: str = "AUVStabilize-v0"
    # derived arrays (not arguments)
    _arrays: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        task = self.__dict__.get("task")
        if task is not None and hasattr(task, name):
            return getattr(task, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def from_kwargs(cls, env_id: str = "AUVStabilize-v0", **kwargs: Any) -> EnvConfig:
        """Validate the env's keyword arguments.

        Raises:
            TypeError: an unknown keyword ("got an unexpected keyword argument", as Python
                says it, so that clients that retry without a keyword, e.g. TorchRL, work).
            ValueError: a bad value, naming the argument.
        """
        from auv_gym.envs.tasks import task_class

        task_cls = task_class(env_id)
        task_keys = task_cls.parameters()
        unknown = sorted(set(kwargs) - set(COMMON_KWARGS) - set(task_keys))
        if unknown:
            raise TypeError(f"{env_id} got an unexpected keyword argument {unknown[0]!r} "
                            f"(known: {', '.join([*COMMON_KWARGS, *task_keys])}; the "
                            "horizon is make's / make_vec's max_episode_steps)")
        common = {k: v for k, v in kwargs.items() if k in COMMON_KWARGS}
        for key, value in getattr(task_cls, "config_defaults", {}).items():
            common.setdefault(key, value)
        task = task_cls.build(**{k: v for k, v in kwargs.items() if k in task_keys})
        return cls._build(env_id=env_id, task=task, **common)

    @classmethod
    def _build(
        cls,
        *,
        env_id: str,
        task: Task,
        vehicle: Any = "paper",
        noise: Any = None,
        gamma: Any = None,
        noise_rel: Any = None,
        scheme: str = "sra",
        control_dt: float = 0.1,
        substeps: int = 10,
        tau_max: Any = DEFAULT_TAU_MAX,
        actuation: Any = "wrench",
        thruster_max: Any = DEFAULT_THRUSTER_MAX,
        action_weight: float = DEFAULT_ACTION_WEIGHT,
        max_speed: float = 5.0,
        max_angular_rate: float = 5.0,
        obs_mode: str = "state",
        sensors: SensorSuite | None = None,
        pose_sensors: PoseSensorSuite | None = None,
        disturbance: Any = None,
    ) -> EnvConfig:
        veh = _vehicle(vehicle)
        model, noise_name = _noise(noise, gamma, noise_rel)
        V.choice("scheme", scheme, sorted(SCHEMES))
        dt = _positive("control_dt", control_dt)
        substeps = V.integer("substeps", substeps, minimum=1)
        tmax = _vector("tau_max", tau_max, lower=0.0, strict=True)
        fmax = _positive("thruster_max", thruster_max)
        act = make_actuation(actuation, tmax, fmax)
        lam = V.positive("action_weight", action_weight, strict=False)
        vmax = _positive("max_speed", max_speed)
        wmax = _positive("max_angular_rate", max_angular_rate)
        corner_v, corner_w = task.box_corners_speed()
        x0 = getattr(task, "x0", None)
        if x0 is None and (corner_v > vmax or corner_w > wmax):
            raise ValueError(
                f"init_state_high reaches |v| = {corner_v:.3g} m/s, |ω| = {corner_w:.3g} rad/s "
                f"at its corners, beyond the lost-control limits (max_speed = {vmax}, "
                f"max_angular_rate = {wmax}): episodes would start lost")
        if hasattr(task, "check_box"):
            task.check_box()
        if x0 is not None:
            check_inside("x0", np.asarray(x0), vmax, wmax)
        V.choice("obs_mode", obs_mode, OBS_MODES)
        suite = SensorSuite() if sensors is None else sensors
        if not isinstance(suite, SensorSuite):
            raise ValueError(f"sensors must be an auv_gym.sensors.SensorSuite, "
                             f"got {type(sensors).__name__}")
        psuite = PoseSensorSuite() if pose_sensors is None else pose_sensors
        if not isinstance(psuite, PoseSensorSuite):
            raise ValueError(f"pose_sensors must be an auv_gym.envs.sensing.PoseSensorSuite, "
                             f"got {type(pose_sensors).__name__}")
        return cls(
            vehicle=veh, noise=model, noise_name=noise_name, scheme=scheme, control_dt=dt,
            substeps=int(substeps), tau_max=tmax, thruster_max=fmax, actuation=act,
            action_weight=lam, max_speed=vmax, max_angular_rate=wmax, obs_mode=obs_mode,
            sensors=suite, pose_sensors=psuite, disturbance=as_disturbance(disturbance),
            task=task, env_id=env_id,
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
                tau_max=np.asarray(self.tau_max),
                act_matrix=np.ascontiguousarray(self.actuation.matrix),
            )
            if hasattr(self.task, "weights"):
                arrs["weights"] = np.asarray(self.task.weights)
            if hasattr(self.task, "init_high"):
                arrs["init_high"] = np.asarray(self.task.init_high)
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
    def sensor_mode(self) -> bool:
        return self.obs_mode == "sensors"

    @property
    def pose_sensor_mode(self) -> bool:
        return self.sensor_mode and self.task.uses_pose

    @property
    def sensor_normals(self) -> int:
        """Standard normals the sensors draw per control step (0 in state mode)."""
        if not self.sensor_mode:
            return 0
        return STATE_DIM + (POSE_SENSOR_NORMALS if self.task.uses_pose else 0)

    @property
    def task_obs_dim(self) -> int:
        return len(self.task.obs_names())

    @property
    def obs_dim(self) -> int:
        if not self.sensor_mode:
            return self.task_obs_dim
        return self.task_obs_dim + STATE_DIM + (len(POSE_FLAGS) if self.task.uses_pose else 0)


#: The historical name of :class:`EnvConfig` (AUVStabilize's configuration).
StabilizeConfig = EnvConfig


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
