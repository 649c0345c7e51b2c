"""The MPC baseline (auv_gym.control.mpc): oracles independent of its solver.

- Near the set point the model is linear and no bound binds, so the MPC with the DARE
  terminal cost *is* the discrete LQR: its first action equals ``-K s`` of
  :class:`~auv_gym.control.LQRController` (scipy's Riccati solver).
- Where the box binds, its OSQP solution is the minimizer of the same bounded
  least-squares problem solved by scipy's ``lsq_linear`` (an independent solver).
- On the underactuated torpedo, where no linear controller exists, it stabilizes.
- Without the extra it says which extra to install.
Skipped only when the ``mpc`` extra (osqp) is absent.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest
import scipy.optimize

import auv_gym  # noqa: F401
from auv_gym.control import CONTROLLERS, LQRController, make_controller
from auv_gym.evaluation import evaluate_policy

pytest.importorskip("osqp")

from auv_gym.control.mpc import MPCController

TASK_IDS = ("AUVStabilize-v0", "AUVStationKeep-v0", "AUVTrack-v0")


def test_mpc_is_registered():
    assert CONTROLLERS["mpc"] is MPCController


@pytest.mark.parametrize("env_id,actuation", [
    ("AUVStabilize-v0", "wrench"),
    ("AUVStabilize-v0", "thrusters"),
    ("AUVStationKeep-v0", "wrench"),
    ("AUVStationKeep-v0", "thrusters"),
])
def test_mpc_equals_lqr_near_the_set_point(env_id, actuation):
    """Small errors: linear model, no bound active, DARE terminal cost -> the LQR law.

    (Not AUVTrack: there LQR's linearization ignores the moving reference's rotation of the
    body-frame errors, which the MPC's model has, so the two gains differ by design.)"""
    env = gym.make(env_id, actuation=actuation)
    lqr = LQRController.from_env(env)
    mpc = MPCController.from_env(env, horizon=8)
    obs, info = env.reset(seed=3)
    obs = 1e-3 * obs.astype(np.float64)
    for _ in range(4):  # real-time iterations from a cold start converge on a fixed state
        mpc.select_action(obs, info)
    a_mpc = mpc.select_action(obs, info).astype(np.float64)
    a_lqr = lqr.select_action(obs, info).astype(np.float64)
    scale = np.abs(a_lqr).max()
    assert scale > 1e-4
    np.testing.assert_allclose(a_mpc, a_lqr, atol=0.01 * scale)


@pytest.mark.parametrize("actuation", ["thrusters", "torpedo"])
def test_qp_solution_matches_scipy_bounded_least_squares(actuation):
    """From a large error the bounds bind; the OSQP step equals scipy's lsq_linear."""
    env = gym.make("AUVStationKeep-v0", actuation=actuation)
    mpc = MPCController.from_env(env, horizon=6)
    obs, info = env.reset(seed=1)
    obs = obs.astype(np.float64)
    obs[:6] *= 3.0  # several metres and a large attitude error
    z0, t0 = mpc._initial(obs[None], info)
    U = np.zeros((1, mpc.horizon, mpc.m))
    new = mpc._gauss_newton(z0, t0, U)[0].reshape(-1)
    assert np.all(np.abs(new) <= 1.0)
    assert np.sum(np.isclose(np.abs(new), 1.0, atol=1e-6)) >= 1  # a bound is active
    u, H, g = mpc.build_qp(z0, t0, U)
    # ½ δᵀHδ + gᵀδ = ½ |L ᵀδ + L⁻¹ g|² + const with H = L Lᵀ
    L = np.linalg.cholesky(H[0])
    ref = scipy.optimize.lsq_linear(L.T, -np.linalg.solve(L, g[0]),
                                    bounds=(-1 - u[0], 1 - u[0]), method="bvls",
                                    tol=1e-12)
    np.testing.assert_allclose(new, u[0] + ref.x, atol=2e-3)

    def objective(d):
        return 0.5 * d @ H[0] @ d + g[0] @ d

    assert objective(new - u[0]) <= objective(ref.x) + 1e-6 * (1 + abs(objective(ref.x)))


def test_mpc_actions_stay_in_the_box_on_every_task_and_actuation():
    for env_id in TASK_IDS:
        for actuation in ("wrench", "thrusters", "torpedo"):
            venv = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point",
                                actuation=actuation)
            mpc = make_controller("mpc", venv)
            obs, info = venv.reset(seed=0)
            for _ in range(3):
                a = mpc.select_action(obs, info)
                assert a.shape == (3, venv.single_action_space.shape[0])
                assert a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
                obs, _, _, _, info = venv.step(a)
            assert mpc.timing()["calls"] == 3
            venv.close()


def test_mpc_stabilizes_the_underactuated_torpedo():
    """No LQR exists here (vy, vz uncontrollable at rest); the MPC, planning through the
    v × ω coupling of eq. 2, removes the initial velocities: on fixed seeds it does far
    better than the uncontrolled vehicle and never fails."""
    venv = gym.make_vec("AUVStabilize-v0", num_envs=4, vectorization_mode="vector_entry_point",
                        actuation="torpedo")
    mpc = make_controller("mpc", venv)
    zero = make_controller("zero", venv)
    rets = []
    for ctrl in (zero, mpc):
        obs, info = venv.reset(seed=5)
        ret = np.zeros(4)
        for _ in range(300):
            obs, r, term, _trunc, info = venv.step(ctrl.select_action(obs, info))
            ret += r
            assert not term.any()
        rets.append(ret)
    assert np.all(rets[1] > 0.5 * rets[0]), rets
    assert rets[1].mean() > 0.3 * rets[0].mean(), rets


def test_mpc_on_track_needs_the_time():
    env = gym.make("AUVTrack-v0")
    mpc = make_controller("mpc", env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="needs info\\['time'\\]"):
        mpc.select_action(obs)


@pytest.mark.parametrize("kw", [{"horizon": 0}, {"stride": 1.5}, {"iterations": True}])
def test_bad_mpc_options_are_refused(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        MPCController.from_env(gym.make("AUVStabilize-v0"), **kw)


def test_without_the_extra_mpc_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "osqp", None)  # import osqp -> ImportError
    with pytest.raises(ValueError, match=r"auv_gym\[mpc\]"):
        make_controller("mpc", gym.make("AUVStabilize-v0"))


def test_evaluate_policy_runs_mpc_episodes_with_the_info_it_needs():
    env = gym.make("AUVTrack-v0", actuation="thrusters", max_episode_steps=20)
    res = evaluate_policy(env, make_controller("mpc", env), 2, 0, policy_name="mpc")
    assert res["episodes"] == 2 and res["failure_rate"] == 0.0


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_physical_state_from_the_observation_round_trips(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=2)
    for _ in range(15):
        obs, _, _, _, info = env.step(env.action_space.sample())
    task = env.unwrapped.config.task
    x, pose = task.physical_from_obs(obs, np.array([info["time"]]))
    np.testing.assert_allclose(x[0], info["state"], atol=1e-6)
    if task.uses_pose:
        np.testing.assert_allclose(pose[0, :3], info["position_ned"], atol=1e-5)
        np.testing.assert_allclose(pose[0, 3:], info["quaternion"], atol=1e-6)
    t = np.array([info["time"]]) if task.uses_time else None
    back = task.observe(x, pose, t)
    np.testing.assert_allclose(back[0], obs, atol=1e-5)
