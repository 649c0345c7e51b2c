"""Numerical safety of covariances: symmetrize, repair lost positive definiteness, count.

A filter running through a long benchmark must never crash halfway because round-off (or
a poor linearization) pushed an eigenvalue of ``P`` below zero. :func:`repair_psd` is the
one place that decides what "repaired" means; the estimators count how often it acted.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import Array

#: Default eigenvalue floor relative to the largest eigenvalue.
FLOOR_REL = 1e-12
#: Default absolute eigenvalue floor (variances in (m/s)² or (rad/s)²).
FLOOR_ABS = 1e-18


def symmetrize(P: npt.ArrayLike) -> Array:
    """(P + Pᵀ)/2 over the last two axes."""
    P = np.asarray(P, dtype=np.float64)
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def is_positive_definite(P: Array) -> bool:
    """True if a Cholesky factorization of the (square, finite) matrix succeeds."""
    # LAPACK's dpotrf, the routine behind numpy.linalg.cholesky, called directly: the same
    # test without numpy's per-call wrapping (this check runs after every filter step).
    return potrf()(P, lower=1, clean=0)[1] == 0


_POTRF: list[Any] = []


def potrf() -> Any:
    """scipy's LAPACK ``dpotrf`` (Cholesky), imported on first use: `auv-gym --help` must
    not load scipy.linalg."""
    if not _POTRF:
        from scipy.linalg.lapack import dpotrf

        _POTRF.append(dpotrf)
    return _POTRF[0]


def repair_psd(
    P: npt.ArrayLike, floor_rel: float = FLOOR_REL, floor_abs: float = FLOOR_ABS
) -> tuple[Array, bool]:
    """Make a covariance symmetric positive definite; say whether it had to be repaired.

    The matrix is symmetrized. If a Cholesky factorization then succeeds it is returned
    unchanged (``repaired=False``). Otherwise its eigenvalues are clipped from below to
    ``max(floor_abs, floor_rel · max|λ|)`` and the matrix is rebuilt from its eigenvectors
    (the nearest symmetric matrix with that floor in the Frobenius norm), ``repaired=True``.

    Args:
        P: a square matrix, shape (n, n), finite.
        floor_rel: eigenvalue floor relative to the largest |eigenvalue|, >= 0.
        floor_abs: absolute eigenvalue floor, > 0.

    Returns:
        (P_repaired, repaired).

    Raises:
        ValueError: P is not square or not finite, or a floor is negative.
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] != P.shape[1]:
        raise ValueError(f"P must be a square matrix, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("P must be finite to be repaired")
    if not (floor_rel >= 0 and floor_abs > 0):
        raise ValueError(f"floor_rel must be >= 0 and floor_abs > 0, got {floor_rel}, "
                         f"{floor_abs}")
    return _repair_finite(P, floor_rel, floor_abs)


def _repair_finite(P: Array, floor_rel: float = FLOOR_REL,
                   floor_abs: float = FLOOR_ABS) -> tuple[Array, bool]:
    """:func:`repair_psd` for a square finite float64 matrix (no argument checks)."""
    S = 0.5 * (P + P.T)
    if is_positive_definite(S):
        return S, False
    lam, V = np.linalg.eigh(S)
    floor = max(floor_abs, floor_rel * float(np.max(np.abs(lam))))
    lam = np.maximum(lam, floor)
    return symmetrize((V * lam) @ V.T), True
