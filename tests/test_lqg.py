"""LQG on the pose tasks: the pose filter (auv_gym.control.pose_filter) against oracles it
does not produce.

- On the linear-Gaussian special case (the belief's mean at the set point, no action, all
  readings zero: the error dynamics are then the task's linearization, time-invariant) its
  covariance equals filterpy's ``KalmanFilter`` run on the discretization computed here
  independently (scipy's matrix exponential and a quadrature of the process noise), with
  the same multi-rate schedule and one sequential update per sensor.
- In the closed loop (nonlinear vehicle, the env's own sensors) its NEES against the true
  state is consistent: the mean over independent episodes is within 3 standard errors of
  the dimension.
- The whole LQG beats the velocity-only one on the same episodes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from filterpy.kalman import KalmanFilter

import auv_gym  # noqa: F401
from auv_gym.control import LQGController, make_controller
from auv_gym.control.pose_filter import PoseFilter
from auv_gym.envs.tasks.station_keep import pose_linearization
from auv_gym.evaluation import evaluate_policy
from auv_gym.noise import diffusion_cov


def _fresh(k: int, rate: float, dt: float) -> bool:
    """Whether a sensor of ``rate`` Hz sampled in the control step (k-1, k] (in steps)."""
    return np.floor(k * dt * rate + 1e-9) > np.floor((k - 1) * dt * rate + 1e-9)


def test_linear_case_equals_filterpy_kalman_filter():
    env = gym.make("AUVStationKeep-v0", obs_mode="sensors")
    cfg = env.unwrapped.config
    f = PoseFilter(cfg)
    assert f.n == 18  # pose, velocities and the OU current
    f.reset(np.zeros(6), np.zeros(3), np.array([1.0, 0, 0, 0]))
    # the oracle: the error dynamics at the set point, built here from the task's
    # linearization (ė = v, θ̇ = ω, ẋ = u) and the OU law of the current
    A12, E = pose_linearization()
    dist = cfg.disturbance
    A = np.zeros((18, 18))
    A[:12, :12] = A12
    A[:12, 12:] = E @ np.diag(cfg.vehicle.input_scale)
    A[12:, 12:] = -np.diag(1.0 / dist.time)
    Qc = np.zeros((18, 18))
    Qc[6:12, 6:12] = diffusion_cov(cfg.noise, np.zeros(6), cfg.vehicle)
    Qc[12:, 12:] = np.diag(2.0 * dist.sigma**2 / dist.time)
    dt = cfg.control_dt
    Fd = scipy.linalg.expm(A * dt)
    Qd, _ = scipy.integrate.quad_vec(
        lambda s: scipy.linalg.expm(A * s) @ Qc @ scipy.linalg.expm(A.T * s), 0.0, dt,
        epsabs=1e-14, epsrel=1e-11)
    kf = KalmanFilter(dim_x=18, dim_z=1)
    kf.x, kf.P, kf.F, kf.Q = np.zeros(18), f.P.copy(), Fd, Qd
    ps = cfg.pose_sensors
    sensors = [(s.rate_hz, [6 + i for i in s.indices], np.asarray(s.sigma) ** 2)
               for s in cfg.sensors.sensors]
    sensors += [(ps.fix_rate_hz, [0, 1], np.full(2, ps.fix_sigma**2)),
                (ps.depth_rate_hz, [2], np.full(1, ps.depth_sigma**2)),
                (ps.ahrs_rate_hz, [3, 4, 5], np.full(3, ps.ahrs_sigma**2))]
    for k in range(1, 31):
        f.predict(np.zeros(6))
        kf.predict()
        fresh = np.zeros(6, dtype=bool)
        fresh_pose = np.zeros(3, dtype=bool)
        for j, (rate, rows, var) in enumerate(sensors):
            if not _fresh(k, rate, dt):
                continue
            if j < len(cfg.sensors.sensors):
                fresh[[r - 6 for r in rows]] = True
            else:
                fresh_pose[j - len(cfg.sensors.sensors)] = True
            H = np.zeros((len(rows), 18))
            H[np.arange(len(rows)), rows] = 1.0
            kf.update(np.zeros(len(rows)), R=np.diag(var), H=H)  # one sensor at a time
        f.update(np.zeros(6), fresh, np.zeros(3), np.array([1.0, 0, 0, 0]), fresh_pose)
        np.testing.assert_allclose(f.P, kf.P, rtol=1e-7, atol=1e-12 * np.max(kf.P))
    # the mean stayed at the set point (zero innovations, no second-order term on a
    # diagonal velocity covariance)
    np.testing.assert_allclose(np.r_[f.p, f.x, f.d], 0.0, atol=1e-15)
    # and the filter learned something: the position fix's 1 Hz cadence shows in P
    assert f.P[0, 0] < ps.fix_sigma**2


def test_pose_filter_nees_is_consistent_in_the_closed_loop():
    """Monte Carlo over episodes of the nonlinear closed loop (LQG in the loop, the env's
    sensors, the OU current): the time-averaged NEES of the pose and velocities (12-D
    marginal of P) has mean 12 over episodes, within 3 of its standard errors; a filter
    whose covariance were off by a factor of 2 would be at 6 or 24."""
    env = gym.make("AUVStationKeep-v0", obs_mode="sensors")
    ctrl = make_controller("lqg", env)
    assert isinstance(ctrl, LQGController) and ctrl.pose_filter
    per_episode = []
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        ctrl.reset()
        nees = []
        for _ in range(40):
            a = ctrl.select_action(obs, info)
            f = ctrl.filter
            e = f.error(info["state"], info["position_ned"], info["quaternion"])[:12]
            nees.append(e @ np.linalg.solve(f.P[:12, :12], e))
            obs, _, term, _, info = env.step(a)
            assert not term
        per_episode.append(np.mean(nees))
    m = float(np.mean(per_episode))
    se = float(np.std(per_episode, ddof=1) / np.sqrt(len(per_episode)))
    assert se < 2.5, se  # the check resolves a factor 2 in the covariance
    assert abs(m - 12.0) < 3.0 * se + 0.5, (m, se)


@pytest.mark.parametrize("env_id", ["AUVStationKeep-v0", "AUVTrack-v0"])
def test_whole_lqg_beats_velocity_only_lqg_on_the_same_episodes(env_id):
    env = gym.make(env_id, obs_mode="sensors", max_episode_steps=50)
    full = evaluate_policy(env, make_controller("lqg", env), 2, 0, episode_returns=True)
    half = evaluate_policy(env, LQGController.from_env(env, pose_filter=False), 2, 0,
                           episode_returns=True)
    assert np.all(np.asarray(full["returns"]) > np.asarray(half["returns"]))
    assert full["failure_rate"] == 0.0
