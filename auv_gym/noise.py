"""Diffusion models of the SDE dx = a dt + b dB (eq. 2–3, SPEC §1).

Both models have a diagonal ``b``; :meth:`NoiseModel.diag` returns its diagonal
``(g1..g6)`` with shape broadcast from ``tau`` (``(6,)`` for a single input, ``(N, 6)``
for one input per path). In neither model does ``b`` depend on the state, so Itô and
Stratonovich readings coincide and the additive-noise integrators apply to both
whenever ``tau`` is held constant over a step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym import validation as V
from auv_gym.dynamics import STATE_DIM, Array, VehicleParams


def _gamma_tuple(name: str, values: npt.ArrayLike) -> tuple[float, ...]:
    arr = V.array(name, values, finite=False).reshape(-1)
    if arr.shape != (STATE_DIM,):
        raise ValueError(f"{name} must be 6 numbers, got {arr.size}")
    arr = V.nonnegative_vec(name, arr, STATE_DIM)
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class AdditiveNoise:
    """Additive noise b = diag(g1..g6), constant (the paper's simulations, eq. 2, 9, 10).

    Attributes:
        gamma: (g1..g6); units m/s/√s for the first three, rad/s/√s for the last three.
    """

    gamma: tuple[float, ...]

    kind = "additive"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", _gamma_tuple("gamma", self.gamma))

    def diag(self, tau: npt.ArrayLike, params: VehicleParams) -> Array:
        """Diagonal of b, shape broadcast(tau) (it does not depend on tau)."""
        tau = np.asarray(tau, dtype=np.float64)
        return np.broadcast_to(np.asarray(self.gamma), tau.shape).copy()

    def scaled(self, factor: float) -> AdditiveNoise:
        """The same noise with every intensity multiplied by ``factor``."""
        factor = V.positive("noise scale factor", factor, strict=False)
        return AdditiveNoise(tuple(factor * g for g in self.gamma))


@dataclass(frozen=True)
class ForceProportionalNoise:
    """Force-proportional noise: the paper's first form X(1 + gx w), … (section 2).

    b = diag(gx X/m, gy Y/m, gz Z/m, gk K/Ix, gm M/Iy, gn N/Iz): the noise scales with
    the applied force, like actuator noise. Its sign is immaterial (only b bᵀ enters the
    law of the process), so the magnitude is used.

    Attributes:
        rel: relative coefficients (gx, gy, gz, gk, gm, gn), in 1/√Hz (√s).
    """

    rel: tuple[float, ...]

    kind = "force-proportional"

    def __post_init__(self) -> None:
        object.__setattr__(self, "rel", _gamma_tuple("rel", self.rel))

    def diag(self, tau: npt.ArrayLike, params: VehicleParams) -> Array:
        tau = np.asarray(tau, dtype=np.float64)
        return np.abs(tau) * params.input_scale * np.asarray(self.rel)


NoiseModel = AdditiveNoise | ForceProportionalNoise

#: eq. (9): the paper's first ("lower") set of diffusion parameters.
PAPER_LOW = AdditiveNoise((4e-4, 2e-4, 4e-4, 1e-4, 1e-4, 8e-5))
#: eq. (10): the paper's second ("larger") set; SPEC §3 erratum 4 (table 3 header).
PAPER_HIGH = AdditiveNoise((4e-3, 2e-3, 4e-3, 1e-3, 1e-3, 8e-4))
#: Rough sea: ten times ``paper-high`` (a scenario of the estimation benchmark).
ROUGH_SEA = PAPER_HIGH.scaled(10.0)
#: No noise at all.
NOISE_FREE = AdditiveNoise((0.0,) * 6)

NOISE_PRESETS: dict[str, AdditiveNoise] = {
    "paper-low": PAPER_LOW,
    "paper-high": PAPER_HIGH,
    "rough-sea": ROUGH_SEA,
    "none": NOISE_FREE,
}


def noise_preset(name: str) -> AdditiveNoise:
    """Look up an additive-noise preset by name (``paper-low``, ``paper-high``, …)."""
    try:
        return NOISE_PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown noise preset {name!r}; known: {', '.join(NOISE_PRESETS)}"
        ) from None


def diffusion_cov(noise: NoiseModel, tau: npt.ArrayLike, params: VehicleParams) -> Array:
    """b bᵀ (= diag(g²)), shape (..., 6, 6); SPEC §3 erratum 2: no mixed terms."""
    g = noise.diag(tau, params)
    out = np.zeros((*g.shape, STATE_DIM))
    idx = np.arange(STATE_DIM)
    out[..., idx, idx] = g * g
    return out
