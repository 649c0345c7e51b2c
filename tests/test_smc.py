"""The resample-move SMC (auv_gym.estimators.smc): exact where the answer is known, its
MCMC moves leave the prior invariant, its path bookkeeping replays to the same particles,
and it stays consistent where the Gaussian filters break (fast-tumble)."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym.estimators import chi2_bounds, evaluate, make_estimator, run_estimator
from auv_gym.estimators.scenarios import bench_scenario
from auv_gym.estimators.smc import PathSMC, next_temperature
from auv_gym.estimators.truth import simulate_truth
from auv_gym.sensors import Sensor, dvl, gyro


def _smc(sc, **kw):
    return PathSMC(sc.params, sc.noise, sc.tau_array, **kw)


def test_first_precise_reading_gives_the_kalman_posterior():
    # The prior has ω σ = 0.02 rad/s, 20 × the gyro's σ in 3 axes: weighting alone leaves
    # a few particles, so the reading takes several tempering stages. Over 1e-4 s the prior
    # stays Gaussian: the exact posterior is the Kalman one. (20 moves per stage: the
    # resampled duplicates must mix for the i.i.d. standard error to apply; at 5 the
    # unobserved v's mean is 3-4 such SE off, seeds 11 and 12.)
    sc = bench_scenario("paper-high")
    g = gyro()
    n = 4000
    f = _smc(sc, n_particles=n, moves=20, seed=11)
    f.reset(sc.m0, sc.P0)
    f.predict_to(1e-4)
    m_prior, P_prior = f.x.copy(), f.P.copy()
    z = sc.m0[3:] + np.array([0.015, -0.01, 0.02])
    f.update(g, z)
    assert f.stages >= 3
    H = g.H
    S = H @ P_prior @ H.T + g.R
    K = P_prior @ H.T @ np.linalg.inv(S)
    m_post = m_prior + K @ (z - H @ m_prior)
    P_post = P_prior - K @ S @ K.T
    se = np.sqrt(np.diag(P_post) / n)
    assert np.all(np.abs(f.x - m_post) < 5 * se + 2e-5), (f.x - m_post) / se
    np.testing.assert_allclose(np.diag(f.P), np.diag(P_post), rtol=0.15)


def test_moves_leave_the_prior_invariant():
    # With no reading (temperature 0) the target is the prior N(0, I) of every noise
    # variable: many rounds of both moves must keep z₀ and the path's normals standard
    # normal. A random walk on z₀ accepted without the prior's ratio would diffuse.
    sc = bench_scenario("paper-high")
    n = 4000
    f = _smc(sc, n_particles=n, moves=30, seed=3)
    f.reset(sc.m0, np.diag(np.square([0.05] * 3 + [0.1] * 3)))
    f.predict_to(0.3)
    s = dvl()
    lam = np.zeros(n)
    f._s = 3.0  # start with big z₀ steps so that a wrong acceptance shows
    f._move((s, sc.m0[:3], list(s.indices)), lam, 0.0)
    assert 0.05 < np.mean(f.accept["z0"]) < 0.95
    z0 = f.Z0
    assert np.all(np.abs(z0.mean(axis=0)) < 4.5 / np.sqrt(n))
    np.testing.assert_allclose(np.var(z0, axis=0), 1.0, atol=0.12)
    xi = f.blocks[0][1]
    assert abs(xi.mean()) < 4.5 / np.sqrt(xi.size) * 5  # (normals of one particle correlate)
    assert abs(xi.var() - 1.0) < 0.05


@pytest.mark.parametrize("lag", [20.0, 0.25])
def test_the_stored_path_replays_to_the_particles_and_their_likelihood(lag):
    # The moves rebuild each particle from its noise path; after predicts, readings,
    # resampling, moves and (lag 0.25 s) frozen prefixes, replaying the stored path must
    # give the current particles and the moved part's log-likelihood.
    sc = bench_scenario("tumble")
    truth = simulate_truth(sc.replace(t_end=1.0), 1, seed=5)
    f = _smc(sc, n_particles=200, moves=2, lag=lag, seed=7)
    run_estimator(f, truth)
    X, ll = f._replay(f.Z0, f._normals())
    np.testing.assert_allclose(X, f.X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ll, f.loglik, rtol=1e-9, atol=1e-9)
    if lag < 1:
        assert f.Z0 is None and f.X0 is not None
        assert sum(h * b.shape[0] for h, b in f.blocks) < lag + 0.2 + 1e-9
    else:
        assert f.Z0 is not None and len(f.blocks) >= 5


def test_next_temperature_keeps_the_effective_sample_size():
    rng = np.random.default_rng(0)
    lam = 50.0 * rng.standard_normal(1000)
    phi = next_temperature(np.zeros(1000), lam, 0.0, 500.0)
    w = np.exp(phi * lam - np.max(phi * lam))
    w /= w.sum()
    assert 0 < phi < 1 and abs(1 / np.sum(w * w) - 500) < 1.0
    assert next_temperature(np.zeros(1000), 1e-6 * lam, 0.0, 500.0) == 1.0


def test_same_seed_same_numbers_and_bad_options_are_refused():
    sc = bench_scenario("tumble")
    truth = simulate_truth(sc.replace(t_end=0.6), 1, seed=1)
    a = run_estimator(_smc(sc, n_particles=100, seed=4), truth)
    b = run_estimator(_smc(sc, n_particles=100, seed=4), truth)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.P, b.P)
    for kw, word in (({"n_particles": 3}, "n_particles"), ({"moves": 0}, "moves"),
                     ({"lag": 0.0}, "lag"), ({"dt": float("nan")}, "dt"),
                     ({"ess_resample": 1.0}, "ess_resample")):
        with pytest.raises(ValueError, match=word):
            _smc(sc, **kw)


def test_outlier_readings_use_the_mixture_density():
    # One reading 40 σ off from a 10 %-outlier DVL: under the mixture it is an outlier and
    # barely moves the belief; a Gaussian-noise DVL would pull v to it.
    sc = bench_scenario("paper-high")
    heavy = Sensor("dvl", (0, 1, 2), 5.0, 0.01, outlier_prob=0.1, outlier_scale=30.0)
    f = _smc(sc, n_particles=1000, seed=2)
    f.reset(sc.m0, sc.P0)
    f.predict_to(0.2)
    before = f.x.copy()
    f.update(heavy, before[:3] + 0.4)
    assert np.all(np.abs(f.x[:3] - before[:3]) < 0.02)


def test_fast_tumble_consistent_where_the_gaussian_filters_break():
    # fast-tumble (ω σ 1 rad/s, DVL alone at 1 Hz), 6 runs of 4 s: the EKF leaves the 99%
    # χ² bounds by far; the SMC, exact as its particles grow, stays inside them.
    sc = bench_scenario("fast-tumble")
    truth = simulate_truth(sc.replace(t_end=4.0), 6, seed=2)
    lo, hi = chi2_bounds(6, truth.n_runs, 0.99)
    m = {name: evaluate(run_estimator(make_estimator(name, truth.scenario, **kw), truth),
                        truth, t_min=1.0)
         for name, kw in (("ekf2", {}), ("smc", {"n_particles": 300, "seed": 4}))}
    assert m["ekf2"].nees.mean > 3 * hi
    assert lo < m["smc"].nees.mean < hi
    assert m["smc"].rmse_linear < 0.5 * m["ekf2"].rmse_linear
