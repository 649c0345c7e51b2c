"""Sensors of SPEC §6: a Doppler velocity log (DVL) and a rate gyro.

Each sensor measures a subset of the state with additive white noise, ``z = H x + v``, at
its own rate. Sample ``k`` of a sensor of rate ``f`` is taken at ``t_k = k / f``
(k = 1, 2, …); integer arithmetic on those indices keeps asynchronous schedules exact (no
drift from summing 0.1 + 0.1 + …).

Two departures from the ideal sensor that real AUV operations produce:

* **gaps**: intervals ``(a, b]`` without readings (a DVL loses bottom lock over a trench,
  in mid-water, when the vehicle pitches); the instants inside are skipped.
* **outliers**: with probability ``outlier_prob`` a reading's noise is drawn with standard
  deviation ``outlier_scale · sigma`` instead of ``sigma`` (returns from fish, bubbles or
  the surface). The noise is then a two-component Gaussian mixture (heavy tails); ``R``
  is its covariance (the best a linear-Gaussian filter can be told) and
  :meth:`Sensor.log_likelihood` its exact density.
* **bias**: an additive bias ``b(t)`` on every component, ``z = H x + b + v``, drawn per
  run as ``b(0) ~ N(0, bias_std²)`` and a random walk ``db = bias_walk dW`` (a MEMS gyro's
  turn-on bias and its drift: bias instability, temperature). The truth draws it
  (:meth:`Sensor.draw_bias`) on its own seed stream; the Gaussian filters estimate it in an
  augmented state (:mod:`auv_gym.estimators.augmented`).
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
        gaps: intervals (a, b] without readings, s (0 <= a < b), sorted, not overlapping.
        outlier_prob: probability in [0, 1) that a reading is an outlier.
        outlier_scale: an outlier's noise standard deviation over ``sigma``, >= 1.
        bias_std: standard deviation of the initial bias b(0) per component, >= 0.
        bias_walk: intensity of the bias random walk, units/√s, >= 0 (the bias moves by
            N(0, bias_walk² Δt) per component over Δt).
    """

    name: str
    indices: tuple[int, ...]
    rate_hz: float
    sigma: tuple[float, ...] | float
    gaps: tuple[tuple[float, float], ...] = ()
    outlier_prob: float = 0.0
    outlier_scale: float = 10.0
    bias_std: float = 0.0
    bias_walk: float = 0.0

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
        gaps = []
        for g in self.gaps:
            try:
                a, b = (float(v) for v in g)
            except (TypeError, ValueError):
                raise ValueError(f"{self.name}.gaps must be pairs (start, end), got {g!r}") \
                    from None
            if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
                raise ValueError(f"{self.name}.gaps: need 0 <= start < end, got {g!r}")
            if gaps and a < gaps[-1][1]:
                raise ValueError(f"{self.name}.gaps must be sorted and not overlap, got "
                                 f"{self.gaps!r}")
            gaps.append((a, b))
        object.__setattr__(self, "gaps", tuple(gaps))
        p, k = float(self.outlier_prob), float(self.outlier_scale)
        if not (math.isfinite(p) and 0 <= p < 1):
            raise ValueError(f"{self.name}.outlier_prob must be in [0, 1), got "
                             f"{self.outlier_prob}")
        if not (math.isfinite(k) and k >= 1):
            raise ValueError(f"{self.name}.outlier_scale must be >= 1, got {self.outlier_scale}")
        object.__setattr__(self, "outlier_prob", p)
        object.__setattr__(self, "outlier_scale", k)
        for fld in ("bias_std", "bias_walk"):
            v = float(getattr(self, fld))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{self.name}.{fld} must be finite and >= 0, got "
                                 f"{getattr(self, fld)}")
            object.__setattr__(self, fld, v)

    @property
    def biased(self) -> bool:
        """True if the readings carry a bias (``bias_std`` or ``bias_walk`` > 0)."""
        return self.bias_std > 0 or self.bias_walk > 0

    def bias_var(self, t: npt.ArrayLike) -> Array:
        """Prior variance of each bias component at times ``t``: bias_std² + bias_walk² t."""
        return self.bias_std**2 + self.bias_walk**2 * np.asarray(t, dtype=np.float64)

    def draw_bias(self, times: npt.ArrayLike, n_runs: int, rng: np.random.Generator
                  ) -> Array:
        """Bias paths at the reading instants ``times`` (K,), shape (n_runs, K, dim):
        b(0) ~ N(0, bias_std²), increments N(0, bias_walk² Δt), independent components."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        dt = np.diff(np.concatenate([[0.0], t]))
        if np.any(dt < 0):
            raise ValueError("times must be sorted and >= 0")
        b0 = rng.standard_normal((n_runs, 1, self.dim)) * self.bias_std
        steps = rng.standard_normal((n_runs, t.size, self.dim)) * (
            self.bias_walk * np.sqrt(dt)[None, :, None])
        return b0 + np.cumsum(steps, axis=1)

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
        """Covariance of the measurement noise, shape (dim, dim): σ² for an ideal sensor,
        ((1 - p) + p k²) σ² with outliers (p = outlier_prob, k = outlier_scale)."""
        p, k = self.outlier_prob, self.outlier_scale
        return np.diag(np.square(self.sigma)) * ((1.0 - p) + p * k * k)

    @property
    def R_inlier(self) -> Array:
        """Covariance of an inlier reading's noise, diag(σ²)."""
        return np.diag(np.square(self.sigma))

    def log_likelihood(self, y: npt.ArrayLike, S_extra: npt.ArrayLike | float = 0.0) -> Array:
        """Exact log-density of the noise at innovations ``y`` (..., dim), optionally
        convolved with a Gaussian of covariance ``S_extra`` (..., dim, dim) (the predictive
        spread of H x): log Σ_c π_c N(y; 0, S_extra + R_c) over the inlier / outlier
        components."""
        y = np.asarray(y, dtype=np.float64)
        comps = [(1.0 - self.outlier_prob, self.R_inlier)]
        if self.outlier_prob > 0:
            comps.append((self.outlier_prob, self.R_inlier * self.outlier_scale**2))
        out = []
        for w, Rc in comps:
            S = np.asarray(S_extra, dtype=np.float64) + Rc
            if S.ndim == 2:  # one covariance for every innovation: factor it once
                L = np.linalg.cholesky(S)
                u = np.linalg.solve(L, y.reshape(-1, self.dim).T).T.reshape(y.shape)
                logdet = 2.0 * float(np.sum(np.log(np.diag(L))))
            else:
                L = np.linalg.cholesky(np.broadcast_to(S, (*y.shape, self.dim)))
                u = np.linalg.solve(L, y[..., None])[..., 0]
                logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
            out.append(math.log(w) - 0.5 * (np.sum(u * u, axis=-1) + logdet
                                            + self.dim * math.log(2.0 * math.pi)))
        return np.logaddexp.reduce(np.stack(out), axis=0) if len(out) > 1 else out[0]

    def _ticks(self, t: float) -> int:
        return math.floor(t * self.rate_hz + _TICK_TOL)

    def count(self, t: float) -> int:
        """Number of readings taken in (0, t]: floor(t·f) with a tolerance for round-off,
        less the instants inside gaps."""
        n = self._ticks(t)
        for a, b in self.gaps:
            if a >= t:
                break
            n -= max(0, self._ticks(min(b, t)) - self._ticks(a))
        return n

    def fires(self, t_prev: float, t: float) -> bool:
        """True if a reading is taken in (t_prev, t]."""
        return self.count(t) > self.count(t_prev)

    def sample_times(self, t_end: float) -> Array:
        """All reading instants in (0, t_end] (gaps left out)."""
        t = np.arange(1, self._ticks(t_end) + 1) / self.rate_hz
        if self.gaps:
            keep = np.ones(t.size, dtype=bool)
            k = np.arange(1, t.size + 1)
            for a, b in self.gaps:
                keep &= ~((k > self._ticks(a)) & (k <= self._ticks(b)))
            t = t[keep]
        return t

    def first_time(self) -> float:
        """The instant of the first reading (gaps skipped)."""
        t = 1.0 / self.rate_hz
        for a, b in self.gaps:
            if t <= a + 1e-12:
                break
            if t <= b + 1e-12:
                t = (self._ticks(b) + 1) / self.rate_hz
        return t

    def ideal(self, x: npt.ArrayLike) -> Array:
        """Noise-free reading H x, batch-first: (..., 6) -> (..., dim)."""
        return np.asarray(x, dtype=np.float64)[..., list(self.indices)]

    def measure(self, x: npt.ArrayLike, rng: np.random.Generator,
                bias: npt.ArrayLike | None = None) -> Array:
        """A noisy reading H x + b + v, batch-first: v ~ N(0, diag σ²), or with probability
        ``outlier_prob`` per reading (all components together) σ scaled by ``outlier_scale``;
        ``bias`` b (broadcast to the readings' shape, default 0) from :meth:`draw_bias`.
        """
        z = self.ideal(x)
        if bias is not None:
            z = z + np.asarray(bias, dtype=np.float64)
        v = rng.standard_normal(z.shape) * np.asarray(self.sigma)
        if self.outlier_prob > 0:
            out = rng.random(z.shape[:-1]) < self.outlier_prob
            v = np.where(out[..., None], v * self.outlier_scale, v)
        return z + v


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
