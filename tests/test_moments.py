"""The Gaussian-closure moment predictor (auv_gym.moments, eq. 5–8) against its oracles.

Oracles, none produced by the code under test: the exact identities of SPEC §1, an
independent ODE solve of the drift, a closed form derived by hand (Airy functions), and
Monte Carlo with its standard error. Run ``python tests/test_moments.py`` for the
predictor-vs-Monte-Carlo table of the report (paper-low, paper-high, 10× paper-high).
"""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.special import airy

from auv_gym.dynamics import (
    PAPER_VEHICLE,
    PAPER_X0,
    VehicleParams,
    drift,
    invariants,
    jacobian,
)
from auv_gym.integrators import simulate
from auv_gym.moments import (
    moment_rhs,
    pack,
    predict,
    propagate_moments,
    unpack,
)
from auv_gym.noise import (
    NOISE_FREE,
    PAPER_HIGH,
    PAPER_LOW,
    ROUGH_SEA,
    AdditiveNoise,
    ForceProportionalNoise,
    diffusion_cov,
)

V = PAPER_VEHICLE
TAU0 = np.zeros(6)
T100 = np.linspace(0.0, 100.0, 101)


# --------------------------------------------------------------- exact identities


@pytest.mark.parametrize("noise", [PAPER_LOW, PAPER_HIGH, ROUGH_SEA], ids=lambda n: str(n.gamma[0]))
def test_exact_identities_of_spec_1_hold_to_ode_tolerance(noise: AdditiveNoise) -> None:
    # With tau = 0 and additive noise, L'|v|² = Σ g1..3², L'(Σ I_i² ω_i²) = Σ I_i² g² and
    # L'(Σ I_i ω_i²) = Σ I_i g²: the cubic terms of L'φ cancel *as polynomials*
    # (v·(v×ω) = 0; Σ I_i² ω_i c_i ω_j ω_k and Σ I_i ω_i c_i ω_j ω_k vanish by the form of
    # c_i). Since the closure computes d/dt E[φ] = E_G[L'φ] for every quadratic φ and
    # L'φ here is a constant, no third central moment ever enters: the identities hold
    # exactly for the Gaussian-closure moments, not only for the SDE.
    sol = predict(V, noise, PAPER_X0, TAU0, T100)
    g2 = np.asarray(noise.gamma) ** 2
    inv0 = invariants(PAPER_X0, V)
    I = V.inertia
    got = sol.expected_invariants(V)
    want = {
        "speed_sq": inv0["speed_sq"] + g2[:3].sum() * T100,
        "angmom_sq": inv0["angmom_sq"] + (I**2 * g2[3:]).sum() * T100,
        "energy2": inv0["energy2"] + (I * g2[3:]).sum() * T100,
    }
    for key in want:
        np.testing.assert_allclose(got[key], want[key], rtol=1e-8, atol=0, err_msg=key)
    # The noise part of E|v|² alone (|v0|² is 3 orders larger at paper-low).
    np.testing.assert_allclose(got["speed_sq"] - inv0["speed_sq"], g2[:3].sum() * T100,
                               rtol=1e-5, atol=1e-15)


def test_noise_free_mean_is_the_deterministic_ode_and_P_stays_zero() -> None:
    sol = predict(V, NOISE_FREE, PAPER_X0, TAU0, T100)
    assert np.all(sol.cov == 0.0)
    tau = np.array([3.0, -2.0, 1.0, 0.1, -0.05, 0.02])
    sol_f = predict(V, NOISE_FREE, PAPER_X0, tau, T100)
    assert np.all(sol_f.cov == 0.0)
    for s, tt in ((sol, TAU0), (sol_f, tau)):
        ref = solve_ivp(lambda _t, x, tt=tt: drift(x, tt, V), (0.0, 100.0), PAPER_X0,
                        method="LSODA", jac=lambda _t, x: jacobian(x, V), t_eval=T100,
                        rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(s.mean, ref.y.T, rtol=0, atol=1e-8 * np.max(np.abs(ref.y)))
    # Noise-free and force-free: |v|, |Iω| and ωᵀIω are conserved.
    inv = invariants(sol.mean, V)
    inv0 = invariants(PAPER_X0, V)
    for key in inv:
        np.testing.assert_allclose(inv[key], inv0[key], rtol=1e-8)


# --------------------------------------------------------- closed form (by hand)


@pytest.mark.parametrize(
    ("u0", "X", "gamma"),
    [
        (1.0, 0.0, (1e-3, 2e-3, 3e-3, 4e-3, 1e-2, 2e-2)),
        (1.0, 0.0, (0.0, 0.0, 0.0, 1e-4, 1e-4, 1e-4)),  # tiny noise: linear regime
        (0.0, 5.0, (1e-3, 2e-3, 3e-3, 1e-3, 2e-3, 4e-3)),  # x0 = 0, a constant surge force
    ],
)
def test_closed_form_with_zero_mean_angular_velocity(
    u0: float, X: float, gamma: tuple[float, ...]
) -> None:
    """x0 = (u0, 0, 0, 0, 0, 0), tau = (X, 0, 0, 0, 0, 0): derived by hand from eq. 5a/5b.

    With <ω> = 0, J = [[0, [<v>]×], [0, 0]] and the Hessian correction of <ω>
    (c4 P56, c5 P46, c6 P45) vanishes while P_ωω = diag(d4, d5, d6) t stays diagonal
    (d_i = g_i²), so <ω> ≡ 0 exactly. With <v> = u e1: dP_{v2ω3}/dt = -u d6 t,
    dP_{v3ω2}/dt = u d5 t and du/dt = X/m + P_{v2ω3} - P_{v3ω2}, hence u'' = -k t u with
    k = d5 + d6 (Airy's equation): u = α Ai(-κt) + β Bi(-κt), κ = k^{1/3}, with
    u(0) = u0, u'(0) = X/m. Then P_{v2ω3} = (d6/k)(u' - X/m),
    P_{v3ω2} = -(d5/k)(u' - X/m), and dP22/dt = d2 - 2u P_{v2ω3} integrates to
    P22 = d2 t + (d6/k)(u0² - u² + 2 (X/m) ∫u), likewise P33 with d5; P11 = d1 t;
    every other entry stays 0. For tiny noise, u ≈ u0 + (X/m) t and
    P22 ≈ d2 t + d6 ∫ (2 u(s) ∫_0^s u) ds: the linear-Gaussian result.
    """
    d = np.asarray(gamma) ** 2
    k = d[4] + d[5]
    kappa = k ** (1.0 / 3.0)
    f = X / V.mass
    t = np.linspace(0.0, 100.0, 41)
    _, aip0, _, bip0 = airy(0.0)
    ai0, bi0 = airy(0.0)[0], airy(0.0)[2]
    # u(0) = α Ai(0) + β Bi(0) = u0, u'(0) = -κ (α Ai'(0) + β Bi'(0)) = X/m.
    alpha, beta = np.linalg.solve([[ai0, bi0], [-kappa * aip0, -kappa * bip0]], [u0, f])
    ai, aip, bi, bip = airy(-kappa * t)
    u = alpha * ai + beta * bi
    du = -kappa * (alpha * aip + beta * bip)
    def u_of(s: float) -> float:
        a_s = airy(-kappa * s)
        return float(alpha * a_s[0] + beta * a_s[2])

    # ∫_0^t u by adaptive quadrature (scipy's itairy is only good to ~1e-8).
    pieces = [quad(u_of, a, b, epsabs=0.0, epsrel=1e-13)[0] for a, b in itertools.pairwise(t)]
    int_u = np.concatenate([[0.0], np.cumsum(pieces)])
    want_mean = np.zeros((t.size, 6))
    want_mean[:, 0] = u
    want_P = np.zeros((t.size, 6, 6))
    for i in (0, 3, 4, 5):
        want_P[:, i, i] = d[i] * t
    growth = u0**2 - u**2 + 2.0 * f * int_u
    want_P[:, 1, 1] = d[1] * t + d[5] / k * growth
    want_P[:, 2, 2] = d[2] * t + d[4] / k * growth
    want_P[:, 1, 5] = want_P[:, 5, 1] = d[5] / k * (du - f)
    want_P[:, 2, 4] = want_P[:, 4, 2] = -d[4] / k * (du - f)

    x0 = np.array([u0, 0, 0, 0, 0, 0.0])
    tau = np.array([X, 0, 0, 0, 0, 0.0])
    sol = predict(V, AdditiveNoise(gamma), x0, tau, t)
    np.testing.assert_allclose(sol.mean, want_mean, rtol=0, atol=1e-8 * np.max(np.abs(u)))
    scale = np.max(np.abs(want_P))
    np.testing.assert_allclose(sol.cov, want_P, rtol=0, atol=1e-8 * scale)
    if gamma[5] == 2e-2:
        assert np.min(u) < 0.0  # the Airy regime: far from the linear-Gaussian one
    elif u0 == 1.0:
        assert np.min(u) > 0.99


# ------------------------------------------------------------------ PSD, symmetry


@pytest.mark.parametrize("noise", [PAPER_HIGH, ROUGH_SEA], ids=["paper-high", "10x"])
def test_P_symmetric_psd_along_the_whole_solution(noise: AdditiveNoise) -> None:
    t = np.linspace(0.0, 100.0, 401)
    sol = predict(V, noise, PAPER_X0, TAU0, t)
    assert np.array_equal(sol.cov, np.swapaxes(sol.cov, 1, 2))
    lam = sol.min_eigenvalue()
    assert np.all(lam >= -sol.psd_tolerance())
    # Not merely PSD: with full-rank noise P(t) is positive definite for t > 0, and its
    # smallest eigenvalue is at least of order min(g²)·t at the start.
    assert np.all(lam[1:] > 0)
    # From a non-zero PSD P0 (rank 2) as well.
    rng = np.random.default_rng(3)
    A = rng.normal(0, 0.01, (6, 2))
    sol0 = predict(V, noise, PAPER_X0, TAU0, t, P0=A @ A.T)
    assert np.all(sol0.min_eigenvalue() >= -sol0.psd_tolerance())
    np.testing.assert_allclose(sol0.cov[0], A @ A.T, atol=1e-18)


# ------------------------------------------------------------------- Monte Carlo


def _z_scores(mc, sol, k: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance z-scores of MC against the predictor at output index k.

    SE of the mean: sqrt(P_ii / n); SE of the sample covariance of a Gaussian:
    sqrt((P_ii P_jj + P_ij²) / (n - 1)).
    """
    Pp = sol.cov[k]
    d = np.diag(Pp)
    z_mean = (mc.mean[k] - sol.mean[k]) / np.sqrt(d / n)
    z_cov = (mc.cov[k] - Pp) / np.sqrt((np.outer(d, d) + Pp**2) / (n - 1))
    return z_mean, z_cov


def test_agrees_with_monte_carlo_at_low_noise() -> None:
    n = 10_000
    # Paper-low up to 100 s, paper-high up to 50 s: the closure's departure there is
    # far below the Monte Carlo standard error (measured: var ratios within ±2% at
    # 2·10⁴ paths, |z| < 2.3). SRA1 at dt = 0.02 (weak bias O(dt²), checked against
    # dt = 0.005 to be within the standard error).
    for noise, times in ((PAPER_LOW, [25.0, 50.0, 100.0]), (PAPER_HIGH, [25.0, 50.0])):
        mc = simulate(V, noise, PAPER_X0, TAU0, times, n, dt=0.02, scheme="sra", seed=11)
        sol = predict(V, noise, PAPER_X0, TAU0, times)
        for k in range(len(times)):
            z_mean, z_cov = _z_scores(mc, sol, k, n)
            assert np.max(np.abs(z_mean)) < 4.5, (noise.gamma, times[k], z_mean)
            assert np.max(np.abs(z_cov)) < 4.5, (noise.gamma, times[k], z_cov)


def test_gaussian_closure_departs_from_monte_carlo_at_high_noise() -> None:
    """10× paper-high, 50–100 s: the departure is real, detectable, and bounded.

    Measured (2·10⁴ paths, SRA1 at dt = 0.02 and 0.005 alike): the linear-velocity means
    miss by up to 0.1 standard deviations (z ≈ 14) from t = 50 s, the variances by up to
    ±10% at t = 100 s (Monte Carlo relative to the predictor: P11 −7..−9%, P33 +9%,
    P44 +10%); the angular-velocity means agree.
    The cause: the angular spread (σ_ω ≈ 0.1 rad/s) integrates to a random rotation of
    the velocity of order 1 rad, which no Gaussian captures. (At paper-high the same
    mechanism gives Monte Carlo P22 +10%, P33 −6% at t = 100 s.)
    """
    n = 10_000
    times = [50.0, 100.0]
    mc = simulate(V, ROUGH_SEA, PAPER_X0, TAU0, times, n, dt=0.02, scheme="sra", seed=12)
    sol = predict(V, ROUGH_SEA, PAPER_X0, TAU0, times)
    zm50, _ = _z_scores(mc, sol, 0, n)
    zm100, zc100 = _z_scores(mc, sol, 1, n)
    # Detectable: the velocity mean at 50 s and the covariance at 100 s.
    assert np.max(np.abs(zm50[:3])) > 6.0
    assert np.max(np.abs(zc100)) > 5.0
    # Bounded: mean off by < 0.25 sd, variances within 25%; angular means still agree.
    for k in range(2):
        sd = np.sqrt(np.diag(sol.cov[k]))
        assert np.max(np.abs(mc.mean[k] - sol.mean[k]) / sd) < 0.25
        ratio = np.diag(mc.cov[k]) / np.diag(sol.cov[k])
        assert np.all((ratio > 0.8) & (ratio < 1.25)), ratio
    assert np.max(np.abs(zm50[3:])) < 4.5 and np.max(np.abs(zm100[3:])) < 4.5


# --------------------------------------------------- moment_rhs, propagate, input


def test_moment_rhs_is_batched_and_first_order_drops_the_hessian_term() -> None:
    rng = np.random.default_rng(0)
    means = rng.normal(0, 0.3, (4, 6))
    A = rng.normal(0, 0.05, (4, 6, 6))
    Ps = A @ np.swapaxes(A, 1, 2)
    taus = rng.normal(0, 1, (4, 6))
    noise = ForceProportionalNoise((0.1, 0.2, 0.1, 0.3, 0.1, 0.2))
    dm, dP = moment_rhs(means, Ps, taus, V, noise)
    assert dm.shape == (4, 6) and dP.shape == (4, 6, 6)
    for i in range(4):
        dmi, dPi = moment_rhs(means[i], Ps[i], taus[i], V, noise)
        np.testing.assert_allclose(dm[i], dmi, rtol=1e-14)
        np.testing.assert_allclose(dP[i], dPi, rtol=1e-14)
    assert np.array_equal(dP, np.swapaxes(dP, 1, 2))
    dm1, dP1 = moment_rhs(means, Ps, taus, V, noise, second_order=False)
    np.testing.assert_array_equal(dP1, dP)
    c = V.inertia_terms
    corr = np.stack([Ps[:, 1, 5] - Ps[:, 2, 4], Ps[:, 2, 3] - Ps[:, 0, 5],
                     Ps[:, 0, 4] - Ps[:, 1, 3], c[0] * Ps[:, 4, 5], c[1] * Ps[:, 3, 5],
                     c[2] * Ps[:, 3, 4]], axis=-1)  # eq. 7's P-terms
    np.testing.assert_allclose(dm - dm1, corr, rtol=1e-12, atol=1e-18)


def test_compiled_kernel_equals_moment_rhs() -> None:
    # predict/propagate_moments evaluate 5a/5b from term tables read off the Hessian
    # (numba); moment_rhs uses dynamics.drift/jacobian/hessian. Same numbers.
    from auv_gym.dynamics import hessian
    from auv_gym.moments import _rhs_flat_nb, _rhs_flat_np, _term_tables

    rng = np.random.default_rng(5)
    params = VehicleParams(80.0, 3.0, 4.0, 5.5)
    ps, qs, ks = _term_tables(params)
    for second_order in (True, False):
        for _ in range(5):
            m = rng.normal(0, 0.5, 6)
            A = rng.normal(0, 0.1, (6, 6))
            P = A @ A.T
            tau = rng.normal(0, 3, 6)
            noise = ForceProportionalNoise(tuple(rng.uniform(0, 0.3, 6)))
            got = _rhs_flat_nb(pack(m, P), tau * params.input_scale,
                               diffusion_cov(noise, tau, params), ps, qs, ks, second_order)
            dm, dP = moment_rhs(m, P, tau, params, noise, second_order)
            np.testing.assert_allclose(got, pack(dm, dP), rtol=1e-13, atol=1e-15)
            H = hessian(params)  # predict's numpy right-hand side (no numba)
            flat = _rhs_flat_np(H.reshape(6, -1), H.reshape(-1, 6), tau * params.input_scale,
                                diffusion_cov(noise, tau, params), second_order)
            np.testing.assert_allclose(flat(0.0, pack(m, P)), pack(dm, dP), rtol=1e-13,
                                       atol=1e-15)


def test_predict_gives_up_instead_of_running_for_hours() -> None:
    with pytest.raises(RuntimeError, match="gave up after 50 evaluations"):
        predict(V, PAPER_LOW, PAPER_X0, TAU0, [100.0], max_nfev=50)
    with pytest.raises(ValueError, match="max_nfev"):
        predict(V, PAPER_LOW, PAPER_X0, TAU0, [1.0], max_nfev=0)


def test_pack_unpack_roundtrip() -> None:
    rng = np.random.default_rng(1)
    A = rng.normal(size=(3, 6, 6))
    P = A + np.swapaxes(A, 1, 2)
    m = rng.normal(size=(3, 6))
    y = pack(m, P)
    assert y.shape == (3, 27)
    m2, P2 = unpack(y)
    np.testing.assert_array_equal(m2, m)
    np.testing.assert_array_equal(P2, P)


@pytest.mark.parametrize("noise", [PAPER_HIGH, ROUGH_SEA], ids=["paper-high", "10x"])
def test_propagate_moments_matches_predict(noise: AdditiveNoise) -> None:
    # The EKF's use: many short steps (50 Hz gyro) — and one long step.
    tau = np.array([1.0, 0.0, 0.0, 0.0, 0.02, 0.0])
    sol = predict(V, noise, PAPER_X0, tau, [10.0], rtol=1e-12, atol=1e-16)
    m, P = PAPER_X0.copy(), np.zeros((6, 6))
    for _ in range(500):
        m, P = propagate_moments(m, P, tau, 0.02, V, noise)
    scale_m, scale_P = np.max(np.abs(sol.mean[-1])), np.max(np.abs(sol.cov[-1]))
    assert np.max(np.abs(m - sol.mean[-1])) < 1e-9 * scale_m
    assert np.max(np.abs(P - sol.cov[-1])) < 1e-9 * scale_P
    m1, P1 = propagate_moments(PAPER_X0, np.zeros((6, 6)), tau, 10.0, V, noise)
    assert np.max(np.abs(m1 - sol.mean[-1])) < 1e-7 * scale_m
    assert np.max(np.abs(P1 - sol.cov[-1])) < 1e-7 * scale_P
    _, P2 = propagate_moments(PAPER_X0, np.zeros((6, 6)), tau, 10.0, V, noise,
                              method="dop853")
    assert np.max(np.abs(P2 - sol.cov[-1])) < 1e-8 * scale_P
    # First-order variant: same covariance equation, mean without the P-terms.
    sol1 = predict(V, noise, PAPER_X0, tau, [10.0], second_order=False)
    m3, P3 = propagate_moments(PAPER_X0, np.zeros((6, 6)), tau, 10.0, V, noise,
                               second_order=False)
    assert np.max(np.abs(m3 - sol1.mean[-1])) < 1e-7 * scale_m
    assert np.max(np.abs(P3 - sol1.cov[-1])) < 1e-7 * scale_P


def test_propagate_moments_batched_rows_equal_single_calls() -> None:
    rng = np.random.default_rng(2)
    means = PAPER_X0 + rng.normal(0, 0.1, (3, 6))
    A = rng.normal(0, 0.01, (3, 6, 6))
    Ps = A @ np.swapaxes(A, 1, 2)
    mb, Pb = propagate_moments(means, Ps, TAU0, 0.5, V, PAPER_HIGH)
    for i in range(3):
        ref = predict(V, PAPER_HIGH, means[i], TAU0, [0.5], P0=Ps[i])
        assert np.max(np.abs(mb[i] - ref.mean[-1])) < 1e-8 * np.max(np.abs(ref.mean[-1]))
        assert np.max(np.abs(Pb[i] - ref.cov[-1])) < 1e-7 * np.max(np.abs(ref.cov[-1]))
    m0, P0 = propagate_moments(means, Ps, TAU0, 0.0, V, PAPER_HIGH)
    np.testing.assert_array_equal(m0, means)
    np.testing.assert_allclose(P0, Ps)


def test_predict_output_times_and_force_proportional_noise() -> None:
    # Duplicated and zero times are allowed; t = 0 returns the initial moments.
    sol = predict(V, PAPER_LOW, PAPER_X0, TAU0, [0.0, 5.0, 5.0, 20.0])
    assert sol.mean.shape == (4, 6) and sol.cov.shape == (4, 6, 6)
    np.testing.assert_array_equal(sol.mean[0], PAPER_X0)
    np.testing.assert_array_equal(sol.mean[1], sol.mean[2])
    only0 = predict(V, PAPER_LOW, PAPER_X0, TAU0, [0.0])
    assert np.all(only0.cov == 0)
    # Force-proportional noise: b = diag(g_rel |tau| / (m, m, m, Ix, Iy, Iz)) enters as
    # the equivalent additive noise with those intensities (constant tau).
    tau = np.array([5.0, -3.0, 2.0, 0.2, 0.1, -0.3])
    rel = (0.1, 0.2, 0.3, 0.1, 0.2, 0.3)
    fp = predict(V, ForceProportionalNoise(rel), PAPER_X0, tau, [10.0])
    gam = tuple(np.asarray(rel) * np.abs(tau) * V.input_scale)
    add = predict(V, AdditiveNoise(gam), PAPER_X0, tau, [10.0])
    np.testing.assert_allclose(fp.cov, add.cov, rtol=1e-12, atol=1e-20)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"times": [-1.0, 2.0]}, "times"),
        ({"times": [2.0, 1.0]}, "times"),
        ({"times": [0.0, np.nan]}, "times"),
        ({"times": [[1.0]]}, "times"),
        ({"times": []}, "times"),
        ({"x0": [0.0] * 5}, "x0"),
        ({"x0": [np.inf] + [0.0] * 5}, "x0"),
        ({"tau": [0.0] * 7}, "tau"),
        ({"P0": np.eye(5)}, "P0"),
        ({"P0": -np.eye(6)}, "P0"),
        ({"P0": np.triu(np.ones((6, 6)))}, "P0"),
        ({"rtol": -1.0}, "rtol"),
    ],
)
def test_predict_rejects_bad_input_naming_the_parameter(kwargs: dict, name: str) -> None:
    args = {"params": V, "noise": PAPER_LOW, "x0": PAPER_X0, "tau": TAU0, "times": [1.0]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        predict(**args)


def test_propagate_moments_rejects_bad_input() -> None:
    P = np.zeros((6, 6))
    with pytest.raises(ValueError, match="duration"):
        propagate_moments(PAPER_X0, P, TAU0, -0.1, V, PAPER_LOW)
    with pytest.raises(ValueError, match="P must have shape"):
        propagate_moments(PAPER_X0, np.zeros((5, 5)), TAU0, 0.1, V, PAPER_LOW)
    with pytest.raises(ValueError, match="method"):
        propagate_moments(PAPER_X0, P, TAU0, 0.1, V, PAPER_LOW, method="euler")
    with pytest.raises(ValueError, match="finite"):
        propagate_moments(PAPER_X0 * np.nan, P, TAU0, 0.1, V, PAPER_LOW)


def test_other_vehicle_and_second_order_flag_changes_only_the_mean() -> None:
    params = VehicleParams(50.0, 2.0, 3.0, 4.0)
    a = predict(params, ROUGH_SEA, PAPER_X0, TAU0, [20.0])
    b = predict(params, ROUGH_SEA, PAPER_X0, TAU0, [20.0], second_order=False)
    assert a.second_order and not b.second_order
    # The mean correction is O(P) and visible at this noise level ...
    assert np.max(np.abs(a.mean - b.mean)) > 1e-4
    # ... and it feeds back into P only through J(<x>): a small but non-zero change.
    assert 0 < np.max(np.abs(a.cov - b.cov)) < 0.1 * np.max(np.abs(a.cov))


# ------------------------------------------------------------------------- report


def report(n: int = 20_000, dt: float = 0.01) -> None:  # pragma: no cover
    """Print predictor vs Monte Carlo at t = 25..100 s for the three noise levels."""
    times = [25.0, 50.0, 75.0, 100.0]
    np.set_printoptions(linewidth=160)
    print(f"Monte Carlo: {n} paths, SRA1, dt = {dt}; paper vehicle and x0, tau = 0")
    for name, noise in (("paper-low", PAPER_LOW), ("paper-high", PAPER_HIGH),
                        ("10x paper-high", ROUGH_SEA)):
        mc = simulate(V, noise, PAPER_X0, TAU0, times, n, dt=dt, scheme="sra", seed=2026)
        sol = predict(V, noise, PAPER_X0, TAU0, times)
        print(f"== {name}")
        for k, t in enumerate(times):
            z_mean, z_cov = _z_scores(mc, sol, k, n)
            ratio = np.diag(mc.cov[k]) / np.diag(sol.cov[k])
            diag_pred = "  ".join(f"{v:.4e}" for v in np.diag(sol.cov[k])[:3])
            diag_mc = "  ".join(f"{v:.4e}" for v in np.diag(mc.cov[k])[:3])
            print(f"  t = {t:5.0f}  P11 P22 P33 predictor {diag_pred}; MC {diag_mc}")
            print(f"           var ratio MC/predictor {np.array2string(ratio, precision=3)}"
                  f" (SE {np.sqrt(2 / (n - 1)):.3f})")
            print(f"           mean z {np.array2string(z_mean, precision=1)}; "
                  f"max |z| of the 21 covariances {np.max(np.abs(z_cov)):.1f}")


if __name__ == "__main__":  # pragma: no cover
    report(*(int(a) if i == 0 else float(a) for i, a in enumerate(sys.argv[1:])))
