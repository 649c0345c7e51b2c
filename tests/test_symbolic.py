"""The symbolic derivation (auv_gym.symbolic) against the numeric predictor and the paper."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from auv_gym import symbolic as S
from auv_gym.dynamics import VehicleParams
from auv_gym.moments import moment_rhs
from auv_gym.noise import AdditiveNoise, ForceProportionalNoise


def _random_case(rng: np.random.Generator):
    # Inertias that satisfy the triangle inequality, a mass, a state, a PSD covariance.
    inertia = rng.uniform(1.0, 10.0, 3)
    while max(inertia) > sum(inertia) - max(inertia):
        inertia = rng.uniform(1.0, 10.0, 3)
    params = VehicleParams(rng.uniform(10.0, 300.0), *inertia)
    mean = rng.normal(0.0, 0.5, 6)
    A = rng.normal(0.0, 0.1, (6, 6))
    P = A @ A.T
    tau = rng.normal(0.0, 5.0, 6)
    gamma = rng.uniform(0.0, 0.05, 6)
    return params, mean, P, tau, gamma


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("force_proportional", [False, True])
def test_derived_equations_equal_numeric_moment_rhs(force_proportional: bool) -> None:
    f = S.lambdify_moment_equations(force_proportional)
    rng = np.random.default_rng(7 + force_proportional)
    for _ in range(20):
        params, mean, P, tau, gamma = _random_case(rng)
        noise = ForceProportionalNoise(tuple(gamma)) if force_proportional else (
            AdditiveNoise(tuple(gamma)))
        dm_sym, dP_sym = f(mean, P, tau, params, gamma)
        dm_num, dP_num = moment_rhs(mean, P, tau, params, noise)
        assert _rel_err(dm_sym, dm_num) < 1e-12
        assert _rel_err(dP_sym, dP_num) < 1e-12
        # The first-order variant differs exactly by the Hessian correction, which the
        # derivation produces as the P-terms of d<x>/dt.
        dm_first, _ = moment_rhs(mean, P, tau, params, noise, second_order=False)
        dm_sym0, _ = f(mean, np.zeros((6, 6)), tau, params, gamma)
        assert _rel_err(dm_first, dm_sym0) < 1e-12


def test_mean_equation_needs_no_closure_covariance_needs_third_moments() -> None:
    # L' x_i = a_i is quadratic: E[a_i] involves raw moments of order <= 2 only (eq. 5a
    # is exact). L'(x_i x_j) is cubic: the hierarchy needs third moments (the closure).
    def orders(expr: sp.Expr) -> set[int]:
        return {s.name.count("x") for s in expr.free_symbols if s.name.startswith("E[")}

    for i in range(6):
        assert max(orders(S.expectation(S.backward_operator(S.X_VARS[i])))) == 2
    eqs = S.derive_moment_equations()
    assert max(orders(eqs.dsecond_raw[0, 0])) == 3
    # No raw moments survive the closure.
    for expr in (*eqs.dmean, *eqs.dcov):
        assert not orders(expr)


def test_isserlis_textbook_formulas() -> None:
    mu, P = S.MU, S.P
    assert sp.expand(S.isserlis([0, 1, 2]) - (mu[0] * mu[1] * mu[2] + mu[0] * P(1, 2)
                                              + mu[1] * P(0, 2) + mu[2] * P(0, 1))) == 0
    zero_mean = {m: 0 for m in mu}
    four = S.isserlis([0, 1, 2, 3]).xreplace(zero_mean)
    assert sp.expand(four - (P(0, 1) * P(2, 3) + P(0, 2) * P(1, 3) + P(0, 3) * P(1, 2))) == 0
    # E[x^4] of a centred Gaussian is 3 σ⁴.
    assert sp.expand(S.isserlis([4, 4, 4, 4]).xreplace(zero_mean) - 3 * P(4, 4) ** 2) == 0


def test_paper_eq7_with_A6_corrected_equals_derivation() -> None:
    eqs = S.derive_moment_equations()
    printed = list(S.paper_eq7())
    N = S.TAU[5]
    corrected = [*printed[:5], printed[5] - N / S.Ix + N / S.Iz]
    for i in range(6):
        assert sp.simplify(corrected[i] - eqs.dmean[i]) == 0
    # As printed, A6 differs by exactly N/Ix - N/Iz (erratum 1), and nothing else does.
    assert sp.simplify(printed[5] - eqs.dmean[5] - (N / S.Ix - N / S.Iz)) == 0


def test_paper_eq8_diagonal_equals_derivation() -> None:
    eqs = S.derive_moment_equations()
    for i, printed in enumerate(S.paper_eq8()):
        assert sp.simplify(printed - eqs.dcov[i, i]) == 0


def test_comparison_detects_the_errata_and_only_them() -> None:
    comp = S.compare_with_paper()
    eq7 = {c.entry: c.agrees for c in comp if c.equation == "eq. 7"}
    assert eq7 == {"A1": True, "A2": True, "A3": True, "A4": True, "A5": True, "A6": False}
    eq8 = {c.entry: c.agrees for c in comp if c.equation == "eq. 8"}
    assert len(eq8) == 21
    assert all(eq8[f"B{i}{i}"] for i in range(1, 7))
    assert sum(v is None for v in eq8.values()) == 15  # erratum 3: off-diagonals missing
    text = S.render_comparison()
    assert "A6: DIFFERS: printed has N/Ix where the derivation has N/Iz" in text
    assert "erratum 1" in text and "erratum 3" in text and "erratum 2" in text


def test_off_diagonal_covariance_equations_have_no_noise_terms() -> None:
    # Erratum 2: b = diag(g) gives b bᵀ = diag(g²); no g_i g_j enters dP_ij/dt.
    eqs = S.derive_moment_equations()
    g = set(S.GAMMA)
    for i in range(6):
        for j in range(6):
            free = eqs.dcov[i, j].free_symbols & g
            assert free == ({S.GAMMA[i]} if i == j else set())
    assert (S.diffusion_symbolic() * S.diffusion_symbolic().T).is_diagonal()
    # The paper's printed mixed terms: index pairs that disagree are reported.
    findings = S.mixed_term_findings()
    assert "contain no noise term" in findings[0]
    assert "g4g6 ∂x3∂x6" in findings[1] and "g3g4 ∂x3∂x6" in findings[2]


def test_fokker_planck_is_the_adjoint_and_the_drift_is_divergence_free() -> None:
    assert S.divergence() == 0
    p = sp.Function("p")(*S.X_VARS)
    phi = sp.Function("phi")(*S.X_VARS)
    Lp = S.fokker_planck(p)
    # Divergence-free drift: L p = -a·∇p + ½ Σ g² ∂²p (SPEC §1).
    assert sp.expand(Lp - S.fokker_planck_reduced(p)) == 0
    # Green's identity φ L p - p L'φ = ∇·F (so <φ, Lp> = <L'φ, p>, eq. A.1), with
    # F_i = -a_i p φ + ½ g_i² (φ ∂_i p - p ∂_i φ).
    a = S.drift_symbolic()
    flux_div = sum(
        sp.diff(-a[i] * p * phi + S.GAMMA[i] ** 2 / 2
                * (phi * sp.diff(p, S.X_VARS[i]) - p * sp.diff(phi, S.X_VARS[i])),
                S.X_VARS[i])
        for i in range(6))
    assert sp.expand(phi * Lp - p * S.backward_operator(phi) - flux_div) == 0


def test_rendered_equations_show_the_corrected_terms() -> None:
    text = S.render_equations("all")
    assert "d<x6>/dt = N/Iz + (Ix - Iy)/Iz*(<x4>*<x5> + P45)" in text
    assert "dP11/dt = 2*(P12*<x6> - P13*<x5> - P15*<x3> + P16*<x2>) + g1^2" in text
    assert "N/Ix" not in text
    assert sum(line.strip().startswith("dP") for line in text.splitlines()) == 21
    tex = S.render_equations("mean", latex=True)
    assert r"\frac{N}{I_z}" in tex and "dP" not in tex
    with pytest.raises(ValueError, match="which"):
        S.render_equations("bogus")
    # The rendered text parses back to the derived expressions (no term lost in printing).
    eqs = S.derive_moment_equations()
    names = {s.name: s for s in (*S.MU, *S.P_UPPER, *S.GAMMA, *S.TAU, *S.PARAMS)}
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("dP"):
            continue
        lhs, rhs = line.split(" = ")
        i, j = int(lhs[2]) - 1, int(lhs[3]) - 1
        src = rhs.replace("^", "**")
        for k in range(6, 0, -1):
            src = src.replace(f"<x{k}>", f"mu{k}")
        local = {**names, **{f"mu{k + 1}": S.MU[k] for k in range(6)}}
        assert sp.expand(sp.sympify(src, locals=local) - eqs.dcov[i, j]) == 0
