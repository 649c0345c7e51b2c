"""The exact Fokker–Planck moment solver (SPEC §8) against oracles it does not produce.

Oracles: the exact identities of SPEC §1 on their noise-driven increments; the Gaussian
closure where it is exact (deterministic ω, SPEC §8); convergence in the basis degree
against the solver's own error estimate; the project's Monte Carlo (SRA1) within its
standard error; the issue's independent Rao-Blackwellised Monte Carlo figures for the
closure's error (P22 -8.4%, P33 +7.7% at 100 s with eq. 10).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_gym import fokker_planck as fp
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, VehicleParams
from auv_gym.fokker_planck.basis import HermiteBasis
from auv_gym.integrators import simulate
from auv_gym.moments import predict as closure
from auv_gym.noise import PAPER_HIGH, AdditiveNoise, ForceProportionalNoise

TIMES = [0.0, 25.0, 50.0, 75.0, 100.0]
OTHER = VehicleParams(mass=100.0, Ix=5.0, Iy=5.6, Iz=6.2)
OTHER_X0 = np.array([0.1, -0.05, 0.05, 0.2, 0.15, -0.25])
OTHER_NOISE = AdditiveNoise((3e-3, 5e-3, 1e-3, 1.5e-3, 1e-3, 1.2e-3))


@pytest.fixture(scope="module")
def paper_high() -> fp.FokkerPlanckSolution:
    return fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), TIMES, degree=8)


def _increments(sol, params, noise, x0):
    """(computed, exact) increments of the three SPEC §1 identities at sol.times."""
    t = sol.times
    g = np.asarray(noise.gamma)
    inertia = params.inertia
    got = sol.expected_invariants(params)
    exact = {"speed_sq": (g[:3] ** 2).sum() * t,
             "angmom_sq": (inertia**2 * g[3:] ** 2).sum() * t,
             "energy2": (inertia * g[3:] ** 2).sum() * t}
    start = {"speed_sq": (x0[:3] ** 2).sum(), "angmom_sq": (inertia**2 * x0[3:] ** 2).sum(),
             "energy2": (inertia * x0[3:] ** 2).sum()}
    return {k: (got[k] - start[k], exact[k]) for k in exact}


def test_paper_case_mass_and_identities(paper_high) -> None:
    sol = paper_high
    assert np.all(sol.from_pde[1:]) and sol.t0 == fp.DEFAULT_T0
    np.testing.assert_allclose(sol.mass, 1.0, rtol=0, atol=1e-12)
    for name, (got, want) in _increments(sol, PAPER_VEHICLE, PAPER_HIGH, PAPER_X0).items():
        rel = np.abs(got[1:] / want[1:] - 1.0)
        assert rel.max() < 1e-3, (name, rel)
    # the reported error estimate is small against the 0.1% target, at every time
    rel_err = sol.relative_error_cov()[1:]
    assert rel_err.max() < 1e-4, rel_err.max()


def test_paper_case_closure_error_matches_independent_measurement(paper_high) -> None:
    """The issue's Rao-Blackwellised Monte Carlo (10⁵ ω-paths): closure P22 −8.4% and
    P33 +7.7% at 100 s with eq. (10); its standard error is a few tenths of a percent."""
    cl = closure(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), TIMES)
    rel = np.diagonal(cl.cov[-1]) / np.diagonal(paper_high.cov[-1]) - 1.0
    assert -0.095 < rel[1] < -0.075, rel
    assert 0.067 < rel[2] < 0.087, rel
    # eq. 5a is exact given P, so the closure's means err only through its P: by ~1% of σ
    z = np.abs(cl.mean[-1] - paper_high.mean[-1]) / paper_high.std[-1]
    assert 1e-3 < z.max() < 0.05, z


def test_second_vehicle_identities() -> None:
    sol = fp.predict(OTHER, OTHER_NOISE, OTHER_X0, np.zeros(6), [10.0, 40.0, 100.0],
                     degree=6, error_estimate=False, grid_points=0)
    np.testing.assert_allclose(sol.mass, 1.0, rtol=0, atol=1e-12)
    for name, (got, want) in _increments(sol, OTHER, OTHER_NOISE, OTHER_X0).items():
        rel = np.abs(got / want - 1.0)
        assert rel.max() < 1e-3, (name, rel)


def test_deterministic_omega_limit_is_the_closure() -> None:
    """g_ω = 0: given ω(0) the ω-path is deterministic and v is exactly Gaussian, so as
    P0_ωω → 0 the exact moments approach the closure's (SPEC §8), like P0_ωω."""
    noise = AdditiveNoise((4e-3, 2e-3, 4e-3, 0.0, 0.0, 0.0))
    tau = np.array([1.0, -0.5, 0.3, 0.0, 0.0, 0.0])
    diffs = []
    for eps in (1e-2, 1e-3):
        P0 = np.diag([1e-4, 2e-4, 1e-4, eps**2, eps**2, eps**2])
        sol = fp.predict(PAPER_VEHICLE, noise, PAPER_X0, tau, [10.0, 30.0], P0=P0, degree=6,
                         error_estimate=False, grid_points=0)
        cl = closure(PAPER_VEHICLE, noise, PAPER_X0, tau, [10.0, 30.0], P0=P0)
        sd = np.sqrt(np.diagonal(cl.cov[-1]))
        diffs.append(np.max(np.abs(sol.cov[-1] - cl.cov[-1]) / np.outer(sd, sd)))
    assert diffs[1] < 1e-3, diffs
    assert diffs[1] < diffs[0] / 20, diffs  # ~ eps²: a factor 100 for eps / 10
    # with a point start and g_ω = 0 the solver returns the (then exact) closure
    sol = fp.predict(PAPER_VEHICLE, noise, PAPER_X0, tau, [20.0])
    cl = closure(PAPER_VEHICLE, noise, PAPER_X0, tau, [20.0], rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(sol.cov, cl.cov, rtol=1e-12, atol=0)
    assert not sol.from_pde.any()


def test_basis_convergence_and_error_estimate_bounds_observed_difference() -> None:
    """Degrees 4, 6 and a reference at 9: spectral convergence (observed algebraic order
    far above 2), and the estimate the degree-6 run reports (from its degree-4 twin)
    bounds its observed difference from the reference, entrywise."""
    args = (OTHER, OTHER_NOISE, OTHER_X0, np.zeros(6), [20.0, 40.0])
    ref = fp.predict(*args, degree=9, error_estimate=False, grid_points=0)
    d4 = fp.predict(*args, degree=4, error_estimate=False, grid_points=0)
    d6 = fp.predict(*args, degree=6, degree_coarse=4, grid_points=0)
    sd = np.sqrt(np.diagonal(ref.cov, axis1=1, axis2=2))
    scale = sd[:, :, None] * sd[:, None, :]
    e4 = np.max(np.abs(d4.cov - ref.cov) / scale)
    e6 = np.max(np.abs(d6.cov - ref.cov) / scale)
    order = math.log(e4 / e6) / math.log(6 / 4)
    assert e6 < e4 and order > 2.0, (e4, e6, order)
    assert np.all(np.abs(d6.cov - ref.cov) <= d6.error_cov + 1e-15), "estimate too small"
    assert np.all(np.abs(d6.mean - ref.mean) <= d6.error_mean + 1e-15)
    # and it is small enough to certify the 0.1% target (it is dominated by the point
    # start's conservative term, see test_start_time_of_point_start)
    assert np.max(d6.error_cov / scale) < 1e-4


def test_start_time_of_point_start() -> None:
    """The point start's error (t0 = 1 s vs 0.25 s) is within the reported start_error."""
    args = (PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [50.0])
    a = fp.predict(*args, degree=8, t0=1.0, error_estimate=False, grid_points=0)
    b = fp.predict(*args, degree=8, t0=0.25, error_estimate=False, grid_points=0)
    sd = np.sqrt(np.diagonal(b.cov[-1]))
    diff = np.max(np.abs(a.cov[-1] - b.cov[-1]) / np.outer(sd, sd))
    assert diff <= a.start_error and a.start_error < 1e-4, (diff, a.start_error)


def test_density_and_conditional_mean_on_the_grid(paper_high) -> None:
    sol = paper_high
    k = -1
    pts = sol.omega_points(k)
    h = np.prod(np.diag(sol.frame_chol[k])) * (sol.xi[1] - sol.xi[0]) ** 3
    mass = sol.density[k].sum() * h
    assert abs(mass - 1.0) < 2e-3  # the grid covers ±4.5 frame σ (tails: ~1e-4)
    w_mean = np.einsum("ijk,ijkc->c", sol.density[k], pts) * h / mass
    np.testing.assert_allclose(w_mean, sol.mean[k, 3:], atol=0.02 * sol.std[k, 3:].max())
    v_mean = np.einsum("ijk,cijk->c", sol.density[k], sol.cond_mean[k]) * h / mass
    np.testing.assert_allclose(v_mean, sol.mean[k, :3], atol=0.02 * sol.std[k, :3].max())


def _mc_check(sol, mc, n, times_idx, n_se=4.0):
    for k in times_idx:
        var = np.diagonal(mc.cov[k])
        se_var = var * math.sqrt(2.0 / (n - 1))
        z_var = (np.diagonal(sol.cov[k]) - var) / se_var
        z_mean = (sol.mean[k] - mc.mean[k]) / np.sqrt(var / n)
        assert np.all(np.abs(z_var) < n_se), (sol.times[k], z_var)
        assert np.all(np.abs(z_mean) < n_se), (sol.times[k], z_mean)


@pytest.mark.slow
def test_against_monte_carlo_paper_case(paper_high) -> None:
    """10⁴ SRA1 paths at dt = 0.04 s (weak bias O(dt²), far below the SE); the 10⁵-path
    comparison at dt = 0.01 s is in scripts/bench_fp.py. The closure is outside 4 SE at
    100 s with the same paths, so this test can tell the two apart."""
    mc = simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), TIMES, 10_000, dt=0.04,
                  scheme="sra", seed=11)
    _mc_check(paper_high, mc, 10_000, range(1, 5))
    cl = closure(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), TIMES)
    se = np.diagonal(mc.cov[-1]) * math.sqrt(2.0 / (10_000 - 1))
    assert np.max(np.abs(np.diagonal(cl.cov[-1]) - np.diagonal(mc.cov[-1])) / se) > 4.0


@pytest.mark.slow
def test_against_monte_carlo_force_and_moment_other_vehicle() -> None:
    """A constant force and moment on another vehicle, additive and force-proportional
    noise; 10⁴ SRA1 paths at dt = 0.02 s, 0-40 s."""
    tau = np.array([3.0, -2.0, 1.0, 0.02, -0.03, 0.025])
    times = [0.0, 10.0, 25.0, 40.0]
    for noise in (OTHER_NOISE, ForceProportionalNoise((0.1, 0.1, 0.1, 0.3, 0.2, 0.3))):
        sol = fp.predict(OTHER, noise, OTHER_X0, tau, times, degree=8, grid_points=0)
        assert sol.relative_error_cov()[1:].max() < 1e-3
        mc = simulate(OTHER, noise, OTHER_X0, tau, times, 10_000, dt=0.02, scheme="sra",
                      seed=5)
        _mc_check(sol, mc, 10_000, range(1, 4))


def test_bad_input() -> None:
    args = (PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [1.0])
    with pytest.raises(ValueError, match="degree"):
        fp.predict(*args, degree=2)
    with pytest.raises(ValueError, match="degree_coarse"):
        fp.predict(*args, degree=8, degree_coarse=8)
    with pytest.raises(ValueError, match="t0"):
        fp.predict(*args, t0=0.0)
    with pytest.raises(ValueError, match="P0"):
        fp.predict(*args, P0=np.diag([1e-4, 1e-4, 1e-4, 1e-4, 0.0, 1e-4]))
    with pytest.raises(ValueError, match="times"):
        fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [-1.0])
    with pytest.raises(ValueError, match="singular"):
        fp.predict(PAPER_VEHICLE, AdditiveNoise((1e-3,) * 3 + (1e-3, 0.0, 0.0)), PAPER_X0,
                   np.zeros(6), [5.0])


def test_basis_moments_against_gauss_hermite_quadrature() -> None:
    """The moments read off the coefficients (used for the output and for the frame)
    equal ∫ ξ^α ũ by a 30-point Gauss–Hermite rule on the expansion's values."""
    b = HermiteBasis(6)
    a = np.random.default_rng(0).normal(size=b.size)
    x, w = np.polynomial.hermite_e.hermegauss(30)
    w = w / math.sqrt(2.0 * math.pi)
    phi = np.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)
    F = b.evaluate(a[:, None], x)[0] / (phi[:, None, None] * phi[None, :, None]
                                        * phi[None, None, :])
    W = w[:, None, None] * w[None, :, None] * w[None, None, :] * F
    X = np.meshgrid(x, x, x, indexing="ij")
    np.testing.assert_allclose(a[0], W.sum(), atol=1e-12)
    m2 = [[np.sum(W * X[i] * X[j]) for j in range(3)] for i in range(3)]
    np.testing.assert_allclose(b.second_moments(a), m2, atol=1e-12)
    m3 = [[[np.sum(W * X[i] * X[j] * X[k]) for k in range(3)] for j in range(3)]
          for i in range(3)]
    np.testing.assert_allclose(b.third_moments(a), m3, atol=1e-12)
