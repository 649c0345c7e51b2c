"""The task suite: every task × actuation × observation mode, allocation, pose kinematics,
vector vs single env, classical baselines (LQR's torpedo error, LQG), client APIs."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import auv_gym  # noqa: F401
from auv_gym.control import CONTROLLERS, LQRController, make_controller
from auv_gym.envs.actuation import (
    DEFAULT_THRUSTER_MAX,
    THRUSTER_LAYOUT,
    allocation_matrix,
    make_actuation,
)
from auv_gym.envs.tasks import TASKS
from auv_gym.evaluation import evaluate_policy, load_policy

TASK_IDS = list(TASKS)


@pytest.fixture(scope="module")
def suite_table():
    """scripts/suite_table.py as a module (its main(argv) runs in this process)."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "suite_table.py"
    spec = importlib.util.spec_from_file_location("suite_table", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ACTUATIONS = ["wrench", "thrusters", "torpedo"]
ACTION_DIMS = {"wrench": 6, "thrusters": 8, "torpedo": 4}


@pytest.mark.parametrize("obs_mode", ["state", "sensors"])
@pytest.mark.parametrize("actuation", ACTUATIONS)
@pytest.mark.parametrize("env_id", TASK_IDS)
def test_checkers_clean_and_spaces(env_id, actuation, obs_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(f"auv_gym:{env_id}", actuation=actuation, obs_mode=obs_mode)
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
    assert env.action_space.shape == (ACTION_DIMS[actuation],)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("actuation", ACTUATIONS)
@pytest.mark.parametrize("env_id", TASK_IDS)
def test_seeded_rollouts_are_identical(env_id, actuation):
    def run(seed):
        env = gym.make(env_id, actuation=actuation, obs_mode="sensors")
        env.action_space.seed(seed)
        out = [env.reset(seed=seed)[0]]
        for _ in range(40):
            o, r, *_ = env.step(env.action_space.sample())
            out.append(np.r_[o, r])
        return np.concatenate(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_vector_rows_equal_single_envs_given_the_same_start(env_id):
    """Without noise the native vector env's rows and single envs started from the same
    state and pose, fed the same actions, agree bit for bit in state and pose (the shared
    core and kernel) and in observation, reward and termination (the shared task)."""
    n = 19  # one block of 16 rows and a tail
    kw = {"noise": "none", "disturbance": None, "actuation": "thrusters"}
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    venv.reset(seed=1)
    core = venv.unwrapped.core
    singles = []
    for i in range(n):
        env = gym.make(env_id, **kw).unwrapped
        env.reset(seed=i)
        env.core.x[0], env.core.pose[0] = core.x[i], core.pose[i]
        singles.append(env)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, (n, 8))
        obs, rew, term, _, info = venv.step(a)
        for i, env in enumerate(singles):
            o, r, t, _, inf = env.step(a[i])
            np.testing.assert_array_equal(inf["state"], info["state"][i])
            np.testing.assert_array_equal(inf["quaternion"], info["quaternion"][i])
            np.testing.assert_array_equal(o, obs[i])
            assert r == pytest.approx(rew[i], rel=1e-13, abs=1e-13) and t == term[i]


# ----- actuation ---------------------------------------------------------------------------
def test_allocation_matrix_from_the_documented_layout():
    T = allocation_matrix()
    assert T.shape == (6, 8) and np.linalg.matrix_rank(T) == 6
    c = np.cos(np.pi / 4)
    # by hand: four horizontal thrusters at 45° push surge 4c per N; verticals heave 1 each
    np.testing.assert_allclose(T[0], [c, c, c, c, 0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(T[2], [0, 0, 0, 0, 1, 1, 1, 1], atol=1e-15)
    # yaw moment of thruster 1 at (0.156, 0.111) pushing (c, -c): x Fy - y Fx
    assert T[5, 0] == pytest.approx(0.156 * -c - 0.111 * c)
    # roll moment of vertical thruster 5 at y = 0.218 pushing +z: y Fz
    assert T[3, 4] == pytest.approx(0.218)
    assert len(THRUSTER_LAYOUT) == 8


def test_a_known_wrench_is_reproduced_or_saturates_as_documented():
    act = make_actuation("thrusters", np.array([20, 20, 20, 1, 1, 1.0]), DEFAULT_THRUSTER_MAX)
    # pure surge of 10 N: each horizontal thruster gives 10 / (4 cos 45°) N, half of f_max
    a = act.allocate([10.0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(a, [0.5, 0.5, 0.5, 0.5, 0, 0, 0, 0], atol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        w = rng.uniform(-1, 1, 6) * [5, 5, 5, 0.5, 0.5, 0.5]
        a = act.allocate(w)
        assert np.all(np.abs(a) <= 1)
        np.testing.assert_allclose(act.wrench(a), w, atol=1e-12)
    # 40 N of surge is twice the capacity: thrusts scaled to the limit, direction kept
    w = np.array([40.0, 0, 0, 0, 0, 0])
    a = act.allocate(w)
    assert np.max(np.abs(a)) == pytest.approx(1.0)
    np.testing.assert_allclose(act.wrench(a), [20.0, 0, 0, 0, 0, 0], atol=1e-12)
    # in the env, an out-of-box command saturates per thruster (clipped to ±1)
    env = gym.make("AUVStabilize-v0", actuation="thrusters", noise="none").unwrapped
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([3.0, 1, 1, 1, 0, 0, 0, 0]))
    np.testing.assert_allclose(info["tau"], act.wrench([1, 1, 1, 1, 0, 0, 0, 0]), atol=1e-12)
    # the torpedo has no sway or heave force, whatever it is asked
    torpedo = make_actuation("torpedo", np.array([20, 20, 20, 1, 1, 1.0]), 7.0)
    assert torpedo.wrench(np.ones(4))[1:3].tolist() == [0.0, 0.0]


# ----- pose kinematics of the pose tasks -------------------------------------------------------
def _still(env_id, **kw):
    return gym.make(env_id, noise="none", disturbance=None, init_position_high=0.0,
                    init_attitude_high=0.0, **kw).unwrapped


def test_station_keep_position_error_moves_with_the_body_velocity():
    env = _still("AUVStationKeep-v0", target_position=[1.0, -2.0, 0.5])
    obs, info = env.reset(seed=0, options={"x0": [0.3, -0.2, 0.1, 0, 0, 0]})
    np.testing.assert_allclose(info["position_ned"], [1.0, -2.0, 0.5])  # starts on target
    np.testing.assert_allclose(obs[:3], 0.0, atol=1e-7)
    for k in range(1, 21):
        obs, _, _, _, info = env.step(np.zeros(6))
        t = 0.1 * k
        np.testing.assert_allclose(obs[:3], [0.3 * t, -0.2 * t, 0.1 * t],
                                   atol=1e-5)  # float32 observation
        np.testing.assert_allclose(info["position_ned"], [1.0 + 0.3 * t, -2.0 - 0.2 * t,
                                                          0.5 + 0.1 * t], atol=1e-12)
        np.testing.assert_allclose(obs[3:6], 0.0, atol=1e-7)


def test_station_keep_attitude_error_is_the_rotation_angle():
    env = _still("AUVStationKeep-v0")
    r = 0.4  # rad/s about body z: θ_z = r t (rotation vector of the heading error)
    obs, _ = env.reset(seed=0, options={"x0": [0, 0, 0, 0, 0, r]})
    for k in range(1, 31):
        obs, reward, *_ = env.step(np.zeros(6))
        angle = r * 0.1 * k
        np.testing.assert_allclose(obs[3:6], [0, 0, angle], atol=1e-6)
        # reward: w_θ θ² + w_ω ω², no action
        assert reward == pytest.approx(-(4.0 * angle**2 + 1.0 * r**2), rel=1e-6)


def test_track_reference_is_the_documented_lemniscate():
    env = gym.make("AUVTrack-v0").unwrapped
    task = env.task
    t = np.linspace(0, 60, 7)
    pos, vel, acc, q, _om = task.reference(t)
    a, v = 10.0, 0.5
    w = v / (np.sqrt(2) * a)
    np.testing.assert_allclose(pos[:, 0], a * np.sin(w * t))
    np.testing.assert_allclose(pos[:, 1], 0.5 * a * np.sin(2 * w * t))
    # derivatives by central differences of the position
    h = 1e-4
    dp = (task.reference(t + h)[0] - task.reference(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(vel, dp, atol=1e-7)
    dv = (task.reference(t + h)[1] - task.reference(t - h)[1]) / (2 * h)
    np.testing.assert_allclose(acc, dv, atol=1e-7)
    # heading along the tangent, speed at most path_speed (peak at the crossing t = 0)
    yaw = 2 * np.arctan2(q[:, 3], q[:, 0])
    np.testing.assert_allclose(np.cos(yaw) * vel[:, 1] - np.sin(yaw) * vel[:, 0], 0.0,
                               atol=1e-12)
    assert np.linalg.norm(vel[0]) == pytest.approx(v)
    assert np.all(np.linalg.norm(vel, axis=1) <= v + 1e-12)
    _obs, info = env.reset(seed=0)
    np.testing.assert_allclose(info["reference_position"], 0.0)


# ----- classical baselines ---------------------------------------------------------------------
@pytest.mark.parametrize("env_id,states", [
    ("AUVStabilize-v0", "vy, vz"),
    ("AUVStationKeep-v0", "e_y, e_z, vy, vz"),
    ("AUVTrack-v0", "e_y, e_z, vy, vz"),
])
def test_lqr_for_torpedo_fails_naming_the_uncontrollable_states(env_id, states):
    env = gym.make(env_id, actuation="torpedo")
    with pytest.raises(ValueError, match=f"uncontrollable states: {states} "):
        LQRController.from_env(env)


@pytest.mark.parametrize("env_id", TASK_IDS)
@pytest.mark.parametrize("actuation", ACTUATIONS)
def test_every_controller_serves_or_says_why(env_id, actuation):
    for obs_mode in ("state", "sensors"):
        env = gym.make(env_id, actuation=actuation, obs_mode=obs_mode)
        obs, info = env.reset(seed=0)
        for name in CONTROLLERS:
            try:
                pol = load_policy(name, env)
            except ValueError as e:
                assert len(str(e)) > 20 and "\n" not in str(e)
                continue
            a = pol.select_action(obs, info)
            assert a.shape == env.action_space.shape and np.all(np.abs(a) <= 1)


@pytest.mark.slow
@pytest.mark.parametrize("env_id,actuation,name,max_failures", [
    ("AUVStationKeep-v0", "wrench", "lqr", 0),
    ("AUVStationKeep-v0", "thrusters", "fl", 0),
    ("AUVTrack-v0", "thrusters", "lqr", 0),
    # the torpedo law loses the path in ~11 % of AUVTrack episodes (README's table)
    ("AUVTrack-v0", "torpedo", "torpedo", 2),
    ("AUVStabilize-v0", "torpedo", "torpedo", 0),
])
def test_classical_baselines_beat_the_zero_action(env_id, actuation, name, max_failures,
                                                  suite_table):
    """On fixed seeds (8 full episodes, the rows of a native vector env, as the suite
    table runs them): the baseline's mean return is better than half the zero action's
    (which drifts away: -600 to -9000 here) and it does not fail (the torpedo law on
    AUVTrack: at most 2 of 8, its known failure rate)."""
    zero = suite_table.run_vector(env_id, actuation, "zero", 8, 0)
    res = suite_table.run_vector(env_id, actuation, name, 8, 0)
    assert res["episodes"] == 8
    assert res["mean_return"] > 0.5 * zero["mean_return"], (res, zero)
    assert res["failure_rate"] * 8 <= max_failures, res


@pytest.mark.slow
def test_lqg_in_the_loop_stabilizes_on_sensor_observations():
    env = gym.make("AUVStabilize-v0", obs_mode="sensors")
    zero = evaluate_policy(env, load_policy("zero", env), 3, 0)
    lqg = evaluate_policy(env, load_policy("lqg", env), 3, 0)
    assert lqg["mean_return"] > 0.1 * zero["mean_return"]
    assert lqg["failure_rate"] == 0.0
    with pytest.raises(ValueError, match="sensors"):
        make_controller("lqg", gym.make("AUVStabilize-v0"))


# ----- clients ---------------------------------------------------------------------------------
def test_sb3_make_vec_env_with_its_rgb_array_render_mode():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("auv_gym:AUVStabilize-v0", n_envs=4, seed=0)
    obs = venv.reset()
    assert obs.shape == (4, 6)
    obs, rew, _done, _infos = venv.step(np.zeros((4, 6), np.float32))
    assert rew.shape == (4,)
    venv.close()


def test_native_vector_env_attribute_api_and_same_step_autoreset():
    from gymnasium.vector import AutoresetMode

    kw = {"noise": "none", "x0": [0.5, 0, 0, 0, 0, 0], "max_speed": 0.6}
    venv = gym.make_vec("AUVStabilize-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        autoreset_mode="same-step", **kw).unwrapped
    assert venv.autoreset_mode == AutoresetMode.SAME_STEP
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert venv.get_attr("num_envs") == (3, 3, 3)
    assert venv.call("observations")[0].shape == (3, 6)
    venv.set_attr("max_episode_steps", [50, 50, 50])
    assert venv.max_episode_steps == 50
    with pytest.raises(ValueError, match="same value"):
        venv.set_attr("max_episode_steps", [1, 2, 3])
    venv.reset(seed=0)
    push = np.tile([1.0, 0, 0, 0, 0, 0], (3, 1))
    for _ in range(20):
        obs, _rew, term, _trunc, info = venv.step(push)
        if term.any():
            break
    assert term.all()  # lost control (|v| > 0.6) in the same step for every row
    np.testing.assert_allclose(obs, np.tile([0.5, 0, 0, 0, 0, 0], (3, 1)))  # already reset
    assert info["_final_obs"].all() and np.all(info["final_obs"][:, 0] > 0.6)
    with pytest.raises(ValueError, match="autoreset_mode"):
        gym.make_vec("AUVStabilize-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode="disabled")


# ----- recordings that never kill a run ----------------------------------------------------
def test_rerun_write_failure_in_step_is_a_warning_that_disables_recording(tmp_path):
    from auv_gym.envs.recording import RecordingDisabledWarning

    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    env = gym.make("AUVStabilize-v0", render_mode="rerun", rerun_dir=blocker / "rec",
                   rerun_flush_every=2)
    env.reset(seed=0)
    with pytest.warns(RecordingDisabledWarning, match="switched off"):
        for _ in range(5):
            env.step(np.zeros(6, np.float32))
    env.step(np.zeros(6, np.float32))  # the run goes on, silently now
    env.close()
    assert env.unwrapped.recordings == []


@pytest.mark.slow
@pytest.mark.parametrize("how", ["never-closed", "finalizer"])
def test_recordings_are_finished_at_exit(tmp_path, how):
    closing = ("import weakref\nweakref.finalize(env, env.close)\n" if how == "finalizer"
               else "")
    script = textwrap.dedent(f"""
        import gymnasium as gym, numpy as np, auv_gym
        env = gym.make("AUVStabilize-v0", render_mode="rerun", rerun_dir={str(tmp_path)!r},
                       rerun_flush_every=10)
        env.reset(seed=0)
        for _ in range(25):
            env.step(np.zeros(6, np.float32))
    """) + closing
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["episode-0.rrd"], names


def test_evaluate_command_runs_a_new_task_with_auv_gym_prefix(capsys):
    import json

    import auv_gym.cli as cli

    rc = cli.main(["evaluate", "--task", "auv_gym:AUVTrack-v0", "--actuation", "torpedo",
                   "--policy", "torpedo", "--episodes", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["episodes"] == 2 and out["failure_rate"] == 0.0


def test_suite_table_script_writes_markdown_json_and_plot(tmp_path, suite_table, capsys):
    """Every task × actuation × controller cell (short episodes: the table's structure,
    the paired comparisons and --merge are what is checked here)."""
    import json

    out = tmp_path / "suite"
    rc = suite_table.main(["--episodes", "2", "--lqg-episodes", "0", "--max-steps", "20",
                           "--controllers", "zero,lqr,fl,torpedo", "--no-recordings",
                           "--out", str(out)])
    assert rc == 0, capsys.readouterr().err[-2000:]
    cells = json.loads((out / "suite.json").read_text())["cells"]
    assert {c["task"] for c in cells} == set(TASK_IDS)
    torpedo_lqr = [c for c in cells if c["actuation"] == "torpedo" and c["controller"] == "lqr"]
    assert all("uncontrollable states" in c["error"] for c in torpedo_lqr)
    ok = [c for c in cells if "error" not in c]
    assert all(c["episodes"] == 2 and c["ci95"][0] <= c["mean_return"] <= c["ci95"][1]
               for c in ok)
    assert "| AUVTrack-v0 | torpedo | torpedo | state |" in (out / "suite.md").read_text()
    assert "--max-steps 20" in json.loads((out / "suite.json").read_text())["header"]
    assert (out / "suite.png").read_bytes()[:4] == b"\x89PNG"
    # paired comparisons: within a group, the best cell and each other's mean difference
    # from it, which is the difference of the two cells' mean returns (same episodes)
    for c in ok:
        group = [d for d in ok if (d["task"], d["actuation"], d["obs"]) ==
                 (c["task"], c["actuation"], c["obs"])]
        best = max(group, key=lambda d: d["mean_return"])
        assert c["best"] == (c is best)
        if not c["best"]:
            assert c["delta_vs_best"][0] == pytest.approx(
                c["mean_return"] - best["mean_return"], rel=1e-9, abs=1e-9)
    assert suite_table.main(["--max-steps", "0", "--out", str(tmp_path / "x")]) == 2
    foreign = tmp_path / "foreign"  # a folder auv-gym did not write is never replaced
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    capsys.readouterr()
    assert suite_table.main(["--merge", str(out / "suite.json"), "--no-recordings",
                             "--out", str(foreign)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out:") and "Traceback" not in err
    assert (foreign / "keep.txt").read_text() == "mine"
    if importlib.util.find_spec("osqp") is None:
        return
    # the MPC cells run apart and merged in, as the README's table is made
    out_b, merged = tmp_path / "mpc", tmp_path / "merged"
    rc = suite_table.main(["--episodes", "2", "--lqg-episodes", "0", "--max-steps", "5",
                           "--tasks", "AUVStabilize-v0", "--controllers", "mpc",
                           "--no-recordings", "--out", str(out_b)])
    assert rc == 0, capsys.readouterr().err[-2000:]
    rc = suite_table.main(["--merge", str(out / "suite.json"), str(out_b / "suite.json"),
                           "--no-recordings", "--out", str(merged)])
    assert rc == 0, capsys.readouterr().err[-2000:]
    md = (merged / "suite.md").read_text()
    assert "| AUVStabilize-v0 | torpedo | mpc | state |" in md and "MPC solve time" in md
    rows = json.loads((merged / "suite.json").read_text())["cells"]
    assert len(rows) == len(cells) + 3
    assert [r["controller"] for r in rows if r["task"] == "AUVStabilize-v0" and
            r["actuation"] == "wrench"] == ["zero", "lqr", "fl", "mpc"]


@pytest.mark.slow
def test_closed_loop_moment_prediction_of_lqr_return_matches_monte_carlo():
    """The moment equations of the controlled vehicle (Gaussian closure with the
    saturation's exact Gaussian moments) predict LQR's mean return over 60 steps; oracle:
    512 native-vector-env episodes (standard error ~2 %). Tolerance 12 %: the closure
    approximates the uniform start by a Gaussian (measured gap ~7 % at 300 steps)."""
    from auv_gym.evaluation import predicted_lqr_return

    env = gym.make("AUVStabilize-v0", max_episode_steps=60)
    pred = predicted_lqr_return(env, horizon=60)
    venv = gym.make_vec("AUVStabilize-v0", num_envs=512, vectorization_mode="vector_entry_point",
                        max_episode_steps=60)
    ctrl = make_controller("lqr", venv)
    obs, _ = venv.reset(seed=0)
    ret = np.zeros(512)
    for _ in range(60):
        obs, r, term, _, _ = venv.step(ctrl.select_action(obs))
        ret += r
        assert not term.any()
    se = ret.std(ddof=1) / np.sqrt(ret.size)
    assert abs(pred - ret.mean()) < 0.12 * abs(ret.mean()) + 3 * se, (pred, ret.mean(), se)


def test_rgb_array_frames_through_auv_gym_rendering():
    """render_mode="rgb_array" draws with auv_gym.rendering and works with Gymnasium's
    RecordVideo-style frame loop."""
    env = gym.make("auv_gym:AUVTrack-v0", render_mode="rgb_array")
    assert "rgb_array" in env.unwrapped.metadata["render_modes"]
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_frame_modes_are_accepted_without_the_renderer():
    """SB3's make_vec_env passes render_mode="rgb_array": the env builds and steps whether
    or not auv_gym.rendering exists (frames are drawn only when asked for)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium's "not in render_modes" while unlisted
        env = gym.make("AUVStationKeep-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


# --- the failure penalty of the pose tasks ---------------------------------------------------
def _zero_action_rewards(env_id: str, seed: int, **kw) -> tuple[list[float], bool]:  # type: ignore[no-untyped-def]
    env = gym.make(env_id, **kw)
    env.reset(seed=seed)
    rewards, terminated, truncated = [], False, False
    while not (terminated or truncated):
        _, r, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape,
                                                           dtype=np.float32))
        rewards.append(float(r))
    env.close()
    return rewards, bool(terminated)


@pytest.mark.parametrize("env_id, penalty", [("AUVTrack-v0", 300 * 1.0 * 5.0**2),
                                              ("AUVStationKeep-v0", 300 * 1.0 * 10.0**2)])
def test_a_failed_pose_episode_pays_the_failure_penalty_once(env_id, penalty) -> None:  # type: ignore[no-untyped-def]
    """The zero action drifts out of the limit: the same episode (same seed) with and
    without the penalty has the same rewards except on the terminating step, which pays
    300 · w_p · max_position_error² more; so a failed episode always costs more than the
    failure distance held to the horizon."""
    for seed in range(20):
        plain, failed = _zero_action_rewards(env_id, seed, failure_penalty=0.0)
        if failed:
            break
    assert failed, "no failing zero-action episode in 20 seeds"
    charged, failed2 = _zero_action_rewards(env_id, seed)
    assert failed2 and len(charged) == len(plain) < 300
    np.testing.assert_array_equal(charged[:-1], plain[:-1])
    assert charged[-1] == pytest.approx(plain[-1] - penalty, rel=1e-12)
    assert sum(charged) < -penalty


def test_the_failure_penalty_is_checked_and_absent_from_stabilize() -> None:
    with pytest.raises(ValueError, match="failure_penalty"):
        gym.make("AUVTrack-v0", failure_penalty=-1.0)
    with pytest.raises(TypeError):  # SPEC §7's reward has no such term
        gym.make("AUVStabilize-v0", failure_penalty=1.0)


def test_a_table_of_cells_that_cannot_serve_still_writes_its_files(suite_table, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Only refusals (LQR and FL on the torpedo): no return to plot, yet the three files
    (the plot says why it is empty), not a matplotlib traceback."""
    st = suite_table
    out = tmp_path / "refusals"
    rc = st.main(["--episodes", "2", "--lqg-episodes", "0", "--no-recordings", "--tasks",
                  "AUVTrack-v0", "--actuations", "torpedo", "--controllers", "lqr,fl",
                  "--obs", "state", "--out", str(out)])
    assert rc == 0
    assert {p.name for p in out.iterdir()} >= {"suite.json", "suite.md", "suite.png"}
    assert "cannot serve" in (out / "suite.md").read_text()
