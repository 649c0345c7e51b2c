"""The one numba step of the SDE, shared by the Monte Carlo kernel and the env kernel.

:func:`sde_step` is the drift of eq. 2 (SPEC §1) and one Euler–Maruyama or SRA1 step of
eq. 3, ``dx = a(x, tau) dt + b dB``, on six scalars; :mod:`auv_gym._kernels` (the Monte
Carlo fast path) and :mod:`auv_gym.envs.kernel` (the env's substeps) both call it, inlined
into their lane loops (``inline="always"``), so there is one written order of operations.
The kernels are compiled without fast-math: IEEE arithmetic in the written order, so a
path's result is the same bit for bit alone, in SIMD lanes or in any thread.

Order of operations (the reference :func:`auv_gym.dynamics.drift` uses the same):

- drift in the equation's order, ``a1 = X/m + x2 x6 - x3 x5`` … ``a4 = K/Ix + c4 x5 x6``
  (``e = tau ⊙ (1/m, 1/m, 1/m, 1/Ix, 1/Iy, 1/Iz)``, ``c4 = (Iy - Iz)/Ix`` …), evaluated
  left to right;
- noise as ``d ξ`` with ``d = g √h`` (the diffusion diagonal times √h, formed once per path
  or row) and ξ standard normal, so ``g ⊙ ΔW = d ξ``;
- Euler–Maruyama (:func:`auv_gym.integrators.em_step`): ``x + a h + d ξ``;
- Rößler's SRA1 (:func:`auv_gym.integrators.sra1_step`, tableau in its docstring):
  ``H2 = x + ¾ h a(x) + ¾ d (ξ + ζ/√3)`` (that is ``(3/2) g ⊙ I10 / h`` with
  ``I10 = ½ h^{3/2} (ξ + ζ/√3)``) and ``x + (h/3) (a(x) + 2 a(H2)) + d ξ``; constant factors
  are folded, so SRA1 agrees with ``sra1_step`` to rounding (about 1e-16 relative per
  step), EM with ``em_step`` bit for bit when the noise is zero.
"""

from __future__ import annotations

import math
from enum import IntEnum

from numba import njit


class Scheme(IntEnum):
    """The integration schemes, one enum for the Monte Carlo kernel and the env kernel:
    Euler–Maruyama and Rößler's SRA1."""

    EM = 0
    SRA = 1


#: plain ints of :class:`Scheme` for the compiled code
EM = int(Scheme.EM)
SRA = int(Scheme.SRA)
INV_SQRT3 = 1.0 / math.sqrt(3.0)


@njit(inline="always")
def drift(x1, x2, x3, x4, x5, x6, e1, e2, e3, e4, e5, e6, c4, c5, c6):  # type: ignore[no-untyped-def]
    """a(x, tau) of eq. 2 (SPEC §1) in the equation's order; e = tau ⊙ input scale."""
    return (e1 + x2 * x6 - x3 * x5,
            e2 + x3 * x4 - x1 * x6,
            e3 + x1 * x5 - x2 * x4,
            e4 + c4 * x5 * x6,
            e5 + c5 * x4 * x6,
            e6 + c6 * x4 * x5)


@njit(inline="always")
def sde_step(scheme, x, e, c, h, d, z, w):  # type: ignore[no-untyped-def]
    """One step of size h of eq. 3 from x; returns the new six states (a tuple).

    Every vector argument is a tuple of scalars (held in registers): x the state (6),
    e = tau ⊙ input scale (6), c the Euler coefficients (c4, c5, c6), d = g √h (the
    diffusion diagonal times √h, 6), z = ξ (ΔW = √h ξ, 6), w = ζ (SRA1's second normal,
    I10 = ½ h^{3/2} (ξ + ζ/√3), 6; unused by EM). See the module docstring.
    """
    x1, x2, x3, x4, x5, x6 = x
    e1, e2, e3, e4, e5, e6 = e
    c4, c5, c6 = c
    d1, d2, d3, d4, d5, d6 = d
    z1, z2, z3, z4, z5, z6 = z
    a1, a2, a3, a4, a5, a6 = drift(x1, x2, x3, x4, x5, x6, e1, e2, e3, e4, e5, e6,
                                   c4, c5, c6)
    if scheme == EM:
        return (x1 + a1 * h + d1 * z1, x2 + a2 * h + d2 * z2, x3 + a3 * h + d3 * z3,
                x4 + a4 * h + d4 * z4, x5 + a5 * h + d5 * z5, x6 + a6 * h + d6 * z6)
    w1, w2, w3, w4, w5, w6 = w
    q = 0.75 * h
    y1 = x1 + q * a1 + (0.75 * d1) * (z1 + w1 * INV_SQRT3)
    y2 = x2 + q * a2 + (0.75 * d2) * (z2 + w2 * INV_SQRT3)
    y3 = x3 + q * a3 + (0.75 * d3) * (z3 + w3 * INV_SQRT3)
    y4 = x4 + q * a4 + (0.75 * d4) * (z4 + w4 * INV_SQRT3)
    y5 = x5 + q * a5 + (0.75 * d5) * (z5 + w5 * INV_SQRT3)
    y6 = x6 + q * a6 + (0.75 * d6) * (z6 + w6 * INV_SQRT3)
    b1, b2, b3, b4, b5, b6 = drift(y1, y2, y3, y4, y5, y6, e1, e2, e3, e4, e5, e6,
                                   c4, c5, c6)
    t = h / 3.0
    return (x1 + t * (a1 + 2.0 * b1) + d1 * z1, x2 + t * (a2 + 2.0 * b2) + d2 * z2,
            x3 + t * (a3 + 2.0 * b3) + d3 * z3, x4 + t * (a4 + 2.0 * b4) + d4 * z4,
            x5 + t * (a5 + 2.0 * b5) + d5 * z5, x6 + t * (a6 + 2.0 * b6) + d6 * z6)
