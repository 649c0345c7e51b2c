"""AUVStabilize-v0, the single env: API checkers, determinism, SPEC §1 identities, pose
kinematics, arguments, actions, observation modes and the info contract."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import auv_gym
from auv_gym.dynamics import PAPER_VEHICLE, invariants
from auv_gym.envs import register_envs
from auv_gym.envs.kinematics import quat_exp, rotate
from auv_gym.integrators import sra1_step
from auv_gym.sensors import SensorSuite, dvl, gyro

ENV_ID = "AUVStabilize-v0"
I = PAPER_VEHICLE.inertia

CONFIGS = {
    "default": {},
    "sensors": {"obs_mode": "sensors"},
    "fp-em-ou": {"noise": "force-proportional", "scheme": "em",
                 "disturbance": {"std": (2, 2, 2, 0.1, 0.1, 0.1), "correlation_time": 1.5}},
}


def rollout(env, seed, steps, actions=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, 0.0, False, False, info)]
    for k in range(steps):
        a = np.zeros(6, np.float32) if actions is None else actions[k]
        out.append(env.step(a))
        if out[-1][2] or out[-1][3]:
            break
    return out


def assert_same_rollouts(r1, r2):
    assert len(r1) == len(r2)
    for (o1, rw1, te1, tr1, i1), (o2, rw2, te2, tr2, i2) in zip(r1, r2):
        np.testing.assert_array_equal(o1, o2)
        assert rw1 == rw2 and te1 == te2 and tr1 == tr2
        assert i1.keys() == i2.keys()
        for k in i1:
            if isinstance(i1[k], dict):
                for kk in i1[k]:
                    np.testing.assert_array_equal(i1[k][kk], i2[k][kk])
            else:
                np.testing.assert_array_equal(i1[k], i2[k])


# ----- registration, checkers ----------------------------------------------------------------
def test_registration_idempotent_and_namespaced_make():
    register_envs()
    register_envs()
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 300
    env = gym.make("auv_gym:AUVStabilize-v0")
    assert isinstance(env.unwrapped, auv_gym.envs.AUVStabilizeEnv)
    from auv_gym.envs.recording import ADVERTISED_RENDER_MODES

    # "rgb_array" / "human" are listed where auv_gym.rendering exists (frames to draw)
    assert env.unwrapped.metadata["render_modes"] == list(ADVERTISED_RENDER_MODES)
    assert "rerun" in env.unwrapped.metadata["render_modes"]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_gymnasium_and_sb3_checkers_pass_without_warnings(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(ENV_ID, **CONFIGS[name])
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
        sb3_check_env(env, warn=True)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_two_seeded_rollouts_are_identical(name):
    acts = np.random.default_rng(3).uniform(-1.2, 1.2, (60, 6)).astype(np.float32)
    r1 = rollout(gym.make(ENV_ID, **CONFIGS[name]), 42, 60, acts)
    r2 = rollout(gym.make(ENV_ID, **CONFIGS[name]), 42, 60, acts)
    assert_same_rollouts(r1, r2)
    r3 = rollout(gym.make(ENV_ID, **CONFIGS[name]), 43, 60, acts)
    assert not np.array_equal(r1[-1][0], r3[-1][0])


def test_truncation_at_horizon_once_and_reward_formula():
    """TimeLimit truncates at step 300 exactly once; the env itself never truncates; the
    reward is -(Σ w x² + λ|a|²) of the state after the step (recomputed from info)."""
    env = gym.make(ENV_ID)
    env.reset(seed=1)
    w = np.full(6, 4.0)
    rng = np.random.default_rng(0)
    for k in range(1, 301):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        _, r, term, trunc, info = env.step(a)
        x = info["state"]
        a64 = np.asarray(a, dtype=np.float64)
        assert r == pytest.approx(-(w @ (x * x) + 0.01 * a64 @ a64), rel=1e-12)
        assert r <= 0.0
        assert not term
        assert trunc == (k == 300)
        assert info["time"] == pytest.approx(0.1 * k)
    assert gym.make(ENV_ID, max_episode_steps=7).spec.max_episode_steps == 7


# ----- SPEC §1 identities ----------------------------------------------------------------
def _final_invariants(substeps, x0, steps=300):
    env = gym.make(ENV_ID, noise="none", substeps=substeps, x0=x0)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, term, _, info = env.step(np.zeros(6, np.float32))
        assert not term
    return invariants(info["state"], PAPER_VEHICLE)


def test_zero_action_no_noise_conserves_spec_identities():
    """|v|², |Iω|², ωᵀIω are conserved by the exact flow (SPEC §1). The env's SRA1 substeps
    are second order without noise: after 30 s the relative drift is < 1e-7, the angular
    invariants' drift drops 4× when the substep halves, |v|²'s (pre-asymptotic at these
    steps) shrinks; and the env's path is the reference integrator's, step for step."""
    x0 = [0.3, -0.4, 0.45, 0.5, -0.45, 0.4]
    ref = invariants(np.asarray(x0), PAPER_VEHICLE)
    errs = {n: {k: abs(v - ref[k]) / ref[k] for k, v in _final_invariants(n, x0).items()}
            for n in (10, 20, 40)}
    for key in ("speed_sq", "angmom_sq", "energy2"):
        assert errs[10][key] < 1e-7, (key, errs[10][key])
    for key in ("angmom_sq", "energy2"):
        assert 3.6 < errs[10][key] / errs[20][key] < 4.4
        assert 3.6 < errs[20][key] / errs[40][key] < 4.4
    assert errs[40]["speed_sq"] < errs[10]["speed_sq"] / 10
    # the same path from the numpy reference step of auv_gym.integrators
    x = np.asarray(x0, dtype=np.float64)
    z = np.zeros(6)
    for _ in range(3000):
        x = sra1_step(x, z, z, 0.01, z, z, PAPER_VEHICLE)
    env = gym.make(ENV_ID, noise="none", x0=x0)
    env.reset(seed=0)
    for _ in range(300):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
    np.testing.assert_allclose(info["state"], x, rtol=1e-12, atol=1e-14)


def test_em_scheme_drifts_at_first_order():
    """With scheme='em' the |v|² error is first order (SPEC §1: EM inflates |v|²)."""
    x0 = [0.3, -0.4, 0.45, 0.5, -0.45, 0.4]
    ref = invariants(np.asarray(x0), PAPER_VEHICLE)["speed_sq"]
    errs = []
    for n in (10, 20):
        env = gym.make(ENV_ID, noise="none", substeps=n, x0=x0, scheme="em")
        env.reset(seed=0)
        for _ in range(100):
            _, _, _, _, info = env.step(np.zeros(6, np.float32))
        errs.append(invariants(info["state"], PAPER_VEHICLE)["speed_sq"] - ref)
    assert errs[0] > 0 and errs[1] > 0  # inflation, as SPEC §1 says
    assert 1.6 < errs[0] / errs[1] < 2.5


# ----- pose kinematics through the env ---------------------------------------------------
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_pure_rotation_about_principal_axis_gives_expected_angle(axis):
    w = 0.4
    x0 = np.zeros(6)
    x0[3 + axis] = w
    env = gym.make(ENV_ID, noise="none", x0=x0)
    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
    t = info["time"]
    rotvec = np.zeros(3)
    rotvec[axis] = w * t
    np.testing.assert_allclose(info["quaternion"], quat_exp(rotvec), atol=1e-12)
    np.testing.assert_allclose(info["position_ned"], 0.0, atol=1e-15)


def test_constant_velocity_without_rotation_moves_in_a_straight_line():
    v = np.array([0.4, -0.3, 0.2])
    env = gym.make(ENV_ID, noise="none", x0=[*v, 0, 0, 0])
    env.reset(seed=0)
    for _ in range(40):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
    np.testing.assert_allclose(info["position_ned"], v * info["time"], rtol=1e-13)
    np.testing.assert_array_equal(info["quaternion"], [1, 0, 0, 0])


def test_tumbling_free_body_momenta_are_fixed_in_ned():
    """Torque- and force-free: the NED linear velocity R(q) v and angular momentum R(q) I ω
    are constant (v̇ = v × ω and I ω̇ = I ω × ω are body-frame views of fixed vectors), so
    the path is a straight line even while the body tumbles. Second-order accurate."""
    x0 = np.array([0.3, -0.2, 0.4, 0.5, -0.4, 0.45])
    env = gym.make(ENV_ID, noise="none", x0=x0)
    env.reset(seed=0)
    for _ in range(200):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
    q, x, t = info["quaternion"], info["state"], info["time"]
    np.testing.assert_allclose(rotate(q, x[:3]), x0[:3], atol=2e-5)
    np.testing.assert_allclose(rotate(q, I * x[3:]), I * x0[3:], atol=2e-4)
    np.testing.assert_allclose(info["position_ned"], x0[:3] * t, atol=2e-4)
    assert abs(np.linalg.norm(q) - 1.0) < 1e-14


def test_quaternion_stays_unit_norm_under_noise_and_control():
    env = gym.make(ENV_ID, noise="rough-sea")
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(300):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert abs(np.linalg.norm(info["quaternion"]) - 1.0) < 1e-13
        if term or trunc:
            break


# ----- arguments -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tau_max": [20, 20, -1, 1, 1, 1]}, "tau_max"),
        ({"tau_max": [20, 20, 20]}, "tau_max"),
        ({"x0": [0, 0, np.nan, 0, 0, 0]}, "x0"),
        ({"x0": [6, 0, 0, 0, 0, 0]}, "x0"),
        ({"noise": "paper-medium"}, "noise"),
        ({"noise": "additive"}, "gamma"),
        ({"gamma": [1e-3] * 5}, "gamma"),
        ({"gamma": [1e-3, 1e-3, 1e-3, 1e-3, 1e-3, -1e-3]}, "gamma"),
        ({"noise": "paper-low", "gamma": [1e-3] * 6}, "gamma"),
        ({"noise_rel": [0.1] * 6}, "noise_rel"),
        ({"noise": "force-proportional", "noise_rel": [-0.1] * 6}, "noise_rel"),
        ({"scheme": "rk4"}, "scheme"),
        ({"control_dt": 0.0}, "control_dt"),
        ({"control_dt": np.inf}, "control_dt"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2.5}, "substeps"),
        ({"state_weights": [1, 1, 1, 1, 1, -1]}, "state_weights"),
        ({"action_weight": -0.1}, "action_weight"),
        ({"init_state_high": [0.5] * 5}, "init_state_high"),
        ({"max_speed": -5}, "max_speed"),
        ({"max_angular_rate": 0}, "max_angular_rate"),
        ({"obs_mode": "pixels"}, "obs_mode"),
        ({"sensors": "dvl"}, "sensors"),
        ({"vehicle": {"mass": -1, "Ix": 1, "Iy": 1, "Iz": 1}}, "mass"),
        ({"vehicle": "submarine"}, "vehicle"),
        ({"disturbance": {"std": [1] * 6, "correlation_time": -1}}, "correlation_time"),
        ({"init_state_high": [3.0, 3.0, 3.0, 0.5, 0.5, 0.5]}, "lost-control"),
        ({"init_state_high": [0.5, 0.5, 0.5, 3.0, 3.0, 3.0], "max_angular_rate": 5.0},
         "lost-control"),
        ({"state_weights": ["a"] * 6}, "state_weights"),
        ({"actuation": "jets"}, "actuation"),
        ({"thruster_max": 0.0}, "thruster_max"),
    ],
)
def test_bad_kwargs_raise_clear_error_at_make(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)


@pytest.mark.parametrize("key", ["horizon", "frameskip"])
def test_unknown_kwargs_raise_type_error_as_python_does(key):
    """Clients (TorchRL's GymEnv) retry without a keyword on the usual TypeError."""
    with pytest.raises(TypeError, match=f"got an unexpected keyword argument '{key}'"):
        gym.make(ENV_ID, **{key: 1})


@pytest.mark.parametrize("bad", [None, [1 + 2j] * 6, [True] * 6, ["0.1"] * 6,
                                 [0.1, 0.1, None, 0.1, 0.1, 0.1]])
def test_non_real_actions_raise_type_error_and_change_nothing(bad):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    before = env.state
    with pytest.raises(TypeError, match="real numbers"):
        env.step(bad)
    np.testing.assert_array_equal(env.state, before)


def test_unknown_render_mode_is_an_error():
    """Modes beyond "rerun", "rgb_array", "human" are errors."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium's own "not in render_modes" warning
        with pytest.raises(ValueError, match="render_mode"):
            gym.make(ENV_ID, render_mode="pixels")


def test_presets_custom_gamma_and_vehicle_are_used():
    env = gym.make(ENV_ID, gamma=[1e-3] * 6, vehicle={"mass": 50, "Ix": 2, "Iy": 2, "Iz": 3})
    cfg = env.unwrapped.config
    assert cfg.noise.gamma == (1e-3,) * 6
    assert cfg.vehicle.mass == 50
    for preset in ("paper-low", "paper-high", "rough-sea", "none"):
        assert gym.make(ENV_ID, noise=preset).unwrapped.config.noise_name == preset


def test_reset_options_fix_x0_and_reject_bad_ones():
    env = gym.make(ENV_ID)
    x0 = [0.1, 0.2, -0.3, 0.05, 0.0, -0.2]
    obs, info = env.reset(seed=0, options={"x0": x0})
    np.testing.assert_array_equal(info["state"], x0)
    np.testing.assert_array_equal(obs, np.asarray(x0, np.float32))
    for bad, match in (({"x0": [0, 0, np.inf, 0, 0, 0]}, "x0"), ({"x0": [1, 2]}, "x0"),
                       ({"speed": 1}, "unknown")):
        with pytest.raises(ValueError, match=match):
            env.reset(options=bad)


def test_reset_distribution_is_the_uniform_box():
    env = gym.make(ENV_ID, init_state_high=[0.5, 0.5, 0.5, 0.2, 0.2, 0.2])
    xs = np.array([env.reset(seed=s)[1]["state"] for s in range(400)])
    assert np.all(np.abs(xs[:, :3]) <= 0.5) and np.all(np.abs(xs[:, 3:]) <= 0.2)
    # uniform on [-c, c]: variance c²/3; 400 samples, 5 standard errors
    for c, col in ((0.5, xs[:, 0]), (0.2, xs[:, 4])):
        assert abs(col.var() - c**2 / 3) < 5 * c**2 * np.sqrt(4 / 45 / 400)


# ----- actions ---------------------------------------------------------------------------
def test_out_of_range_actions_are_clipped():
    a_big = np.array([5, -7, 1.5, -2, 3, -1.01], np.float32)
    r_big = rollout(gym.make(ENV_ID), 9, 3, [a_big] * 3)
    r_clip = rollout(gym.make(ENV_ID), 9, 3, [np.clip(a_big, -1, 1)] * 3)
    assert_same_rollouts(r_big, r_clip)
    np.testing.assert_allclose(r_big[1][4]["tau"], np.clip(a_big, -1, 1) * [20, 20, 20, 1, 1, 1])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise_and_leave_the_env_unchanged(bad):
    env = gym.make(ENV_ID)
    env.reset(seed=4)
    a = np.zeros(6, np.float32)
    a[2] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(a)
    obs, *_ = env.step(np.zeros(6, np.float32))
    ref = gym.make(ENV_ID)
    ref.reset(seed=4)
    obs_ref, *_ = ref.step(np.zeros(6, np.float32))
    np.testing.assert_array_equal(obs, obs_ref)
    assert np.all(np.isfinite(obs))


def test_wrong_action_shape_raises():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(5))


def test_lost_control_terminates():
    env = gym.make(ENV_ID, noise="none", x0=[0.5, 0, 0, 0, 0, 0], max_speed=0.6)
    env.reset(seed=0)
    steps = 0
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.array([1, 0, 0, 0, 0, 0], np.float32))
        steps += 1
        assert info["lost_control"] == term
        if term:
            break
    assert term and not trunc
    assert np.linalg.norm(info["state"][:3]) > 0.6
    # 0.1 m/s at 20/123.8 m/s² takes 0.62 s: terminated at the 7th step
    assert steps == 7


# ----- info contract and observation modes -----------------------------------------------
def test_info_contract_state_mode():
    env = gym.make(ENV_ID, disturbance={"std": [1] * 6})
    obs, info = env.reset(seed=0)
    for _ in range(2):
        expect = {"state": (6,), "tau": (6,), "position_ned": (3,), "quaternion": (4,),
                  "disturbance": (6,)}
        for key, shape in expect.items():
            assert info[key].shape == shape and info[key].dtype == np.float64, key
        assert isinstance(info["time"], float) and isinstance(info["lost_control"], bool)
        assert "sensors" not in info
        assert obs.dtype == np.float32 and obs.shape == (6,)
        np.testing.assert_allclose(obs, info["state"], rtol=1e-6)
        obs, _, _, _, info2 = env.step(np.ones(6, np.float32))
        assert info2["state"] is not info["state"]
        info = info2
    assert "disturbance" not in gym.make(ENV_ID).reset(seed=0)[1]


def test_sensor_mode_rates_hold_and_noise():
    """DVL at 5 Hz is fresh every other 0.1 s step (t = 0.2, 0.4, …) and held between;
    the 50 Hz gyro is fresh every step; readings = truth + N(0, σ²) at the sample instant."""
    sens = SensorSuite(dvl=dvl(5.0, 1e-9), gyro=gyro(50.0, 1e-9))
    env = gym.make(ENV_ID, obs_mode="sensors", sensors=sens)
    obs, info = env.reset(seed=0)
    assert obs.shape == (12,) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs[6:], 1.0)  # the initial reading at reset
    np.testing.assert_allclose(info["sensors"]["readings"], info["state"], atol=1e-8)
    held = info["sensors"]["readings"][:3].copy()
    for k in range(1, 9):
        obs, _, _, _, info = env.step(np.full(6, 0.5, np.float32))
        s = info["sensors"]
        dvl_fresh = k % 2 == 0
        np.testing.assert_array_equal(s["fresh"], [dvl_fresh] * 3 + [True] * 3)
        np.testing.assert_array_equal(obs[6:], s["fresh"].astype(np.float32))
        np.testing.assert_allclose(s["readings"][3:], info["state"][3:], atol=1e-8)
        if dvl_fresh:
            np.testing.assert_allclose(s["readings"][:3], info["state"][:3], atol=1e-8)
            held = s["readings"][:3].copy()
        else:
            np.testing.assert_array_equal(s["readings"][:3], held)
            assert np.max(np.abs(held - info["state"][:3])) > 1e-4  # it is stale
        np.testing.assert_allclose(obs[:6], s["readings"], rtol=1e-6)


def test_sensor_noise_level():
    env = gym.make(ENV_ID, obs_mode="sensors")  # σ_dvl = 0.01, σ_gyro = 1e-3
    env.reset(seed=1)
    err = []
    for _ in range(300):
        _, _, _, _, info = env.step(np.zeros(6, np.float32))
        s = info["sensors"]
        err.append(np.where(s["fresh"], s["readings"] - info["state"], np.nan))
    err = np.array(err)
    sd = np.nanstd(err, axis=0)
    # DVL: 150 fresh samples per axis, gyro: 300; 5 SE of a standard deviation σ/√(2n)
    np.testing.assert_allclose(sd[:3], 0.01, atol=5 * 0.01 / np.sqrt(300))
    np.testing.assert_allclose(sd[3:], 1e-3, atol=5 * 1e-3 / np.sqrt(600))


def test_sample_instant_between_substep_boundaries():
    """A 3 Hz DVL samples at 1/3 s: inside the 4th step (0.3, 0.4] and between substep
    boundaries 0.33 and 0.34; the reading is the state at 0.34 (first boundary after)."""
    x0 = [0.3, -0.2, 0.1, 0.3, 0.2, -0.1]
    sens = SensorSuite(dvl=dvl(3.0, 1e-12), gyro=None)
    env = gym.make(ENV_ID, obs_mode="sensors", sensors=sens, noise="none", x0=x0)
    fine = gym.make(ENV_ID, noise="none", x0=x0, control_dt=0.01, substeps=1)
    env.reset(seed=0)
    fine.reset(seed=0)
    a = np.full(6, 0.3, np.float32)
    for _ in range(4):
        _, _, _, _, info = env.step(a)
    for _ in range(34):
        _, _, _, _, finfo = fine.step(a)
    np.testing.assert_array_equal(info["sensors"]["fresh"], [True] * 3 + [False] * 3)
    np.testing.assert_allclose(info["sensors"]["readings"][:3], finfo["state"][:3], atol=1e-11)
    np.testing.assert_array_equal(info["sensors"]["readings"][3:], 0.0)  # gyro off
