"""Estimators of SPEC §6: consistency, accuracy, cross-checks, safety, schedules."""

from __future__ import annotations

import contextlib
import io
import json
import runpy
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from _est_runs import N_RUNS, T_END, shared_runs, shared_truths
from filterpy.kalman import ExtendedKalmanFilter, SimplexSigmaPoints, UnscentedKalmanFilter

from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, jacobian
from auv_gym.estimators import (
    ESTIMATORS,
    BatchedUKF,
    ContinuousDiscreteEKF,
    MomentPredictor,
    SDEEnsembleKF,
    benchmark,
    chi2_bounds,
    evaluate,
    make_estimator,
    metrics_table,
    predictor_check,
    repair_psd,
    rmse,
    run_estimator,
    run_filter,
    scenario,
    simulate_truth,
    van_loan,
)
from auv_gym.estimators.ukf import (
    cubature_points,
    drift_rk4,
    merwe_points,
    propagate_sigma_moments,
)
from auv_gym.integrators import sample_paths
from auv_gym.moments import predict
from auv_gym.noise import PAPER_HIGH, PAPER_LOW, diffusion_cov
from auv_gym.sensors import SensorSuite, dvl, gyro

NO_SENSORS = SensorSuite(None, None)


@pytest.fixture(scope="module")
def truths():
    return shared_truths()


@pytest.fixture(scope="module")
def results(truths):
    """Metrics of predictor, ekf2 and ukf on both scenarios (the runs computed once per
    session, tests/_est_runs.py; the predictor's belief, the same in every run, is run
    once and scored against all N truth runs)."""
    return {key: evaluate(runs, truths[key[0]]) for key, runs in shared_runs().items()}


# -- the results the issue asks for ---------------------------------------------------

@pytest.mark.parametrize("sc_name", ["paper-low", "paper-high"])
@pytest.mark.parametrize("est", ["ekf2", "ukf"])
def test_filters_are_consistent(results, sc_name, est):
    m = results[sc_name, est]
    # ANEES at each step against chi2.ppf([.025, .975], 6N)/N (SPEC §6). The steps of one
    # run are strongly correlated (with this little process noise an error persists for
    # seconds), so the share of steps inside is a coarse statistic of a few effective
    # samples: require a majority. The sharp check is on the time-averaged ANEES: an
    # average of correlated χ²(6N)/N variables is less spread than one of them, so it lies
    # inside the per-step 99% bounds for a consistent filter.
    lo99, hi99 = chi2_bounds(6, N_RUNS, 0.99)
    assert m.nees.fraction_inside >= 0.6, m.nees.as_dict()
    assert lo99 < m.nees.mean < hi99, m.nees.as_dict()
    for sensor, c in m.nis.items():
        # Innovations of a consistent filter are white: the K steps are independent, so
        # the share inside is Binomial(K, 0.95)/K; allow 4 standard errors.
        K = c.average.size
        assert c.fraction_inside >= 0.95 - 4 * np.sqrt(0.95 * 0.05 / K), (sensor, c.as_dict())
        # All N·K innovations together: their mean is χ²(dim·N·K)/(N·K); 99.9% bounds
        # (4 such checks per filter; the tolerance is a few percent of dim).
        lo, hi = chi2_bounds(c.dim, N_RUNS * K, 0.999)
        assert lo < c.mean < hi, (sensor, c.as_dict())
    assert m.repairs == 0 and m.failures == 0


@pytest.mark.parametrize("sc_name", ["paper-low", "paper-high"])
@pytest.mark.parametrize("est", ["ekf2", "ukf"])
def test_filter_rmse_far_below_predictor(results, sc_name, est):
    f, p = results[sc_name, est], results[sc_name, "predictor"]
    assert f.rmse_linear < p.rmse_linear / 4 and f.rmse_angular < p.rmse_angular / 4
    assert np.all(f.rmse < p.rmse / 3)  # every state, velocities (DVL) and rates (gyro)


def test_predictor_is_marginally_consistent_but_learns_nothing(results):
    # The predictor's N(m, P) is the right marginal law of the state (x0 ~ N(m0, P0)),
    # so its ANEES is χ²-consistent too; its errors just never shrink.
    m = results["paper-high", "predictor"]
    lo99, hi99 = chi2_bounds(6, N_RUNS, 0.99)
    assert lo99 < m.nees.mean < hi99
    assert m.rmse[3] > 0.5 * 0.02  # of the order of the prior spread (P0 std 0.02 rad/s)


def test_consistency_check_has_power(truths):
    # The same EKF told the wrong noise (paper-low for paper-high truth) is overconfident.
    truth = truths["paper-high"].subset(8)
    sc = truth.scenario
    ekf = ContinuousDiscreteEKF(sc.params, PAPER_LOW, sc.tau_array)
    m = evaluate(run_estimator(ekf, truth), truth)
    assert m.nees.mean > chi2_bounds(6, 8, 0.99)[1]
    assert m.nees.fraction_inside < 0.5


def test_enkf_agrees_with_ekf(truths):
    truth = truths["paper-high"]
    sub = simulate_truth(truth.scenario.replace(t_end=2.0), 8, seed=5)
    enkf = evaluate(run_estimator(make_estimator("enkf", sub.scenario, n_members=200,
                                                 seed=1), sub), sub)
    ekf = evaluate(run_estimator(make_estimator("ekf2", sub.scenario), sub), sub)
    np.testing.assert_allclose(enkf.rmse, ekf.rmse, rtol=0.25)
    lo, hi = chi2_bounds(6, 8, 0.99)
    assert lo < enkf.nees.mean < 1.3 * hi  # finite-ensemble sampling error allowed
    # The same seed gives the same ensemble results.
    again = evaluate(run_estimator(make_estimator("enkf", sub.scenario, n_members=200,
                                                  seed=1), sub), sub)
    np.testing.assert_array_equal(again.rmse, enkf.rmse)


# -- cross-checks ----------------------------------------------------------------------

def test_sigma_point_moment_ode_reproduces_eq5_for_a_degree3_rule():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6)) * 0.1
    P0 = A @ A.T + 0.01 * np.eye(6)  # large P: the second-order mean term matters
    tau = np.array([5.0, -3.0, 2.0, 0.1, 0.05, -0.1])
    ref = predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, tau, [2.0], P0=P0)
    m, P = propagate_sigma_moments(PAPER_X0, P0, tau, 2.0, PAPER_VEHICLE, PAPER_HIGH,
                                   merwe_points(), n_steps=200)
    np.testing.assert_allclose(m, ref.mean[-1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(P, ref.cov[-1], rtol=0, atol=1e-10 * np.abs(P).max())
    # The check can fail: filterpy's simplex rule matches mean and covariance but not the
    # third moments, so its dP/dt is wrong for the quadratic drift.
    _, Ps = propagate_sigma_moments(PAPER_X0, P0, tau, 2.0, PAPER_VEHICLE, PAPER_HIGH,
                                    SimplexSigmaPoints(6), n_steps=200)
    assert np.abs(Ps - ref.cov[-1]).max() > 1e-3 * np.abs(P).max()


def test_ckf_is_the_cubature_rule_and_differs_from_the_ukf_by_the_beta_term():
    # Arasaratnam & Haykin 2009, eq. 34-35: 2n points m ± √n L e_k, weights 1/(2n).
    rng = np.random.default_rng(4)
    A = rng.standard_normal((6, 6)) * 0.05
    P0 = A @ A.T + 1e-3 * np.eye(6)
    pts = cubature_points()
    chi = pts.sigma_points(PAPER_X0, P0)
    L = np.linalg.cholesky(P0)
    ref = np.concatenate([PAPER_X0 + np.sqrt(6) * L.T, PAPER_X0 - np.sqrt(6) * L.T])
    np.testing.assert_allclose(chi[1:], ref, atol=1e-15)
    assert pts.Wm[0] == 0 and pts.Wc[0] == 0
    np.testing.assert_allclose(pts.Wm[1:], 1 / 12), np.testing.assert_allclose(pts.Wc[1:],
                                                                                1 / 12)
    # One predict of both filters from the same wide belief: same mean, and the
    # covariances differ by exactly Wc0 (χ0 - x̄)(χ0 - x̄)ᵀ, Wc0 = β = 2 for the ukf.
    sc = scenario("paper-high")
    ukf, ckf = make_estimator("ukf", sc), make_estimator("ckf", sc)
    for f in (ukf, ckf):
        f.reset(PAPER_X0, P0)
        f.predict_to(1.0)
    np.testing.assert_allclose(ckf.x, ukf.x, atol=1e-15)
    centre = drift_rk4(PAPER_X0, sc.tau_array, sc.params, 1.0)  # χ0 through the flow
    d = centre - ckf.x
    assert np.abs(d).max() > 1e-6  # the flow is nonlinear: the β-term is not zero here
    np.testing.assert_allclose(ukf.P - ckf.P, 2.0 * np.outer(d, d), atol=1e-15)


def test_van_loan_matches_block_exponential_and_limits():
    rng = np.random.default_rng(1)
    for scale, dt in ((0.3, 0.02), (0.3, 1.0), (5.0, 2.0)):
        J = rng.standard_normal((6, 6)) * scale
        B = rng.standard_normal((6, 6)) * 1e-3
        Qc = B @ B.T
        M = np.zeros((12, 12))
        M[:6, :6], M[:6, 6:], M[6:, 6:] = -J, Qc, J.T
        G = scipy.linalg.expm(M * dt)
        Phi_ref = G[6:, 6:].T
        Phi, Q = van_loan(J, Qc, dt)
        np.testing.assert_allclose(Phi, Phi_ref, atol=1e-11 * np.abs(Phi_ref).max())
        np.testing.assert_allclose(Q, Phi_ref @ G[:6, 6:], atol=1e-10 * np.abs(Q).max())
    Qc = np.diag([1.0, 2, 3, 4, 5, 6])
    Phi, Q = van_loan(np.zeros((6, 6)), Qc, 0.5)  # no dynamics: Brownian motion
    np.testing.assert_allclose(Phi, np.eye(6))
    np.testing.assert_allclose(Q, 0.5 * Qc)


def test_batched_ukf_equals_filterpy_stock_loop():
    sc = scenario("force-proportional").replace(t_end=1.0)  # under a constant force
    truth = simulate_truth(sc, 1, seed=3)
    fast = BatchedUKF(sc.params, sc.noise, sc.tau_array, batched=True)
    stock = BatchedUKF(sc.params, sc.noise, sc.tau_array, batched=False)
    assert isinstance(fast, UnscentedKalmanFilter)
    a = run_filter(fast, truth.times, truth.run_measurements(0), sc.sensors,
                   truth.x0_mean, truth.P0)
    b = run_filter(stock, truth.times, truth.run_measurements(0), sc.sensors,
                   truth.x0_mean, truth.P0)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(a.P, b.P, rtol=0, atol=1e-16)
    # The batched flow is the RK4 flow of each point on its own.
    pts = fast.points_fn.sigma_points(truth.x0_mean, truth.P0)
    one = np.stack([drift_rk4(p, sc.tau_array, sc.params, 0.05) for p in pts])
    np.testing.assert_allclose(drift_rk4(pts, sc.tau_array, sc.params, 0.05), one,
                               atol=1e-15)


def test_batched_ukf_step_equals_filterpys_stock_predict_and_update_from_a_wide_belief():
    # One predict and two readings at the same instant (DVL, then gyro) from a wide,
    # correlated belief, where the unscented transform's round-off is largest: the batched
    # array products against filterpy's own predict/update loops (the stock path).
    sc = scenario("paper-high")
    rng = np.random.default_rng(11)
    A = rng.standard_normal((6, 6)) * 0.1
    P0 = A @ A.T + 1e-3 * np.eye(6)
    fast = BatchedUKF(sc.params, sc.noise, sc.tau_array, batched=True)
    stock = BatchedUKF(sc.params, sc.noise, sc.tau_array, batched=False)
    out = {}
    for f in (fast, stock):
        f.reset(PAPER_X0, P0)
        f.predict_to(0.5)
        prior = (f.x.copy(), f.P.copy())
        i1 = f.update(dvl(), np.array([0.05, 0.01, 0.02]))
        i2 = f.update(gyro(), np.array([0.2, -0.15, 0.1]))
        out[f.batched] = (prior, f.x.copy(), f.P.copy(), i1, i2)
    (pa, xa, Pa, a1, a2), (pb, xb, Pb, b1, b2) = out[True], out[False]
    np.testing.assert_array_equal(pa[0], pb[0])  # the prior: filterpy's order, bitwise
    np.testing.assert_array_equal(pa[1], pb[1])
    scale = np.abs(pb[1]).max()  # P - K S Kᵀ cancels from the prior's size
    np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Pa, Pb, rtol=0, atol=1e-13 * scale)
    for u, v in ((a1, b1), (a2, b2)):
        assert u.nis == pytest.approx(v.nis, rel=1e-12)
        assert u.log_likelihood == pytest.approx(v.log_likelihood, rel=1e-12)
    assert np.abs(xa - pa[0]).max() > 1e-3  # the readings moved the belief
    # A non-finite Jacobian gives a NaN Q (the estimator then rolls back), never a hang.
    _, Q = van_loan(np.full((6, 6), np.inf), np.eye(6), 0.1)
    assert np.isnan(Q).all()


def test_ekf_predict_is_eq5_and_update_is_filterpys_joseph_form():
    sc = scenario("paper-high")
    ekf = ContinuousDiscreteEKF(sc.params, sc.noise, sc.tau_array)
    assert isinstance(ekf, ExtendedKalmanFilter)
    ekf.reset(sc.m0, sc.P0)
    ekf.predict_to(0.7)
    ref = predict(sc.params, sc.noise, sc.m0, sc.tau_array, [0.7], P0=sc.P0)
    np.testing.assert_allclose(ekf.x, ref.mean[-1], atol=1e-12)
    np.testing.assert_allclose(ekf.P, ref.cov[-1], atol=1e-9 * np.abs(ref.cov).max())
    # Update against the textbook Joseph form written out here.
    s = dvl()
    z = np.array([0.05, 0.01, 0.02])
    P, x, H, R = ekf.P.copy(), ekf.x.copy(), s.H, s.R
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(6) - K @ H
    inn = ekf.update(s, z)
    np.testing.assert_allclose(ekf.x, x + K @ (z - H @ x), atol=1e-14)
    np.testing.assert_allclose(ekf.P, IKH @ P @ IKH.T + K @ R @ K.T, atol=1e-18)
    assert inn.nis == pytest.approx(float((z - H @ x) @ np.linalg.solve(S, z - H @ x)))
    assert inn.dim == 3 and inn.sensor == "dvl"


def test_second_order_mean_beats_first_order_where_P_is_large():
    # Strongly correlated (x2, x6) and (x3, x5): eq. 5a's correction P26 - P35 drives
    # <x1>; the first-order EKF misses it. Oracle: Monte Carlo of the SDE itself.
    sd = np.array([0.2, 0.2, 0.2, 0.2, 0.2, 0.2])
    C = np.eye(6)
    C[1, 5] = C[5, 1] = 0.8
    C[2, 4] = C[4, 2] = -0.8
    P0 = C * np.outer(sd, sd)
    x0 = PAPER_X0
    tau = np.zeros(6)
    M, t_out = 4000, np.array([0.0, 0.5, 1.0])
    rng = np.random.default_rng(7)
    starts = x0 + rng.standard_normal((M, 6)) @ np.linalg.cholesky(P0).T
    paths = sample_paths(PAPER_VEHICLE, PAPER_HIGH, starts, tau, t_out, n_paths=M,
                         dt=0.01, scheme="sra", seed=8, backend="numpy")  # (T, M, 6)
    mc_mean, mc_se = paths.mean(axis=1), paths.std(axis=1, ddof=1) / np.sqrt(M)
    z = {}
    for order in (True, False):
        ekf = ContinuousDiscreteEKF(PAPER_VEHICLE, PAPER_HIGH, tau, second_order=order)
        run = run_filter(ekf, t_out, {}, NO_SENSORS, x0, P0)
        z[order] = np.abs(run.x[-1] - mc_mean[-1]) / mc_se[-1]
    assert z[True].max() < 4.5  # 6 z-scores of a correct mean
    assert z[False][0] > 10  # <x1> moves by ~0.064 m/s, ~20 standard errors
    assert z[False].max() > 3 * z[True].max()


def test_predictor_in_runner_follows_reference_and_ignores_readings(truths):
    truth = truths["paper-high"]
    sc = truth.scenario
    pred = MomentPredictor(sc.params, sc.noise, sc.tau_array)
    run = run_filter(pred, truth.times, truth.run_measurements(0), sc.sensors,
                     truth.x0_mean, truth.P0)
    ref = predict(sc.params, sc.noise, sc.m0, sc.tau_array, truth.times[::50], P0=sc.P0)
    np.testing.assert_allclose(run.x[::50], ref.mean, atol=1e-11)
    np.testing.assert_allclose(run.P[::50], ref.cov, atol=1e-9 * np.abs(ref.cov).max())
    assert run.nis["gyro"].shape == (50 * T_END,) and np.all(np.isfinite(run.nis["gyro"]))


# -- schedules ---------------------------------------------------------------------------

def test_asynchronous_sensors_and_switching_one_off(truths):
    truth = truths["paper-high"]
    sc = truth.scenario
    est = ContinuousDiscreteEKF(sc.params, sc.noise, sc.tau_array)
    both = run_filter(est, truth.times, truth.run_measurements(0), sc.sensors,
                      truth.x0_mean, truth.P0)
    assert both.nis["dvl"].size == 5 * T_END and both.nis["gyro"].size == 50 * T_END
    assert both.update_wall.size == 55 * T_END  # coinciding instants: two updates
    assert both.predict_wall.size == 50 * T_END  # one predict per distinct instant
    truth = truth.subset(8)
    late = truth.times > T_END / 2  # after the transient of the prior
    r_both = run_estimator(est, truth)
    gyro_only = SensorSuite(dvl=None, gyro=gyro())
    r_gyro = run_estimator(est, truth, sensors=gyro_only)
    dvl_only = SensorSuite(dvl=dvl(), gyro=None)
    r_dvl = run_estimator(est, truth, sensors=dvl_only)
    err = {k: rmse(r.x[:, late], truth.states[:, late])[0]
           for k, r in (("both", r_both), ("gyro", r_gyro), ("dvl", r_dvl))}
    m_gyro, m_dvl = evaluate(r_gyro, truth), evaluate(r_dvl, truth)
    assert set(m_gyro.nis) == {"gyro"} and m_gyro.nis["gyro"].average.size == 50 * T_END
    assert set(m_dvl.nis) == {"dvl"} and m_dvl.nis["dvl"].average.size == 5 * T_END
    # Without the DVL the velocities are only predicted (errors of the prior's size);
    # without the gyro the rates are. The other half of the state is barely affected.
    assert np.all(err["gyro"][:3] > 5 * err["both"][:3])
    np.testing.assert_allclose(err["gyro"][3:], err["both"][3:], rtol=0.2)
    assert np.all(err["dvl"][3:] > 5 * err["both"][3:])
    lo, hi = chi2_bounds(6, 8, 0.99)
    for m in (m_gyro, m_dvl):
        assert lo < m.nees.mean < hi
    with pytest.raises(ValueError, match="differs"):
        run_estimator(est, truth, sensors=SensorSuite(dvl=dvl(rate_hz=2.0), gyro=None))


def test_runner_records_at_coarse_times_and_updates_in_between(truths):
    truth = truths["paper-high"]
    sc = truth.scenario
    est = ContinuousDiscreteEKF(sc.params, sc.noise, sc.tau_array)
    full = run_filter(est, truth.times, truth.run_measurements(0), sc.sensors,
                      truth.x0_mean, truth.P0)
    coarse_t = np.array([0.0, 0.5, 1.0, T_END])
    coarse = run_filter(est, coarse_t, truth.run_measurements(0), sc.sensors,
                        truth.x0_mean, truth.P0)
    assert coarse.x.shape == (4, 6) and coarse.nis["gyro"].size == 50 * T_END
    idx = np.searchsorted(truth.times, coarse_t - 1e-9)
    np.testing.assert_allclose(coarse.x, full.x[idx], atol=1e-15)
    np.testing.assert_allclose(coarse.nis["dvl"], full.nis["dvl"], rtol=1e-12)


def test_truth_readings_and_initial_states_have_the_stated_law():
    sc = scenario("paper-high").replace(t_end=1.0)
    truth = simulate_truth(sc, 400, seed=9)
    x0 = truth.states[:, 0]
    d = (x0 - sc.m0) / np.asarray(sc.P0_std)
    assert np.abs(d.mean(axis=0)).max() < 4 / np.sqrt(400)
    np.testing.assert_allclose(d.std(axis=0), 1.0, atol=0.15)
    for s in sc.sensors.sensors:
        idx = np.searchsorted(truth.times, truth.sensor_times[s.name] - 1e-9)
        v = (truth.measurements[s.name] - truth.states[:, idx][..., list(s.indices)])
        r = v / np.asarray(s.sigma)
        assert abs(r.std() - 1.0) < 0.03 and abs(r.mean()) < 0.03
    # Switching a sensor off changes neither the paths nor the other sensor's readings.
    t2 = simulate_truth(sc.replace(sensors=SensorSuite(dvl=None)), 400, seed=9)
    assert "dvl" not in t2.measurements
    np.testing.assert_array_equal(t2.measurements["gyro"], truth.measurements["gyro"])
    np.testing.assert_array_equal(t2.states, truth.states)


# -- numerical safety ------------------------------------------------------------------

def test_repair_psd_clips_and_counts():
    P = np.diag([1.0, 2.0, -1e-3, 3.0, 4.0, 5.0])
    R, repaired = repair_psd(P)
    assert repaired
    lam = np.linalg.eigvalsh(R)
    assert lam.min() > 0 and lam.min() == pytest.approx(5e-12, rel=1e-6)
    np.testing.assert_allclose(np.sort(lam)[1:], [1, 2, 3, 4, 5])
    Q = np.array([[2.0, 1.0], [1.0 + 1e-14, 2.0]])  # PD, slightly asymmetric
    S, repaired = repair_psd(Q)
    assert not repaired and np.array_equal(S, S.T)
    with pytest.raises(ValueError, match="finite"):
        repair_psd(np.full((2, 2), np.nan))


@pytest.mark.parametrize("kind", ["ekf2", "ukf", "enkf", "predictor"])
def test_estimators_repair_or_roll_back_instead_of_crashing(kind):
    sc = scenario("paper-high")
    est = make_estimator(kind, sc, **({"n_members": 50} if kind == "enkf" else {}))
    est.reset(sc.m0, sc.P0)
    est.predict_to(0.02)
    good_x = est.x.copy()
    # An indefinite covariance (as round-off can make): repaired or rolled back, counted.
    bad = est.P.copy()
    bad[0, 0] = -1e-4
    est.P = bad
    est.predict_to(0.04)
    assert est.repairs + est.failures >= 1
    assert np.linalg.eigvalsh(est.P).min() > 0
    est.update(gyro(), np.array([0.25, -0.19, 0.15]))
    # A non-finite state: the step fails, the last good belief comes back, counted.
    before = est.failures
    est.x = np.full(6, np.nan)
    est.predict_to(0.06)
    assert est.failures == before + 1
    assert np.all(np.isfinite(est.x)) and np.all(np.isfinite(est.P))
    assert np.abs(est.x - good_x).max() < 0.1
    assert est.t == pytest.approx(0.06)


@pytest.mark.parametrize("kind", ["ekf2", "ukf", "predictor"])
def test_known_initial_state_is_accepted(kind):
    # The paper's setting: P0 = 0. The belief starts (lifted to the floor) without a
    # repair or failure and follows eq. 5 from there.
    sc = scenario("paper-high")
    est = make_estimator(kind, sc)
    est.reset(sc.m0, np.zeros((6, 6)))
    for k in range(1, 51):  # the gyro's 50 Hz intervals
        est.predict_to(k * 0.02)
    assert est.repairs == 0 and est.failures == 0
    ref = predict(sc.params, sc.noise, sc.m0, sc.tau_array, [1.0])
    np.testing.assert_allclose(est.x, ref.mean[-1], atol=1e-9)
    np.testing.assert_allclose(est.P, ref.cov[-1], atol=1e-4 * np.abs(ref.cov).max())


def test_tiny_sensor_noise_is_survived_with_counts():
    # Sensors 10¹⁰ times more precise than the default: the UKF's P - K S Kᵀ cancels to
    # round-off and loses positive definiteness; it is repaired and counted, the run
    # completes. The EKF's Joseph form keeps P positive definite without repairs.
    sc = scenario("paper-high").replace(
        t_end=1.0, sensors=SensorSuite(dvl=dvl(sigma=1e-12), gyro=gyro(sigma=1e-12)))
    truth = simulate_truth(sc, 2, seed=4)
    counts = {}
    for kind in ("ukf", "ekf2"):
        runs = run_estimator(make_estimator(kind, sc), truth)
        assert np.all(np.linalg.eigvalsh(runs.P)[..., 0] > 0)
        assert np.all(np.isfinite(runs.x))
        assert runs.failures.sum() == 0
        counts[kind] = int(runs.repairs.sum())
    assert counts["ukf"] >= 1
    assert counts["ekf2"] == 0


# -- input validation --------------------------------------------------------------------

def test_bad_input_is_a_clear_value_error():
    sc = scenario("paper-low")
    ekf = make_estimator("ekf2", sc)
    with pytest.raises(ValueError, match="unknown estimator"):
        make_estimator("kalman", sc)
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario("calm")
    with pytest.raises(ValueError, match="P0"):
        ekf.reset(sc.m0, -np.eye(6))
    with pytest.raises(ValueError, match="x0"):
        ekf.reset(np.zeros(5), sc.P0)
    ekf.reset(sc.m0, sc.P0)
    ekf.predict_to(1.0)
    with pytest.raises(ValueError, match="before"):
        ekf.predict_to(0.5)
    with pytest.raises(ValueError, match="z must be 3"):
        ekf.update(dvl(), np.zeros(6))
    with pytest.raises(ValueError, match="tau"):
        ContinuousDiscreteEKF(sc.params, sc.noise, np.zeros(5))
    with pytest.raises(ValueError, match="n_members"):
        SDEEnsembleKF(sc.params, sc.noise, sc.tau_array, n_members=3)
    with pytest.raises(ValueError, match="n_runs"):
        simulate_truth(sc, 0)
    with pytest.raises(ValueError, match="P0_std"):
        sc.replace(P0_std=(0.0,) * 6)
    with pytest.raises(ValueError, match="measurements"):
        run_filter(ekf, np.array([0.0, 1.0]), {"dvl": np.zeros((2, 3))},
                   SensorSuite(gyro=None), sc.m0, sc.P0)


def test_noise_covariance_used_by_filters_is_b_bT():
    sc = scenario("force-proportional")
    ukf = make_estimator("ukf", sc)
    np.testing.assert_allclose(ukf.Qc, diffusion_cov(sc.noise, sc.tau_array, sc.params))
    assert np.all(np.diag(ukf.Qc) > 0)  # force-proportional noise under a nonzero force
    ukf.reset(sc.m0, sc.P0)
    ukf.predict_to(0.02)
    _, Q = van_loan(jacobian(sc.m0, sc.params), ukf.Qc, 0.02)
    np.testing.assert_allclose(ukf.Q, Q)


# -- the benchmark entry points ------------------------------------------------------------

def test_benchmark_runs_every_estimator_on_the_same_truth():
    sc = scenario("force-proportional").replace(t_end=1.0)
    truth = simulate_truth(sc, 3, seed=6)
    res = benchmark(sc, n_runs=3, truth=truth, options={
        "enkf": {"n_members": 50}, "pf": {"n_particles": 200}, "rbpf": {"n_particles": 100}})
    assert list(res.metrics) == [k for k, v in ESTIMATORS.items() if v.in_all]
    assert res.t_min == pytest.approx(0.2)  # the first full set of readings (DVL at 5 Hz)
    d = res.as_dict()
    json.dumps(d, allow_nan=False)  # JSON-ready, no NaN
    assert d["n_runs"] == 3 and d["sensors"] == ["dvl", "gyro"]
    # Same truth: the EKF's metrics equal a direct run on that truth set.
    direct = evaluate(run_estimator(make_estimator("ekf2", sc), truth), truth, t_min=0.2)
    np.testing.assert_array_equal(res.metrics["ekf2"].rmse, direct.rmse)
    table = metrics_table(res).splitlines()
    assert len(table) == 2 + len(res.metrics) and table[2].startswith("| predictor |")
    with pytest.raises(ValueError, match="unknown estimator"):
        benchmark(sc, estimators=["ekf3"], truth=truth)


def test_predictor_check_against_monte_carlo():
    chk = predictor_check(scenario("paper-high"), [1.0, 4.0], n_paths=2000, seed=3)
    assert np.max(np.abs(chk.mean_z)) < 4.5
    assert np.all((chk.nees > chk.nees_lower) & (chk.nees < chk.nees_upper))
    assert np.all(chk.rel_cov_error < 0.1)


def test_bench_ukf_script_compares_the_same_model():
    script = Path(__file__).resolve().parents[1] / "scripts" / "bench_ukf.py"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = runpy.run_path(str(script))["main"](["--steps", "3", "--repeats", "1", "--json"])
    assert rc == 0
    out = json.loads(buf.getvalue())
    assert out["max_abs_diff_x"] == 0.0 and out["max_abs_diff_P"] == 0.0
    assert out["sigma_points"] == 13 and out["speedup"] > 0
