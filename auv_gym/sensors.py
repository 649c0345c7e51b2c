"""Sensors of SPEC §6: a Doppler velocity log (DVL) and a rate gyro.

Each sensor measures a subset of the state with additive white Gaussian noise,
``z = H x + v``, ``v ~ N(0, R)``, at its own rate. Sample ``k`` of a sensor of rate ``f``
is taken at ``t_k = k / f`` (k = 1, 2, …); integer arithmetic on those indices keeps
asynchronous schedules exact (no drift from summing 0.1 + 0.1 + …).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array

# Tolerance, in samples, for deciding that t lies on a sample instant (t·f integer).
_TICK_TOL = 1e-9


@dataclass(frozen=True)
class Sensor:
    """One sensor: which states it sees, how often, how noisy.

    Attributes:
        name: identifier ("dvl", "gyro").
        indices: state indices measured (0-based into x = (vx, vy, vz, p, q, r)).
        rate_hz: sampling rate in Hz, > 0.
        sigma: standard deviation of the measurement noise per measured component, > 0
            (a scalar applies to all components).
    """

    name: str
    indices: tuple[int, ...]
    rate_hz: float
    sigma: tuple[float, ...] | float

    def __post_init__(self) -> None:
        idx = tuple(int(i) for i in self.indices)
        if not idx or len(set(idx)) != len(idx) or not all(0 <= i < STATE_DIM for i in idx):
            raise ValueError(f"{self.name}.indices must be distinct state indices in 0..5, "
                             f"got {self.indices}")
        object.__setattr__(self, "indices", idx)
        rate = float(self.rate_hz)
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"{self.name}.rate_hz must be finite and > 0, got {self.rate_hz}")
        object.__setattr__(self, "rate_hz", rate)
        sig = np.broadcast_to(np.asarray(self.sigma, dtype=np.float64), (len(idx),))
        if not (np.all(np.isfinite(sig)) and np.all(sig > 0)):
            raise ValueError(f"{self.name}.sigma must be finite and > 0, got {self.sigma}")
        object.__setattr__(self, "sigma", tuple(float(s) for s in sig))

    @property
    def dim(self) -> int:
        return len(self.indices)

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def H(self) -> Array:
        """Measurement matrix, shape (dim, 6)."""
        H = np.zeros((self.dim, STATE_DIM))
        H[np.arange(self.dim), self.indices] = 1.0
        return H

    @property
    def R(self) -> Array:
        """Measurement noise covariance, shape (dim, dim)."""
        return np.diag(np.square(self.sigma))

    def count(self, t: float) -> int:
        """Number of samples taken in (0, t]: floor(t·f) with a tolerance for round-off."""
        return math.floor(t * self.rate_hz + _TICK_TOL)

    def fires(self, t_prev: float, t: float) -> bool:
        """True if a sample instant lies in (t_prev, t]."""
        return self.count(t) > self.count(t_prev)

    def sample_times(self, t_end: float) -> Array:
        """All sample instants in (0, t_end]."""
        return np.arange(1, self.count(t_end) + 1) / self.rate_hz

    def ideal(self, x: npt.ArrayLike) -> Array:
        """Noise-free reading H x, batch-first: (..., 6) -> (..., dim)."""
        return np.asarray(x, dtype=np.float64)[..., list(self.indices)]

    def measure(self, x: npt.ArrayLike, rng: np.random.Generator) -> Array:
        """A noisy reading H x + v, v ~ N(0, R), batch-first."""
        z = self.ideal(x)
        return z + rng.standard_normal(z.shape) * np.asarray(self.sigma)


def dvl(rate_hz: float = 5.0, sigma: float = 0.01) -> Sensor:
    """Doppler velocity log: measures (vx, vy, vz) in m/s; SPEC §6 defaults 5 Hz, 0.01 m/s."""
    return Sensor("dvl", (0, 1, 2), rate_hz, sigma)


def gyro(rate_hz: float = 50.0, sigma: float = 1e-3) -> Sensor:
    """Rate gyro: measures (p, q, r) in rad/s; SPEC §6 defaults 50 Hz, 1e-3 rad/s."""
    return Sensor("gyro", (3, 4, 5), rate_hz, sigma)


@dataclass(frozen=True)
class SensorSuite:
    """The sensors in use; either may be switched off (``None``).

    Attributes:
        dvl: the DVL, or None.
        gyro: the gyro, or None.
    """

    dvl: Sensor | None = field(default_factory=dvl)
    gyro: Sensor | None = field(default_factory=gyro)

    @property
    def sensors(self) -> tuple[Sensor, ...]:
        """The enabled sensors, DVL first."""
        return tuple(s for s in (self.dvl, self.gyro) if s is not None)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.sensors)

    def events(self, t_end: float) -> list[tuple[float, tuple[Sensor, ...]]]:
        """Merged schedule in (0, t_end]: a sorted list of (t, sensors firing at t).

        Sensors whose instants coincide (e.g. 5 Hz and 50 Hz at t = 0.2) fire together.
        """
        stamped = sorted(
            ((t, order, s) for order, s in enumerate(self.sensors) for t in s.sample_times(t_end)),
            key=lambda e: (e[0], e[1]),
        )
        out: list[tuple[float, tuple[Sensor, ...]]] = []
        for t, _, s in stamped:
            if out and abs(t - out[-1][0]) <= _TICK_TOL * max(1.0, abs(t)):
                out[-1] = (out[-1][0], (*out[-1][1], s))
            else:
                out.append((float(t), (s,)))
        return out
