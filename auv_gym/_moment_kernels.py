"""Numba kernels of the moment equations 5a/5b (private; used by auv_gym.moments).

Kept apart so that importing :mod:`auv_gym.moments` (and running :func:`~auv_gym.moments.
predict`, e.g. ``auv-gym predict``) does not import numba; :func:`~auv_gym.moments.
propagate_moments` (the EKF's RK4 step) imports this module on first use. The term tables
(ps, qs, ks) are :func:`auv_gym.moments._term_tables`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _eval_nb(m, P, acc, Q, ps, qs, ks, second_order, dm, dP, J):  # pragma: no cover
    """In place: dm, dP = eq. 5a/5b at (m, P) for one state (numba; see _term_tables)."""
    n = m.shape[0]
    for i in range(n):
        dm[i] = acc[i]
        for j in range(n):
            J[i, j] = 0.0
    for k in range(ps.shape[0]):
        for i in range(n):
            p = ps[k, i]
            q = qs[k, i]
            c = ks[k, i]
            dm[i] += c * m[p] * m[q]
            if second_order:
                dm[i] += c * P[p, q]
            J[i, p] += c * m[q]
            J[i, q] += c * m[p]
    for i in range(n):
        for j in range(i, n):
            acc_ij = Q[i, j]
            for r in range(n):
                acc_ij += J[i, r] * P[r, j] + P[i, r] * J[j, r]
            dP[i, j] = acc_ij
            dP[j, i] = acc_ij


@njit(cache=True)
def _rk4_nb(M, PP, ACC, QQ, ps, qs, ks, second_order, duration, max_step,
            h_rho):  # pragma: no cover
    """RK4 over ``duration`` for each row of a batch (M (B, 6), PP (B, 6, 6)), in place.

    Step count per row: the largest h ≤ max_step with h·ρ ≤ h_rho, ρ = ‖J(m)‖_∞ +
    sqrt(max diag P)·max_i Σ_pq |H_ipq| (see :func:`propagate_moments`).
    """
    n = M.shape[1]
    dm = np.empty((4, n))
    dP = np.empty((4, n, n))
    J = np.empty((n, n))
    mt = np.empty(n)
    Pt = np.empty((n, n))
    hsum = 0.0
    for i in range(n):
        row = 0.0
        for k in range(ps.shape[0]):
            row += 2.0 * abs(ks[k, i])
        hsum = max(hsum, row)
    for b in range(M.shape[0]):
        m = M[b]
        P = PP[b]
        # step size from the state
        rho = 0.0
        for i in range(n):
            for j in range(n):
                J[i, j] = 0.0
        for k in range(ps.shape[0]):
            for i in range(n):
                J[i, ps[k, i]] += ks[k, i] * m[qs[k, i]]
                J[i, qs[k, i]] += ks[k, i] * m[ps[k, i]]
        spread = 0.0
        for i in range(n):
            row = 0.0
            for j in range(n):
                row += abs(J[i, j])
            rho = max(rho, row)
            spread = max(spread, P[i, i])
        rho += math.sqrt(max(spread, 0.0)) * hsum
        h = max_step
        if rho * h > h_rho:
            h = h_rho / rho
        nsteps = max(1, math.ceil(duration / h - 1e-12))
        h = duration / nsteps
        for _ in range(nsteps):
            for s in range(4):
                if s == 0:
                    for i in range(n):
                        mt[i] = m[i]
                        for j in range(n):
                            Pt[i, j] = P[i, j]
                else:
                    f = 0.5 * h if s < 3 else h
                    for i in range(n):
                        mt[i] = m[i] + f * dm[s - 1, i]
                        for j in range(n):
                            Pt[i, j] = P[i, j] + f * dP[s - 1, i, j]
                _eval_nb(mt, Pt, ACC[b], QQ[b], ps, qs, ks, second_order, dm[s], dP[s], J)
            w = h / 6.0
            for i in range(n):
                m[i] += w * (dm[0, i] + 2.0 * dm[1, i] + 2.0 * dm[2, i] + dm[3, i])
                for j in range(n):
                    P[i, j] += w * (dP[0, i, j] + 2.0 * dP[1, i, j] + 2.0 * dP[2, i, j]
                                    + dP[3, i, j])


@njit(cache=True)
def _rhs_flat_nb(y, acc, Q, ps, qs, ks, second_order):  # pragma: no cover
    """Flat right-hand side on the 27 unknowns (mean, P's upper triangle) for solve_ivp."""
    n = 6
    m = y[:n].copy()
    P = np.empty((n, n))
    idx = n
    for i in range(n):
        for j in range(i, n):
            P[i, j] = y[idx]
            P[j, i] = y[idx]
            idx += 1
    dm = np.empty(n)
    dP = np.empty((n, n))
    J = np.empty((n, n))
    _eval_nb(m, P, acc, Q, ps, qs, ks, second_order, dm, dP, J)
    out = np.empty(y.shape[0])
    out[:n] = dm
    idx = n
    for i in range(n):
        for j in range(i, n):
            out[idx] = dP[i, j]
            idx += 1
    return out
