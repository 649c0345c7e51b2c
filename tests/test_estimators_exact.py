"""The exact Fokker–Planck moments (SPEC §8) as the benchmark's open-loop row."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym.estimators.bench import benchmark
from auv_gym.estimators.exact import ExactPredictor, UnresolvedError
from auv_gym.estimators.scenarios import bench_scenario


def _prior(sc):
    return np.asarray(sc.x0_mean, dtype=float), np.diag(np.asarray(sc.P0_std, float) ** 2)


def test_exact_row_keeps_the_energy_identity_from_a_gaussian_prior():
    """SPEC §1 with tau = 0 and additive noise, from any prior:
    E|v|²(t) - E|v|²(0) = (g1² + g2² + g3²) t, with E|v|² = |m_v|² + tr P_vv."""
    sc = bench_scenario("paper-high")
    m0, P0 = _prior(sc)
    est = ExactPredictor(sc.params, sc.noise, sc.tau_array, horizon=sc.t_end)
    est.reset(m0, P0)
    g = np.asarray(sc.noise.gamma)
    e0 = m0[:3] @ m0[:3] + np.trace(P0[:3, :3])
    for t in (2.5, 5.0, 10.0):
        est.predict_to(t)
        e = est.x[:3] @ est.x[:3] + np.trace(est.P[:3, :3])
        expected = (g[:3] @ g[:3]) * t
        assert abs((e - e0) - expected) < 1e-5 * expected, (t, e - e0, expected)
    assert est.max_rel_error < 0.01


def test_exact_row_refuses_an_unresolved_prior():
    sc = bench_scenario("tumble")  # ω σ 0.3 rad/s over 20 s: the expansion loses it
    m0, P0 = _prior(sc)
    est = ExactPredictor(sc.params, sc.noise, sc.tau_array, horizon=sc.t_end)
    with pytest.raises(UnresolvedError, match="not resolved"):
        est.reset(m0, P0)


def test_benchmark_scores_the_exact_row_beside_the_predictor():
    sc = bench_scenario("paper-high")
    res = benchmark(sc, ["predictor", "fokker-planck"], n_runs=3, seed=0)
    assert list(res.metrics) == ["predictor", "fokker-planck"]
    p, e = res.metrics["predictor"], res.metrics["fokker-planck"]
    # over 10 s from this prior the closure is within a fraction of a percent of exact
    np.testing.assert_allclose(e.rmse, p.rmse, rtol=0.05)
    assert np.isfinite(e.nees.mean)


def test_long_horizon_closure_check_against_the_exact_solution():
    """The bench's closure check reports the closure's error against the exact moments:
    at 100 s with eq. (10) P22 about -8.4% and P33 about +7.7% (the issue's independent
    Rao-Blackwellised Monte Carlo over 10^5 ω-paths), resolved, and the Monte Carlo
    within a few standard errors of the exact variances."""
    from auv_gym.estimators.report import exact_table, run_closure

    c = run_closure(bench_scenario("paper-high"), times=(50.0, 100.0), n_paths=400)
    ex = c.exact
    assert ex is not None and ex.resolved.all() and ex.failure == ""
    np.testing.assert_allclose(ex.closure_rel_var[-1, 1:3], [-0.084, 0.077], atol=0.004)
    assert np.max(np.abs(ex.mc_var_z)) < 4.5
    table = exact_table([c])
    assert "| paper-high | 100 |" in table and "not resolved" not in table
