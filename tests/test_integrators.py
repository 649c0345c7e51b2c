"""Tests of auv_gym.integrators (EM, SRA1, drivers) and the fused numba kernel.

Every oracle here is independent of the code under test: exact identities of SPEC §1,
a very fine solution on the same Brownian path (strong order), np.cov of the raw paths,
the reference numpy steps and scipy's normal law (the generator itself: tests/test_rng.py).
Monte Carlo comparisons use their standard error (SE) with the stated n-sigma bound;
all seeds are fixed, so the suite is deterministic.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest
from scipy import stats
from scipy.integrate import solve_ivp

from auv_gym import _rng, integrators
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, VehicleParams, drift
from auv_gym.integrators import (
    SimulationResult,
    em_step,
    propagate,
    sample_paths,
    simulate,
    sra1_step,
)
from auv_gym.noise import NOISE_FREE, AdditiveNoise, ForceProportionalNoise

TAU0 = np.zeros(6)
#: A vehicle with clearly unequal inertias, so the rotational coupling (c ~ 0.5) matters.
ASYM = VehicleParams(mass=10.0, Ix=1.0, Iy=2.0, Iz=2.5)
#: Noise for the identity tests: large enough that the g² t terms stand far above the
#: Monte Carlo SE (checked in the tests), small enough that dt = 0.01 is accurate.
ID_NOISE = AdditiveNoise((0.02, 0.02, 0.02, 0.05, 0.05, 0.05))
N_SIGMA = 4.0


def _quadratic_weights(params: VehicleParams) -> dict[str, np.ndarray]:
    """Diagonal weights A of the SPEC §1 quadratic invariants Q = xᵀ A x."""
    inertia = params.inertia
    return {
        "speed_sq": np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
        "angmom_sq": np.concatenate([np.zeros(3), inertia**2]),
        "energy2": np.concatenate([np.zeros(3), inertia]),
    }


# --------------------------------------------------------------------------------------
# The kernel's random numbers
# --------------------------------------------------------------------------------------

def test_kernel_normals_follow_the_normal_law() -> None:
    """The kernels' generator (xoshiro256++ + ziggurat, auv_gym._rng), one stream."""
    z = _rng.draw_normals(np.random.SeedSequence(3).generate_state(4, np.uint64), 2_000_000)
    n = z.size
    assert abs(z.mean()) < N_SIGMA / np.sqrt(n)
    assert abs(z.var() - 1.0) < N_SIGMA * np.sqrt(2.0 / n)
    assert abs(stats.skew(z)) < N_SIGMA * np.sqrt(6.0 / n)
    assert abs(stats.kurtosis(z)) < N_SIGMA * np.sqrt(24.0 / n)
    assert stats.kstest(z[:200_000], "norm").pvalue > 1e-3
    # The tail branch (beyond r = 3.654) and a central band, against binomial SEs.
    for lo in (_rng.ZIG_R, 4.5, 1.0):
        p = 2.0 * stats.norm.sf(lo)
        frac = np.mean(np.abs(z) > lo)
        assert abs(frac - p) < N_SIGMA * np.sqrt(p * (1 - p) / n), lo


# --------------------------------------------------------------------------------------
# Strong order on one refined Brownian path
# --------------------------------------------------------------------------------------

def _strong_errors(levels: range, fine_level: int, m_paths: int, seed: int
                   ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """RMS errors at T = 1 s of EM and SRA1 with dt = 2**-l against a 2**-fine solution.

    One Brownian path per sample is drawn on the fine grid (ΔW and I10 from their joint
    Gaussian law: Var ΔW = h, Var I10 = h³/3, Cov = h²/2), and aggregated exactly for
    each coarse step: ΔW_c = Σ ΔW_k, I10_c = Σ_k [(W_k - W_0) h_f + I10_k].
    """
    rng = np.random.default_rng(seed)
    n_fine = 2**fine_level
    hf = 1.0 / n_fine
    cov = np.array([[hf, hf**2 / 2], [hf**2 / 2, hf**3 / 3]])
    L = np.linalg.cholesky(cov)
    xi = rng.standard_normal((2, n_fine, m_paths, 6))
    dW = L[0, 0] * xi[0]
    dI = L[1, 0] * xi[0] + L[1, 1] * xi[1]
    x0 = np.array([0.1, -0.06, 0.08, 0.3, -0.2, 0.4])
    g = np.ones(6)

    def solve(scheme: str, m: int) -> np.ndarray:
        n, h = n_fine // m, hf * m
        w = dW.reshape(n, m, m_paths, 6)
        i10 = dI.reshape(n, m, m_paths, 6)
        w_before = np.cumsum(w, axis=1) - w
        W = w.sum(axis=1)
        I10 = (w_before * hf + i10).sum(axis=1)
        x = np.tile(x0, (m_paths, 1))
        for k in range(n):
            if scheme == "em":
                x = em_step(x, TAU0, g, h, W[k], ASYM)
            else:
                x = sra1_step(x, TAU0, g, h, W[k], I10[k], ASYM)
        return x

    ref = solve("sra", 1)
    out = {}
    for scheme in ("em", "sra"):
        hs = np.array([2.0**-lv for lv in levels])
        errs = np.array([
            np.sqrt(np.mean(np.sum((solve(scheme, 2 ** (fine_level - lv)) - ref) ** 2, -1)))
            for lv in levels])
        out[scheme] = (hs, errs)
    return out


def test_strong_order_em_1_and_sra_1p5() -> None:
    """Fitted slopes of log RMS error vs log dt: EM ≈ 1 and SRA1 ≈ 1.5.

    The order-1.5 leading error of SRA1 on additive noise is ∝ g² × (Hessian of a);
    its deterministic part is RK2 with error O(dt²). With paper-sized noise the
    deterministic part dominates and the fit shows ~2 (not a test of 1.5), so this uses
    unit noise on a vehicle with unequal inertias over 1 s: the stochastic terms
    dominate and the asymptotic orders show. Windows: EM in [0.85, 1.2] (theory 1.0;
    additive noise makes EM order 1), SRA in [1.3, 1.8] (theory 1.5; the upper edge
    excludes the deterministic order 2). The reference (dt = 2**-12) is 16 times finer
    than the finest tested step, so its own error is below 2% of the finest SRA error.
    """
    res = _strong_errors(levels=range(3, 9), fine_level=12, m_paths=100, seed=11)
    slopes = {k: np.polyfit(np.log(h), np.log(e), 1)[0] for k, (h, e) in res.items()}
    assert 0.85 <= slopes["em"] <= 1.2, slopes
    assert 1.3 <= slopes["sra"] <= 1.8, slopes
    # The higher-order scheme is also far more accurate at every tested step.
    assert np.all(res["sra"][1] < 0.25 * res["em"][1])


# --------------------------------------------------------------------------------------
# The kernel's arithmetic against the reference steps (noise-free)
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_one_noise_free_step_equals_reference_step(backend: str) -> None:
    rng = np.random.default_rng(5)
    n = 300
    x0 = rng.normal(scale=0.5, size=(n, 6))
    tau = np.array([3.0, -2.0, 1.0, 0.2, -0.1, 0.3])
    dt = 0.05
    zero = np.zeros((n, 6))
    for scheme in ("em", "sra"):
        got = sample_paths(ASYM, NOISE_FREE, x0, tau, [dt], n, dt=dt, scheme=scheme,
                           seed=0, backend=backend)[0]
        if scheme == "em":
            # EM in the kernel: same operations, same order as em_step/drift: bit for bit.
            np.testing.assert_array_equal(got, em_step(x0, tau, zero, dt, zero, ASYM))
            np.testing.assert_array_equal(
                got, x0 + drift(x0, tau, ASYM) * dt)
        else:
            want = sra1_step(x0, tau, zero, dt, zero, zero, ASYM)
            np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-16)


def test_output_times_off_the_grid_are_hit_exactly() -> None:
    """times 0, 0.015, 0.015, 0.1 with dt = 0.01: steps 0.01, 0.005 | none | 8×0.01, 0.005."""
    x0 = np.array([0.3, -0.2, 0.1, 0.9, -0.7, 1.1])
    times = [0.0, 0.015, 0.015, 0.1]
    x = x0[None, :]
    want = [x]
    for h in (0.01, 0.005):
        x = em_step(x, TAU0, 0.0, h, 0.0, ASYM)
    want += [x, x]
    for h in [0.01] * 8 + [0.1 - 0.015 - 0.08]:
        x = em_step(x, TAU0, 0.0, h, 0.0, ASYM)
    want.append(x)
    for backend in ("numba", "numpy"):
        got = sample_paths(ASYM, NOISE_FREE, x0, TAU0, times, 1, dt=0.01, seed=1,
                           backend=backend)
        np.testing.assert_allclose(got[:, 0], np.concatenate(want), rtol=1e-13, atol=0)
        np.testing.assert_array_equal(got[0, 0], x0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_noise_free_error_and_invariants_converge_at_the_scheme_order(backend: str) -> None:
    """Noise-free, a strongly rotating state over 5 s, dt = 0.01 and 0.005.

    State error against scipy's DOP853 at rtol 1e-12: halves (EM, order 1) or quarters
    (SRA1, whose deterministic part is a 2-stage order-2 Runge–Kutta) when dt halves.
    |v|², |Iω|², ωᵀIω are exact invariants (SPEC §1): their EM error halves too (EM adds
    h²|a|²-type terms each step); SRA1's shrinks at least at order 2 (ratio >= 3.5; for
    some invariants the leading term cancels and the ratio is nearer 8).
    """
    x0 = np.array([0.4, -0.3, 0.5, 1.2, -0.8, 1.5])
    T = 5.0
    ref = solve_ivp(lambda t, x: drift(x, TAU0, ASYM), (0.0, T), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14).y[:, -1]
    weights = _quadratic_weights(ASYM)
    q0 = {k: float(x0 @ (a * x0)) for k, a in weights.items()}
    for scheme, (lo, hi), (qlo, qhi) in (("em", (1.8, 2.2), (1.8, 2.2)),
                                         ("sra", (3.5, 4.5), (3.5, 9.0))):
        errs, qerrs = [], []
        for dt in (0.01, 0.005):
            x = sample_paths(ASYM, NOISE_FREE, x0, TAU0, [T], 1, dt=dt, scheme=scheme,
                             seed=0, backend=backend)[0, 0]
            errs.append(np.linalg.norm(x - ref))
            qerrs.append({k: abs(float(x @ (a * x)) - q0[k]) for k, a in weights.items()})
        assert lo <= errs[0] / errs[1] <= hi, (scheme, errs)
        for k in weights:
            ratio = qerrs[0][k] / qerrs[1][k]
            assert qlo <= ratio <= qhi, (scheme, k, ratio)


# --------------------------------------------------------------------------------------
# SPEC §1 exact identities, Monte Carlo
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize(("backend", "scheme", "dt", "n"), [
    ("numba", "sra", 0.01, 8000),
    ("numba", "em", 0.002, 8000),
    ("numpy", "sra", 0.01, 3000),
])
def test_spec_identities_within_monte_carlo_error(backend: str, scheme: str, dt: float,
                                                  n: int) -> None:
    """E|v|², E[Σ I²ω²], E[Σ Iω²] grow exactly linearly: Q(0) + tr(A diag(g²)) t.

    Bound: |mean - exact| <= 4 SE + bias, SE from the sample std over the n paths.
    Bias: SRA1 has weak order 2 (O(dt²) here, below 1e-3 SE: taken as 0). EM adds
    h² aᵀAa per step to E Q (a the drift), i.e. dt ∫ E[aᵀAa] ds in total, estimated by
    dt · t · max over output times of the sample E[aᵀAa]. The test also checks its power:
    the value without the noise term (Q(0)) lies more than 10 SE away.
    """
    times = np.array([0.0, 2.0, 5.0])
    g2 = np.asarray(ID_NOISE.gamma) ** 2
    xs = sample_paths(PAPER_VEHICLE, ID_NOISE, PAPER_X0, TAU0, times, n, dt=dt,
                      scheme=scheme, seed=2024, backend=backend)
    for name, a in _quadratic_weights(PAPER_VEHICLE).items():
        q = np.einsum("tni,i,tni->tn", xs, a, xs)
        qdot = drift(xs, TAU0, PAPER_VEHICLE)
        growth = np.einsum("tni,i,tni->t", qdot, a, qdot) / n
        exact = float(PAPER_X0 @ (a * PAPER_X0)) + float(a @ g2) * times
        se = q.std(axis=1, ddof=1) / np.sqrt(n)
        bias = dt * times[1:] * growth.max() if scheme == "em" else 0.0
        err = np.abs(q.mean(axis=1) - exact)
        assert np.all(err[1:] <= N_SIGMA * se[1:] + bias), (name, err, se, bias)
        assert err[0] == pytest.approx(0.0, abs=1e-15)
        power = np.abs(float(a @ g2) * times[1:]) / se[1:]
        assert np.all(power > 10), (name, power)


def test_force_proportional_noise_short_time_covariance() -> None:
    """b = diag(gx X/m, …) (SPEC §1). The diagonal of P(t) = b bᵀ t + O(t³) (dP/dt =
    J P + P Jᵀ + b bᵀ and J has a zero diagonal), checked at t = 0.05 s within 4 SE
    (SE of a variance: σ² √(2/(n-1)), Gaussian at this short time)."""
    noise = ForceProportionalNoise((0.5, 0.4, 0.3, 0.5, 0.4, 0.3))
    tau = np.array([20.0, -15.0, 10.0, 1.0, -0.8, 0.6])
    g = noise.diag(tau, PAPER_VEHICLE)
    n, t = 8000, 0.05
    res = simulate(PAPER_VEHICLE, noise, PAPER_X0, tau, [t], n, dt=0.005, scheme="sra",
                   seed=9)
    want = g**2 * t
    se = want * np.sqrt(2.0 / (n - 1))
    assert np.all(np.abs(np.diag(res.cov[0]) - want) <= N_SIGMA * se)


# --------------------------------------------------------------------------------------
# Backends, seeds, threads, streaming statistics
# --------------------------------------------------------------------------------------

def test_numba_and_numpy_backends_agree_within_monte_carlo_error() -> None:
    """Different generators, same law: every mean within 5 SE of the difference, every
    covariance entry likewise, with SE(Σ_ij) = √((Σ_ii Σ_jj + Σ_ij²)/(n-1)) (Gaussian)."""
    noise = AdditiveNoise((0.04, 0.02, 0.04, 0.01, 0.01, 0.008))  # 10 × paper-high
    n = 4000
    times = [1.0, 6.0]
    kw = {"dt": 0.01, "scheme": "em"}
    a = simulate(PAPER_VEHICLE, noise, PAPER_X0, TAU0, times, n, seed=1, backend="numba",
                 **kw)
    b = simulate(PAPER_VEHICLE, noise, PAPER_X0, TAU0, times, n, seed=2, backend="numpy",
                 **kw)
    for k in range(len(times)):
        S = 0.5 * (a.cov[k] + b.cov[k])
        var = np.diag(S)
        se_mean = np.sqrt(2.0 * var / n)
        assert np.all(np.abs(a.mean[k] - b.mean[k]) <= 5 * se_mean)
        se_cov = np.sqrt(2.0 * (np.outer(var, var) + S**2) / (n - 1))
        assert np.all(np.abs(a.cov[k] - b.cov[k]) <= 5 * se_cov)
        # and the noise is really there: variances far from 0
        assert np.all(var > 10 * se_cov.diagonal())


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_seeds_reproduce_exactly_and_differ(backend: str) -> None:
    kw = {"params": PAPER_VEHICLE, "noise": ID_NOISE, "x0": PAPER_X0, "tau": TAU0,
          "times": [0.5, 1.0], "n_paths": 300, "dt": 0.01, "scheme": "sra",
          "backend": backend}
    r1, r2, r3 = simulate(seed=5, **kw), simulate(seed=5, **kw), simulate(seed=6, **kw)
    np.testing.assert_array_equal(r1.mean, r2.mean)
    np.testing.assert_array_equal(r1.cov, r2.cov)
    assert r1.seed == 5
    assert not np.any(r1.mean[-1] == r3.mean[-1])
    # seed=None draws fresh entropy and reports it, so the run can be replayed.
    r4 = simulate(seed=None, **kw)
    np.testing.assert_array_equal(simulate(seed=r4.seed, **kw).cov, r4.cov)


def test_numba_results_do_not_depend_on_threads_or_blocks(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    kw = {"params": PAPER_VEHICLE, "noise": ID_NOISE, "x0": PAPER_X0, "tau": TAU0,
          "times": [0.3, 1.0], "n_paths": 3000, "dt": 0.01, "seed": 77}
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate(**kw)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = simulate(**kw)
        # Blocks of 1 chunk per kernel call (as with a progress bar), same numbers.
        monkeypatch.setattr(integrators, "_BLOCK_BYTES", 1)
        blocks = simulate(progress=True, **kw)
    finally:
        numba.set_num_threads(before)
    for r in (many, blocks):
        np.testing.assert_array_equal(one.mean, r.mean)
        np.testing.assert_array_equal(one.cov, r.cov)
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_streaming_statistics_equal_np_cov_of_the_same_paths(
        backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # Several chunks in either backend, the last one partial.
    monkeypatch.setattr(integrators, "NUMPY_CHUNK", 128)
    n = 3 * integrators.NUMBA_CHUNK + 17
    kw = {"params": PAPER_VEHICLE, "noise": ID_NOISE, "x0": PAPER_X0, "tau": TAU0,
          "times": [0.0, 0.25, 1.0], "n_paths": n, "dt": 0.01, "scheme": "em", "seed": 3,
          "backend": backend}
    xs = sample_paths(**kw)
    res = simulate(**kw)
    assert isinstance(res, SimulationResult)
    assert res.mean.shape == (3, 6) and res.cov.shape == (3, 6, 6) and res.paths == n
    assert res.dt == 0.01 and res.scheme == "em" and res.backend == backend
    np.testing.assert_allclose(res.mean, xs.mean(axis=1), rtol=1e-12, atol=0)
    for k in range(1, 3):
        np.testing.assert_allclose(res.cov[k], np.cov(xs[k].T), rtol=1e-9,
                                   atol=1e-12 * np.abs(res.cov[k]).max())
    np.testing.assert_array_equal(res.cov[0], 0.0)


def test_streaming_statistics_keep_tiny_variances_around_large_means() -> None:
    """Variance 1e-16 around means ~0.1-0.3 (t = 0, per-path x0): naive E[x²] - E[x]²
    would return noise of order 1e-17 relative error ~1; shifted sums keep 1e-6."""
    rng = np.random.default_rng(0)
    n = 1000
    x0 = PAPER_X0 + 1e-8 * rng.standard_normal((n, 6))
    for backend in ("numba", "numpy"):
        res = simulate(PAPER_VEHICLE, NOISE_FREE, x0, TAU0, [0.0], n, seed=0,
                       backend=backend)
        np.testing.assert_allclose(res.cov[0], np.cov(x0.T), rtol=1e-6, atol=1e-22)
        np.testing.assert_allclose(res.mean[0], x0.mean(axis=0), rtol=1e-14)


# --------------------------------------------------------------------------------------
# propagate
# --------------------------------------------------------------------------------------

def test_propagate_steps_exactly_and_obeys_the_energy_identity() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(scale=0.3, size=(50, 6))
    # noise-free: 3 steps of 0.01 and one of 0.005 (duration 0.035)
    want = x
    for h in (0.01, 0.01, 0.01, 0.035 - 0.03):
        want = em_step(want, TAU0, 0.0, h, 0.0, ASYM)
    got = propagate(x, TAU0, np.zeros(6), 0.035, 0.01, ASYM, rng)
    np.testing.assert_allclose(got, want, rtol=1e-13)
    np.testing.assert_array_equal(propagate(x, TAU0, np.ones(6), 0.0, 0.01, ASYM, rng), x)
    # same Generator state, same result
    a = propagate(x, TAU0, np.ones(6), 0.2, 0.01, ASYM, np.random.default_rng(4), "sra")
    b = propagate(x, TAU0, np.ones(6), 0.2, 0.01, ASYM, np.random.default_rng(4), "sra")
    np.testing.assert_array_equal(a, b)
    # E|v|² identity over a batch of given states (SRA, 4 SE).
    n, T = 4000, 3.0
    g = np.asarray(ID_NOISE.gamma)
    xs = np.tile(PAPER_X0, (n, 1))
    out = propagate(xs, TAU0, g, T, 0.01, PAPER_VEHICLE, np.random.default_rng(8), "sra")
    q = np.sum(out[:, :3] ** 2, axis=1)
    exact = float(PAPER_X0[:3] @ PAPER_X0[:3]) + float(np.sum(g[:3] ** 2)) * T
    assert abs(q.mean() - exact) <= N_SIGMA * q.std(ddof=1) / np.sqrt(n)


# --------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------

BASE = {"params": PAPER_VEHICLE, "noise": ID_NOISE, "x0": PAPER_X0, "tau": TAU0,
        "times": [1.0], "n_paths": 10, "dt": 0.01, "scheme": "em", "seed": 0}


@pytest.mark.parametrize(("key", "value", "word"), [
    ("times", [1.0, 0.5], "times"),
    ("times", [-1.0], "times"),
    ("times", [np.nan], "times"),
    ("times", [], "times"),
    ("times", [[1.0]], "times"),
    ("dt", 0.0, "dt"),
    ("dt", -0.01, "dt"),
    ("dt", np.inf, "dt"),
    ("dt", "0.01", "dt"),
    ("n_paths", 1, "n_paths"),
    ("n_paths", 2.5, "n_paths"),
    ("n_paths", True, "n_paths"),
    ("scheme", "rk4", "scheme"),
    ("backend", "cuda", "backend"),
    ("x0", np.zeros(5), "x0"),
    ("x0", np.zeros((3, 6)), "x0"),
    ("x0", np.full(6, np.inf), "x0"),
    ("tau", np.zeros(7), "tau"),
    ("tau", [np.nan] * 6, "tau"),
    ("seed", -1, "seed"),
    ("seed", 1.5, "seed"),
    ("params", "paper", "params"),
    ("noise", (1.0,) * 6, "noise"),
])
def test_bad_input_raises_value_error_naming_the_parameter(key: str, value: object,
                                                           word: str) -> None:
    kw = dict(BASE, **{key: value})
    if key == "backend":
        kw["backend"] = value
    with pytest.raises(ValueError, match=word):
        simulate(**kw)  # type: ignore[arg-type]


def test_sample_paths_allows_one_path_simulate_needs_two() -> None:
    kw = dict(BASE, n_paths=1)
    assert sample_paths(**kw).shape == (1, 1, 6)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_paths"):
        simulate(**kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_divergence_is_an_error_not_nan(backend: str) -> None:
    with pytest.raises(FloatingPointError, match="dt"):
        simulate(ASYM, NOISE_FREE, np.full(6, 50.0), TAU0, [40.0], 2, dt=0.5, seed=0,
                 backend=backend)


def test_propagate_bad_input() -> None:
    x = np.zeros((3, 6))
    rng = np.random.default_rng(0)
    g = np.zeros(6)
    with pytest.raises(ValueError, match="duration"):
        propagate(x, TAU0, g, -1.0, 0.01, ASYM, rng)
    with pytest.raises(ValueError, match="dt"):
        propagate(x, TAU0, g, 1.0, 0.0, ASYM, rng)
    with pytest.raises(ValueError, match="scheme"):
        propagate(x, TAU0, g, 1.0, 0.01, ASYM, rng, "rk")
    with pytest.raises(ValueError, match="rng"):
        propagate(x, TAU0, g, 1.0, 0.01, ASYM, 0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="x"):
        propagate(np.zeros((3, 5)), TAU0, g, 1.0, 0.01, ASYM, rng)
    with pytest.raises(FloatingPointError, match="dt"):
        propagate(np.full((3, 6), 50.0), TAU0, g, 40.0, 0.5, ASYM, rng)
