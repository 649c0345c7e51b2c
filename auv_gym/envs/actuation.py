"""Actuation models: how a normalized action becomes the body wrench ``tau`` (SPEC §7).

Every model is linear in the clipped action: ``tau = M a`` with ``a ∈ [-1, 1]^m`` and an
actuation matrix ``M`` (6, m) (forces X, Y, Z in N, moments K, M, N in N·m, body frame
FRD: x forward, y starboard, z down). Clipping ``a`` to the box is the saturation of each
channel, so with ``thrusters`` every thruster saturates on its own.

==============  =====  =======================================================================
name            m      channels
==============  =====  =======================================================================
``wrench``      6      X, Y, Z, K, M, N directly: ``M = diag(tau_max)`` (the paper's input)
``thrusters``   8      8-thruster vectored layout (below): ``M = T diag(f_max)``
``torpedo``     4      surge thrust X and fin moments K, M, N; no sway or heave force
                       (underactuated): ``M`` = the columns X, K, M, N of ``diag(tau_max)``
==============  =====  =======================================================================

Thruster layout (``thrusters``), the common "vectored 8" frame of ROVs such as the
BlueROV2 Heavy: four horizontal thrusters at ``(±0.156, ±0.111, 0)`` m, turned 45° so
that together they give surge X, sway Y and yaw N, and four vertical thrusters at
``(±0.120, ±0.218, 0)`` m, pointing down (+z), for heave Z, roll K and pitch M. Thruster
``j`` at position ``r_j`` with unit thrust direction ``d_j`` contributes column
``(d_j, r_j × d_j)`` of the allocation matrix ``T`` (6, 8); each produces at most
``f_max = 7.07`` N either way (``thruster_max``), so the pure surge capacity,
``4 f_max cos 45° = 20`` N, equals the ``wrench`` default's. ``T`` has rank 6: any wrench
in the polytope ``T [-f_max, f_max]^8`` is reproduced exactly by
:func:`allocate` (the least-norm thrusts ``T⁺ tau``) when those thrusts lie inside the box;
otherwise :func:`allocate` scales the thrust vector down uniformly until the largest one
is at ``f_max`` (the wrench keeps its direction and shrinks).

The torpedo's fins are modelled as moment sources with the ``tau_max`` limits of K, M, N
(no speed dependence: a simplification that, if anything, helps the controller).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array

#: Per-thruster limit (N) of the ``thrusters`` model.
DEFAULT_THRUSTER_MAX = 20.0 / (4.0 * np.cos(np.pi / 4.0))

_C = 1.0 / np.sqrt(2.0)
#: (position (3,) m, thrust direction (3,)) of the eight thrusters, body frame FRD.
THRUSTER_LAYOUT: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.156, 0.111, 0.0), (_C, -_C, 0.0)),    # 1 front starboard, horizontal
    ((0.156, -0.111, 0.0), (_C, _C, 0.0)),    # 2 front port, horizontal
    ((-0.156, 0.111, 0.0), (_C, _C, 0.0)),    # 3 rear starboard, horizontal
    ((-0.156, -0.111, 0.0), (_C, -_C, 0.0)),  # 4 rear port, horizontal
    ((0.120, 0.218, 0.0), (0.0, 0.0, 1.0)),   # 5 front starboard, vertical
    ((0.120, -0.218, 0.0), (0.0, 0.0, 1.0)),  # 6 front port, vertical
    ((-0.120, 0.218, 0.0), (0.0, 0.0, 1.0)),  # 7 rear starboard, vertical
    ((-0.120, -0.218, 0.0), (0.0, 0.0, 1.0)),  # 8 rear port, vertical
)


def allocation_matrix() -> Array:
    """T (6, 8): column j = (d_j, r_j × d_j) of :data:`THRUSTER_LAYOUT` (N per N of thrust)."""
    cols = []
    for r, d in THRUSTER_LAYOUT:
        r_a, d_a = np.asarray(r), np.asarray(d)
        cols.append(np.concatenate([d_a, np.cross(r_a, d_a)]))
    return np.stack(cols, axis=1)


@dataclass(frozen=True)
class Actuation:
    """One actuation model: its name, action channels and matrix ``M`` (6, m).

    Attributes:
        name: the registry key.
        channels: names of the action components (entities ``action/<name>``).
        matrix: M (6, m), ``tau = M a`` for the clipped normalized action a.
        limits: the largest magnitude of each channel (N or N·m), i.e. the scale of a.
    """

    name: str
    channels: tuple[str, ...]
    matrix: Array
    limits: Array

    @property
    def dim(self) -> int:
        return len(self.channels)

    @property
    def is_diagonal_wrench(self) -> bool:
        """True for ``wrench``: tau = a ⊙ tau_max (the envs use an exact elementwise path)."""
        return self.name == "wrench"

    def wrench(self, a: npt.ArrayLike) -> Array:
        """tau (..., 6) of clipped normalized actions a (..., m)."""
        a = np.asarray(a, dtype=np.float64)
        if self.is_diagonal_wrench:
            return a * self.limits
        return a @ self.matrix.T

    def allocate(self, tau: npt.ArrayLike) -> Array:
        """Normalized action (..., m) that best produces the wrench tau (..., 6).

        The least-norm solution ``M⁺ tau``; if a component leaves [-1, 1] the whole vector
        is scaled down to the box (the direction of the produced wrench is kept where the
        model can produce it). For ``torpedo`` the sway and heave parts of tau are lost.
        """
        tau = np.asarray(tau, dtype=np.float64)
        if self.is_diagonal_wrench:
            return np.clip(tau / self.limits, -1.0, 1.0)
        a = tau @ np.linalg.pinv(self.matrix).T
        peak = np.max(np.abs(a), axis=-1, keepdims=True)
        return a / np.maximum(peak, 1.0)


def _wrench(tau_max: Array, thruster_max: float) -> Actuation:
    t = np.asarray(tau_max, dtype=np.float64)
    return Actuation("wrench", ("X", "Y", "Z", "K", "M", "N"), np.diag(t), t)


def _thrusters(tau_max: Array, thruster_max: float) -> Actuation:
    f = np.full(8, float(thruster_max))
    return Actuation("thrusters", tuple(f"T{j}" for j in range(1, 9)),
                     allocation_matrix() * f, f)


def _torpedo(tau_max: Array, thruster_max: float) -> Actuation:
    t = np.asarray(tau_max, dtype=np.float64)
    cols = [0, 3, 4, 5]
    return Actuation("torpedo", ("X", "K", "M", "N"), np.diag(t)[:, cols], t[cols])


#: Actuation models by name (the ``actuation`` make keyword, ``auv-gym evaluate
#: --actuation``); each builds its :class:`Actuation` from (tau_max, thruster_max).
ACTUATIONS: dict[str, Callable[[Array, float], Actuation]] = {
    "wrench": _wrench,
    "thrusters": _thrusters,
    "torpedo": _torpedo,
}


def make_actuation(name: str, tau_max: npt.ArrayLike, thruster_max: float) -> Actuation:
    """The named actuation; ValueError for an unknown name."""
    try:
        build = ACTUATIONS[name]
    except (KeyError, TypeError):
        raise ValueError(f"actuation must be one of {list(ACTUATIONS)}, got {name!r}") from None
    return build(np.asarray(tau_max, dtype=np.float64).reshape(STATE_DIM), thruster_max)
