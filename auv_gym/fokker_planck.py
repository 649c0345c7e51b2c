"""Exact moments from the Fokker–Planck equation, with no closure (SPEC §8).

The 6-D Fokker–Planck equation of the SDE (eq. 3) reduces exactly to ten linear PDEs on
the 3-D angular-velocity space, because the linear-velocity drift is affine in v given ω
(SPEC §8): with ``L u = -∇·(c u) + ½ Σ_j g_{3+j}² ∂²u/∂ω_j²``,

    ∂f/∂t = L f                                                          (§8, 1 field)
    ∂μ/∂t = L μ + (F/m) f - [ω]× μ                                        (§8, 3 fields)
    ∂S/∂t = L S + (F/m) μᵀ + μ (F/m)ᵀ - [ω]× S + S [ω]× + diag(g_v²) f     (§8, 6 fields)

for ``f = ∫ p dv``, ``μ = ∫ v p dv``, ``S = ∫ v vᵀ p dv``; the 6-D mean and 6×6
covariance follow by quadrature (``E[ω] = ∫ ω f``, ``E[v] = ∫ μ``, ``E[v vᵀ] = ∫ S``,
``E[v ωᵀ] = ∫ μ ωᵀ``). This module solves them; :func:`predict` returns a
:class:`FokkerPlanckSolution`, a :class:`~auv_gym.moments.MomentSolution` (times, mean,
full cov) with the ω-density, ``E[v|ω]`` on the grid, and an error estimate.

Numerics, and why
-----------------
SPEC §8's facts decide them: with eq. (10) the ω-density is narrow (σ ≈ 0.01–0.02 rad/s
at 100 s) and its centre travels ≈ 0.2 rad/s along the free-body orbit; diffusion is tiny
(½g² ≈ 5·10⁻⁷), so the problem is advection-dominated, and any numerical diffusion breaks
the exact angular identities of SPEC §1. Hence:

* **A basis that follows the density.** The fields are expanded in the affine
  coordinates ``ξ = L(t)⁻¹ (ω - m(t))``, where ``m`` and ``L Lᵀ`` are the density's own
  (exact) ω-mean and ω-covariance, integrated alongside the fields: their rates
  ``d E[ω]/dt = E[c(ω)]`` and ``d Cov[ω]/dt`` (which needs the third moments) are read
  off the current coefficients. (Following the Gaussian closure's ω-moments instead was
  tried first: on a vehicle with more asymmetric inertias the closure's ω-covariance is
  50% off by 40 s and the expansion diverged.) In ξ the density keeps zero mean and
  unit covariance at every time and noise level, wherever along the orbit it has
  travelled: nothing is
  spent on the path it has left, and the noise level (eq. 9, eq. 10, 10×) changes
  nothing in the numerics. The change of variables is exact: with ``ũ = det L · u`` each
  field obeys ``∂ũ/∂t = -∇_ξ·(w ũ) + ½ ∇_ξ·(D ∇_ξ ũ) + reaction``, where
  ``w = L⁻¹ (c(m + Lξ) - ṁ - L̇ ξ)`` is the (small, quadratic) velocity relative to the
  frame and ``D = L⁻¹ diag(g_ω²) L⁻ᵀ``; the frame only affects how fast the expansion
  converges, never what it converges to.
* **A co-rotating frame for μ and S.** ``μ = R μ̃``, ``S = R S̃ Rᵀ`` with
  ``Ṙ = -[m]× R``: the fast rotation of v at the mean rate (|ω| ≈ 0.35 rad/s, a period of
  18 s) is integrated once, in R, and the fields only see the residual rotation
  ``[Rᵀ (ω - m)]×`` (a few σ_ω), which is what makes v non-Gaussian.
* **A Hermite spectral (Galerkin) basis** ``ψ_α = h_α(ξ) φ(ξ)`` of total degree ≤ d
  (orthonormal Hermite polynomials times the standard normal; 286 functions per field
  at d = 10). Every operator of the PDEs is a polynomial in ξ and ∂/∂ξ, and both are
  exact sparse ladder operators in this basis, so the discretization has no numerical
  diffusion, no grid and no box edge; the quantities wanted are read off exactly (mass,
  first and second moments are the coefficients of degree ≤ 2). ``∫ f`` is conserved to
  rounding by construction (every transport term is a ξ-derivative, which has no
  degree-0 component). With the frame, the coefficients decay fast: for eq. (10) at
  100 s degrees 6, 8, 10 differ from degree 16 by 1e-7, 1e-10, 2e-12 (relative, in the
  covariance). A fixed ω-grid would need ~(0.2/0.001)³ cells to follow the density
  from a point start; a moving grid with finite differences would diffuse it.
  (A Fourier pseudo-spectral grid in the same frame was tried first: it needs ~32³
  points per field for the Gaussian's own tails and was ~50× slower.)
* **Time integration** by scipy's adaptive DOP853 (rtol 1e-10 by default) on the
  ``10 × (number of basis functions)`` coefficients, outputs by its dense output.

Start
-----
* A Gaussian prior ``N(m0, P0)`` with ``P0_ωω`` positive definite starts at t = 0 with
  SPEC §8's initial fields (``f0 = N(m_ω, P_ωω)``, ``μ0 = f0 E[v|ω]``,
  ``S0 = f0 (E[v|ω] E[v|ω]ᵀ + P_vv - P_vω P_ωω⁻¹ P_ωv)``).
* The paper's point start (``P0 = 0``) has a singular density at t = 0. It starts at a
  small ``t0 > 0`` (1 s by default) from the short-time solution: the Gaussian whose mean
  and covariance are the closure's at t0 (eq. 5a/5b from the point). That is the exact
  law up to its third and higher cumulants, which grow like ``t0^{3/2}`` relative to the
  spread (a quadratic drift acting on a Brownian-sized spread). Its error is estimated
  a posteriori and added to the reported estimate: the closure's own error e(t) grows
  like a power t^p with p ≥ 1, so ``e(t0) ≤ e(2 t0) - e(t0)``, which is exactly the
  difference between this solver (started at t0) and the closure at ``2 t0``
  (``start_error``, relative). For eq. (10) it is ~1e-8 relative at t0 = 1 s.
  Requested times before t0 get the closure's values (exact to the same estimate).
  With ``g_ω = 0`` and a point start, ω is deterministic and v is exactly Gaussian:
  the closure is then exact and is returned (error estimate 0).

Error estimate
--------------
``error_mean`` and ``error_cov`` add (i) the resolution term: the difference from a
second solution with a smaller basis (``degree_coarse``, by default ``degree - 4``):
with the fast (spectral) convergence the smaller basis's error dominates that
difference, so it bounds the larger basis's error; (ii) the start term above (times the
standard deviations); (iii) the time integrator's tolerance (10 rtol times the value).
``error_estimate=False`` skips (i).

Cost: the paper's case (eq. 10, 0–100 s, degree 10 plus the degree-6 error run) takes
seconds on two cores (``scripts/bench_fp.py`` prints the figure with the machine's load).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.integrate import DOP853

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.fokker_planck_basis import HermiteBasis
from auv_gym.integrators import check_times
from auv_gym.moments import MomentSolution, _check_cov, _check_state
from auv_gym.moments import predict as closure_predict
from auv_gym.noise import NoiseModel

__all__ = ["DEFAULT_DEGREE", "DEFAULT_T0", "FokkerPlanckSolution", "predict"]

#: Total degree of the Hermite basis (the default resolution).
DEFAULT_DEGREE = 10
#: Points per axis of the output grid (density, E[v|ω]), over ξ in [-4.5, 4.5].
DEFAULT_GRID_POINTS = 25
#: Start time of the point start, s.
DEFAULT_T0 = 1.0
#: Number of fields: f, μ (3), S (6: xx, yy, zz, xy, xz, yz).
N_FIELDS = 10
_S_IDX = ((4, 7, 8), (7, 5, 9), (8, 9, 6))  # S̃[a][b] -> field index


@dataclass(frozen=True)
class FokkerPlanckSolution(MomentSolution):
    """Exact (no closure) mean and covariance, with the ω-density and E[v|ω] (SPEC §8).

    The inherited ``times``, ``mean`` (T, 6) and ``cov`` (T, 6, 6) are those of
    :class:`~auv_gym.moments.MomentSolution`. The grid of output k is
    ``ω = frame_mean[k] + frame_chol[k] @ ξ`` for ξ on ``xi × xi × xi``.

    Attributes:
        error_mean: estimated absolute error of ``mean``, (T, 6).
        error_cov: estimated absolute error of ``cov``, (T, 6, 6).
        mass: ∫ f at each output (1 to rounding), (T,).
        xi: the output grid's axis in frame coordinates (``grid_points`` values in
            [-4.5, 4.5]), (n,).
        frame_mean: m(t), the grid's centre in ω (rad/s), (T, 3).
        frame_chol: L(t), the grid's axes (rad/s), (T, 3, 3), lower triangular.
        density: f(ω) on the grid, in (rad/s)⁻³, (T, n, n, n).
        cond_mean: E[v | ω] on the grid (m/s), (T, 3, n, n, n); 0 where
            ``support`` is False.
        support: where density > 1e-9 of its maximum, (T, n, n, n).
        t0: start time of the PDE solve (0 for a Gaussian prior).
        degree, degree_coarse: total degree of the Hermite basis of the solution and of
            the error run (degree_coarse 0: no resolution estimate).
        start_error: relative error estimate of the point start (0 for a prior).
        from_pde: per output, whether it came from the PDE (False: the closure, before
            t0 or with a deterministic ω).
        tail: norm of the density's coefficients of the top degree (a resolution
            indicator), (T,).
        n_modes: basis functions per field.
        failure: why the solve stopped early (only with ``partial=True``), else "".
    """

    error_mean: Array = field(default_factory=lambda: np.zeros((0, 6)))
    error_cov: Array = field(default_factory=lambda: np.zeros((0, 6, 6)))
    mass: Array = field(default_factory=lambda: np.zeros(0))
    xi: Array = field(default_factory=lambda: np.zeros(0))
    frame_mean: Array = field(default_factory=lambda: np.zeros((0, 3)))
    frame_chol: Array = field(default_factory=lambda: np.zeros((0, 3, 3)))
    density: Array = field(default_factory=lambda: np.zeros((0, 0, 0, 0)))
    cond_mean: Array = field(default_factory=lambda: np.zeros((0, 3, 0, 0, 0)))
    support: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0, 0, 0),
                                                                           dtype=bool))
    t0: float = 0.0
    degree: int = 0
    degree_coarse: int = 0
    start_error: float = 0.0
    from_pde: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    tail: Array = field(default_factory=lambda: np.zeros(0))
    n_modes: int = 0
    failure: str = ""

    def omega_points(self, k: int) -> Array:
        """The grid's ω points at output k, shape (n, n, n, 3)."""
        g = np.stack(np.meshgrid(self.xi, self.xi, self.xi, indexing="ij"), axis=-1)
        return self.frame_mean[k] + g @ self.frame_chol[k].T

    def relative_error_cov(self) -> Array:
        """error_cov / |cov| entrywise (diagonal scale for off-diagonals), (T, 6, 6)."""
        d = np.sqrt(np.abs(np.diagonal(self.cov, axis1=-2, axis2=-1)))
        scale = d[:, :, None] * d[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(scale > 0, self.error_cov / np.where(scale > 0, scale, 1), 0.0)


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


def _solve_pde(params: VehicleParams, g: Array, tau: Array, t_start: float, m0: Array,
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


def predict(
    params: VehicleParams,
    noise: NoiseModel,
    x0: npt.ArrayLike,
    tau: npt.ArrayLike,
    times: npt.ArrayLike,
    P0: npt.ArrayLike | None = None,
    *,
    degree: int = DEFAULT_DEGREE,
    degree_coarse: int | None = None,
    t0: float = DEFAULT_T0,
    rtol: float = 1e-10,
    error_estimate: bool = True,
    grid_points: int = DEFAULT_GRID_POINTS,
    max_nfev: int = 200_000,
    partial: bool = False,
) -> FokkerPlanckSolution:
    """Exact mean and covariance of the SDE (eq. 3) from the Fokker–Planck equation (SPEC §8).

    Same arguments and result fields as :func:`auv_gym.moments.predict` (the Gaussian
    closure), but no closure: the ten PDEs of SPEC §8 on ω-space, solved as the module
    docstring explains.

    Args:
        params: the vehicle.
        noise: the diffusion model (additive or force-proportional; constant b).
        x0: initial mean, (6,).
        tau: constant forces and moments, (6,).
        times: output times in s (>= 0, non-decreasing).
        P0: initial covariance (6, 6); None or zero: the paper's point start (from t0).
            Otherwise its ω-block must be positive definite (a Gaussian prior).
        degree: total degree of the Hermite basis (>= 4).
        degree_coarse: degree of the error run (default ``max(3, degree - 4)``; the frame
            needs the third moments).
        t0: start time of the point start, s (> 0).
        rtol: relative tolerance of the time integrator.
        error_estimate: run the coarse basis too and report the difference.
        grid_points: points per axis of the output grid of the density and E[v|ω]
            (0: none).
        max_nfev: give up (RuntimeError) after this many right-hand-side evaluations.
        partial: instead of raising when the solve fails (gives up, or the expansion
            breaks down), return the times reached before the failure (``failure``
            says why; ``times`` is then shorter than asked).

    Returns:
        A :class:`FokkerPlanckSolution`.

    Raises:
        ValueError: bad input, naming the parameter.
        RuntimeError: the time integrator failed or produced non-finite values.
    """
    x0 = _check_state(x0, "x0")
    tau = _check_state(tau, "tau")
    t = check_times(times)
    point = P0 is None or not np.any(np.asarray(P0, dtype=np.float64))
    P0a = np.zeros((STATE_DIM, STATE_DIM)) if P0 is None else _check_cov(P0, "P0")
    degree = _int_at_least("degree", degree, 4)
    if degree_coarse is None:
        degree_coarse = max(3, degree - 4)
    degree_coarse = _int_at_least("degree_coarse", degree_coarse, 3)
    if degree_coarse >= degree:
        raise ValueError(f"degree_coarse must be < degree = {degree}, got {degree_coarse}")
    grid_points = _int_at_least("grid_points", grid_points, 0)
    max_nfev = _int_at_least("max_nfev", max_nfev, 1)
    if not (isinstance(t0, (int, float)) and math.isfinite(t0) and t0 > 0):
        raise ValueError(f"t0 must be a finite number > 0, got {t0!r}")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 < rtol < 1e-3):
        raise ValueError(f"rtol must be a number in (0, 1e-3), got {rtol!r}")
    g = noise.diag(tau, params)
    T = t.size

    def closure(times_: Array) -> MomentSolution:
        return closure_predict(params, noise, x0, tau, times_, P0=None, rtol=1e-12,
                               atol=1e-16)

    if point and not np.any(g[3:]):
        # ω deterministic: v solves a linear SDE with known coefficients, exactly Gaussian.
        return _closure_solution(closure(t), degree)
    if point:
        t_start = float(t0)
        st = closure(np.array([t_start, 2.0 * t_start]))
        m_s, P_s = st.mean[0], st.cov[0]
    else:
        t_start = 0.0
        m_s, P_s = x0, P0a
    Pw = P_s[3:, 3:]
    lam = np.linalg.eigvalsh(Pw)
    if not lam[0] > 1e-14 * max(lam[-1], 0.0) or lam[0] <= 0:
        what = ("P0's angular-velocity block P0[3:, 3:] must be positive definite (a "
                "Gaussian prior)" if not point else
                f"the angular-velocity covariance at t0 = {t_start:g} s is singular "
                "(some but not all of g4..g6 are zero, with a point start)")
        raise ValueError(f"{what}: the Fokker-Planck solver needs a non-degenerate "
                         "ω-density")
    pde = t >= t_start if point else np.ones(T, dtype=bool)
    t_pde = t[pde]
    t_run = np.unique(np.concatenate([t_pde, [2.0 * t_start]])) if point else t_pde
    half = 4.5
    grid = (np.linspace(-half, half, grid_points) if grid_points else None)
    fine = _solve_pde(params, g, tau, t_start, m_s, P_s, t_run, degree, rtol, grid, max_nfev,
                      partial)
    failure = fine["failure"]
    if failure:  # partial: keep the times reached
        reached = t_run[fine["n_done"] - 1] if fine["n_done"] else -1.0
        keep = t <= reached
        if not np.any(keep):
            raise RuntimeError(failure)
        t, pde = t[keep], pde[keep]
        t_pde = t[pde]
        T = t.size
    idx = np.searchsorted(t_run, t_pde)
    start_err = 0.0
    if point:
        k2 = int(np.searchsorted(t_run, 2.0 * t_start))
        if k2 < fine["n_done"]:
            d = np.sqrt(np.abs(np.diagonal(st.cov[1])))
            sc = np.outer(d, d)
            start_err = float(np.max(np.abs(fine["cov"][k2] - st.cov[1])
                                     / np.where(sc > 0, sc, 1.0)))
        else:
            start_err = math.inf
    err_m = np.zeros((T, 6))
    err_c = np.zeros((T, 6, 6))
    mean = np.empty((T, 6))
    cov = np.empty((T, 6, 6))
    mean[pde] = fine["mean"][idx]
    cov[pde] = fine["cov"][idx]
    if not np.all(pde):
        cl = closure(t[~pde])
        mean[~pde], cov[~pde] = cl.mean, cl.cov
    if error_estimate and t_pde.size:
        coarse = _solve_pde(params, g, tau, t_start, m_s, P_s, t_pde, degree_coarse, rtol,
                            None, max_nfev, partial)
        nc = coarse["n_done"]
        rows = np.nonzero(pde)[0]
        err_m[rows[:nc]] += np.abs(coarse["mean"] - mean[rows[:nc]])
        err_c[rows[:nc]] += np.abs(coarse["cov"] - cov[rows[:nc]])
        err_m[rows[nc:]] = math.inf  # the coarse run failed first: no estimate there
        err_c[rows[nc:]] = math.inf
    else:
        degree_coarse = 0
    sd = np.sqrt(np.abs(np.diagonal(cov, axis1=-2, axis2=-1)))
    err_c += start_err * sd[:, :, None] * sd[:, None, :] + 10 * rtol * np.abs(cov)
    err_m += start_err * sd + 10 * rtol * np.abs(mean)
    ng = grid_points
    dens = np.zeros((T, ng, ng, ng))
    cm = np.zeros((T, 3, ng, ng, ng))
    sp = np.zeros((T, ng, ng, ng), dtype=bool)
    if ng:
        dens[pde], cm[pde], sp[pde] = (fine["density"][idx], fine["cond_mean"][idx],
                                       fine["support"][idx])
    fm = np.zeros((T, 3))
    fL = np.zeros((T, 3, 3))
    fm[pde], fL[pde] = fine["frame_mean"][idx], fine["frame_chol"][idx]
    fm[~pde] = mean[~pde, 3:]
    ms = np.ones(T)
    ms[pde] = fine["mass"][idx]
    tail = np.zeros(T)
    tail[pde] = fine["tail"][idx]
    return FokkerPlanckSolution(
        times=t, mean=mean, cov=cov, second_order=True, rtol=rtol, atol=0.0,
        nfev=int(fine["nfev"]), error_mean=err_m, error_cov=err_c, mass=ms,
        xi=grid if grid is not None else np.zeros(0), frame_mean=fm, frame_chol=fL,
        density=dens, cond_mean=cm, support=sp, t0=t_start, degree=degree,
        degree_coarse=degree_coarse, start_error=start_err, from_pde=pde, tail=tail,
        n_modes=int(fine["size"]))


def _int_at_least(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _closure_solution(cl: MomentSolution, degree: int) -> FokkerPlanckSolution:
    """The exact answer when ω is deterministic (point start, g_ω = 0): the closure."""
    T = cl.times.size
    return FokkerPlanckSolution(
        times=cl.times, mean=cl.mean, cov=cl.cov, second_order=True, rtol=cl.rtol,
        atol=cl.atol, nfev=cl.nfev, error_mean=np.zeros((T, 6)),
        error_cov=np.zeros((T, 6, 6)), mass=np.ones(T), frame_mean=cl.mean[:, 3:].copy(),
        frame_chol=np.zeros((T, 3, 3)), t0=0.0, degree=degree, degree_coarse=0,
        start_error=0.0, from_pde=np.zeros(T, dtype=bool), tail=np.zeros(T))
