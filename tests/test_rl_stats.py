"""The rliable statistics (auv_gym.rl.stats) against exact values of known distributions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as sps

from auv_gym.rl import stats as S


def exp_iqm() -> float:
    """IQM of Exp(1): 2 ∫_{q25}^{q75} x e^{-x} dx, with ∫ x e^{-x} = -(x + 1) e^{-x}."""
    q25, q75 = -math.log(0.75), math.log(4.0)
    return 2.0 * ((q25 + 1.0) * 0.75 - (q75 + 1.0) * 0.25)


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert S.iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert S.iqm([[0.0, 100.0], [1.0, 1.0]]) == pytest.approx(1.0)  # pooled
    with pytest.raises(ValueError, match="no scores"):
        S.iqm([])


def test_the_vectorized_iqm_is_scipys_trimmed_mean() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 5, 7, 8, 13, 40):
        x = rng.standard_cauchy(size=(6, n))
        want = [sps.trim_mean(row, 0.25) for row in x]
        np.testing.assert_allclose(S.aggregate_iqm([x[:, : n // 2], x[:, n // 2:]]), want,
                                   rtol=1e-14)


def test_the_iqm_interval_covers_the_true_iqm_at_its_nominal_rate() -> None:
    rng = np.random.default_rng(7)
    truth, hits, trials = exp_iqm(), 0, 300
    for k in range(trials):
        scores = {"a": rng.exponential(size=40), "b": rng.exponential(size=40)}
        _, lo, hi = S.stratified_bootstrap_ci(scores, reps=400, seed=k)
        hits += lo <= truth <= hi
    # 95% nominal; binomial SE over 300 trials is 1.3%, the percentile interval of a
    # trimmed mean at n = 80 runs is slightly anti-conservative.
    assert 0.88 <= hits / trials <= 0.99


def test_resamples_are_stratified_by_task() -> None:
    # A resample that mixed tasks would change the mean of task means; stratified, every
    # resample of constant tasks is the same.
    scores = {"zeros": np.zeros(3), "ones": np.ones(5)}
    v, lo, hi = S.stratified_bootstrap_ci(scores, S.aggregate_mean, reps=200)
    assert v == lo == hi == 0.5
    v, lo, hi = S.stratified_bootstrap_ci(scores, S.aggregate_iqm, reps=200)
    assert v == lo == hi == pytest.approx(S.iqm([0, 0, 0, 1, 1, 1, 1, 1]))


def test_episodes_are_averaged_per_seed_and_results_are_seeded() -> None:
    rng = np.random.default_rng(1)
    per_episode = rng.normal(1.0, 0.2, size=(6, 10))
    a = S.stratified_bootstrap_ci({"t": per_episode}, seed=3)
    b = S.stratified_bootstrap_ci({"t": per_episode.mean(axis=1)}, seed=3)
    assert a == b
    assert S.stratified_bootstrap_ci({"t": per_episode}, seed=4) != a


def test_the_performance_profile_is_the_survival_function() -> None:
    rng = np.random.default_rng(2)
    n = 4000
    taus = np.array([0.1, 0.5, 1.0, 2.0])
    frac, lo, hi = S.performance_profile({"a": rng.exponential(size=n),
                                          "b": rng.exponential(size=n)}, taus, reps=200)
    exact = np.exp(-taus)
    se = np.sqrt(exact * (1 - exact) / (2 * n))
    assert np.all(np.abs(frac - exact) < 4 * se)
    assert np.all((lo <= frac) & (frac <= hi)) and np.all(hi - lo < 8 * se)


def test_probability_of_improvement_matches_the_normal_difference() -> None:
    rng = np.random.default_rng(3)
    x = {t: rng.normal(1.0, 1.0, size=300) for t in ("a", "b")}
    y = {t: rng.normal(0.0, 1.0, size=300) for t in ("a", "b")}
    p, lo, hi = S.probability_of_improvement(x, y, reps=200)
    exact = sps.norm.cdf(1.0 / math.sqrt(2.0))  # P(X - Y > 0), X - Y ~ N(1, 2)
    assert abs(p - exact) < 0.03 and lo < exact < hi
    half, _, _ = S.probability_of_improvement(x, x, reps=200)
    assert half == pytest.approx(0.5)  # ties count half
    with pytest.raises(ValueError, match="same tasks"):
        S.probability_of_improvement(x, {"a": y["a"]})


def test_normalized_score_is_the_cost_ratio() -> None:
    np.testing.assert_allclose(S.normalized_score([-2.0, -4.0, -1.0], [-1.0, -3.0]),
                               [1.0, 0.5, 2.0])
    with pytest.raises(ValueError, match="negative"):
        S.normalized_score([-1.0, 0.0], [-1.0])
    with pytest.raises(ValueError, match="finite"):
        S.normalized_score([np.nan], [-1.0])


def test_the_optimality_gap_is_the_mean_shortfall() -> None:
    assert S.aggregate_optimality_gap([np.array([0.5, 1.5]), np.array([0.9])]) == \
        pytest.approx((0.5 + 0.0 + 0.1) / 3)


def test_summary_is_json_and_reproducible() -> None:
    rng = np.random.default_rng(4)
    scores = {"sac": {"stabilize": rng.normal(0.97, 0.02, 5), "track": rng.normal(0.9, 0.05, 5)},
              "lqr": {"stabilize": np.ones(1), "track": np.ones(1)}}
    a = S.summarize(scores, reps=200)
    assert json.loads(json.dumps(a)) == a == S.summarize(scores, reps=200)
    sac = a["methods"]["sac"]
    assert sac["runs"] == {"stabilize": 5, "track": 5}
    for key in ("iqm", "median", "mean", "optimality_gap"):
        assert sac[key]["lo"] <= sac[key]["value"] <= sac[key]["hi"]
    assert len(sac["profile"]["fraction"]) == len(a["taus"]) == 51
    assert a["methods"]["lqr"]["iqm"] == {"value": 1.0, "lo": 1.0, "hi": 1.0}


@pytest.mark.parametrize(("call", "match"), [
    (lambda: S.stratified_bootstrap_ci({}), "non-empty"),
    (lambda: S.stratified_bootstrap_ci({"t": [1.0, np.inf]}), "finite"),
    (lambda: S.stratified_bootstrap_ci({"t": np.ones((2, 2, 2))}), "shape"),
    (lambda: S.stratified_bootstrap_ci({"t": [1.0]}, reps=10), "reps"),
    (lambda: S.stratified_bootstrap_ci({"t": [1.0]}, alpha=1.5), "alpha"),
    (lambda: S.performance_profile({"t": [1.0]}, []), "taus"),
    (lambda: S.summarize({}), "non-empty"),
])
def test_bad_input_is_refused_by_name(call, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=match):
        call()
