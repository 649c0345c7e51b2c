"""Integrators of the SDE dx = a(x, tau) dt + b dB (eq. 3), batched over paths.

Reference steps in plain numpy (this file's first part): one step of size ``dt`` for a
batch of states ``x`` of shape (N, 6), with ``tau`` broadcastable to (N, 6) and ``g`` the
diagonal of b (broadcastable to (N, 6), from :meth:`auv_gym.noise.NoiseModel.diag`),
held constant over the step.
"""

from __future__ import annotations

import numpy as np

from auv_gym.dynamics import Array, VehicleParams, drift


def em_step(
    x: Array, tau: Array, g: Array, dt: float, dW: Array, params: VehicleParams
) -> Array:
    """One Euler–Maruyama step: x + a(x, tau) dt + g ⊙ dW (strong order 1.0 here).

    Args:
        dW: Brownian increments over the step, shape like x, each N(0, dt).
    """
    return x + drift(x, tau, params) * dt + g * dW


def sra1_step(
    x: Array, tau: Array, g: Array, dt: float, dW: Array, dI10: Array,
    params: VehicleParams,
) -> Array:
    """One step of Rößler's SRA1 (strong order 1.5 for additive noise).

    Rößler, "Runge–Kutta methods for the strong approximation of solutions of stochastic
    differential equations", SIAM J. Numer. Anal. 48 (2010), tableau SRA1:
    c0 = (0, 3/4), A0 = [[0, 0], [3/4, 0]], B0 = [[0, 0], [3/2, 0]], α = (1/3, 2/3),
    β1 = (1, 0), β2 = (-1, 1). With b constant over the step the β-terms reduce to g ⊙ ΔW:

        H2    = x + ¾ a(x) dt + (3/2) g ⊙ I10 / dt
        x_new = x + (⅓ a(x) + ⅔ a(H2)) dt + g ⊙ ΔW

    Args:
        dW: Brownian increments ΔW = ∫ dW, each N(0, dt).
        dI10: the iterated integrals I10 = ∫_t^{t+dt} (W_s - W_t) ds, jointly Gaussian
            with dW: Var = dt³/3, Cov(ΔW, I10) = dt²/2. From two independent standard
            normals ξ, ζ: ΔW = √dt ξ, I10 = ½ dt^{3/2} (ξ + ζ/√3).
    """
    a1 = drift(x, tau, params)
    h2 = x + 0.75 * dt * a1 + 1.5 * g * dI10 / dt
    a2 = drift(h2, tau, params)
    return x + dt * (a1 / 3.0 + 2.0 * a2 / 3.0) + g * dW


def brownian_increments(
    rng: np.random.Generator, shape: tuple[int, ...], dt: float
) -> tuple[Array, Array]:
    """Draw (ΔW, I10) for one step of size ``dt``, each of ``shape`` (see sra1_step)."""
    xi = rng.standard_normal(shape)
    zeta = rng.standard_normal(shape)
    sq = np.sqrt(dt)
    return sq * xi, 0.5 * dt * sq * (xi + zeta / np.sqrt(3.0))
