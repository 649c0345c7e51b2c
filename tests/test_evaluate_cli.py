"""``auv-gym evaluate``: JSON keys and metric definitions, the table, and bad input."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import auv_gym.cli as cli
from auv_gym.evaluation import RESULT_KEYS, evaluate_policy, load_policy


@pytest.fixture
def only_evaluate(monkeypatch):
    """Load only this command's parser (the others are not under test here)."""
    monkeypatch.setattr(cli, "COMMANDS", ("evaluate",))


def run_cli(argv, capsys):
    rc = cli.main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_json_keys_and_metrics_match_an_independent_rollout(only_evaluate, capsys):
    rc, out, err = run_cli(["evaluate", "--policy", "lqr", "--episodes", "3", "--seed", "5",
                            "--noise", "paper-low", "--json"], capsys)
    assert rc == 0, err
    res = json.loads(out)
    assert tuple(res) == RESULT_KEYS
    assert res["policy"] == "lqr" and res["episodes"] == 3
    # recompute every metric from a plain rollout with seeds 5, 6, 7
    env = gym.make("AUVStabilize-v0", noise="paper-low")
    ctrl = load_policy("lqr", env)
    rets, energies, sq, fails = [], [], [], 0
    for s in (5, 6, 7):
        obs, info = env.reset(seed=s)
        ret = energy = 0.0
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(ctrl.select_action(obs, info))
            ret += r
            energy += float(np.sum(info["tau"] ** 2)) * 0.1
            sq.append(float(np.sum(4.0 * info["state"] ** 2)))
            done = term or trunc
        fails += term
        rets.append(ret)
        energies.append(energy)
    assert len(sq) == 900  # three full 300-step episodes
    m, sd = np.mean(rets), np.std(rets, ddof=1)
    half = stats.t.ppf(0.975, 2) * sd / math.sqrt(3)
    assert res["mean_return"] == pytest.approx(m, rel=1e-12)
    assert res["std_return"] == pytest.approx(sd, rel=1e-10)
    assert res["ci95"] == pytest.approx([m - half, m + half], rel=1e-10)
    assert res["failure_rate"] == fails / 3 == 0.0
    assert res["rms_error"] == pytest.approx(math.sqrt(np.mean(sq)), rel=1e-10)
    assert res["control_energy"] == pytest.approx(np.mean(energies), rel=1e-10)


@pytest.mark.parametrize("noise", ["force-proportional", "correlated", "none"])
def test_noise_options_and_table(only_evaluate, capsys, noise):
    rc, out, err = run_cli(["evaluate", "--policy", "fl", "--episodes", "2", "--noise", noise,
                            "--obs", "sensors"], capsys)
    assert rc == 0, err
    for key in RESULT_KEYS[2:]:
        assert key in out
    assert f"noise {noise}" in out


def test_zero_policy_fails_more_expensively(only_evaluate, capsys):
    res = {}
    for pol in ("zero", "lqr"):
        rc, out, _ = run_cli(["evaluate", "--policy", pol, "--episodes", "2", "--json"], capsys)
        assert rc == 0
        res[pol] = json.loads(out)
    assert res["zero"]["control_energy"] == 0.0
    assert res["lqr"]["control_energy"] > 0.0
    assert res["lqr"]["mean_return"] > 10 * res["zero"]["mean_return"]
    assert res["lqr"]["rms_error"] < res["zero"]["rms_error"] / 3


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--policy", "ppo"], "--policy"),
        (["--policy", "lqr", "--episodes", "1"], "--episodes"),
        (["--policy", "lqr", "--episodes", "x"], "--episodes"),
        (["--policy", "lqr", "--seed", "-1"], "--seed"),
        (["--policy", "lqr", "--seed", "1.5"], "--seed"),
        (["--policy", "lqr", "--noise", "storm"], "--noise"),
        (["--policy", "lqr", "--obs", "camera"], "--obs"),
        (["--policy", "lqr", "--task", "AUVFly-v0"], "--task"),
        (["--policy", "lqr", "--actuation", "sails"], "--actuation"),
        (["--policy", "lqr", "--actuation", "torpedo"], "uncontrollable states: vy, vz"),
        (["--policy", "fl", "--task", "AUVTrack-v0", "--actuation", "torpedo"], "fl cannot"),
        (["--policy", "torpedo"], "torpedo serves only"),
        (["--policy", "lqg"], "lqg needs obs_mode='sensors'"),
        ([], "--policy"),
    ],
)
def test_bad_input_exits_2_with_one_line(only_evaluate, capsys, argv, option):
    rc, out, err = run_cli(["evaluate", *argv], capsys)
    assert rc == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and option in err


def test_evaluate_policy_needs_two_episodes():
    env = gym.make("AUVStabilize-v0")
    with pytest.raises(ValueError, match="episodes"):
        evaluate_policy(env, load_policy("zero", env), 1, 0)
    with pytest.raises(ValueError, match="unknown policy"):
        load_policy("nope", env)


def test_help_defines_every_metric(only_evaluate, capsys):
    with pytest.raises(SystemExit):
        cli.main(["evaluate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for key in RESULT_KEYS[2:]:
        assert f"{key} =" in text, key


def test_console_script_entry(tmp_path):
    """The installed `auv-gym` script runs the command (the full CLI, all subcommands)."""
    script = Path(sys.executable).with_name("auv-gym")
    assert script.exists(), script
    proc = subprocess.run(
        [str(script), "evaluate", "--policy", "zero", "--episodes", "2", "--noise", "none",
         "--json"], capture_output=True, text=True, cwd=tmp_path, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert tuple(json.loads(proc.stdout)) == RESULT_KEYS


def test_rerun_to_an_unwritable_place_is_refused_before_running(capsys):
    """/proc looks writable to root (os.access) but nothing can be created there."""
    rc, out, err = run_cli(["evaluate", "--policy", "zero", "--episodes", "2",
                            "--rerun", "/proc/auv-gym-no-such-dir/x.rrd"], capsys)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("error: --rerun: cannot write")


def test_a_failed_recording_keeps_the_printed_metrics(capsys, monkeypatch, tmp_path):
    from auv_gym.cli import WriteFailed
    from auv_gym.commands import evaluate as ev

    def fail(*a, **k):
        raise WriteFailed("--rerun: No space left on device")

    monkeypatch.setattr(ev, "write_recording", fail)
    rc, out, err = run_cli(["evaluate", "--policy", "zero", "--episodes", "2", "--json",
                            "--rerun", str(tmp_path / "x.rrd")], capsys)
    assert rc == 1 and set(json.loads(out)) == set(RESULT_KEYS)
    assert err.count("\n") == 1 and "No space left" in err


def test_recording_layout_follows_the_actuation(capsys, tmp_path):
    """With 8 thrusters the action panels show T1..T8, not the wrench's X..N (which the
    recording does not hold)."""
    from auv_gym.rerun_log import RecordingReader

    path = tmp_path / "thr.rrd"
    rc, _, err = run_cli(["evaluate", "--policy", "zero", "--episodes", "2", "--actuation",
                          "thrusters", "--rerun", str(path)], capsys)
    assert rc == 0, err
    views = [v for v in RecordingReader(path).views()
             if v["origin"].endswith("/action") and v["kind"] == "TimeSeries"]
    assert views and all("$origin/X" not in v["contents"] for v in views), views
    logged = {e.rsplit("/", 1)[-1] for e in RecordingReader(path).entity_paths()
              if "/action/" in e}
    assert {f"T{i}" for i in range(1, 9)} <= logged
