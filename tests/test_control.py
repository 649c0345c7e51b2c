"""Classical controllers: LQR against the closed-form scalar Riccati solution, the
feedback-linearizing cancellation, actuator limits, and returns against the zero action."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_gym  # noqa: F401
from auv_gym.control import (
    FeedbackLinearizingController,
    LQRController,
    ZeroController,
    discrete_lqr_gain,
    make_controller,
)
from auv_gym.dynamics import PAPER_VEHICLE, drift, jacobian

ENV_ID = "AUVStabilize-v0"
TAU_MAX = np.array([20, 20, 20, 1, 1, 1.0])


def test_linearization_at_rest_is_zero():
    """The premise of the LQR design: J(0) = 0, so A = 0 and A_d = I."""
    np.testing.assert_array_equal(jacobian(np.zeros(6), PAPER_VEHICLE), 0.0)


def test_lqr_gain_equals_closed_form_scalar_riccati():
    """A_d = I and diagonal B_d, Q, R decouple the DARE into six scalar equations
    b²P² - q b² P - q r = 0: P = (q + √(q² + 4 q r / b²)) / 2, K = b P / (r + b² P)."""
    dt = 0.1
    q = np.array([4.0, 3.0, 2.0, 1.0, 5.0, 0.5])
    r = 0.02
    K, P = discrete_lqr_gain(PAPER_VEHICLE, TAU_MAX, dt, q, r)
    b = PAPER_VEHICLE.input_scale * TAU_MAX * dt
    p_exact = (q + np.sqrt(q**2 + 4 * q * r / b**2)) / 2
    np.testing.assert_allclose(np.diag(P), p_exact, rtol=1e-9)
    np.testing.assert_allclose(np.diag(K), b * p_exact / (r + b**2 * p_exact), rtol=1e-9)
    np.testing.assert_allclose(K - np.diag(np.diag(K)), 0.0, atol=1e-9)
    # the closed loop of the linear model is stable: |1 - b K| < 1
    assert np.all(np.abs(1 - b * np.diag(K)) < 1)


def test_from_env_reads_the_env_configuration():
    env = gym.make(ENV_ID, tau_max=[10, 10, 10, 2, 2, 2], control_dt=0.05, substeps=5,
                   state_weights=[1, 2, 3, 4, 5, 6], action_weight=0.1)
    K_env = LQRController.from_env(env).K
    K_ref, _ = discrete_lqr_gain(PAPER_VEHICLE, [10, 10, 10, 2, 2, 2], 0.05,
                                 [1, 2, 3, 4, 5, 6], 0.1)
    np.testing.assert_allclose(K_env, K_ref)
    vec = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    np.testing.assert_allclose(LQRController.from_env(vec).K,
                               LQRController.from_env(gym.make(ENV_ID)).K)
    with pytest.raises(ValueError, match="configuration"):
        LQRController.from_env(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid", env)


@pytest.mark.parametrize("name", ["zero", "lqr", "fl"])
def test_controllers_respect_actuator_limits(name):
    ctrl = make_controller(name, gym.make(ENV_ID))
    rng = np.random.default_rng(0)
    obs = rng.uniform(-8, 8, (500, 6)).astype(np.float32)
    a = ctrl.select_action(obs)
    assert a.shape == (500, 6) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1.0)
    single = ctrl.select_action(obs[0])
    assert single.shape == (6,)
    np.testing.assert_array_equal(single, a[0])
    if name != "zero":
        assert np.mean(np.abs(a) == 1.0) > 0.5  # large states saturate: the clip is active


def test_sensor_observations_use_the_held_readings():
    env = gym.make(ENV_ID, obs_mode="sensors")
    obs, info = env.reset(seed=3)
    for name in ("zero", "lqr", "fl"):
        ctrl = make_controller(name, env)
        np.testing.assert_array_equal(ctrl.select_action(obs, info),
                                      ctrl.select_action(obs[:6]))
    with pytest.raises(ValueError, match="obs"):
        ZeroController().select_action(np.zeros(7))


def test_feedback_linearization_cancels_coriolis_and_gyroscopic_terms():
    """Unsaturated, the commanded acceleration a(x, tau_FL) equals the linear law -b K x:
    checked with dynamics.drift, independently of the controller's arithmetic."""
    env = gym.make(ENV_ID)
    fl = FeedbackLinearizingController.from_env(env)
    lqr = LQRController.from_env(env)
    rng = np.random.default_rng(2)
    x = rng.uniform(-0.02, 0.02, (50, 6))
    x[:, 3:] *= 0.5
    a_fl = fl.select_action(x).astype(np.float64)
    assert np.all(np.abs(a_fl) < 1)
    b = PAPER_VEHICLE.input_scale * TAU_MAX
    accel = drift(x, a_fl * TAU_MAX, PAPER_VEHICLE)
    np.testing.assert_allclose(accel, -(x @ lqr.K.T) * b, rtol=1e-5, atol=1e-8)
    # while LQR alone leaves the couplings in: a(x, tau_LQR) - (-b K x) = f(x) ≠ 0
    accel_lqr = drift(x, lqr.select_action(x) * TAU_MAX, PAPER_VEHICLE)
    f = drift(x, np.zeros(6), PAPER_VEHICLE)
    np.testing.assert_allclose(accel_lqr + (x @ lqr.K.T) * b, f, rtol=1e-5, atol=1e-8)
    assert np.max(np.abs(f)) > 1e-5


def _returns(env, ctrl, seeds):
    out = []
    for s in seeds:
        obs, info = env.reset(seed=s)
        ret, done = 0.0, False
        while not done:
            obs, r, term, trunc, info = env.step(ctrl.select_action(obs, info))
            ret += r
            done = term or trunc
            assert not term, "lost control"
        out.append(ret)
    return np.array(out)


@pytest.mark.parametrize("obs_mode", ["state", "sensors"])
def test_lqr_and_fl_clearly_beat_zero_action(obs_mode):
    """Seeds 0..3, default noise: zero action returns about -700 (the vehicle keeps its
    initial rates); LQR and FL stop it in ~3 s. Margin: at least 10× less cost, on every
    seed, and never lost control."""
    env = gym.make(ENV_ID, obs_mode=obs_mode)
    seeds = range(4)
    zero = _returns(env, ZeroController(), seeds)
    for name in ("lqr", "fl"):
        ret = _returns(env, make_controller(name, env), seeds)
        assert np.all(ret > 0.1 * zero), (name, ret, zero)
        assert np.all(ret < 0)
