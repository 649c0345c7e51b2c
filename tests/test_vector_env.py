"""The native vector env (Gymnasium 1.x VectorEnv, NEXT_STEP autoreset) and its
stable-baselines3 VecEnv adapter (same-step autoreset)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import auv_gym  # noqa: F401
from auv_gym.control import LQRController
from auv_gym.dynamics import PAPER_VEHICLE, invariants
from auv_gym.envs.sb3 import AUVStabilizeSB3VecEnv
from auv_gym.envs.vector import AUVStabilizeVectorEnv
from auv_gym.noise import ROUGH_SEA

ENV_ID = "AUVStabilize-v0"


def make_vec(n, **kw):
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def test_make_vec_builds_the_native_env_with_registered_horizon():
    envs = make_vec(3)
    assert isinstance(envs, AUVStabilizeVectorEnv)
    assert envs.max_episode_steps == 300
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space.shape == (3, 6) and envs.action_space.shape == (3, 6)
    assert envs.single_observation_space == gym.make(ENV_ID).observation_space
    obs, info = envs.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (3, 6)
    assert envs.observation_space.contains(obs)
    for key, shape in (("state", (3, 6)), ("tau", (3, 6)), ("position_ned", (3, 3)),
                       ("quaternion", (3, 4)), ("time", (3,)), ("lost_control", (3,))):
        assert info[key].shape == shape, key
        assert info[f"_{key}"].all()
    assert make_vec(2, max_episode_steps=7).max_episode_steps == 7


def test_bad_arguments_raise():
    for kw, match in (({"num_envs": 0}, "num_envs"), ({"max_episode_steps": 0}, "max_episode"),
                      ({"tau_max": -1.0}, "tau_max"), ({"noise": "storm"}, "noise")):
        with pytest.raises(ValueError, match=match):
            AUVStabilizeVectorEnv(**{"num_envs": 2, **kw})
    envs = AUVStabilizeVectorEnv(num_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        envs.step(np.zeros((2, 6)))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 6)))
    bad = np.zeros((2, 6))
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        envs.step(bad)
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([1, 0])})
    with pytest.raises(ValueError, match="x0"):
        envs.reset(options={"x0": np.zeros((3, 6))})


def test_autoreset_matches_gymnasium_sync_vector_env():
    """Deterministic scenario (no noise, fixed x0): row 0 pushes until it loses control at
    step 7, row 1 idles to the 10-step horizon. The native env's observations, rewards and
    flags equal SyncVectorEnv's over single envs (Gymnasium's NEXT_STEP autoreset)."""
    kw = {"noise": "none", "x0": [0.5, 0, 0, 0.1, -0.1, 0.2], "max_speed": 0.6}
    native = make_vec(2, max_episode_steps=10, **kw)
    sync = SyncVectorEnv([lambda: gym.make(ENV_ID, max_episode_steps=10, **kw)] * 2)
    assert sync.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    o1, _ = native.reset(seed=0)
    o2, _ = sync.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    actions = np.array([[1, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]], np.float32)
    pattern = []
    for _ in range(25):
        r1 = native.step(actions)
        r2 = sync.step(actions)
        np.testing.assert_allclose(r1[0], r2[0], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(r1[1], r2[1], rtol=1e-12)
        np.testing.assert_array_equal(r1[2], r2[2])
        np.testing.assert_array_equal(r1[3], r2[3])
        pattern.append((r1[2].tolist(), r1[3].tolist(), r1[1].tolist()))
    # row 0: terminated at step 7, reset at step 8 with reward 0, terminated again 7 later
    term0 = [k for k, (te, _, _) in enumerate(pattern, 1) if te[0]]
    trunc1 = [k for k, (_, tr, _) in enumerate(pattern, 1) if tr[1]]
    assert term0 == [7, 15, 23]
    assert trunc1 == [10, 21]
    assert pattern[7][2][0] == 0.0 and pattern[10][2][1] == 0.0  # the reset steps


def test_only_finished_rows_reset_and_their_action_is_ignored():
    kw = {"noise": "none", "x0": [0.5, 0, 0, 0.1, -0.1, 0.2], "max_speed": 0.6}
    envs = make_vec(3, max_episode_steps=None, **kw)
    envs.reset(seed=0)
    push = np.array([[1, 0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0, 0], [0] * 6], np.float32)
    for _ in range(7):
        _, _, term, trunc, info = envs.step(push)
    assert term.tolist() == [True, False, False] and not trunc.any()
    before = info["state"].copy()
    nan_row0 = push.copy()
    nan_row0[0] = np.nan  # row 0 is being reset: its action is ignored, not an error
    _, rew, term, trunc, info = envs.step(nan_row0)
    np.testing.assert_array_equal(info["state"][0], kw["x0"])
    assert rew[0] == 0.0 and not term[0] and info["time"][0] == 0.0
    assert np.all(info["state"][1:] != before[1:])
    assert info["time"][1] == pytest.approx(0.8)


def test_reset_mask_and_per_row_x0():
    envs = make_vec(3)
    x0 = np.array([[0.1] * 6, [0.2] * 6, [0.3] * 6])
    _, info = envs.reset(seed=0, options={"x0": x0})
    np.testing.assert_array_equal(info["state"], x0)
    for _ in range(3):
        envs.step(np.zeros((3, 6), np.float32))
    mid = envs.states
    _, info = envs.reset(options={"reset_mask": np.array([False, True, False]),
                                  "x0": [0.05] * 6})
    np.testing.assert_array_equal(info["state"][1], [0.05] * 6)
    np.testing.assert_array_equal(info["state"][[0, 2]], mid[[0, 2]])
    assert info["time"].tolist() == pytest.approx([0.3, 0.0, 0.3])


def test_seeded_rollouts_identical_and_rows_independent():
    def run(seed):
        envs = make_vec(4, obs_mode="sensors", disturbance={"std": 1.0})
        obs, _ = envs.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(1)
        for _ in range(20):
            out.append(envs.step(rng.uniform(-1, 1, (4, 6)).astype(np.float32))[0])
        return np.array(out)

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (21, 4, 12)
    assert len({tuple(row) for row in a[-1]}) == 4  # rows differ


def _moment_oracles(x0, t, g):
    """SPEC §1: E|v|², E Σ I²ω², E Σ Iω² at time t for zero forces, additive noise g."""
    ref = invariants(np.asarray(x0), PAPER_VEHICLE)
    inertia = PAPER_VEHICLE.inertia
    return {
        "speed_sq": ref["speed_sq"] + np.sum(g[:3] ** 2) * t,
        "angmom_sq": ref["angmom_sq"] + np.sum(inertia**2 * g[3:] ** 2) * t,
        "energy2": ref["energy2"] + np.sum(inertia * g[3:] ** 2) * t,
    }


def test_same_statistics_as_single_envs_and_spec_identities():
    """Zero action, rough-sea noise, fixed x0, 10 s: the native env's rows (N = 4000) and
    150 single-env episodes both match the exact SPEC §1 moment identities, and each
    other, within 4.5 standard errors."""
    x0 = [0.3, -0.2, 0.25, 0.3, -0.3, 0.2]
    steps = 100
    g = np.asarray(ROUGH_SEA.gamma)
    oracle = _moment_oracles(x0, steps * 0.1, g)

    envs = make_vec(4000, noise="rough-sea", x0=x0)
    envs.reset(seed=123)
    zero = np.zeros((4000, 6), np.float32)
    for _ in range(steps):
        envs.step(zero)
    vec = invariants(envs.states, PAPER_VEHICLE)

    env = gym.make(ENV_ID, noise="rough-sea", x0=x0)
    finals = []
    for ep in range(150):
        env.reset(seed=1000 + ep)
        for _ in range(steps):
            _, _, _, _, info = env.step(np.zeros(6, np.float32))
        finals.append(info["state"])
    single = invariants(np.array(finals), PAPER_VEHICLE)

    for key, expect in oracle.items():
        for sample in (vec[key], single[key]):
            se = sample.std(ddof=1) / np.sqrt(sample.size)
            assert abs(sample.mean() - expect) < 4.5 * se, (key, sample.mean(), expect, se)
        se2 = np.hypot(vec[key].std() / np.sqrt(vec[key].size),
                       single[key].std() / np.sqrt(single[key].size))
        assert abs(vec[key].mean() - single[key].mean()) < 4.5 * se2
    # per-component mean and variance, two-sample
    xs_v, xs_s = envs.states, np.array(finals)
    se_mean = np.sqrt(xs_v.var(0) / len(xs_v) + xs_s.var(0) / len(xs_s))
    assert np.all(np.abs(xs_v.mean(0) - xs_s.mean(0)) < 4.5 * se_mean)
    ratio = xs_s.var(0, ddof=1) / xs_v.var(0, ddof=1)
    assert np.all(np.abs(np.log(ratio)) < 4.5 * np.sqrt(2 / 149 + 2 / 3999))


def test_controlled_statistics_match_single_envs():
    """Under LQR from the random reset distribution, the state after 15 steps has the same
    mean and variance in the vector env (N = 3000) as in 300 single envs."""
    envs = make_vec(3000, noise="rough-sea", obs_mode="sensors")
    ctrl = LQRController.from_env(envs)
    obs, _ = envs.reset(seed=7)
    for _ in range(15):
        obs, *_ = envs.step(ctrl.select_action(obs))
    xv = envs.states
    env = gym.make(ENV_ID, noise="rough-sea", obs_mode="sensors")
    xs = []
    for ep in range(300):
        o, _ = env.reset(seed=ep)
        for _ in range(15):
            o, _, _, _, info = env.step(ctrl.select_action(o))
        xs.append(info["state"])
    xs = np.array(xs)
    se_mean = np.sqrt(xv.var(0) / len(xv) + xs.var(0) / len(xs))
    assert np.all(np.abs(xv.mean(0) - xs.mean(0)) < 4.5 * se_mean)
    ratio = xs.var(0, ddof=1) / xv.var(0, ddof=1)
    assert np.all(np.abs(np.log(ratio)) < 4.5 * np.sqrt(2 / 299 + 2 / 2999))


# ----- stable-baselines3 adapter -----------------------------------------------------------
def test_sb3_adapter_same_step_autoreset_and_time_limit_flag():
    kw = {"noise": "none", "x0": [0.5, 0, 0, 0, 0, 0], "max_speed": 0.6}
    venv = AUVStabilizeSB3VecEnv(2, max_episode_steps=10, **kw)
    obs = venv.reset()
    assert obs.shape == (2, 6) and obs.dtype == np.float32
    actions = np.array([[1, 0, 0, 0, 0, 0], [0] * 6], np.float32)
    for k in range(1, 11):
        obs, rew, done, infos = venv.step(actions)
        assert rew.dtype == np.float32 and done.dtype == np.bool_
        if k == 7:  # row 0 lost control: terminated, not a time limit
            assert done.tolist() == [True, False]
            assert infos[0]["lost_control"] and not infos[0]["TimeLimit.truncated"]
            assert np.linalg.norm(infos[0]["terminal_observation"][:3]) > 0.6
            np.testing.assert_array_equal(obs[0], np.float32([0.5, 0, 0, 0, 0, 0]))
        elif k == 10:  # row 1 reaches the horizon: truncated
            assert done[1] and infos[1]["TimeLimit.truncated"]
            np.testing.assert_array_equal(obs[1], np.float32([0.5, 0, 0, 0, 0, 0]))
            assert "terminal_observation" in infos[1] and not done[0]
        else:
            assert not done.any() and "terminal_observation" not in infos[0]
    assert venv.last_info["state"].shape == (2, 6)
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]


def test_sb3_adapter_seeding():
    def first_steps(seed):
        venv = AUVStabilizeSB3VecEnv(3)
        venv.seed(seed)
        out = [venv.reset()]
        for _ in range(5):
            out.append(venv.step(np.full((3, 6), 0.3, np.float32))[0])
        return np.array(out)

    np.testing.assert_array_equal(first_steps(11), first_steps(11))
    assert not np.array_equal(first_steps(11), first_steps(12))
    native = make_vec(3)
    obs, _ = native.reset(seed=11)
    np.testing.assert_array_equal(first_steps(11)[0], obs)


def test_sb3_vecenv_wrappers_and_ppo_learn_smoke():
    """SB3's VecCheckNan (raising), VecMonitor and VecNormalize accept the adapter, and a
    short PPO learn run on it completes and records episodes."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor, VecNormalize

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        base = AUVStabilizeSB3VecEnv(8, max_episode_steps=20, seed=0)
        venv = VecNormalize(VecMonitor(VecCheckNan(base, raise_exception=True)))
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0,
                    device="cpu", policy_kwargs={"net_arch": [16]})
        model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) >= 8  # 20-step episodes in 64 steps per row
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8, 6)


def test_disturbance_in_info_has_the_analytic_block_mean_variance():
    """info["disturbance"] is the OU disturbance averaged over the step's n substeps of a
    stationary process sampled every h: Var = σ²/n² Σ_jk ρ^|j-k|, ρ = e^{-h/T}; and
    successive steps' means have the analytic lag-one covariance. N = 4000 rows, 5 SE."""
    sigma = np.array([2.0, 1.0, 3.0, 0.1, 0.2, 0.3])
    T = 0.25
    envs = make_vec(4000, noise="none", disturbance={"std": sigma, "correlation_time": T})
    envs.reset(seed=3)
    zero = np.zeros((4000, 6), np.float32)
    m1 = envs.step(zero)[4]["disturbance"]
    m2 = envs.step(zero)[4]["disturbance"]
    n, h = 10, 0.01
    rho = np.exp(-h / T)
    j = np.arange(n)
    var_factor = np.sum(rho ** np.abs(j[:, None] - j[None, :])) / n**2
    cov_factor = np.sum(rho ** np.abs(j[:, None] + n - j[None, :])) / n**2
    var = m1.var(axis=0, ddof=1)
    expect = sigma**2 * var_factor
    assert np.all(np.abs(var - expect) < 5 * expect * np.sqrt(2 / 3999)), (var, expect)
    cov = np.mean(m1 * m2, axis=0)
    expect_cov = sigma**2 * cov_factor
    se = np.sqrt(expect**2 + expect_cov**2) / np.sqrt(4000)
    assert np.all(np.abs(cov - expect_cov) < 5 * se), (cov, expect_cov)


def test_parallel_rows_give_identical_rollouts():
    def run(parallel):
        envs = make_vec(16, parallel=parallel, obs_mode="sensors", disturbance={"std": 1.0})
        out = [envs.reset(seed=9)[0]]
        rng = np.random.default_rng(0)
        for _ in range(30):
            out.append(envs.step(rng.uniform(-1, 1, (16, 6)).astype(np.float32))[0])
        return np.array(out), envs.states

    (o1, x1), (o2, x2) = run(False), run(True)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(x1, x2)
    with pytest.raises(ValueError, match="parallel"):
        make_vec(2, parallel="yes")
