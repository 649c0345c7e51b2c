"""Every source of Rerun recordings wired to auv_gym.rerun_log: the env (``render_mode=
"rerun"``, single and vector), ``auv-gym simulate|predict|evaluate --rerun FILE``.

Each recording passes the bundled ``rerun rrd verify`` and is read back through Rerun's own
reader (rerun.chunk.RrdReader, via RecordingReader). The oracles are independent of the
writer: the env's ``info`` of the same seeded rollout run without recording, the JSON the
command prints, and the library functions (moments.predict, integrators.sample_paths)
evaluated at the times read back from the file.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from test_rerun_log import assert_verifies, read_scalars, read_states, view_origins

import auv_gym  # registers the env
from auv_gym import cli
from auv_gym import rerun_log as rl
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, STATE_NAMES
from auv_gym.evaluation import load_policy
from auv_gym.integrators import sample_paths
from auv_gym.moments import predict
from auv_gym.noise import NOISE_FREE, PAPER_HIGH, PAPER_LOW

ENV_ID = "AUVStabilize-v0"
TAU_MAX = np.array([20, 20, 20, 1, 1, 1.0])


def rollout(env, seed, actions, options=None):
    """(points, transitions) of one episode: the info/obs after reset and after each step."""
    obs, info = env.reset(seed=seed, options=options)
    pts = {"state": [info["state"]], "obs": [obs], "time": [info["time"]],
           "pos": [info["position_ned"]], "quat": [info["quaternion"]]}
    tr = {"action": [], "reward": [], "tau": []}
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        for k, v in (("state", info["state"]), ("obs", obs), ("time", info["time"]),
                     ("pos", info["position_ned"]), ("quat", info["quaternion"])):
            pts[k].append(v)
        tr["action"].append(np.clip(a, -1, 1))
        tr["reward"].append(r)
        tr["tau"].append(info["tau"])
        if term or trunc:
            break
    return ({k: np.array(v, dtype=np.float64) for k, v in pts.items()},
            {k: np.array(v, dtype=np.float64) for k, v in tr.items()})


def assert_episode(path: Path, pts, tr, prefix: str = "", obs_names=STATE_NAMES):
    """The recording at ``path`` holds exactly the episode (pts, tr) under ``prefix``."""
    p = (prefix + "/") if prefix else ""
    r = path if isinstance(path, rl.RecordingReader) else rl.RecordingReader(path)
    n = len(pts["state"])
    steps, x = read_states(r, root=p + "state")
    np.testing.assert_array_equal(steps, np.arange(n))  # one sample per point, no duplicate
    np.testing.assert_array_equal(x, pts["state"])
    t, _ = read_scalars(r, p + "state/v/vx", "sim_time")
    np.testing.assert_allclose(t, pts["time"], rtol=0, atol=1e-9)
    for j, name in enumerate(obs_names):
        np.testing.assert_array_equal(read_scalars(r, f"{p}obs/{name}")[1],
                                      pts["obs"][:, j])
    for j, name in enumerate("XYZKMN"):
        s, a = read_scalars(r, f"{p}action/{name}")
        np.testing.assert_array_equal(s, np.arange(n - 1))
        np.testing.assert_array_equal(a, tr["action"][:, j])
    np.testing.assert_array_equal(read_scalars(r, p + "tau/moment/M")[1], tr["tau"][:, 4])
    np.testing.assert_array_equal(tr["tau"], tr["action"] * TAU_MAX)  # the env's contract
    s, rew = read_scalars(r, p + "reward")
    np.testing.assert_array_equal(s, np.arange(1, n))
    np.testing.assert_array_equal(rew, tr["reward"])
    s, trans = r.component(p + "world/auv", "Transform3D:translation")
    np.testing.assert_array_equal(s, np.arange(n))
    np.testing.assert_allclose(np.array(trans)[:, 0], pts["pos"], rtol=1e-6, atol=1e-7)
    _, q = r.component(p + "world/auv", "Transform3D:quaternion")
    np.testing.assert_allclose(np.array(q)[:, 0], pts["quat"][:, [1, 2, 3, 0]], atol=1e-6)
    _, strips = r.component(p + "world/trail", "LineStrips3D:strips")
    assert len(strips) == n
    for k in (0, n // 2, n - 1):  # the trail runs from the start, across flushed segments
        np.testing.assert_allclose(np.array(strips[k][0]), pts["pos"][: k + 1], atol=1e-6)
    origins = view_origins(r)
    assert p + "world" in origins["3D"]
    assert {p + "state/v", p + "state/omega", p + "reward"} <= origins["TimeSeries"]
    return r


# ----- the env ---------------------------------------------------------------------------
def test_render_mode_none_allocates_nothing_and_never_imports_rerun():
    code = textwrap.dedent("""
        import sys, numpy as np, gymnasium as gym, auv_gym
        env = gym.make("AUVStabilize-v0", rerun_dir="/nonexistent/never", rerun_flush_every=3)
        env.reset(seed=0)
        for _ in range(40):
            env.step(np.ones(6, np.float32))
        env.render(); env.close()
        assert env.unwrapped._recorder is None and env.unwrapped.recordings == []
        print("rerun" in sys.modules, "auv_gym.rerun_log" in sys.modules)
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.split() == ["False", "False"]


def test_env_episodes_equal_the_seeded_rollout(tmp_path):
    acts = np.random.default_rng(2).uniform(-1.5, 1.5, (40, 6)).astype(np.float32)
    env = gym.make(ENV_ID, render_mode="rerun", rerun_dir=tmp_path, rerun_flush_every=7,
                   max_episode_steps=30)
    ref = gym.make(ENV_ID, max_episode_steps=30)
    from auv_gym.envs.recording import ADVERTISED_RENDER_MODES

    # "rgb_array" / "human" are listed where auv_gym.rendering exists (frames to draw)
    assert env.unwrapped.metadata["render_modes"] == list(ADVERTISED_RENDER_MODES)
    assert "rerun" in env.unwrapped.metadata["render_modes"]
    ep0 = rollout(env, 5, acts)  # truncated by TimeLimit after 30 steps
    assert env.unwrapped.recordings == []  # ... which the env sees only at the next reset
    ep1 = rollout(env, 6, acts[:11])
    assert [p.name for p in env.unwrapped.recordings] == ["episode-0.rrd"]
    env.close()  # writes the open (partial) episode
    paths = env.unwrapped.recordings
    assert [p.name for p in paths] == ["episode-0.rrd", "episode-1.rrd"]
    assert sorted(os.listdir(tmp_path)) == ["episode-0.rrd", "episode-1.rrd"]  # no .partial
    for path, (pts, _), seed, steps in zip(paths, (ep0, ep1), (5, 6), (30, 11)):
        ref_pts, ref_tr = rollout(ref, seed, acts[:steps])
        for k in pts:  # recording changes nothing in the rollout
            np.testing.assert_array_equal(pts[k], ref_pts[k])
        assert len(ref_pts["state"]) == steps + 1
        assert_verifies(path)
        r = assert_episode(path, ref_pts, ref_tr)
        assert r.recording_name == f"episode {paths.index(path)}"


def test_env_writes_at_termination_and_sensor_observations(tmp_path):
    env = gym.make(ENV_ID, render_mode="rerun", rerun_dir=tmp_path, obs_mode="sensors")
    acts = np.tile(np.float32([1, 0, 0, 0, 0, 0]), (100, 1))
    pts, tr = rollout(env, 0, acts, options={"x0": [4.5, 0, 0, 0, 0, 0]})
    n = len(pts["state"])
    assert 2 <= n < 100 and np.linalg.norm(pts["state"][-1, :3]) > 5  # lost control
    (path,) = env.unwrapped.recordings  # written in the terminating step itself
    assert_verifies(path)
    names = [f"{s}_reading" for s in STATE_NAMES] + [f"{s}_fresh" for s in STATE_NAMES]
    assert_episode(path, pts, tr, obs_names=names)
    env.close()
    assert len(env.unwrapped.recordings) == 1


def test_checkers_pass_without_warnings_with_render_mode_rerun(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(ENV_ID, render_mode="rerun", rerun_dir=tmp_path)
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)
        sb3_check_env(env, warn=True)
        assert env.render() is None
        env.close()
    for path in tmp_path.iterdir():  # the checkers' episodes are recordings too
        assert path.suffix == ".rrd"
    assert_verifies(sorted(tmp_path.iterdir())[0])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"render_mode": "pixels"}, "render_mode"),
    ({"render_mode": "rerun", "rerun_flush_every": 0}, "rerun_flush_every"),
    ({"render_mode": "rerun", "rerun_dir": ""}, "rerun_dir"),
    ({"rerun_flush_every": 2.5}, "rerun_flush_every"),
])
def test_bad_render_arguments_name_the_argument(kwargs, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium's own "not in render_modes" warning
        with pytest.raises(ValueError, match=match):
            gym.make(ENV_ID, **kwargs)
    with pytest.raises(ValueError, match=match):
        auv_gym.envs.AUVStabilizeVectorEnv(num_envs=2, **kwargs)


def test_render_flushes_the_open_episode(tmp_path):
    env = gym.make(ENV_ID, render_mode="rerun", rerun_dir=tmp_path, rerun_flush_every=1000)
    pts, tr = rollout(env, 3, np.zeros((5, 6), np.float32))
    assert not rl.partial_files(tmp_path / "episode-0.rrd")  # nothing sent before 1000 steps
    assert env.render() is None
    (partial,) = rl.partial_files(tmp_path / "episode-0.rrd")  # ... until render()
    assert_episode(partial, pts, tr)
    more = [env.step(np.zeros(6, np.float32))[4]["state"] for _ in range(3)]
    env.close()
    r = rl.RecordingReader(tmp_path / "episode-0.rrd")
    steps, x = read_states(r)
    np.testing.assert_array_equal(steps, np.arange(9))
    np.testing.assert_array_equal(x, np.vstack([pts["state"], more]))


KILLED_ENV = textwrap.dedent("""
    import sys, time, numpy as np, gymnasium as gym, auv_gym
    env = gym.make("AUVStabilize-v0", render_mode="rerun", rerun_dir=sys.argv[1],
                   rerun_flush_every=10)
    env.reset(seed=11)
    for k in range(35):
        env.step(np.full(6, 0.3, np.float32))
    print("stepped", flush=True)
    time.sleep(120)
""")


def test_a_killed_env_leaves_its_flushed_prefix(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", KILLED_ENV, str(tmp_path)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "stepped"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    (partial,) = rl.partial_files(tmp_path / "episode-0.rrd")
    assert partial.exists() and not (tmp_path / "episode-0.rrd").exists()
    pts, tr = rollout(gym.make(ENV_ID), 11, np.full((35, 6), 0.3, np.float32))
    # Flushed at steps 10, 20, 30: exactly 30 steps (31 points) survive the kill.
    cut = {k: v[:31] for k, v in pts.items()}, {k: v[:30] for k, v in tr.items()}
    assert_episode(partial, *cut)
    recovered = rl.recover(partial)
    assert_verifies(recovered)
    assert_episode(recovered, *cut)


def test_vector_env_records_row_0(tmp_path):
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        render_mode="rerun", rerun_dir=tmp_path, rerun_flush_every=4,
                        max_episode_steps=12)
    acts = np.random.default_rng(0).uniform(-1.2, 1.2, (30, 3, 6))
    obs, info = venv.reset(seed=4)
    eps = [[(info["state"][0], obs[0], None, None, None)]]
    for k in range(30):
        obs, r, te, tr, info = venv.step(acts[k])
        if len(eps[-1]) == 0:  # the autoreset step: row 0 starts again
            eps[-1].append((info["state"][0], obs[0], None, None, None))
        else:
            eps[-1].append((info["state"][0], obs[0], np.clip(acts[k, 0], -1, 1), r[0],
                            info["tau"][0]))
        if te[0] or tr[0]:
            eps.append([])
    venv.close()
    paths = venv.recordings
    assert [len(e) for e in eps] == [13, 13, 5]  # 12 + 1, 12 + 1, then 4 steps + 1
    assert [p.name for p in paths] == ["episode-0.rrd", "episode-1.rrd", "episode-2.rrd"]
    for path, ep in zip(paths, eps):
        assert_verifies(path)
        r = rl.RecordingReader(path)
        steps, x = read_states(r)
        np.testing.assert_array_equal(steps, np.arange(len(ep)))
        np.testing.assert_array_equal(x, np.array([e[0] for e in ep]))
        np.testing.assert_array_equal(read_scalars(r, "obs/q")[1], [e[1][4] for e in ep])
        np.testing.assert_array_equal(read_scalars(r, "action/Y")[1],
                                      [e[2][1] for e in ep[1:]])
        np.testing.assert_array_equal(read_scalars(r, "reward")[1], [e[3] for e in ep[1:]])
        np.testing.assert_array_equal(read_scalars(r, "tau/force/Z")[1],
                                      [e[4][2] for e in ep[1:]])


# ----- the commands ------------------------------------------------------------------------
def run_cli(capsys, argv):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def bands(reader, root, timeline="sim_time"):
    """(times, mean, lower, upper), each (T, 6), of the bands logged under ``root``."""
    out = []
    for part in rl.BAND_PARTS:
        cols = [reader.scalars(f"{rl.state_entity(i, root)}/{part}", timeline)
                for i in range(6)]
        for t, _ in cols:
            np.testing.assert_array_equal(t, cols[0][0])
        out.append(np.column_stack([v for _, v in cols]))
    return (cols[0][0], *out)


SIM = ["simulate", "--paths", "200", "--times", "0,0.5,2", "--seed", "3", "--scheme", "sra",
       "--json"]


def test_simulate_rerun(capsys, tmp_path):
    path = tmp_path / "out" / "sim.rrd"
    rc, out, err = run_cli(capsys, [*SIM, "--rerun", str(path), "--rerun-paths", "3"])
    assert rc == 0, err
    assert out == run_cli(capsys, SIM)[1]  # the printed output is unchanged
    res = json.loads(out)
    assert_verifies(path)
    r = rl.RecordingReader(path)
    assert r.recording_name.startswith("auv-gym simulate (sra")
    # Monte Carlo mean ± 3σ: at the requested times, the printed numbers.
    t, mean, lo, hi = bands(r, "mc")
    np.testing.assert_allclose(t, res["times"], atol=1e-9)
    sd = np.sqrt(np.diagonal(np.array(res["cov"]), axis1=1, axis2=2))
    np.testing.assert_array_equal(mean, res["mean"])
    np.testing.assert_allclose(lo, np.array(res["mean"]) - 3 * sd, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(hi, np.array(res["mean"]) + 3 * sd, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(read_scalars(r, "mc/v/vx/mean")[0], [0, 50, 200])  # t/dt
    # Predictor, noise-free trajectory, sample paths: a display grid through the times.
    tg, pm, plo, phi = bands(r, "predict")
    assert len(tg) >= 200 and np.all(np.diff(tg) > 0) and tg[-1] == pytest.approx(2.0)
    assert all(np.min(np.abs(tg - s)) < 1e-9 for s in res["times"])
    sol = predict(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, np.zeros(6), tg)
    sd = np.sqrt(np.diagonal(sol.cov, axis1=1, axis2=2))
    np.testing.assert_allclose(pm, sol.mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(phi - plo, 6 * sd, rtol=1e-6, atol=1e-12)
    ts, x = read_states(r, timeline="sim_time")
    np.testing.assert_array_equal(ts, tg)
    np.testing.assert_allclose(x, predict(PAPER_VEHICLE, NOISE_FREE, PAPER_X0, np.zeros(6),
                                          tg).mean, rtol=1e-9, atol=1e-12)
    paths = sample_paths(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, np.zeros(6), tg, 3, dt=0.01,
                         scheme="sra", seed=3)
    ents = r.entity_paths()
    assert {f"mc/paths/omega/q/{j}" for j in range(3)} <= ents
    assert "mc/paths/omega/q/3" not in ents
    for j in range(3):
        for i in range(6):
            tp, v = r.scalars(f"{rl.state_entity(i, 'mc/paths')}/{j}", "sim_time")
            np.testing.assert_array_equal(tp, tg)
            assert v[0] == PAPER_X0[i]  # every path starts at x0
            np.testing.assert_allclose(v, paths[:, j, i], rtol=1e-9, atol=1e-12)
    origins = {v["name"]: v for v in r.views()}
    assert "vx [m/s]" in origins and "mc/v/vx/**" in origins["vx [m/s]"]["contents"]


def test_simulate_rerun_bad_file_is_a_usage_error(capsys, tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    (tmp_path / "dir.rrd").mkdir()
    for target, needle in ((blocker / "sim.rrd", "not a folder"), (tmp_path / "sim.txt", ".rrd"),
                           (tmp_path / "dir.rrd", "is a folder")):
        rc, out, err = run_cli(capsys, [*SIM, "--rerun", str(target)])
        assert rc == 2 and out == ""
        assert err.count("\n") == 1 and "--rerun" in err and needle in err
    rc, out, err = run_cli(capsys, [*SIM, "--rerun", str(tmp_path / "a.rrd"),
                                    "--rerun-paths", "-1"])
    assert rc == 2 and "--rerun-paths" in err


def test_predict_rerun(capsys, tmp_path):
    argv = ["predict", "--gamma", "paper-high", "--times", "0,1,5", "--json"]
    path = tmp_path / "pred.rrd"
    rc, out, err = run_cli(capsys, [*argv, "--rerun", str(path)])
    assert rc == 0, err
    assert out == run_cli(capsys, argv)[1]
    res = json.loads(out)
    assert_verifies(path)
    r = rl.RecordingReader(path)
    t, mean, lo, hi = bands(r, "predict")
    assert len(t) >= 1000 and np.all(np.diff(t) > 0)
    np.testing.assert_array_equal(read_scalars(r, "predict/omega/r/upper")[0],
                                  np.arange(len(t)))  # step: the index on the grid
    at = [int(np.argmin(np.abs(t - s))) for s in res["times"]]
    np.testing.assert_allclose(t[at], res["times"], atol=1e-9)
    np.testing.assert_allclose(mean[at], res["mean"], rtol=1e-9, atol=1e-12)
    sol = predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), t)
    np.testing.assert_allclose(mean, sol.mean, rtol=1e-9, atol=1e-12)
    sd = np.sqrt(np.diagonal(sol.cov, axis1=1, axis2=2))
    np.testing.assert_allclose(hi - mean, 3 * sd, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(mean - lo, 3 * sd, rtol=1e-6, atol=1e-12)
    assert "state" in {e.split("/")[0] for e in r.entity_paths()}
    assert "mc" not in {e.split("/")[0] for e in r.entity_paths()}
    rc, out, err = run_cli(capsys, [*argv, "--rerun", str(tmp_path / "p.rrd.partial")])
    assert rc == 2 and "--rerun" in err and out == ""


def test_evaluate_rerun(capsys, tmp_path):
    argv = ["evaluate", "--policy", "lqr", "--episodes", "3", "--seed", "7", "--json"]
    path = tmp_path / "eval.rrd"
    rc, out, err = run_cli(capsys, [*argv, "--rerun", str(path), "--rerun-episodes", "2"])
    assert rc == 0, err
    assert out == run_cli(capsys, argv)[1]  # the metrics do not see the recording
    assert_verifies(path)
    r = rl.RecordingReader(path)
    assert {e.split("/")[0] for e in r.entity_paths()} == {"world", "episode-0", "episode-1"}
    env = gym.make(ENV_ID)
    policy = load_policy("lqr", env)
    tabs = {v["name"] for v in r.views()}
    assert "Vehicle (NED)" in tabs
    for k in range(2):
        obs, info = env.reset(seed=7 + k)
        acts = []
        pts = {"state": [info["state"]], "obs": [obs], "time": [info["time"]],
               "pos": [info["position_ned"]], "quat": [info["quaternion"]]}
        tr = {"action": [], "reward": [], "tau": []}
        done = False
        while not done:
            a = policy.select_action(obs, info)
            acts.append(a)
            obs, rew, term, trunc, info = env.step(a)
            for key, v in (("state", info["state"]), ("obs", obs), ("time", info["time"]),
                           ("pos", info["position_ned"]), ("quat", info["quaternion"])):
                pts[key].append(v)
            tr["action"].append(np.clip(a, -1, 1))
            tr["reward"].append(rew)
            tr["tau"].append(info["tau"])
            done = term or trunc
        pts = {key: np.array(v, dtype=np.float64) for key, v in pts.items()}
        tr = {key: np.array(v, dtype=np.float64) for key, v in tr.items()}
        assert len(pts["state"]) == 301  # 300 steps: truncated
        assert_episode(r, pts, tr, prefix=f"episode-{k}")
    rc, out, err = run_cli(capsys, [*argv, "--rerun", str(path), "--rerun-episodes", "4"])
    assert rc == 2 and "--rerun-episodes" in err and out == ""


def test_track_recording_draws_the_reference_and_its_path(tmp_path):
    """AUVTrack-v0's reference point per step and its whole path, in segments too: the
    oracle is the env's own ``info["reference_position"]``."""
    env = gym.make("AUVTrack-v0", render_mode="rerun", rerun_dir=tmp_path,
                   rerun_flush_every=7, max_episode_steps=25)
    _, info = env.reset(seed=3)
    refs = [info["reference_position"]]
    for _ in range(25):
        *_, info = env.step(np.zeros(6, np.float32))
        refs.append(info["reference_position"])
    env.reset(seed=4)  # the truncated episode is written at the next reset
    env.close()
    path = env.unwrapped.recordings[0]
    assert_verifies(path)
    ref = np.array(refs)
    assert np.ptp(ref[:, 0]) > 0.5  # the reference moves: a test that can fail
    r = rl.RecordingReader(path)
    s, pts = r.component("world/reference", "Points3D:positions")
    np.testing.assert_array_equal(s, np.arange(26))
    np.testing.assert_allclose(np.array(pts)[:, 0], ref, rtol=1e-6, atol=1e-6)
    strip = r.static("world/reference_path", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strip[0]), ref, rtol=1e-6, atol=1e-6)
    # a task without a reference logs none
    env = gym.make(ENV_ID, render_mode="rerun", rerun_dir=tmp_path / "s", max_episode_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(6, np.float32))
    env.reset(seed=1)
    env.close()
    assert "world/reference" not in rl.RecordingReader(env.unwrapped.recordings[0]).entity_paths()
