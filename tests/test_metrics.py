"""Metrics of the estimation benchmark (SPEC §6) against hand computations and χ² laws."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from auv_gym.estimators import (
    chi2_bounds,
    consistency,
    evaluate,
    innovation_stats,
    nees,
    predictor_vs_mc,
    rmse,
)


def _random_cov(rng: np.random.Generator, n: int = 6) -> np.ndarray:
    A = rng.standard_normal((n, n))
    return A @ A.T + 0.1 * np.eye(n)


def test_chi2_bounds_are_spec_formula():
    lo, hi = chi2_bounds(6, 1)
    # Tabulated χ²(6) quantiles: 1.2373 (2.5%), 14.449 (97.5%).
    assert lo == pytest.approx(1.2373, abs=1e-4)
    assert hi == pytest.approx(14.4494, abs=1e-4)
    lo, hi = chi2_bounds(6, 50)
    assert lo == pytest.approx(stats.chi2.ppf(0.025, 300) / 50)
    assert hi == pytest.approx(stats.chi2.ppf(0.975, 300) / 50)
    assert lo < 6 < hi
    lo_a, hi_a = chi2_bounds(3, np.array([1, 50]))
    assert lo_a[0] == pytest.approx(stats.chi2.ppf(0.025, 3))
    assert hi_a[1] == pytest.approx(stats.chi2.ppf(0.975, 150) / 50)
    with pytest.raises(ValueError, match="dim"):
        chi2_bounds(0, 5)
    with pytest.raises(ValueError, match="n_runs"):
        chi2_bounds(6, 0)
    with pytest.raises(ValueError, match="level"):
        chi2_bounds(6, 5, level=1.5)


def test_rmse_by_hand():
    truth = np.zeros((2, 2, 6))
    est = np.zeros((2, 2, 6))
    est[0, 0, 0] = 2.0  # one error of 2 in vx among 4 samples: rmse_vx = sqrt(4/4) = 1
    est[:, :, 5] = 3.0  # r off by 3 everywhere: rmse_r = 3
    per, lin, ang = rmse(est, truth)
    np.testing.assert_allclose(per, [1.0, 0, 0, 0, 0, 3.0])
    assert lin == pytest.approx(1.0) and ang == pytest.approx(3.0)  # apart, never summed
    with pytest.raises(ValueError, match="last axis 6"):
        rmse(np.zeros((3, 5)), np.zeros((3, 5)))


def test_nees_by_hand_and_against_explicit_inverse():
    P = np.diag([1.0, 4.0, 1.0, 1.0, 1.0, 1.0])
    e = np.array([1.0, 2.0, 0, 0, 0, 0])
    assert nees(np.zeros(6), P, e) == pytest.approx(2.0)
    rng = np.random.default_rng(3)
    Ps = np.stack([_random_cov(rng) for _ in range(5)])
    xs = rng.standard_normal((5, 6))
    xt = rng.standard_normal((5, 6))
    want = [float((t - x) @ np.linalg.inv(C) @ (t - x)) for x, C, t in zip(xs, Ps, xt)]
    np.testing.assert_allclose(nees(xs, Ps, xt), want, rtol=1e-10)
    with pytest.raises(ValueError, match="positive definite"):
        nees(np.zeros(6), -np.eye(6), np.ones(6))
    with pytest.raises(ValueError, match="P must have shape"):
        nees(np.zeros(6), np.eye(5), np.ones(6))


def test_innovation_stats_match_scipy():
    rng = np.random.default_rng(4)
    S = _random_cov(rng, 3)
    y = rng.standard_normal(3)
    nis, ll = innovation_stats(y, S)
    assert nis == pytest.approx(float(y @ np.linalg.solve(S, y)), rel=1e-12)
    assert ll == pytest.approx(stats.multivariate_normal(np.zeros(3), S).logpdf(y), rel=1e-12)


def test_anees_bounds_cover_95_percent_of_exact_gaussian_steps():
    # K independent steps, N runs each, errors exactly N(0, P): NEES ~ χ²(6), so the
    # ANEES at a step lies inside chi2.ppf([.025, .975], 6N)/N with probability 0.95.
    rng = np.random.default_rng(11)
    K, N = 4000, 10
    P = _random_cov(rng)
    L = np.linalg.cholesky(P)
    err = rng.standard_normal((N, K, 6)) @ L.T
    values = nees(np.zeros_like(err), np.broadcast_to(P, (N, K, 6, 6)), err)
    c = consistency(values, dim=6)
    se = np.sqrt(0.95 * 0.05 / K)
    assert abs(c.fraction_inside - 0.95) < 4 * se
    assert c.mean == pytest.approx(6.0, abs=4 * np.sqrt(12 / (N * K)))
    assert c.n_runs == N and c.missing == 0
    # A covariance twice too large halves NEES: almost no step inside.
    c2 = consistency(values / 2.0, dim=6)
    assert c2.fraction_inside < 0.05


def test_anis_coverage_for_measurement_dimension():
    rng = np.random.default_rng(12)
    K, N = 4000, 20
    values = rng.chisquare(3, size=(N, K))
    c = consistency(values, dim=3)
    assert abs(c.fraction_inside - 0.95) < 4 * np.sqrt(0.95 * 0.05 / K)
    # Wrong dimension (6 instead of 3): rejected at nearly every step.
    assert consistency(values, dim=6).fraction_inside < 0.01


def test_consistency_leaves_out_failed_updates_and_counts_them():
    v = np.array([[1.0, 2.0], [3.0, np.nan], [5.0, 4.0]])
    c = consistency(v, dim=1)
    np.testing.assert_allclose(c.average, [3.0, 3.0])
    assert c.missing == 1 and c.n_runs == 2
    lo, hi = chi2_bounds(1, np.array([3, 2]))
    np.testing.assert_allclose(c.lower, lo)
    np.testing.assert_allclose(c.upper, hi)
    with pytest.raises(ValueError, match="no finite value"):
        consistency(np.array([[np.nan]]), dim=1)
    with pytest.raises(ValueError, match="shape"):
        consistency(np.ones(3), dim=1)


def test_evaluate_by_hand():
    times = np.array([0.0, 1.0])
    truth = SimpleNamespace(states=np.zeros((2, 2, 6)))
    x = np.zeros((2, 2, 6))
    x[:, :, 0] = 1.0  # vx off by 1 everywhere; P = I: NEES = 1 at every step
    runs = SimpleNamespace(
        name="hand", times=times, x=x, P=np.tile(np.eye(6), (2, 2, 1, 1)),
        nis={"dvl": np.array([[3.0], [1.0]])},
        log_likelihood={"dvl": np.array([[-1.0], [-3.0]])}, sensor_dims={"dvl": 3},
        predict_wall=np.array([1.0, 2.0, 9.0]), update_wall=np.array([4.0]),
        repairs=np.array([1, 2]), failures=np.array([0, 0]))
    m = evaluate(runs, truth)
    np.testing.assert_allclose(m.rmse, [1, 0, 0, 0, 0, 0])
    assert m.rmse_linear == pytest.approx(1.0) and m.rmse_angular == 0.0
    np.testing.assert_allclose(m.nees.average, [1.0, 1.0])
    assert m.nees.fraction_inside == 0.0  # 1 is far below the χ²(12)/2 bounds
    np.testing.assert_allclose(m.nis["dvl"].average, [2.0])
    assert m.log_likelihood == pytest.approx(-2.0)
    assert m.predict_wall_median == 2.0 and m.update_wall_median == 4.0
    assert m.repairs == 3 and m.failures == 0
    d = m.as_dict()
    assert d["rmse"]["vx"] == pytest.approx(1.0) and d["anis"]["dvl"]["dim"] == 3
    runs.x[:, 0, 0] = 5.0  # a transient at t = 0, left out by t_min
    late = evaluate(runs, truth, t_min=0.5)
    np.testing.assert_allclose(late.rmse, [1, 0, 0, 0, 0, 0])
    assert late.nees.average.size == 1
    assert evaluate(runs, truth).rmse[0] == pytest.approx(np.sqrt((25 + 1) / 2))
    with pytest.raises(ValueError, match="t_min"):
        evaluate(runs, truth, t_min=2.0)
    # Per-run scores over the scored times: run means of |v - v̂|², |ω - ω̂|², NEES.
    np.testing.assert_allclose(late.per_run["mse_linear"], [1.0, 1.0])
    np.testing.assert_allclose(evaluate(runs, truth).per_run["mse_linear"], [13.0, 13.0])
    np.testing.assert_allclose(late.per_run["mse_angular"], [0.0, 0.0])
    np.testing.assert_allclose(late.per_run["nees"], [1.0, 1.0])


def _scored(name, **per_run):
    return SimpleNamespace(name=name, per_run={k: np.asarray(v) for k, v in per_run.items()})


def test_paired_difference_by_hand_and_its_power_over_an_unpaired_test():
    from auv_gym.estimators.paired import compare_to, paired_difference, significant

    rng = np.random.default_rng(0)
    n = 100
    common = rng.lognormal(0.0, 1.0, n)  # the truth runs' spread, shared by both
    a = common * 1.02 + 0.002 * rng.standard_normal(n)
    b = common.copy()
    ma = _scored("a", mse_linear=a, mse_angular=a, nees=6 + a)
    mb = _scored("b", mse_linear=b, mse_angular=b, nees=6 + b)
    d = paired_difference(ma, mb, "mse_linear")
    # Hand: t = mean(d) / (sd(d)/√n), two-sided p from Student's t with n - 1 dof.
    diff = a - b
    t = diff.mean() / (diff.std(ddof=1) / np.sqrt(n))
    assert d.p_value == pytest.approx(2 * stats.t.sf(abs(t), n - 1), rel=1e-9)
    assert d.diff == pytest.approx(diff.mean()) and d.n_runs == n
    assert d.ratio == pytest.approx(np.sqrt(a.mean() / b.mean()))
    assert d.p_value < 1e-6  # pairing removes the common spread ...
    assert stats.ttest_ind(a, b).pvalue > 0.5  # ... which hides a 2% shift unpaired
    diffs = compare_to({"a": ma, "b": mb}, "b")
    assert [x.score for x in diffs] == ["mse_linear", "mse_angular", "nees"]
    assert significant(diffs) == [True, True, True]
    same = paired_difference(mb, mb, "nees")
    assert same.p_value == 1.0 and not significant([same])[0]
    with pytest.raises(ValueError, match="score"):
        paired_difference(ma, mb, "rmse")
    with pytest.raises(ValueError, match="same N"):
        paired_difference(ma, _scored("c", nees=[1.0, 2.0]), "nees")


def test_predictor_vs_mc_accepts_the_right_gaussian_and_rejects_a_wrong_one():
    rng = np.random.default_rng(5)
    T, M = 3, 20000
    means = rng.standard_normal((T, 6))
    covs = np.stack([_random_cov(rng) for _ in range(T)])
    Ls = np.linalg.cholesky(covs)
    samples = means + np.einsum("tij,mtj->mti", Ls, rng.standard_normal((M, T, 6)))
    chk = predictor_vs_mc(means, covs, samples)
    assert np.max(np.abs(chk.mean_z)) < 4.5  # 18 z-scores, each ~N(0, 1)
    assert np.all((chk.nees > chk.nees_lower) & (chk.nees < chk.nees_upper))
    # Sampling floor of the relative Frobenius error of a Wishart estimate.
    tr = np.trace(covs, axis1=1, axis2=2)
    fro = np.linalg.norm(covs, axis=(1, 2))
    floor = np.sqrt(tr**2 + fro**2) / (fro * np.sqrt(M))
    assert np.all(chk.rel_cov_error < 2.0 * floor)
    bad = predictor_vs_mc(means + 0.05 * np.sqrt(np.diagonal(covs, axis1=1, axis2=2)),
                          1.3 * covs, samples)
    assert np.max(np.abs(bad.mean_z)) > 6
    assert np.all(bad.nees < bad.nees_lower)
    assert np.all(bad.rel_cov_error > 0.2)
    with pytest.raises(ValueError, match="samples must have shape"):
        predictor_vs_mc(means, covs, samples[:, :2])
