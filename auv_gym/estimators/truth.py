"""Scenarios and truth data of the estimation benchmark (SPEC §6).

A :class:`Scenario` fixes the vehicle, the noise, a constant tau, the prior N(m0, P0), the
horizon and the sensors. :func:`simulate_truth` draws N runs: per run an initial state
x0 ~ N(m0, P0) (the filters start from N(m0, P0), so NEES is meaningful from t = 0 on), a
fine-step sample path of the SDE eq. 3 (Rößler SRA1, strong order 1.5, dt ≤ 0.01 s, via
:func:`auv_gym.integrators.sample_paths`) and each sensor's readings at its own instants,
sampled from the path. Independent random streams for the initial states, the paths and
each sensor: switching a sensor off leaves the paths and the other sensor's readings
unchanged, so every estimator and sensor configuration runs on the same truth.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, STATE_DIM, Array, VehicleParams
from auv_gym.integrators import sample_paths
from auv_gym.noise import (
    PAPER_HIGH,
    PAPER_LOW,
    ROUGH_SEA,
    ForceProportionalNoise,
    NoiseModel,
)
from auv_gym.sensors import SensorSuite

#: Prior standard deviations of the benchmark scenarios: 0.05 m/s, 0.02 rad/s.
DEFAULT_P0_STD = (0.05, 0.05, 0.05, 0.02, 0.02, 0.02)
#: Tolerance (s) for matching a sensor instant to an evaluation time.
_TIME_TOL = 1e-9


def _vec6(name: str, v: npt.ArrayLike) -> tuple[float, ...]:
    arr = np.asarray(v, dtype=np.float64).reshape(-1)
    if arr.shape != (STATE_DIM,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 6 finite numbers, got {v!r}")
    return tuple(float(a) for a in arr)


@dataclass(frozen=True)
class Scenario:
    """One benchmark setting.

    Attributes:
        name: label.
        params: the vehicle.
        noise: the diffusion model of the truth (the estimators are told the same).
        tau: constant forces and moments (N, N·m).
        x0_mean: prior mean m0 of the initial state.
        P0_std: prior standard deviations (P0 = diag(P0_std²)), all > 0.
        t_end: horizon, s, > 0.
        sensors: the sensor suite (either sensor may be None: switched off).
        eval_dt: if set, the beliefs are also scored on a grid of this step, s (so gaps
            between readings are scored too); default: at the sensor instants only.
    """

    name: str
    params: VehicleParams = PAPER_VEHICLE
    noise: NoiseModel = PAPER_LOW
    tau: tuple[float, ...] = (0.0,) * STATE_DIM
    x0_mean: tuple[float, ...] = tuple(float(v) for v in PAPER_X0)
    P0_std: tuple[float, ...] = DEFAULT_P0_STD
    t_end: float = 10.0
    sensors: SensorSuite = field(default_factory=SensorSuite)
    eval_dt: float | None = None

    def __post_init__(self) -> None:
        if self.eval_dt is not None:
            e = float(self.eval_dt)
            if not (math.isfinite(e) and e > 0):
                raise ValueError(f"eval_dt must be finite and > 0, got {self.eval_dt}")
            object.__setattr__(self, "eval_dt", e)
        object.__setattr__(self, "tau", _vec6("tau", self.tau))
        object.__setattr__(self, "x0_mean", _vec6("x0_mean", self.x0_mean))
        std = _vec6("P0_std", self.P0_std)
        if any(s <= 0 for s in std):
            raise ValueError(f"P0_std must be > 0, got {std}")
        object.__setattr__(self, "P0_std", std)
        t_end = float(self.t_end)
        if not (math.isfinite(t_end) and t_end > 0):
            raise ValueError(f"t_end must be finite and > 0, got {self.t_end}")
        object.__setattr__(self, "t_end", t_end)

    @property
    def P0(self) -> Array:
        return np.diag(np.square(self.P0_std))

    @property
    def tau_array(self) -> Array:
        return np.asarray(self.tau)

    @property
    def m0(self) -> Array:
        return np.asarray(self.x0_mean)

    def replace(self, **changes: object) -> Scenario:
        """A copy with some fields changed (e.g. ``t_end``, ``sensors``)."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def _thrust_tau() -> tuple[float, ...]:
    # Accelerations (0.1, 0.05, 0.05) m/s² and 0.01 rad/s² about each axis.
    m, ix, iy, iz = PAPER_VEHICLE.mass, PAPER_VEHICLE.Ix, PAPER_VEHICLE.Iy, PAPER_VEHICLE.Iz
    return (0.1 * m, 0.05 * m, 0.05 * m, 0.01 * ix, -0.01 * iy, 0.01 * iz)


#: The benchmark scenarios; ``force-proportional`` has force-proportional noise under a
#: constant force (the project's one spelling, as ``--noise force-proportional`` elsewhere).
SCENARIOS: dict[str, Scenario] = {
    "paper-low": Scenario("paper-low", noise=PAPER_LOW),
    "paper-high": Scenario("paper-high", noise=PAPER_HIGH),
    "rough-sea": Scenario("rough-sea", noise=ROUGH_SEA),
    "force-proportional": Scenario("force-proportional",
                                   noise=ForceProportionalNoise((0.2,) * STATE_DIM),
                                   tau=_thrust_tau()),
}


def scenario(name: str) -> Scenario:
    """Look up a benchmark scenario by name."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None


@dataclass(frozen=True)
class TruthSet:
    """N truth runs of a scenario with their sensor readings.

    Attributes:
        scenario: the scenario.
        times: evaluation times (T,), s: 0, every sensor instant and any extra times.
        states: true states (N, T, 6).
        x0_mean, P0: the prior the estimators start from.
        sensor_times: per enabled sensor, its instants (K,) (each is one of ``times``).
        measurements: per enabled sensor, the readings (N, K, dim).
        seed: the seed the runs were drawn with.
        biases: per biased sensor, its bias at its instants (N, K, dim) (the readings
            include it); empty when no sensor is biased.
    """

    scenario: Scenario
    times: Array
    states: Array
    x0_mean: Array
    P0: Array
    sensor_times: dict[str, Array]
    measurements: dict[str, Array]
    seed: int | None
    biases: dict[str, Array] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        return int(self.states.shape[0])

    @property
    def sensors(self) -> SensorSuite:
        return self.scenario.sensors

    def subset(self, runs: int | slice | npt.ArrayLike) -> TruthSet:
        """The truth set restricted to some runs (an int n means the first n)."""
        sel = slice(0, runs) if isinstance(runs, int | np.integer) else runs
        states = self.states[sel]
        if states.ndim != 3 or states.shape[0] == 0:
            raise ValueError(f"runs must select at least one run, got {runs!r}")
        return dataclasses.replace(
            self, states=states,
            measurements={k: v[sel] for k, v in self.measurements.items()},
            biases={k: v[sel] for k, v in self.biases.items()})

    def run_measurements(self, run: int) -> dict[str, Array]:
        """Readings of one run: per sensor, shape (K, dim)."""
        return {name: z[run] for name, z in self.measurements.items()}


def evaluation_times(sensors: SensorSuite, t_end: float,
                     extra: npt.ArrayLike | None = None) -> Array:
    """Sorted times {0} ∪ sensor instants in (0, t_end] ∪ extra, merged within 1e-9 s.

    With no sensor and no extra times, a 0.1 s grid.
    """
    parts = [np.zeros(1)] + [s.sample_times(t_end) for s in sensors.sensors]
    if extra is not None:
        e = np.asarray(extra, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(e)) or np.any(e < 0) or np.any(e > t_end + _TIME_TOL):
            raise ValueError(f"extra times must be finite and in [0, t_end = {t_end}]")
        parts.append(e)
    if not sensors.sensors and extra is None:
        parts.append(np.arange(1, math.floor(t_end / 0.1 + 1e-9) + 1) * 0.1)
    t = np.sort(np.concatenate(parts))
    keep = np.concatenate([[True], np.diff(t) > _TIME_TOL])
    return t[keep]


def index_of(times: Array, t: Array) -> npt.NDArray[np.int64]:
    """Indices of the instants ``t`` in the sorted ``times`` (each must be present)."""
    i = np.clip(np.searchsorted(times, t - _TIME_TOL), 0, times.size - 1)
    if not np.all(np.abs(times[i] - t) <= _TIME_TOL):
        raise ValueError("some instants are not evaluation times")
    return i


def default_t_min(sensors: SensorSuite) -> float:
    """Start of the default scoring window: the instant by which every enabled sensor has
    delivered its first reading (the first full set of readings); 0 without sensors.

    Before it the error is mostly the prior draw at t = 0 (the filters start from the
    prior and nothing has been measured yet), which would dominate the RMSE and NEES.
    """
    return max((s.first_time() for s in sensors.sensors), default=0.0)


def seed_stream(seed: int | None, purpose: str) -> np.random.SeedSequence:
    """An independent seed stream of the benchmark for one ``purpose``.

    :func:`simulate_truth` spawns children 0–3 of ``SeedSequence(seed)`` (x0, paths, DVL,
    gyro) and, for biased sensors, children 4–5 (the DVL's and the gyro's bias). Every
    other random consumer (a Monte Carlo check, the closure check, a stochastic estimator)
    gets ``SeedSequence(seed, spawn_key=(2**31 + crc32(purpose),))``:
    a child key no truth stream uses, different for every purpose, so no check reuses the
    truth runs' draws and no two checks share theirs.
    """
    import zlib

    key = (2**31 + zlib.crc32(purpose.encode()),)
    return np.random.SeedSequence(seed, spawn_key=key)


def int_seed(seq: np.random.SeedSequence) -> int:
    """A non-negative 63-bit integer seed drawn from a seed stream (for APIs taking ints)."""
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


def simulate_truth(sc: Scenario, n_runs: int, seed: int | None = 0, dt: float = 0.01,
                   scheme: str = "sra", backend: str = "numpy",
                   extra_times: npt.ArrayLike | None = None) -> TruthSet:
    """Draw ``n_runs`` truth runs of a scenario (see the module docstring).

    Args:
        sc: the scenario.
        n_runs: number of runs N, >= 1.
        seed: integer seed (or None for fresh entropy).
        dt: largest SDE step, s, in (0, 0.01].
        scheme: SDE scheme of :func:`auv_gym.integrators.sample_paths` ("sra" default).
        backend: "numpy" or "numba".
        extra_times: further evaluation times in [0, t_end].

    Returns:
        The :class:`TruthSet`.
    """
    if isinstance(n_runs, bool) or not isinstance(n_runs, int | np.integer) or n_runs < 1:
        raise ValueError(f"n_runs must be an integer >= 1, got {n_runs!r}")
    if not (math.isfinite(dt) and 0 < dt <= 0.01):
        raise ValueError(f"dt must be in (0, 0.01] s, got {dt}")
    if sc.eval_dt is not None:
        grid = np.arange(1, math.floor(sc.t_end / sc.eval_dt + 1e-9) + 1) * sc.eval_dt
        extra_times = grid if extra_times is None else np.concatenate(
            [grid, np.asarray(extra_times, dtype=np.float64).reshape(-1)])
    times = evaluation_times(sc.sensors, sc.t_end, extra_times)
    ss = np.random.SeedSequence(seed)
    s_x0, s_path, s_dvl, s_gyro = ss.spawn(4)
    rng_x0 = np.random.default_rng(s_x0)
    L = np.linalg.cholesky(sc.P0)
    x0 = sc.m0 + rng_x0.standard_normal((n_runs, STATE_DIM)) @ L.T
    path_seed = int(s_path.generate_state(1, np.uint64)[0] >> np.uint64(1))
    paths = sample_paths(sc.params, sc.noise, x0, sc.tau_array, times, n_paths=n_runs,
                         dt=dt, scheme=scheme, seed=path_seed, backend=backend)
    states = np.ascontiguousarray(np.swapaxes(paths, 0, 1))  # (N, T, 6)
    sensor_times: dict[str, Array] = {}
    meas: dict[str, Array] = {}
    biases: dict[str, Array] = {}
    # Spawned after children 0-3 (and only if needed): the unbiased streams are unchanged.
    s_bias = ss.spawn(2) if any(s.biased for s in sc.sensors.sensors) else (None, None)
    for s, seq, bseq in ((sc.sensors.dvl, s_dvl, s_bias[0]),
                         (sc.sensors.gyro, s_gyro, s_bias[1])):
        if s is None:
            continue
        ts = s.sample_times(sc.t_end)
        idx = index_of(times, ts)
        sensor_times[s.name] = ts
        bias = None
        if s.biased:
            bias = biases[s.name] = s.draw_bias(ts, n_runs, np.random.default_rng(bseq))
        meas[s.name] = s.measure(states[:, idx, :], np.random.default_rng(seq), bias=bias)
    return TruthSet(scenario=sc, times=times, states=states, x0_mean=sc.m0, P0=sc.P0,
                    sensor_times=sensor_times, measurements=meas, seed=seed, biases=biases)
