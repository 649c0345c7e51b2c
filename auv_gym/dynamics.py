"""Vehicle parameters and the drift of the paper's SDE (eq. 1–3), with its derivatives.

Everything here is pure numpy, float64 and batch-first: a state is an array whose last
axis has length 6, ``x = (vx, vy, vz, p, q, r)`` (body-frame linear velocity in m/s and
angular velocity in rad/s); any leading axes are batch axes. Forces and moments
``tau = (X, Y, Z, K, M, N)`` (N, N·m) broadcast against ``x``.

The module knows nothing of noise, integrators, rewards or spaces.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym.validation import positive, states

Array = npt.NDArray[np.float64]

STATE_DIM = 6
STATE_NAMES = ("vx", "vy", "vz", "p", "q", "r")
STATE_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
INPUT_NAMES = ("X", "Y", "Z", "K", "M", "N")
INPUT_UNITS = ("N", "N", "N", "N·m", "N·m", "N·m")


def _finite_positive(name: str, value: float) -> float:
    """``value`` > 0 and finite, with a finite reciprocal (eq. 2 divides by it: a subnormal
    mass such as 2.2e-309 would make 1/m overflow to inf)."""
    v = positive(name, value)
    if not math.isfinite(1.0 / v):
        raise ValueError(f"{name} must be at least {1 / sys.float_info.max:.3g} "
                         f"(its reciprocal overflows), got {value!r}")
    return v


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body parameters of the vehicle (SPEC §1), centre of gravity at the origin.

    Attributes:
        mass: mass m in kg, > 0.
        Ix, Iy, Iz: principal moments of inertia in kg·m², > 0, satisfying the triangle
            inequality (each at most the sum of the other two), as any rigid body does.
    """

    mass: float
    Ix: float
    Iy: float
    Iz: float

    def __post_init__(self) -> None:
        for name in ("mass", "Ix", "Iy", "Iz"):
            object.__setattr__(self, name, _finite_positive(name, getattr(self, name)))
        ix, iy, iz = self.Ix, self.Iy, self.Iz
        # A relative tolerance keeps exactly-planar bodies (Iz = Ix + Iy) admissible.
        tol = 1e-12 * (ix + iy + iz)
        for name, a, b, c in (("Ix", ix, iy, iz), ("Iy", iy, iz, ix), ("Iz", iz, ix, iy)):
            if a > b + c + tol:
                raise ValueError(
                    f"inertias break the triangle inequality: {name} = {a} > "
                    f"{b + c} (sum of the other two); no rigid body has these inertias"
                )

    @property
    def inertia(self) -> Array:
        """(Ix, Iy, Iz) as an array."""
        return np.array([self.Ix, self.Iy, self.Iz])

    @property
    def inertia_terms(self) -> Array:
        """Euler coefficients c = ((Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz) of eq. 2."""
        ix, iy, iz = self.Ix, self.Iy, self.Iz
        return np.array([(iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz])

    @property
    def input_scale(self) -> Array:
        """(1/m, 1/m, 1/m, 1/Ix, 1/Iy, 1/Iz): tau times this is the acceleration."""
        m = self.mass
        return 1.0 / np.array([m, m, m, self.Ix, self.Iy, self.Iz])

    def as_dict(self) -> dict[str, float]:
        return {"mass": self.mass, "Ix": self.Ix, "Iy": self.Iy, "Iz": self.Iz}


#: The paper's vehicle (section 4; Singh et al. 2009, Smith 2008 as cited).
PAPER_VEHICLE = VehicleParams(mass=123.8, Ix=5.46, Iy=5.29, Iz=5.72)
#: The paper's initial state (section 4).
PAPER_X0 = np.array([0.03, 0.04, 0.045, 0.252, -0.189, 0.147])

VEHICLE_PRESETS: dict[str, VehicleParams] = {"paper": PAPER_VEHICLE}


def vehicle_preset(name: str) -> VehicleParams:
    """Look up a named vehicle (``"paper"``)."""
    try:
        return VEHICLE_PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown vehicle preset {name!r}; known: {', '.join(sorted(VEHICLE_PRESETS))}"
        ) from None


def as_state(x: npt.ArrayLike, name: str = "x") -> Array:
    """Convert to a float64 array with last axis 6, or raise naming ``name``."""
    return states(name, x)


def drift(x: npt.ArrayLike, tau: npt.ArrayLike, params: VehicleParams) -> Array:
    """Drift a(x, tau) of eq. 2/3 (SPEC §1), batch-first.

    Args:
        x: states, shape (..., 6).
        tau: forces and moments, shape broadcastable to x, e.g. (6,) or (..., 6).
        params: the vehicle.

    Returns:
        a(x, tau), shape broadcast(x, tau).
    """
    x = np.asarray(x, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    x1, x2, x3, x4, x5, x6 = np.moveaxis(x, -1, 0)
    c4, c5, c6 = params.inertia_terms
    # In the equation's order, left to right (e1 + x2 x6 - x3 x5, ...): the numba kernels'
    # order too (auv_gym._step.drift), so the fast paths reproduce this bit for bit.
    e1, e2, e3, e4, e5, e6 = np.moveaxis(tau * params.input_scale, -1, 0)
    return np.stack(
        [
            e1 + x2 * x6 - x3 * x5,
            e2 + x3 * x4 - x1 * x6,
            e3 + x1 * x5 - x2 * x4,
            e4 + c4 * x5 * x6,
            e5 + c5 * x4 * x6,
            e6 + c6 * x4 * x5,
        ],
        axis=-1,
    )


def jacobian(x: npt.ArrayLike, params: VehicleParams) -> Array:
    """Jacobian J_ij = ∂a_i/∂x_j at x (independent of tau), shape (..., 6, 6).

    The diagonal is zero: the drift is divergence-free (SPEC §1).
    """
    x = np.asarray(x, dtype=np.float64)
    x1, x2, x3, x4, x5, x6 = np.moveaxis(x, -1, 0)
    c4, c5, c6 = params.inertia_terms
    J = np.zeros((*x.shape, STATE_DIM))
    # a1 = x2 x6 - x3 x5
    J[..., 0, 1], J[..., 0, 2], J[..., 0, 4], J[..., 0, 5] = x6, -x5, -x3, x2
    # a2 = x3 x4 - x1 x6
    J[..., 1, 0], J[..., 1, 2], J[..., 1, 3], J[..., 1, 5] = -x6, x4, x3, -x1
    # a3 = x1 x5 - x2 x4
    J[..., 2, 0], J[..., 2, 1], J[..., 2, 3], J[..., 2, 4] = x5, -x4, -x2, x1
    # a4 = c4 x5 x6, a5 = c5 x4 x6, a6 = c6 x4 x5
    J[..., 3, 4], J[..., 3, 5] = c4 * x6, c4 * x5
    J[..., 4, 3], J[..., 4, 5] = c5 * x6, c5 * x4
    J[..., 5, 3], J[..., 5, 4] = c6 * x5, c6 * x4
    return J


def hessian(params: VehicleParams) -> Array:
    """Hessian H_ipq = ∂²a_i/∂x_p∂x_q, shape (6, 6, 6), symmetric in (p, q).

    The drift is quadratic, so the Hessian is constant: it does not depend on x or tau.
    """
    c4, c5, c6 = params.inertia_terms
    H = np.zeros((STATE_DIM, STATE_DIM, STATE_DIM))

    def put(i: int, p: int, q: int, v: float) -> None:
        H[i, p, q] = H[i, q, p] = v

    put(0, 1, 5, 1.0)
    put(0, 2, 4, -1.0)
    put(1, 2, 3, 1.0)
    put(1, 0, 5, -1.0)
    put(2, 0, 4, 1.0)
    put(2, 1, 3, -1.0)
    put(3, 4, 5, c4)
    put(4, 3, 5, c5)
    put(5, 3, 4, c6)
    return H


def invariants(x: npt.ArrayLike, params: VehicleParams) -> dict[str, Array]:
    """Quantities conserved by the noise-free, force-free flow (SPEC §1).

    Returns a dict of arrays of shape x.shape[:-1]:
        ``speed_sq`` = |v|², ``angmom_sq`` = Σ I_i² ω_i², ``energy2`` = Σ I_i ω_i²
        (twice the rotational kinetic energy).
    """
    x = as_state(x)
    v, w = x[..., :3], x[..., 3:]
    inertia = params.inertia
    return {
        "speed_sq": np.sum(v * v, axis=-1),
        "angmom_sq": np.sum((inertia * w) ** 2, axis=-1),
        "energy2": np.sum(inertia * w * w, axis=-1),
    }
