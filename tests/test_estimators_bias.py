"""Biased sensors (the gyro-bias scenario) and the augmented-state filters."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auv_gym.dynamics import drift, jacobian
from auv_gym.estimators import chi2_bounds, evaluate, run_estimator
from auv_gym.estimators.augmented import BiasAugmented
from auv_gym.estimators.bench import benchmark, make_estimator
from auv_gym.estimators.ekf import ContinuousDiscreteEKF
from auv_gym.estimators.scenarios import bench_scenario, scenario_from_dict
from auv_gym.estimators.truth import simulate_truth
from auv_gym.noise import diffusion_cov
from auv_gym.sensors import Sensor, SensorSuite

N_RUNS = 8
T_END = 2.0


@pytest.fixture(scope="module")
def truth():
    return simulate_truth(bench_scenario("gyro-bias").replace(t_end=T_END), N_RUNS, seed=7)


def test_bias_paths_have_the_stated_law():
    s = Sensor("gyro", (3, 4, 5), 10.0, 1e-3, bias_std=0.02, bias_walk=0.01)
    t = s.sample_times(4.0)
    b = s.draw_bias(t, 4000, np.random.default_rng(1))
    var = b.var(axis=0).mean(axis=-1)  # pooled over the 3 components
    want = s.bias_var(t)
    # sample variance of 12000 Gaussian draws: relative SE sqrt(2/12000) ≈ 1.3%
    np.testing.assert_allclose(var, want, rtol=5 * np.sqrt(2 / 12000))
    inc = np.diff(b, axis=1)
    np.testing.assert_allclose(inc.var(), 0.01**2 * 0.1, rtol=0.02)
    # increments independent of the past: lag-1 correlation of increments ~ 0
    c = np.corrcoef(inc[:, :-1].ravel(), inc[:, 1:].ravel())[0, 1]
    assert abs(c) < 5 / np.sqrt(inc[:, 1:].size)


def test_truth_readings_include_the_bias_and_leave_other_streams_alone(truth):
    sc = truth.scenario
    z = truth.measurements["gyro"]
    idx = np.searchsorted(truth.times, truth.sensor_times["gyro"] - 1e-9)
    resid = z - truth.states[:, idx, 3:] - truth.biases["gyro"]
    assert abs(resid.std() / 1e-3 - 1) < 0.05  # the white noise alone is left
    unbiased = sc.replace(sensors=SensorSuite(dvl=sc.sensors.dvl, gyro=Sensor(
        "gyro", (3, 4, 5), 50.0, 1e-3)))
    plain = simulate_truth(unbiased, N_RUNS, seed=7)
    np.testing.assert_array_equal(plain.states, truth.states)
    np.testing.assert_array_equal(plain.measurements["dvl"], truth.measurements["dvl"])
    np.testing.assert_allclose(plain.measurements["gyro"] + truth.biases["gyro"], z,
                               rtol=0, atol=1e-15)
    assert plain.biases == {}
    assert truth.subset(3).biases["gyro"].shape[0] == 3


def _joint_ekf1_oracle(sc, meas, times):
    """Independent 9-D first-order continuous-discrete EKF: solve_ivp on
    dm/dt = (a(x), 0), dP/dt = J9 P + P J9ᵀ + diag(b bᵀ, walk² I), Kalman updates."""
    g = sc.sensors.gyro
    Qc = diffusion_cov(sc.noise, sc.tau_array, sc.params)
    Q9 = np.zeros((9, 9))
    Q9[:6, :6], Q9[6:, 6:] = Qc, np.eye(3) * g.bias_walk**2
    m = np.concatenate([sc.m0, np.zeros(3)])
    P = np.zeros((9, 9))
    P[:6, :6], P[6:, 6:] = sc.P0, np.eye(3) * g.bias_std**2

    def rhs(_t, y):
        x, Pm = y[:9], y[9:].reshape(9, 9)
        J9 = np.zeros((9, 9))
        J9[:6, :6] = jacobian(x[:6], sc.params)
        dx = np.concatenate([drift(x[:6], sc.tau_array, sc.params), np.zeros(3)])
        return np.concatenate([dx, (J9 @ Pm + Pm @ J9.T + Q9).ravel()])

    t, out = 0.0, {}
    for te, fired in sc.sensors.events(times[-1]):
        y = solve_ivp(rhs, (t, te), np.concatenate([m, P.ravel()]), rtol=1e-11,
                      atol=1e-14, method="DOP853").y[:, -1]
        m, P, t = y[:9], y[9:].reshape(9, 9), te
        for s in fired:
            H = np.zeros((s.dim, 9))
            H[:, :6] = s.H
            if s.biased:
                H[:, 6:] = np.eye(3)
            z = meas[s.name][s.count(te) - 1]
            S = H @ P @ H.T + s.R
            K = np.linalg.solve(S, H @ P).T
            m, P = m + K @ (z - H @ m), (np.eye(9) - K @ H) @ P
        out[round(te, 9)] = (m.copy(), 0.5 * (P + P.T))
    return out


def test_augmented_ekf1_equals_an_independent_joint_9d_filter(truth):
    sc = truth.scenario.replace(t_end=0.6)
    tr = simulate_truth(sc, 1, seed=3)
    est = make_estimator("ekf1", sc)
    assert isinstance(est, BiasAugmented)
    oracle = _joint_ekf1_oracle(sc, tr.run_measurements(0), tr.times)
    est.reset(sc.m0, sc.P0)
    worst = []
    for te, fired in sc.sensors.events(sc.t_end):
        est.predict_to(te)
        for s in fired:
            est.update(s, tr.measurements[s.name][0][s.count(te) - 1])
        m, P = oracle[round(te, 9)]
        sd = np.sqrt(np.diag(P))
        mine_m = np.concatenate([est.x, est.bias])
        mine_P = np.block([[est.P, est.cross], [est.cross.T, est.bias_cov]])
        worst.append([np.max(np.abs(mine_m - m) / sd),
                      np.max(np.abs(mine_P - P) / np.outer(sd, sd))])
    # in posterior σ and in correlation units: the two integrators agree to ~1e-5
    assert np.max(worst, axis=0)[0] < 1e-3 and np.max(worst, axis=0)[1] < 1e-5


@pytest.mark.parametrize("name", ["ekf2", "ukf"])
def test_augmented_filters_are_consistent_and_the_bias_is_estimated(truth, name):
    sc = truth.scenario
    est = make_estimator(name, sc)
    final = []  # the bias belief at the end of each run (on_run: after each run)
    runs = run_estimator(est, truth, on_run=lambda: final.append(
        (est.bias.copy(), est.bias_cov.copy())))
    lo, hi = chi2_bounds(6, N_RUNS, 0.99)
    assert lo < evaluate(runs, truth, t_min=0.2).nees.mean < hi
    nb = [(b - truth.biases["gyro"][i, -1]) @ np.linalg.solve(B, b - truth.biases["gyro"][
        i, -1]) for i, (b, B) in enumerate(final)]
    lo3, hi3 = chi2_bounds(3, N_RUNS, 0.99)
    assert lo3 < np.mean(nb) < hi3
    # learnt where observable: ω × v with v ≈ (1, 0.1, 0.05) m/s shows the q and r biases
    # within 2 s (σ about halved); the roll-rate bias (about v's own axis) barely
    sd = np.sqrt(np.diag(final[-1][1]))
    assert np.all(sd[1:] < 0.7 * 0.01) and sd[0] < 0.01 + 1e-3


def test_a_filter_that_ignores_the_bias_fails_the_same_check(truth):
    sc = truth.scenario
    plain = ContinuousDiscreteEKF(sc.params, sc.noise, sc.tau_array)
    m = evaluate(run_estimator(plain, truth), truth, t_min=0.2)
    assert m.nees.mean > 3 * chi2_bounds(6, N_RUNS, 0.99)[1]


def test_estimators_without_a_bias_model_are_refused_with_the_reason(truth):
    for name in ("pf", "rbpf", "enkf"):
        with pytest.raises(ValueError, match=rf"{name}.*biased.*ekf2, ekf1, ukf or ckf"):
            benchmark(truth.scenario, [name], truth=truth)
    with pytest.raises(ValueError, match="smoothers do not carry sensor biases"):
        benchmark(truth.scenario, ["ekf2-rts"], truth=truth)


def test_open_loop_predictor_scores_the_biased_gyro_with_the_bias_spread(truth):
    r = benchmark(truth.scenario, ["predictor"], truth=truth)
    m = r.metrics["predictor"]
    # the predictor's NIS includes the bias's prior variance: near its 3 dof on average
    assert 1.5 < float(np.mean(m.nis["gyro"].average)) < 4.5


def test_scenario_file_takes_bias_keys_and_checks_them():
    sc = scenario_from_dict({"name": "x", "sensors": {"gyro": {"bias_std": 0.01,
                                                               "bias_walk": 1e-3}}})
    assert sc.sensors.gyro.biased and sc.sensors.gyro.bias_walk == 1e-3
    with pytest.raises(ValueError, match=r"sensors\.gyro\.bias_walk must be finite and >= 0"):
        scenario_from_dict({"name": "x", "sensors": {"gyro": {"bias_walk": -1}}})


def test_cli_refuses_a_bias_blind_estimator_before_any_work(capsys):
    from auv_gym.cli import main

    rc = main(["bench", "estimators", "--runs", "2", "--t-end", "1", "--scenario",
               "gyro-bias", "--estimators", "ekf2,rbpf", "--mc-paths", "0",
               "--closure-times", "none", "--ukf-steps", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "--estimators: estimator 'rbpf' does not estimate sensor biases" in err


def test_benchmark_rows_run_the_augmented_filter_run_by_run(truth):
    """The benchmark sends each run of a registered filter to its own task: every such
    task wraps the filter in the bias-augmented state, as make_estimator does (the row's
    NEES equals the augmented filter's run on the same truth)."""
    r = benchmark(truth.scenario, ["ekf2"], truth=truth)
    direct = evaluate(run_estimator(make_estimator("ekf2", truth.scenario), truth), truth,
                      t_min=r.t_min)
    np.testing.assert_allclose(r.metrics["ekf2"].nees.average, direct.nees.average,
                               rtol=1e-12)
    lo, hi = chi2_bounds(6, N_RUNS, 0.99)
    assert lo < r.metrics["ekf2"].nees.mean < hi
