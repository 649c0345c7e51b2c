"""A time-correlated force and moment disturbance: a Gauss–Markov (Ornstein–Uhlenbeck) process.

Beyond the paper's white noise (eq. 2), the environment can add to the actuator forces a
disturbance ``d(t) ∈ R⁶`` (N, N·m) whose components are independent stationary OU processes

    dd = -d / T dt + σ √(2/T) dW,

with stationary standard deviation ``σ`` and correlation time ``T``:
``E d = 0``, ``Var d = σ²``, ``Corr(d(t), d(t+s)) = exp(-|s|/T)``.

It is discretized *exactly* on a grid of step ``h``:

    d_{k+1} = e^{-h/T} d_k + σ √(1 - e^{-2h/T}) ξ_k,   ξ_k ~ N(0, 1) i.i.d.,

so the law of the sampled sequence is the continuous process's law at those instants for any
``h`` (√dt-consistency: refining the substep does not change its statistics). The
environment starts it from its stationary law, ``d_0 ~ N(0, σ²)``, and holds ``d_k`` over
the substep ``[t_k, t_k + h)``, added to the commanded forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array


def _six(name: str, value: npt.ArrayLike, *, positive: bool) -> tuple[float, ...]:
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (STATE_DIM,))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or 6 numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {arr.tolist()}")
    if not positive and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class OUDisturbance:
    """Stationary Ornstein–Uhlenbeck force/moment disturbance, one process per axis.

    Attributes:
        std: stationary standard deviation σ per component (X, Y, Z in N; K, M, N in N·m),
            >= 0; a scalar applies to all six.
        correlation_time: T in s, > 0; a scalar applies to all six.
    """

    std: tuple[float, ...] | float
    correlation_time: tuple[float, ...] | float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _six("disturbance std", self.std, positive=False))
        object.__setattr__(
            self, "correlation_time",
            _six("disturbance correlation_time", self.correlation_time, positive=True),
        )

    @property
    def sigma(self) -> Array:
        """σ as an array (6,)."""
        return np.asarray(self.std)

    @property
    def time(self) -> Array:
        """T as an array (6,)."""
        return np.asarray(self.correlation_time)

    def coefficients(self, h: float) -> tuple[Array, Array]:
        """(a, b) of the exact step d_{k+1} = a d_k + b ξ for a step h > 0.

        ``a = e^{-h/T}``, ``b = σ √(1 - e^{-2h/T})`` (computed with expm1, accurate for h ≪ T).
        """
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"disturbance step h must be finite and > 0, got {h}")
        a = np.exp(-h / self.time)
        b = self.sigma * np.sqrt(-np.expm1(-2.0 * h / self.time))
        return a, b

    def step(self, d: npt.ArrayLike, h: float, xi: npt.ArrayLike) -> Array:
        """One exact step from d with standard normals xi (shape like d, (..., 6))."""
        a, b = self.coefficients(h)
        return a * np.asarray(d, dtype=np.float64) + b * np.asarray(xi, dtype=np.float64)

    def stationary(self, xi: npt.ArrayLike) -> Array:
        """A draw from the stationary law N(0, σ²) from standard normals xi (..., 6)."""
        return self.sigma * np.asarray(xi, dtype=np.float64)

    def autocorrelation(self, lag: npt.ArrayLike) -> Array:
        """Corr(d_i(t), d_i(t + lag)) = exp(-|lag|/T_i), shape (..., 6) for lag (...,)."""
        lag = np.abs(np.asarray(lag, dtype=np.float64))[..., None]
        return np.exp(-lag / self.time)


def as_disturbance(value: object) -> OUDisturbance | None:
    """Normalize the env's ``disturbance`` argument.

    Accepts None (no disturbance), an :class:`OUDisturbance`, or a mapping with keys
    ``std`` and optionally ``correlation_time``. A disturbance whose σ is all zero is
    returned as None (it would add nothing).
    """
    if value is None:
        return None
    if isinstance(value, OUDisturbance):
        dist = value
    elif isinstance(value, dict):
        unknown = set(value) - {"std", "correlation_time"}
        if unknown or "std" not in value:
            raise ValueError(
                "disturbance must be None, an OUDisturbance or a dict with keys 'std' and "
                f"optionally 'correlation_time', got keys {sorted(value)}"
            )
        dist = OUDisturbance(**value)
    else:
        raise ValueError(
            f"disturbance must be None, an OUDisturbance or a dict, got {type(value).__name__}"
        )
    return dist if any(s > 0 for s in dist.std) else None
