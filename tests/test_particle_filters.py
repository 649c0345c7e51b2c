"""Particle filter and Rao-Blackwellised PF against independent oracles.

Oracles: the library's SRA1 step (the PF's compiled kernel must be the same scheme, bitwise),
scipy's matrix exponential (the RBPF's rotations), the exact Kalman filter of a linear-Gaussian
case (known ω: the RBPF's v-filters must be it), the closed-form Kalman posterior of one
reading under the Gaussian prior (the rescue step), χ² laws of NEES over Monte Carlo runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from auv_gym.estimators import chi2_bounds, evaluate, make_estimator, run_estimator
from auv_gym.estimators.metrics import nees, versus_reference
from auv_gym.estimators.particle import ParticleFilter, sra1_substeps
from auv_gym.estimators.rbpf import RaoBlackwellizedPF, _substeps, rotation
from auv_gym.estimators.scenarios import bench_scenario
from auv_gym.estimators.truth import Scenario, simulate_truth
from auv_gym.integrators import sra1_step
from auv_gym.noise import AdditiveNoise
from auv_gym.sensors import SensorSuite, gyro


def test_pf_kernel_is_the_librarys_sra1_step_bitwise():
    sc = bench_scenario("force-proportional")
    p = sc.params
    g = sc.noise.diag(sc.tau_array, p)
    rng = np.random.default_rng(0)
    X = rng.standard_normal((7, 6)) * 0.3
    normals = rng.standard_normal((3, 7, 6, 2))
    h = 0.01
    Y = X.copy()
    sra1_substeps(Y, h, normals, g, sc.tau_array * p.input_scale,
                  np.asarray(p.inertia_terms, dtype=np.float64))
    Z = X.copy()
    for s in range(3):
        dW = math.sqrt(h) * normals[s, :, :, 0]
        dI = 0.5 * h**1.5 * (normals[s, :, :, 0] + normals[s, :, :, 1] / math.sqrt(3.0))
        Z = sra1_step(Z, sc.tau_array, g, h, dW, dI, p)
    np.testing.assert_allclose(Y, Z, rtol=0, atol=1e-15)


def test_rotation_is_the_matrix_exponential():
    rng = np.random.default_rng(1)
    for a in [*rng.standard_normal((5, 3)), np.array([1e-9, 0, 2e-9]), np.zeros(3)]:
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        np.testing.assert_allclose(rotation(a), expm(K), atol=1e-14)


def test_rbpf_kernel_matches_the_numpy_formulas():
    sc = bench_scenario("force-proportional")
    f = RaoBlackwellizedPF(sc.params, sc.noise, sc.tau_array, n_particles=20, seed=3)
    f.reset(sc.m0, sc.P0)
    w, mv, Pv = f.w.copy(), f.mv.copy(), f.Pv.copy()
    normals = np.random.default_rng(1).standard_normal((3, 20, 3))
    h = 0.01
    W, M, P = w.copy(), mv.copy(), Pv.copy()
    _substeps(W, M, P, h, normals, f.gw, f.qv, f.fm, f.cw, f.k)
    Qh = np.diag(f.qv) * h
    for s in range(3):
        dW = normals[s] * (f.gw * math.sqrt(h))
        c0 = f._c(w)
        wn = w + 0.5 * (c0 + f._c(w + c0 * h + dW)) * h + dW
        wm = 0.5 * (w + wn)
        Phi, Phi2 = rotation(-wm * h), rotation(-wm * 0.5 * h)
        mv = np.einsum("nij,nj->ni", Phi, mv) + (Phi2 @ f.fm) * h
        Pv = Phi @ Pv @ np.swapaxes(Phi, 1, 2) + Phi2 @ Qh @ np.swapaxes(Phi2, 1, 2)
        w = wn
    np.testing.assert_allclose(W, w, atol=1e-15)
    np.testing.assert_allclose(M, mv, atol=1e-15)
    np.testing.assert_allclose(P, Pv, atol=1e-17)


def test_rbpf_with_known_rates_is_the_exact_kalman_filter():
    # g_ω = 0 and a point prior on ω: every particle has the same deterministic ω path and
    # v is linear-Gaussian given it. The oracle: a Kalman filter whose transition over
    # each interval is the fundamental matrix of dv/dt = -ω(t) × v + F/m, integrated with
    # ω(t) by scipy's solve_ivp (tight tolerances), Q by the same ODE for P.
    from scipy.integrate import solve_ivp

    noise = AdditiveNoise((4e-3, 2e-3, 4e-3, 0.0, 0.0, 0.0))
    sc = Scenario("known-rates", noise=noise, tau=(6.0, -3.0, 2.0, 0.05, -0.02, 0.03),
                  P0_std=(0.05, 0.05, 0.05, 1e-12, 1e-12, 1e-12), t_end=1.0,
                  sensors=SensorSuite(gyro=None))
    f = RaoBlackwellizedPF(sc.params, sc.noise, sc.tau_array, n_particles=10, dt=0.002,
                           seed=0)
    f.reset(sc.m0, sc.P0)
    p = sc.params
    I = np.array([p.Ix, p.Iy, p.Iz])
    k = np.array([(p.Iy - p.Iz) / p.Ix, (p.Iz - p.Ix) / p.Iy, (p.Ix - p.Iy) / p.Iz])
    fm = sc.tau_array[:3] / p.mass
    cw = sc.tau_array[3:] / I

    qv = np.diag(np.square(noise.gamma[:3]))

    def rhs(_t, y):
        w, m, P = y[:3], y[3:6], y[6:].reshape(3, 3)
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        dw = cw + k * np.array([w[1] * w[2], w[0] * w[2], w[0] * w[1]])
        return np.concatenate([dw, -W @ m + fm, (-W @ P - P @ W.T + qv).ravel()])

    y = np.concatenate([sc.m0[3:], sc.m0[:3], sc.P0[:3, :3].ravel()])
    dvl_s = sc.sensors.dvl
    rng = np.random.default_rng(4)
    t = 0.0
    for t_next in (0.2, 0.4, 0.6):
        y = solve_ivp(rhs, (t, t_next), y, rtol=1e-11, atol=1e-14).y[:, -1]
        f.predict_to(t_next)
        z = y[3:6] + rng.standard_normal(3) * 0.01
        m, P = y[3:6], y[6:].reshape(3, 3)
        S = P + dvl_s.R
        K = P @ np.linalg.inv(S)
        y = np.concatenate([y[:3], m + K @ (z - m), ((np.eye(3) - K) @ P).ravel()])
        f.update(dvl_s, z)
        t = t_next
        np.testing.assert_allclose(f.x[3:], y[:3], atol=1e-9)
        np.testing.assert_allclose(f.x[:3], y[3:6], rtol=0, atol=1e-6 * 0.01)
        np.testing.assert_allclose(f.P[:3, :3], y[6:].reshape(3, 3), rtol=1e-4)


@pytest.mark.parametrize("cls", [ParticleFilter, RaoBlackwellizedPF])
def test_rescue_step_gives_the_kalman_posterior_of_the_first_precise_reading(cls):
    # The prior N(m0, P0) has ω σ = 0.02 rad/s, 20 × the gyro's σ in 3 axes: weighting
    # alone leaves an effective sample size of a few particles. Over a short interval the
    # prior stays Gaussian, so the exact posterior of the reading is the Kalman one.
    sc = bench_scenario("paper-high")
    g = gyro()
    f = cls(sc.params, sc.noise, sc.tau_array, n_particles=4000, seed=11)
    f.reset(sc.m0, sc.P0)
    f.predict_to(1e-4)
    m_prior, P_prior = f.x.copy(), f.P.copy()
    z = sc.m0[3:] + np.array([0.015, -0.01, 0.02])  # about one prior σ off in each axis
    f.update(g, z)
    assert f.rescues == 1
    H = g.H
    S = H @ P_prior @ H.T + g.R
    K = P_prior @ H.T @ np.linalg.inv(S)
    m_post = m_prior + K @ (z - H @ m_prior)
    P_post = P_prior - K @ S @ K.T
    se = np.sqrt(np.diag(P_post) / 4000)
    assert np.all(np.abs(f.x[3:] - m_post[3:]) < 5 * se[3:] + 2e-5)
    np.testing.assert_allclose(np.diag(f.P)[3:], np.diag(P_post)[3:], rtol=0.15)
    # Without the rescue step the same reading collapses the particles.
    plain = cls(sc.params, sc.noise, sc.tau_array, n_particles=4000, seed=11, ess_rescue=0.0)
    plain.reset(sc.m0, sc.P0)
    plain.predict_to(1e-4)
    plain.update(g, z)
    assert np.max(np.abs(np.diag(plain.P)[3:] / np.diag(P_post)[3:] - 1)) > 0.3


def test_rbpf_dvl_rescue_gives_the_kalman_posterior_and_moves_omega():
    # A prior whose v is tied to ω (v - m_v = 2 (ω - m_ω) + small): the particles' Kalman
    # means of v spread 10 DVL σ apart, so weighting a DVL reading alone leaves a few particles;
    # the joint (m_v, ω) rescue must give the Kalman posterior of the (Gaussian) prior,
    # ω included, which the reading moves only through the v-ω correlation.
    from auv_gym.sensors import dvl

    sc = bench_scenario("paper-high")
    s = dvl()
    A = np.zeros((6, 6))
    A[3:, 3:] = 0.05 * np.eye(3)
    A[:3, 3:] = 0.1 * np.eye(3)
    A[:3, :3] = 0.002 * np.eye(3)
    P0 = A @ A.T
    n = 4000
    f = RaoBlackwellizedPF(sc.params, sc.noise, sc.tau_array, n_particles=n, seed=12)
    f.reset(sc.m0, P0)
    f.predict_to(1e-4)
    m_prior, P_prior = f.x.copy(), f.P.copy()
    z = sc.m0[:3] + np.array([0.08, -0.06, 0.1])  # about one prior σ off in each axis
    f.update(s, z)
    assert f.rescues == 1
    H = s.H
    S = H @ P_prior @ H.T + s.R
    K = P_prior @ H.T @ np.linalg.inv(S)
    m_post = m_prior + K @ (z - H @ m_prior)
    P_post = P_prior - K @ S @ K.T
    se = np.sqrt(np.diag(P_post) / n)
    assert np.all(np.abs(f.x - m_post) < 5 * se + 2e-5), (f.x - m_post) / se
    assert np.abs(m_post[3:] - m_prior[3:]).min() > 0.02  # ω did move
    np.testing.assert_allclose(np.diag(f.P), np.diag(P_post), rtol=0.15)
    # Without the rescue step the same reading collapses the weights.
    plain = RaoBlackwellizedPF(sc.params, sc.noise, sc.tau_array, n_particles=n, seed=12,
                               ess_rescue=0.0)
    plain.reset(sc.m0, P0)
    plain.predict_to(1e-4)
    plain.update(s, z)
    assert np.max(np.abs(plain.x - m_post) / se) > 10  # (seeds 0-5: 30-47 SE off)


@pytest.fixture(scope="module")
def easy_truth():
    sc = bench_scenario("paper-high").replace(t_end=2.0)
    return simulate_truth(sc, 12, seed=21)


def test_rbpf_and_pf_are_consistent_and_agree_with_the_ekf_where_the_law_is_gaussian(
        easy_truth):
    truth = easy_truth
    sc = truth.scenario
    lo, hi = chi2_bounds(6, truth.n_runs, 0.99)
    ekf = run_estimator(make_estimator("ekf2", sc), truth)
    for name, n in (("rbpf", 400), ("pf", 1500)):
        runs = run_estimator(make_estimator(name, sc, n_particles=n, seed=5), truth)
        m = evaluate(runs, truth, t_min=0.2)
        assert lo < m.nees.mean < 1.4 * hi, name
        # Near-Gaussian posterior: the particle means sit well inside the EKF's σ.
        score = versus_reference(runs, ekf, t_min=0.2)
        assert score.mean_sigma < (0.35 if name == "rbpf" else 0.8), name
        assert 0.7 < score.cov_ratio < 1.3, name
        assert m.repairs == 0 and m.failures == 0


def test_versus_reference_by_hand(easy_truth):
    ekf = run_estimator(make_estimator("ekf2", easy_truth.scenario), easy_truth.subset(2))
    same = versus_reference(ekf, ekf)
    assert same.mean_sigma == 0.0 and same.cov_ratio == pytest.approx(1.0)
    import dataclasses

    wide = dataclasses.replace(ekf, P=4.0 * ekf.P, x=ekf.x + 0.0)
    s = versus_reference(wide, ekf)
    assert s.cov_ratio == pytest.approx(4.0) and s.cov_ratio_linear == pytest.approx(4.0)
    # Shift every mean by one reference σ along vx: distance 1 σ everywhere.
    shifted = dataclasses.replace(ekf, x=ekf.x + np.sqrt(ekf.P[..., 0, 0])[..., None]
                                  * np.eye(6)[0])
    d = versus_reference(shifted, ekf)
    expect = np.sqrt(nees(ekf.x, ekf.P, shifted.x))
    assert d.mean_sigma == pytest.approx(float(np.mean(expect)))
    assert d.mean_sigma >= 1.0 - 1e-12  # ≥ 1 σ: correlations only lengthen it


def test_particle_filters_reject_bad_options():
    sc = bench_scenario("paper-high")
    for cls in (ParticleFilter, RaoBlackwellizedPF):
        with pytest.raises(ValueError, match="n_particles"):
            cls(sc.params, sc.noise, sc.tau_array, n_particles=3)
        with pytest.raises(ValueError, match="ess_rescue"):
            cls(sc.params, sc.noise, sc.tau_array, ess_rescue=1.5)


def test_rts_smoothers_are_consistent_beat_their_filters_and_agree(easy_truth):
    from auv_gym.estimators.bench import benchmark
    from auv_gym.estimators.smoother import rts_ekf, rts_ukf
    from auv_gym.estimators.truth import default_t_min

    truth = easy_truth.subset(8)
    sc = truth.scenario
    t_min = default_t_min(sc.sensors)
    # Each filter runs once; its smoother is applied to that track (what the registry's
    # ekf2-rts / ukf-rts rows do, checked on one run at the end).
    filt = {f: run_estimator(make_estimator(f, sc), truth) for f in ("ekf2", "ukf")}
    smooth = {"ekf2": rts_ekf(filt["ekf2"], sc), "ukf": rts_ukf(filt["ukf"], sc)}
    lo, hi = chi2_bounds(6, truth.n_runs, 0.99)
    for f in ("ekf2", "ukf"):
        s = evaluate(smooth[f], truth, t_min=t_min)
        m = evaluate(filt[f], truth, t_min=t_min)
        assert lo < s.nees.mean < hi
        # All of a run's readings: smaller errors than the filter's (v: the DVL every 0.2 s).
        assert s.rmse_linear < 0.85 * m.rmse_linear
        assert s.rmse_angular < m.rmse_angular
    # Smoothing changes nothing at the last time (no later reading); the two smoothers
    # are the same smoother where the model is nearly linear.
    a, b = smooth["ukf"], rts_ekf(filt["ukf"], sc)
    np.testing.assert_array_equal(a.x[:, -1], filt["ukf"].x[:, -1])
    assert np.max(np.sqrt(nees(a.x, a.P, b.x))) < 0.05
    # The registry rows are these smoothers over their filters' tracks.
    one = truth.subset(1)
    res = benchmark(sc, ["ekf2-rts"], truth=one)
    want = evaluate(rts_ekf(run_estimator(make_estimator("ekf2", sc), one), sc), one,
                    t_min=t_min)
    np.testing.assert_array_equal(res.metrics["ekf2-rts"].rmse, want.rmse)


def test_fast_tumble_separates_the_gaussian_filters_from_the_rbpf():
    # fast-tumble (ω prior σ 1 rad/s, DVL alone at 1 Hz): between two readings v turns by
    # up to radians about a poorly known axis. The Gaussian filters leave the χ² bounds
    # by far; the RBPF, exact as its particles grow, stays near them with a lower RMSE.
    sc = bench_scenario("fast-tumble")
    assert sc.sensors.gyro is None and sc.sensors.dvl.rate_hz == 1.0
    truth = simulate_truth(sc.replace(t_end=4.0), 6, seed=2)
    lo, hi = chi2_bounds(6, truth.n_runs, 0.99)
    m = {name: evaluate(run_estimator(make_estimator(name, truth.scenario, **kw), truth),
                        truth, t_min=1.0)
         for name, kw in (("ekf2", {}), ("ukf", {}),
                          ("rbpf", {"n_particles": 500, "seed": 4}))}
    assert m["ekf2"].nees.mean > 3 * hi and m["ukf"].nees.mean > 3 * hi
    assert lo < m["rbpf"].nees.mean < 1.4 * hi
    assert m["rbpf"].rmse_linear < 0.8 * m["ekf2"].rmse_linear
