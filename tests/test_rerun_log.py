"""Rerun recordings (auv_gym.rerun_log, auv_gym.wrappers): written, verified, read back.

Every recording is checked with the bundled ``rerun rrd verify`` and read back through
Rerun's own reader (rerun.chunk.RrdReader, via RecordingReader); the oracle is always the
data handed to the writer (or the env's own trajectory), never the writer's output.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from auv_gym import rerun_log as rl
from auv_gym.dynamics import STATE_NAMES
from auv_gym.wrappers import RecordEpisodes

T = 60  # steps per synthetic episode (T + 1 time points)
DT = 0.1


def assert_verifies(path: Path, check_footers: bool = True) -> None:
    ok, out = rl.verify(path, check_footers=check_footers)
    assert ok, out


def read_scalars(path: Path | rl.RecordingReader, entity: str, timeline: str = "step"):
    """(index, values) of one scalar entity; reusable for every source of recordings."""
    reader = path if isinstance(path, rl.RecordingReader) else rl.RecordingReader(path)
    return reader.scalars(entity, timeline)


def read_states(reader: rl.RecordingReader, root: str = "state", timeline: str = "step"):
    """The (T, 6) state trajectory logged under ``root`` and its index."""
    cols = [reader.scalars(rl.state_entity(i, root), timeline) for i in range(6)]
    for idx, _ in cols[1:]:
        np.testing.assert_array_equal(idx, cols[0][0])
    return cols[0][0], np.column_stack([v for _, v in cols])


def view_origins(reader: rl.RecordingReader) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for v in reader.views():
        out.setdefault(v["kind"], set()).add(v["origin"])
    return out


def synthetic_episode(seed: int = 0):
    rng = np.random.default_rng(seed)
    times = DT * np.arange(T + 1)
    states = rng.normal(scale=0.3, size=(T + 1, 6))
    actions = rng.uniform(-1, 1, size=(T, 6))
    tau = actions * np.array([20, 20, 20, 1, 1, 1.0])
    rewards = -np.sum(states[1:] ** 2, axis=1)
    positions = np.cumsum(states[:, :3] * DT, axis=0)
    q = rng.normal(size=(T + 1, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return dict(times=times, states=states, actions=actions, tau=tau, rewards=rewards,
                positions_ned=positions, quaternions=q)


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory):
    ep = synthetic_episode()
    path = tmp_path_factory.mktemp("rr") / "synthetic.rrd"
    with rl.Recording(path, recording_name="synthetic", blueprint="episode") as rec:
        rl.log_episode(rec, ep["times"], ep["states"], actions=ep["actions"], tau=ep["tau"],
                       rewards=ep["rewards"], positions_ned=ep["positions_ned"],
                       quaternions=ep["quaternions"])
    return path, ep


def test_importing_the_module_does_not_import_rerun():
    code = ("import sys, numpy as np\n"
            "import auv_gym.rerun_log as rl, auv_gym.wrappers\n"
            "b = rl.EpisodeBuffer(capacity=2)\n"
            "b.start(time=0.0, state=np.zeros(6), obs=np.zeros(6))\n"
            "for k in range(10):\n"
            "    b.step(action=np.ones(6), reward=-1.0, time=0.1*k, state=np.ones(6),\n"
            "           obs=np.ones(6))\n"
            "assert len(b) == 10 and b.n_points == 11\n"
            "print('rerun' in sys.modules)\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert res.stdout.strip() == "False"


def test_synthetic_episode_round_trip(episode_file):
    path, ep = episode_file
    assert path.exists() and not rl.partial_files(path)
    assert_verifies(path)
    r = rl.RecordingReader(path)
    assert r.application_id == rl.APPLICATION_ID and r.recording_name == "synthetic"
    expected = ({rl.state_entity(i) for i in range(6)} | {rl.tau_entity(i) for i in range(6)}
                | {f"action/{n}" for n in "XYZKMN"}
                | {"reward", "world", "world/auv", "world/auv/body", "world/auv/axes",
                   "world/auv/velocity", "world/auv/angular_velocity", "world/trail"})
    assert expected <= r.entity_paths()
    # States: T+1 samples at steps 0..T and at the given sim_time, values exactly the input.
    steps, x = read_states(r)
    np.testing.assert_array_equal(steps, np.arange(T + 1))
    np.testing.assert_array_equal(x, ep["states"])
    t, vx = read_scalars(r, "state/v/vx", "sim_time")
    np.testing.assert_allclose(t, ep["times"], rtol=0, atol=1e-9)  # integer nanoseconds
    np.testing.assert_array_equal(vx, ep["states"][:, 0])
    # Transitions: actions and tau held from step i, rewards received at step i + 1.
    s, a_x = read_scalars(r, "action/X")
    np.testing.assert_array_equal(s, np.arange(T))
    np.testing.assert_array_equal(a_x, ep["actions"][:, 0])
    s, n_moment = read_scalars(r, "tau/moment/N")
    np.testing.assert_array_equal(n_moment, ep["tau"][:, 5])
    s, rew = read_scalars(r, "reward")
    np.testing.assert_array_equal(s, np.arange(1, T + 1))
    np.testing.assert_array_equal(rew, ep["rewards"])
    assert r.static("state/omega/q", "SeriesLines:names") == ["q"]


def test_pose_trail_and_velocity_arrows(episode_file):
    path, ep = episode_file
    r = rl.RecordingReader(path)
    s, trans = r.component("world/auv", "Transform3D:translation")
    np.testing.assert_array_equal(s, np.arange(T + 1))
    np.testing.assert_allclose(np.array(trans)[:, 0], ep["positions_ned"], rtol=1e-6, atol=1e-7)
    # Rerun quaternions are (x, y, z, w); the env's are (w, x, y, z).
    _, quat = r.component("world/auv", "Transform3D:quaternion")
    q = ep["quaternions"]
    np.testing.assert_allclose(np.array(quat)[:, 0], q[:, [1, 2, 3, 0]], atol=1e-6)
    _, strips = r.component("world/trail", "LineStrips3D:strips")
    assert len(strips) == T + 1
    for k in (0, 7, T):
        np.testing.assert_allclose(np.array(strips[k][0]), ep["positions_ned"][: k + 1],
                                   rtol=1e-6, atol=1e-7)
    _, vel = r.component("world/auv/velocity", "Arrows3D:vectors")
    np.testing.assert_allclose(np.array(vel)[:, 0], 2.0 * ep["states"][:, :3], rtol=1e-6,
                               atol=1e-7)
    assert r.static("world", "ViewCoordinates:xyz") is not None
    assert len(r.static("world/auv/body", "Ellipsoids3D:half_sizes")) == 1


def test_long_trail_is_thinned_but_ends_at_the_vehicle(tmp_path):
    n = 40
    pos = np.column_stack([np.arange(n), np.zeros(n), np.zeros(n)]).astype(float)
    path = tmp_path / "trail.rrd"
    with rl.Recording(path) as rec:
        rl.log_episode(rec, positions_ned=pos, trail_max_points=10)
    _, strips = rl.RecordingReader(path).component("world/trail", "LineStrips3D:strips")
    for k, strip in enumerate(strips):
        pts = np.array(strip[0])
        assert len(pts) == min(k + 1, 10)
        np.testing.assert_array_equal(pts[0], pos[0])
        np.testing.assert_array_equal(pts[-1], pos[k])


def test_long_reference_path_is_thinned_but_spans_it(tmp_path):
    n = 40
    ref = np.column_stack([np.arange(n), np.sin(np.arange(n)), np.zeros(n)]).astype(float)
    path = tmp_path / "ref.rrd"
    with rl.Recording(path) as rec:
        rl.log_episode(rec, positions_ned=ref + 1.0, reference_positions_ned=ref,
                       trail_max_points=10)
    r = rl.RecordingReader(path)
    pts = np.array(r.static("world/reference_path", "LineStrips3D:strips")[0])
    assert len(pts) == 10
    np.testing.assert_allclose(pts[[0, -1]], ref[[0, -1]], rtol=1e-6, atol=1e-6)
    _, marks = r.component("world/reference", "Points3D:positions")
    np.testing.assert_allclose(np.array(marks)[:, 0], ref, rtol=1e-6, atol=1e-6)


def test_default_blueprint_is_saved_with_the_recording(episode_file):
    path, _ = episode_file
    origins = view_origins(rl.RecordingReader(path))
    assert origins["3D"] == {"world"}
    assert {"state/v", "state/omega", "action", "reward", "tau/force"} <= origins["TimeSeries"]


def test_every_entity_is_sent_in_one_column_call(tmp_path):
    import rerun as rr

    class Spy:
        def __init__(self, stream):
            self.stream, self.columns, self.temporal_logs = stream, [], []

        def log(self, entity, *args, static=False, **kw):
            if not static:
                self.temporal_logs.append(entity)
            return self.stream.log(entity, *args, static=static, **kw)

        def send_columns(self, entity, **kw):
            self.columns.append(entity)
            return self.stream.send_columns(entity, **kw)

    ep = synthetic_episode(1)
    with rl.Recording(tmp_path / "spy.rrd") as rec:
        spy = Spy(rec.stream)
        assert isinstance(spy.stream, rr.RecordingStream)
        rl.log_episode(spy, ep["times"], ep["states"], actions=ep["actions"], tau=ep["tau"],
                       rewards=ep["rewards"], positions_ned=ep["positions_ned"],
                       quaternions=ep["quaternions"])
    assert spy.temporal_logs == []
    assert len(spy.columns) == len(set(spy.columns))
    # 6 states + 6 actions + 6 tau + reward + pose + trail + 2 arrows
    assert len(spy.columns) == 6 + 6 + 6 + 1 + 1 + 1 + 2


def test_moments_estimates_and_training_curves(tmp_path):
    rng = np.random.default_rng(3)
    n = 25
    times = 0.5 * np.arange(n)
    mean = rng.normal(size=(n, 6))
    a = rng.normal(size=(n, 6, 6))
    cov = a @ np.swapaxes(a, 1, 2) * 1e-3
    sd = np.sqrt(np.einsum("tii->ti", cov))
    truth = mean + 0.01
    paths = rng.normal(size=(8, n, 6))
    nees = rng.chisquare(6, size=n)
    nis_t, nis = times[::5], rng.chisquare(3, size=len(times[::5]))
    path = tmp_path / "est.rrd"
    bp = rl.default_blueprint("estimation", estimators=["ekf", "ukf"])
    with rl.Recording(path, blueprint=bp) as rec:
        rl.log_states(rec, times, truth)
        rl.log_moments(rec, times, mean, cov, root=rl.PREDICT, k=3)
        assert rl.log_sample_paths(rec, times, paths, max_paths=5) == 5
        for name in ("ekf", "ukf"):
            rl.log_estimate(rec, name, times, mean, cov, k=2, nees=nees,
                            nees_bounds=(4.0, 8.5), nis=nis, nis_times=nis_t,
                            nis_bounds=(0.2, 9.3))
        rl.log_scalars(rec, "train/episode_return", np.arange(10) * 1000, -np.arange(10.0),
                       timeline="timestep")
    assert_verifies(path)
    r = rl.RecordingReader(path)
    for i in range(len(STATE_NAMES)):
        base = rl.state_entity(i, "predict")
        _, lo = read_scalars(r, f"{base}/lower", "sim_time")
        _, mu = read_scalars(r, f"{base}/mean", "sim_time")
        t, hi = read_scalars(r, f"{base}/upper", "sim_time")
        np.testing.assert_allclose(t, times, atol=1e-9)
        np.testing.assert_array_equal(mu, mean[:, i])
        np.testing.assert_allclose(hi - mu, 3 * sd[:, i], rtol=1e-12)
        np.testing.assert_allclose(mu - lo, 3 * sd[:, i], rtol=1e-12)
        _, ehi = read_scalars(r, f"{rl.state_entity(i, 'estimate/ukf')}/upper")
        np.testing.assert_allclose(ehi - mean[:, i], 2 * sd[:, i], rtol=1e-12)
        assert r.num_rows(f"mc/paths/{rl.state_entity(i, '')[1:]}/4") == n
        assert f"mc/paths/{rl.state_entity(i, '')[1:]}/5" not in r.entity_paths()
        np.testing.assert_array_equal(read_scalars(r, rl.state_entity(i))[1], truth[:, i])
    np.testing.assert_array_equal(read_scalars(r, "nees/ekf/value")[1], nees)
    np.testing.assert_array_equal(read_scalars(r, "nees/bounds/upper")[1], np.full(n, 8.5))
    assert not any(e.startswith(("nees/ekf/l", "nees/ukf/", "nis/ukf/u")) and "value" not in e
                   for e in r.entity_paths())  # the shared bounds are logged once
    t, v = read_scalars(r, "nis/ukf/value", "sim_time")
    np.testing.assert_allclose(t, nis_t, atol=1e-9)
    np.testing.assert_array_equal(v, nis)
    steps, ret = read_scalars(r, "train/episode_return", "timestep")
    np.testing.assert_array_equal(steps, np.arange(10) * 1000)
    np.testing.assert_array_equal(ret, -np.arange(10.0))
    views = r.views()
    panel = next(v for v in views if v["name"] == "vx [m/s]")
    assert set(panel["contents"]) == {"state/v/vx", "estimate/ekf/v/vx/**",
                                      "estimate/ukf/v/vx/**"}
    assert {"nees", "nis"} <= view_origins(r)["TimeSeries"]


@pytest.mark.parametrize("kind", ["episode", "simulation", "estimation", "training"])
def test_every_blueprint_kind_is_written(tmp_path, kind):
    path = tmp_path / f"{kind}.rrd"
    with rl.Recording(path, blueprint=rl.default_blueprint(kind, estimators=["ekf"])) as rec:
        rl.log_scalars(rec, "train/x", np.arange(3), np.ones(3))
    origins = view_origins(rl.RecordingReader(path))
    assert ("3D" in origins) == (kind == "episode")
    panels = {"episode": "state/v", "simulation": "/", "estimation": "nees",
              "training": "train"}
    assert panels[kind] in origins["TimeSeries"]


def test_bad_input_names_the_parameter(tmp_path):
    ep = synthetic_episode()
    with rl.Recording(tmp_path / "bad.rrd") as rec:
        with pytest.raises(ValueError, match="rewards"):
            rl.log_episode(rec, ep["times"], ep["states"], rewards=ep["rewards"][:-1])
        with pytest.raises(ValueError, match="actions"):
            rl.log_episode(rec, ep["times"], ep["states"], actions=ep["actions"][:, None])
        bad = ep["states"].copy()
        bad[3, 2] = np.nan
        with pytest.raises(ValueError, match="states"):
            rl.log_episode(rec, ep["times"], bad)
        with pytest.raises(ValueError, match="states: expected 60 rows"):
            rl.log_episode(rec, ep["times"][:-1], ep["states"])
        with pytest.raises(ValueError, match="quaternions"):
            rl.log_episode(rec, ep["times"], quaternions=np.zeros((T + 1, 4)))
        cov = np.tile(np.eye(6), (T + 1, 1, 1))
        cov[4, 1, 1] = -1.0
        with pytest.raises(ValueError, match="cov"):
            rl.log_moments(rec, ep["times"], ep["states"], cov)
        with pytest.raises(ValueError, match="name"):
            rl.log_estimate(rec, "ekf/x", ep["times"], ep["states"], np.abs(cov))
        with pytest.raises(ValueError, match="nis_times"):
            rl.log_estimate(rec, "ekf", ep["times"], ep["states"], np.abs(cov), nis=[1.0])
        with pytest.raises(ValueError, match="index"):
            rl.log_scalars(rec, "train/x", [0.5, 1.5], [1.0, 2.0])
    with pytest.raises(ValueError, match="path"):
        rl.Recording(tmp_path / "x.txt")
    with pytest.raises(ValueError, match="kind"):
        rl.default_blueprint("nope")


def test_episode_buffer_grows_and_checks_keys():
    b = rl.EpisodeBuffer(capacity=2)
    b.start(time=0.0, state=np.zeros(6))
    for k in range(1, 12):
        b.step(action=[k, -k], reward=float(k), time=0.1 * k, state=np.full(6, k))
    a = b.arrays()
    assert len(b) == 11 and a["state"].shape == (12, 6) and a["action"].shape == (11, 2)
    np.testing.assert_array_equal(a["reward"], np.arange(1.0, 12.0))
    np.testing.assert_array_equal(a["state"][:, 0], np.arange(12.0))
    with pytest.raises(ValueError, match="state"):
        b.step(action=[0, 0], reward=0.0, time=2.0)
    with pytest.raises(ValueError, match="tau"):
        b.step(action=[0, 0], reward=0.0, time=2.0, state=np.zeros(6), tau=np.zeros(6))
    with pytest.raises(ValueError, match="start"):
        rl.EpisodeBuffer().step(action=[0.0], reward=0.0)
    b.start(obs=[1.0, 2.0])  # a new episode with another set of keys
    assert set(b.arrays()) == {"obs"} and len(b) == 0


def test_record_episodes_pendulum_matches_the_rollout(tmp_path):
    env = RecordEpisodes(gym.make("Pendulum-v1", max_episode_steps=25), tmp_path / "pend")
    obs_log, act_log, rew_log = [], [], []
    for ep in range(2):
        obs, _ = env.reset(seed=10 + ep)
        obs_e, act_e, rew_e = [obs], [], []
        done = False
        while not done:
            action = env.action_space.sample()
            obs, rew, term, trunc, _ = env.step(action)
            obs_e.append(obs)
            act_e.append(action)
            rew_e.append(rew)
            done = term or trunc
        obs_log.append(np.array(obs_e, dtype=np.float64))
        act_log.append(np.array(act_e, dtype=np.float64))
        rew_log.append(np.array(rew_e, dtype=np.float64))
    for n_steps in (4, 7):  # cut short by a reset, then by close
        env.reset(seed=99)
        for _ in range(n_steps):
            env.step(env.action_space.sample())
    env.close()
    assert [p.name for p in env.episode_paths] == [f"episode-{k}.rrd" for k in range(4)]
    for k, path in enumerate(env.episode_paths[:2]):
        assert_verifies(path)
        r = rl.RecordingReader(path)
        assert r.recording_name == f"episode {k}"
        for j in range(3):
            steps, o = read_scalars(r, f"obs/o{j}")
            np.testing.assert_array_equal(steps, np.arange(26))
            np.testing.assert_array_equal(o, obs_log[k][:, j])
        t, a = read_scalars(r, "action/a0", "sim_time")
        np.testing.assert_allclose(t, 0.05 * np.arange(25), atol=1e-9)  # Pendulum's dt
        np.testing.assert_array_equal(a, act_log[k][:, 0])
        np.testing.assert_array_equal(read_scalars(r, "reward")[1], rew_log[k])
        assert "reward" in view_origins(r)["TimeSeries"]
    assert rl.RecordingReader(env.episode_paths[2]).num_rows("reward") == 4
    assert rl.RecordingReader(env.episode_paths[3]).num_rows("reward") == 7
    assert not list((tmp_path / "pend").glob("*.partial"))


class FakeAUV(gym.Env):
    """Emits the auv_gym info contract: time, state, tau, position_ned, quaternion (w first)."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (6,), np.float32)

    def _info(self):
        k = self.k
        ang = 0.05 * k
        return {"time": 0.1 * k, "state": self.x.copy(), "tau": 20.0 * self.a,
                "position_ned": np.array([0.3 * k, -0.1 * k, 0.02 * k]),
                "quaternion": np.array([np.cos(ang / 2), 0.0, 0.0, np.sin(ang / 2)])}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.k, self.x, self.a = 0, self.np_random.normal(size=6), np.zeros(6)
        return self.x.astype(np.float32), self._info()

    def step(self, action):
        self.k += 1
        self.a = np.asarray(action, dtype=np.float64)
        self.x = 0.9 * self.x + 0.1 * self.a
        return self.x.astype(np.float32), -float(self.x @ self.x), False, self.k >= 12, \
            self._info()


def test_record_episodes_logs_the_auv_info_contract(tmp_path):
    env = RecordEpisodes(FakeAUV(), tmp_path, name_prefix="auv")
    _, info = env.reset(seed=1)
    states, taus, quats = [info["state"]], [], [info["quaternion"]]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(env.action_space.sample())
        states.append(info["state"])
        taus.append(info["tau"])
        quats.append(info["quaternion"])
        done = term or trunc
    (path,) = env.episode_paths
    assert path.name == "auv-0.rrd"
    assert_verifies(path)
    r = rl.RecordingReader(path)
    t, x = read_states(r, timeline="sim_time")
    np.testing.assert_allclose(t, 0.1 * np.arange(13), atol=1e-9)
    np.testing.assert_array_equal(x, np.array(states))
    np.testing.assert_array_equal(read_scalars(r, "tau/force/Y")[1], np.array(taus)[:, 1])
    _, q = r.component("world/auv", "Transform3D:quaternion")
    np.testing.assert_allclose(np.array(q)[:, 0], np.array(quats)[:, [1, 2, 3, 0]], atol=1e-6)
    _, p = r.component("world/auv", "Transform3D:translation")
    np.testing.assert_allclose(np.array(p)[-1, 0], [3.6, -1.2, 0.24], rtol=1e-6)


def test_an_interrupted_with_block_keeps_the_partial_name(tmp_path):
    path = tmp_path / "interrupted.rrd"
    with pytest.raises(KeyboardInterrupt), rl.Recording(path) as rec:
        rl.log_scalars(rec, "train/x", np.arange(5), np.arange(5.0))
        raise KeyboardInterrupt
    (partial,) = rl.partial_files(path)
    assert not path.exists() and partial.exists()
    np.testing.assert_array_equal(read_scalars(partial, "train/x")[1], np.arange(5.0))


WRITER = textwrap.dedent("""
    import sys, numpy as np
    from auv_gym import rerun_log as rl
    rec = rl.Recording(sys.argv[1], blueprint="training", flush_interval_s=0.05)
    k = 0
    while True:
        idx = np.arange(50 * k, 50 * (k + 1))
        rl.log_scalars(rec, "train/x", idx, idx * 0.5)
        rec.flush()
        print(k, flush=True)
        k += 1
""")


def test_a_killed_writer_leaves_a_readable_prefix(tmp_path):
    path = tmp_path / "killed.rrd"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE,
                            text=True)
    flushed = 0
    try:
        for line in proc.stdout:
            flushed = int(line) + 1
            if flushed >= 6:
                break
        assert flushed >= 6, "the writer stopped before flushing 6 blocks"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    (partial,) = rl.partial_files(path)
    assert partial.exists() and not path.exists()
    idx, v = read_scalars(partial, "train/x")  # Rerun's reader, whole-message prefix
    assert len(idx) >= 50 * flushed and len(idx) % 50 == 0
    np.testing.assert_array_equal(idx, np.arange(len(idx)))
    np.testing.assert_array_equal(v, 0.5 * idx)
    recovered = rl.recover(partial)
    assert recovered.name == "killed.recovered.rrd"
    assert_verifies(recovered)
    r = rl.RecordingReader(recovered)
    assert r.num_rows("train/x") == len(idx)
    assert "train" in view_origins(r)["TimeSeries"]  # the blueprint was flushed first


def test_a_torn_last_message_is_cut_off(tmp_path):
    path = tmp_path / "whole.rrd"
    with rl.Recording(path) as rec:
        for k in range(8):
            idx = np.arange(20 * k, 20 * (k + 1))
            rl.log_scalars(rec, "train/x", idx, idx * 1.0)
            rec.flush()
    n_whole, finished = rl.whole_frames_length(path)
    assert finished and n_whole == path.stat().st_size
    data = path.read_bytes()
    torn = tmp_path / "torn.rrd.partial"
    torn.write_bytes(data[: len(data) * 2 // 3 + 5])
    n, finished = rl.whole_frames_length(torn)
    assert not finished and n < torn.stat().st_size
    with pytest.raises(RuntimeError):
        rl.RecordingReader(torn, salvage=False)
    r = rl.RecordingReader(torn)
    assert r.salvaged
    rows = r.num_rows("train/x")
    assert 0 < rows < 160 and rows % 20 == 0
    out = rl.recover(torn)
    assert_verifies(out)
    assert rl.RecordingReader(out).num_rows("train/x") == rows
    with pytest.raises(ValueError, match="path"):
        rl.whole_frames_length(Path(__file__))
