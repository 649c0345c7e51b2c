"""The Galerkin solver of SPEC §8's ten PDEs in the frame that follows the density.

The numerics are explained in :mod:`auv_gym.fokker_planck`: the right-hand side of the
ten PDEs and of the frame (:class:`_Problem`), SPEC §8's initial fields as Hermite
coefficients, the moments read off the coefficients, and the time integration
(:func:`solve_pde`, scipy's DOP853). :func:`auv_gym.fokker_planck.predict` drives it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import DOP853

from auv_gym.dynamics import Array, VehicleParams
from auv_gym.fokker_planck.basis import HermiteBasis

#: Number of fields: f, μ (3), S (6: xx, yy, zz, xy, xz, yz).
N_FIELDS = 10
_S_IDX = ((4, 7, 8), (7, 5, 9), (8, 9, 6))  # S̃[a][b] -> field index

# ----------------------------------------------------------------------------- frame


def _skew(a: Array) -> Array:
    """[a]× with [a]× u = a × u."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _chol_rate(L: Array, dP: Array) -> Array:
    """L̇ for P = L Lᵀ (L lower triangular): L̇ = L Φ(L⁻¹ Ṗ L⁻ᵀ), Φ = lower part, half
    diagonal."""
    Li = np.linalg.inv(L)
    Phi = np.tril(Li @ dP @ Li.T)
    Phi[np.diag_indices(3)] *= 0.5
    return L @ Phi


class _TooManySteps(Exception):
    """Internal: the right-hand side was evaluated more than ``max_nfev`` times."""


class _Problem:
    """Right-hand side of the ten PDEs of SPEC §8 and of the frame, on one state vector.

    State: the Hermite coefficients (size, 10), then the frame m (3), P (3×3), R (3×3).
    The frame follows the *exact* ω-moments of the current density: ``ṁ = d E[ω]/dt =
    E[c(ω)]`` and ``Ṗ = d Cov[ω]/dt = J(E ω) Σ + Σ J(E ω)ᵀ + Θ + Θᵀ + diag(g_ω²)`` with
    ``Θ_ad = k_a E[η_b η_c η_d]`` (η = ω - E ω; (a, b, c) the cyclic triples of eq. 2),
    the third central moments read off the degree-3 coefficients; ``Ṙ = -[m]× R``. So
    the density keeps zero mean and unit covariance in ξ wherever it travels and however
    far the closure's ω-covariance drifts from the truth.

    Transport (every field): ``-∇_ξ·(w ũ) + ½ ∇_ξ·(D ∇_ξ ũ)``, written as
    ``-Σ_j ∂_j V_j`` with ``V_j = w_j ũ - ½ Σ_k D_jk ∂_k ũ`` and ``w`` the quadratic
    velocity relative to the frame, ``w(ξ) = w0 + W1 ξ + (ξᵀ Q_j ξ)_j``:
    ``w0 = L⁻¹(c(m) - ṁ)``, ``W1 = L⁻¹(J(m) L - L̇)``,
    ``Q_j = Σ_a (L⁻¹)_ja k_a sym(L_bᵀ L_c)``. Reactions (co-rotated,
    δ = Rᵀ(ω - m) = B ξ): ``μ̃``: ``F̃ f - δ × μ̃``; ``S̃``:
    ``F̃ μ̃ᵀ + μ̃ F̃ᵀ - [δ]× S̃ + S̃ [δ]× + G̃ f``.
    """

    def __init__(self, basis: HermiteBasis, acc_w: Array, kk: Array, Fv: Array, gv2: Array,
                 g_w: Array) -> None:
        self.b = basis
        self.acc = acc_w
        self.kk = kk
        self.Fv = Fv
        self.Gv = np.diag(gv2)
        self.Gw = np.diag(g_w * g_w)
        self.nfev = 0
        self.shape = (basis.size, N_FIELDS)
        self.nc = basis.size * N_FIELDS
        self.max_nfev = 10**9

    def split(self, y: Array) -> tuple[Array, Array, Array, Array]:
        nc = self.nc
        C = y[:nc].reshape(self.shape)
        m = y[nc:nc + 3]
        P = y[nc + 3:nc + 12].reshape(3, 3)
        R = y[nc + 12:nc + 21].reshape(3, 3)
        return C, m, 0.5 * (P + P.T), R

    def pack(self, C: Array, m: Array, P: Array, R: Array) -> Array:
        return np.concatenate([C.reshape(-1), m, P.reshape(-1), R.reshape(-1)])

    def _c_J(self, w: Array) -> tuple[Array, Array]:
        k = self.kk
        c = self.acc + np.array([k[0] * w[1] * w[2], k[1] * w[0] * w[2], k[2] * w[0] * w[1]])
        J = np.array([[0.0, k[0] * w[2], k[0] * w[1]],
                      [k[1] * w[2], 0.0, k[1] * w[0]],
                      [k[2] * w[1], k[2] * w[0], 0.0]])
        return c, J

    def frame_rates(self, C: Array, m: Array, L: Array) -> tuple[Array, Array]:
        """(d E[ω]/dt, d Cov[ω]/dt) of the density the coefficients C describe (exact)."""
        b = self.b
        a = C[:, 0]
        mass = a[0]
        e = a[b.i1] / mass
        M2 = b.second_moments(a) / mass
        M3 = b.third_moments(a) / mass
        Cx = M2 - np.outer(e, e)
        eM = e[:, None, None] * M2[None]
        Tx = (M3 - eM - eM.transpose(1, 0, 2) - eM.transpose(1, 2, 0)
              + 3.0 * e[:, None, None] * e[None, :, None] * e[None, None, :])
        mu = m + L @ e
        S = L @ Cx @ L.T
        Tw = np.tensordot(L, L @ (Tx @ L.T), axes=(1, 0))  # Σ L_ia L_jb L_kc Tx_abc
        k = self.kk
        c_mu, J = self._c_J(mu)
        dm = c_mu + np.array([k[0] * S[1, 2], k[1] * S[0, 2], k[2] * S[0, 1]])
        Th = np.array([k[0] * Tw[1, 2], k[1] * Tw[0, 2], k[2] * Tw[0, 1]])
        JS = J @ S
        dP = JS + JS.T + Th + Th.T + self.Gw
        return dm, dP

    def rhs(self, t: float, y: Array) -> Array:
        self.nfev += 1
        if self.nfev > self.max_nfev:
            raise _TooManySteps(t)
        b = self.b
        nS, nE = b.size, b.size_e
        C, m, P, R = self.split(y)
        L = np.linalg.cholesky(P)
        dm, dP = self.frame_rates(C, m, L)
        dL = _chol_rate(L, dP)
        Li = np.linalg.inv(L)
        k = self.kk
        c_m, J = self._c_J(m)
        w0 = Li @ (c_m - dm)
        W1 = Li @ (J @ L - dL)
        Qa = np.empty((3, 3, 3))
        for a, (p, q) in enumerate(((1, 2), (0, 2), (0, 1))):
            o = np.outer(L[p], L[q])
            Qa[a] = k[a] * 0.5 * (o + o.T)
        Q = np.einsum("ja,akl->jkl", Li, Qa)
        D = Li @ self.Gw @ Li.T
        Ce = np.zeros((nE, N_FIELDS))
        Ce[:nS] = C
        Y = (b.Xs @ Ce).reshape(3, nE, N_FIELDS)  # ξ_k ũ
        Z = (b.Xs @ Y.transpose(1, 0, 2).reshape(nE, 3 * N_FIELDS)).reshape(
            3, nE, 3, N_FIELDS).transpose(0, 2, 1, 3)  # Z[k, l] = ξ_k ξ_l ũ
        Ed = b.Ds @ Ce  # ∂_k ũ, stacked over k
        V = (w0[:, None] * Ce.reshape(1, -1) + W1 @ Y.reshape(3, -1)
             + Q.reshape(3, 9) @ Z.reshape(9, -1) - (0.5 * D) @ Ed.reshape(3, -1))
        out = -(b.Dh @ V.reshape(3 * nE, N_FIELDS))[:nS]
        # reactions (rows of degree <= deg only)
        B = R.T @ L
        Ft = R.T @ self.Fv
        Gt = R.T @ self.Gv @ R
        Ys = Y[:, :nS]
        f = C[:, 0]
        mu = C[:, 1:4]
        # δ × μ̃ = Σ_c [B_c]× (ξ_c μ̃), [δ]× S̃ = Σ_c [B_c]× (ξ_c S̃) (B_c: column c of B)
        dmu = np.zeros((nS, 3))
        CS = np.zeros((nS, 3, 3))
        for c in range(3):
            Kc = _skew(B[:, c])
            dmu += Ys[c][:, 1:4] @ Kc.T
            CS += (Ys[c][:, _S_FLAT].reshape(nS, 3, 3).transpose(0, 2, 1) @ Kc.T
                   ).transpose(0, 2, 1)
        out[:, 1:4] += Ft[None, :] * f[:, None] - dmu
        Fm = Ft[None, :, None] * mu[:, None, :]
        RS = Fm + Fm.transpose(0, 2, 1) - CS - CS.transpose(0, 2, 1) + Gt[None] * f[:, None, None]
        for a in range(3):
            for c in range(a, 3):
                out[:, _S_IDX[a][c]] += RS[:, a, c]
        return self.pack(out, dm, dP, -_skew(m) @ R)


_S_FLAT = [_S_IDX[a][c] for a in range(3) for c in range(3)]


def _initial_coefficients(basis: HermiteBasis, m: Array, P: Array, L: Array) -> Array:
    """SPEC §8's initial fields of N(m, P) as Hermite coefficients (frame (m_ω, L), R = I).

    In ξ, f0 is the standard normal (a_0 = 1); ``E[v|ω] = m_v + G ξ`` with
    ``G = P_vω P_ωω⁻¹ L``; ``μ0 = f0 E[v|ω]``, ``S0 = f0 (E[v|ω] E[v|ω]ᵀ + Pc)``,
    ``Pc = P_vv - P_vω P_ωω⁻¹ P_ωv``, expanded with ξ_j = h_1(ξ_j), ξ_j² = √2 h_2 + 1.
    """
    A = np.zeros((basis.size, N_FIELDS))
    K = P[:3, 3:] @ np.linalg.inv(P[3:, 3:])
    G = K @ L
    Pc = P[:3, :3] - K @ P[3:, :3]
    mv = m[:3]
    A[0, 0] = 1.0
    A[0, 1:4] = mv
    for j in range(3):
        A[basis.i1[j], 1:4] = G[:, j]
    for a in range(3):
        for c in range(a, 3):
            q = _S_IDX[a][c]
            A[0, q] = mv[a] * mv[c] + Pc[a, c] + G[a] @ G[c]
            for j in range(3):
                A[basis.i1[j], q] = mv[a] * G[c, j] + mv[c] * G[a, j]
                A[basis.i2[j, j], q] = math.sqrt(2.0) * G[a, j] * G[c, j]
                for kk in range(j + 1, 3):
                    A[basis.i2[j, kk], q] = G[a, j] * G[c, kk] + G[a, kk] * G[c, j]
    return A


def _moments(basis: HermiteBasis, C: Array, m: Array, L: Array, R: Array,
             ) -> tuple[Array, Array, float]:
    """Full 6-D mean and covariance from the coefficients (SPEC §8 quadratures)."""
    mass = float(C[0, 0])
    ex = C[basis.i1, 0] / mass
    M2 = basis.second_moments(C[:, 0]) / mass
    cov_xi = M2 - np.outer(ex, ex)
    mean_w = m + L @ ex
    cov_ww = L @ cov_xi @ L.T
    mu_t = C[0, 1:4] / mass
    S_t = np.array([[C[0, _S_IDX[a][c]] for c in range(3)] for a in range(3)]) / mass
    Cvx = C[basis.i1][:, 1:4].T / mass - np.outer(mu_t, ex)  # E[μ̃ (ξ - Eξ)ᵀ]
    mean_v = R @ mu_t
    cov_vv = R @ (S_t - np.outer(mu_t, mu_t)) @ R.T
    cov_vw = R @ Cvx @ L.T
    mean = np.concatenate([mean_v, mean_w])
    cov = np.zeros((6, 6))
    cov[:3, :3] = 0.5 * (cov_vv + cov_vv.T)
    cov[3:, 3:] = 0.5 * (cov_ww + cov_ww.T)
    cov[:3, 3:] = cov_vw
    cov[3:, :3] = cov_vw.T
    return mean, cov, mass


def solve_pde(params: VehicleParams, g: Array, tau: Array, t_start: float, m0: Array,
               P0: Array, t_out: Array, deg: int, rtol: float, grid: Array | None,
               max_nfev: int = 10**9, partial: bool = False) -> dict[str, Any]:
    """Run the PDEs from a Gaussian N(m0, P0) at t_start to the times t_out (>= t_start)."""
    acc = tau * params.input_scale
    basis = HermiteBasis(deg)
    t_end = float(t_out[-1]) if t_out.size else t_start
    prob = _Problem(basis, acc[3:], params.inertia_terms, acc[:3], g[:3] ** 2, g[3:])
    prob.max_nfev = max_nfev
    Pw0 = 0.5 * (P0[3:, 3:] + P0[3:, 3:].T)
    A0 = _initial_coefficients(basis, m0, P0, np.linalg.cholesky(Pw0))
    y0 = prob.pack(A0, m0[3:], Pw0, np.eye(3))
    scale = np.max(np.abs(A0), axis=0)
    scale = np.where(scale > 0, scale, np.max(scale))
    atol = np.concatenate([np.tile(rtol * 1e-3 * scale, basis.size),
                           np.full(3, rtol * 1e-3 * max(np.max(np.abs(m0[3:])), 1e-3)),
                           np.full(9, rtol * 1e-3 * np.max(np.diag(Pw0))),
                           np.full(9, rtol * 1e-3)])
    T = t_out.size
    means = np.empty((T, 6))
    covs = np.empty((T, 6, 6))
    mass = np.empty(T)
    fr_m = np.empty((T, 3))
    fr_L = np.empty((T, 3, 3))
    ng = 0 if grid is None else grid.size
    dens = np.empty((T, ng, ng, ng))
    cmean = np.empty((T, 3, ng, ng, ng))
    supp = np.empty((T, ng, ng, ng), dtype=bool)
    later = t_out > t_start
    ys: list[Array] = []
    failure = ""
    if np.any(later):
        want = t_out[later]
        solver = DOP853(prob.rhs, t_start, y0, t_end, rtol=rtol, atol=atol)
        try:
            with np.errstate(over="raise", invalid="raise"):
                while len(ys) < want.size:
                    msg = solver.step()
                    if solver.status == "failed":
                        raise RuntimeError(f"Fokker-Planck solve: {msg}")
                    if np.any(want[len(ys):] <= solver.t):
                        dense = solver.dense_output()
                        while len(ys) < want.size and want[len(ys)] <= solver.t:
                            ys.append(dense(want[len(ys)]))
        except _TooManySteps as e:
            failure = (f"Fokker-Planck solve: gave up after {max_nfev} evaluations at t = "
                       f"{e.args[0]:.4g} s (the density has left what a degree-{deg} basis "
                       "resolves, or raise max_nfev)")
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            failure = (f"Fokker-Planck solve: the expansion broke down near t = "
                       f"{solver.t:.4g} s ({e}); the density is too far from Gaussian for a "
                       f"degree-{deg} basis at this horizon")
        except RuntimeError as e:
            failure = str(e)
        if failure and not partial:
            raise RuntimeError(failure)
    n_done = int(np.sum(~later)) + len(ys)
    ys_it = iter(ys)
    tail = np.zeros(T)
    top = basis.alphas[: basis.size].sum(axis=1) == deg
    for k, t in enumerate(t_out):
        if k >= n_done:
            break
        y = y0 if not later[k] else next(ys_it)
        if not np.all(np.isfinite(y)):
            raise RuntimeError(f"Fokker-Planck solve: non-finite values at t = {t:g} s")
        C, m, P, R = prob.split(y)
        L = np.linalg.cholesky(P)
        means[k], covs[k], mass[k] = _moments(basis, C, m, L, R)
        fr_m[k], fr_L[k] = m, L
        tail[k] = float(np.sqrt(np.sum(C[top, 0] ** 2)))
        if grid is not None:
            detL = float(np.prod(np.diag(L)))
            F = basis.evaluate(C[:, :4], grid)
            f = F[0]
            dens[k] = f / detL
            s = f > 1e-9 * float(np.max(f))
            supp[k] = s
            safe = np.where(s, f, 1.0)
            mu = np.einsum("ab,bijk->aijk", R, F[1:4])
            cmean[k] = np.where(s, mu / safe, 0.0)
    cut = slice(0, n_done)
    return {"mean": means[cut], "cov": covs[cut], "mass": mass[cut], "frame_mean": fr_m[cut],
            "frame_chol": fr_L[cut], "density": dens[cut], "cond_mean": cmean[cut],
            "support": supp[cut], "nfev": prob.nfev, "tail": tail[cut], "size": basis.size,
            "failure": failure, "n_done": n_done}


