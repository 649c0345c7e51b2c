"""Exact moments from the Fokker–Planck equation, with no closure (SPEC §8).

The 6-D Fokker–Planck equation of the SDE (eq. 3) reduces exactly to ten linear PDEs on
the 3-D angular-velocity space, because the linear-velocity drift is affine in v given ω
(SPEC §8): with ``L u = -∇·(c u) + ½ Σ_j g_{3+j}² ∂²u/∂ω_j²``,

    ∂f/∂t = L f                                                          (§8, 1 field)
    ∂μ/∂t = L μ + (F/m) f - [ω]× μ                                        (§8, 3 fields)
    ∂S/∂t = L S + (F/m) μᵀ + μ (F/m)ᵀ - [ω]× S + S [ω]× + diag(g_v²) f     (§8, 6 fields)

for ``f = ∫ p dv``, ``μ = ∫ v p dv``, ``S = ∫ v vᵀ p dv``; the 6-D mean and 6×6
covariance follow by quadrature (``E[ω] = ∫ ω f``, ``E[v] = ∫ μ``, ``E[v vᵀ] = ∫ S``,
``E[v ωᵀ] = ∫ μ ωᵀ``). This package solves them; :func:`predict` returns a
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

from auv_gym.fokker_planck.solve import (
    DEFAULT_DEGREE,
    DEFAULT_GRID_POINTS,
    DEFAULT_T0,
    FokkerPlanckSolution,
    predict,
)

__all__ = ["DEFAULT_DEGREE", "DEFAULT_GRID_POINTS", "DEFAULT_T0", "FokkerPlanckSolution",
           "predict"]
