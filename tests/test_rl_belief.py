"""The belief observation (auv_gym.rl.belief), its training and evaluation hooks, and the
torpedo actuation option of ``auv-gym train``.

Oracles: the LQG controller (auv_gym.control, written separately) runs the same filter on
the readings and feeds the LQR its mean, so LQR on the belief env must act as LQG does on
the sensors env, step by step; the vector wrapper's rows against one filter per row run
by hand on the native env's readings (episode ends and terminal observations included).
The learning runs are tiny (plumbing, not learning)."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import auv_gym  # noqa: F401  (registers the envs)
from auv_gym.cli import main
from auv_gym.control import LQGController, LQRController
from auv_gym.evaluation import make_env
from auv_gym.rl.belief import BeliefFilter, BeliefObservation, wrap_vec_belief
from auv_gym.rl.train import train

TINY_SAC = {"n_timesteps": 160, "policy": "auv_gym.rl.sb3_policies.CenteredSACPolicy",
            "n_envs": 2, "normalize": {"norm_obs": True, "norm_reward": False},
            "eval_freq": 80, "n_eval_episodes": 2, "learning_starts": 100,
            "batch_size": 32, "buffer_size": 1000, "gradient_steps": 1,
            "action_margin": 0.1, "policy_kwargs": {"net_arch": [16]}}


def test_belief_is_lqgs_filter_mean_and_lqr_on_it_is_lqg() -> None:
    sensors = make_env(obs="sensors")
    lqg = LQGController.from_env(sensors)
    belief = make_env(obs="belief")
    assert isinstance(belief, BeliefObservation)
    lqr = LQRController.from_env(make_env())
    state_space = make_env().observation_space
    assert belief.observation_space == state_space  # the mean: the state task's box
    o_s, _ = sensors.reset(seed=3)
    lqg.reset()
    o_b, _ = belief.reset(seed=3)
    ret_s = ret_b = 0.0
    for _ in range(60):
        a_s = lqg.select_action(o_s)
        np.testing.assert_allclose(o_b, np.float32(lqg.ekf.x), rtol=0, atol=0)
        a_b = lqr.select_action(o_b)
        np.testing.assert_allclose(a_b, a_s, rtol=0, atol=1e-6)
        o_s, r_s, *_ = sensors.step(a_s)
        o_b, r_b, *_ = belief.step(a_s)  # the same action: the same env trajectory
        ret_s, ret_b = ret_s + r_s, ret_b + r_b
    assert ret_b == ret_s  # the wrapper changes no reward (and draws no random number)


def test_log_variances_option_and_bad_envs() -> None:
    env = BeliefObservation(make_env(obs="sensors"), log_variances=True)
    assert env.observation_space.shape == (12,)
    o, _ = env.reset(seed=0)
    np.testing.assert_array_equal(o[6:], 0.0)  # P = the sensors' variances at the start
    for _ in range(5):
        o, *_ = env.step(np.zeros(6, np.float32))
    f = env.filter
    np.testing.assert_allclose(o[6:], np.log(np.diag(f.ekf.P) / f.var0), rtol=1e-5,
                               atol=1e-6)
    assert env.observation_space.contains(o)
    with pytest.raises(ValueError, match="obs_mode='sensors'"):
        BeliefObservation(make_env(obs="state"))
    with pytest.raises(ValueError, match="without pose"):
        BeliefObservation(make_env("AUVStationKeep-v0", obs="sensors"))


def test_vector_wrapper_rows_against_filters_run_by_hand() -> None:
    from auv_gym.envs.sb3 import AUVStabilizeSB3VecEnv

    inner = AUVStabilizeSB3VecEnv(3, max_episode_steps=7, seed=5, obs_mode="sensors")
    raw_terminal: dict[int, np.ndarray] = {}
    step_wait = inner.step_wait

    def spy() -> tuple:  # the readings the inner env ended each episode with
        out = step_wait()
        raw_terminal.clear()
        raw_terminal.update({i: d["terminal_observation"].copy()
                             for i, d in enumerate(out[3]) if "terminal_observation" in d})
        return out

    inner.step_wait = spy  # type: ignore[method-assign]
    venv = wrap_vec_belief(inner)
    cfg = inner.venv.config
    hand = [BeliefFilter(cfg) for _ in range(3)]
    obs = venv.reset()
    raw = inner.venv.observations()
    np.testing.assert_array_equal(obs, np.stack([f.reset(r) for f, r in zip(hand, raw)]))
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(16):  # two episode ends per row
        a = rng.uniform(-1.2, 1.2, size=(3, 6)).astype(np.float32)  # beyond the box: clipped
        obs, _, done, infos = venv.step(a)
        raw = inner.venv.observations()
        for i, f in enumerate(hand):
            if done[i]:
                ends += 1
                # the finished episode's last belief, then a new filter on the new readings
                np.testing.assert_array_equal(infos[i]["terminal_observation"],
                                              f.step(a[i], raw_terminal[i]))
                np.testing.assert_array_equal(obs[i], f.reset(raw[i]))
            else:
                np.testing.assert_array_equal(obs[i], f.step(a[i], raw[i]))
    assert ends == 6


def test_belief_training_smoke_and_evaluate_cli(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    res = train("sac", obs="belief", seed=1, out=tmp_path / "run", hyperparams=TINY_SAC,
                progress=False, log_curves=False)
    assert res.model.observation_space == make_env().observation_space
    meta = json.loads((res.out / "metadata.json").read_text())
    assert meta["obs"] == "belief" and meta["env_kwargs"]["obs_mode"] == "sensors"
    assert res.best_model is not None
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(res.best_model), "--obs", "belief",
                 "--episodes", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.isfinite(out["mean_return"])
    # the same model on the raw state (also a 6-D box) would act on the wrong numbers
    assert main(["evaluate", "--policy", str(res.best_model), "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert "--obs:" in err and "trained with obs belief" in err and "pass --obs belief" in err
    assert err.count("\n") == 1  # one line, no traceback
    # LQR on the belief scores as LQG on the readings (the same filter)
    got = []
    for argv in (["--policy", "lqr", "--obs", "belief"], ["--policy", "lqg", "--obs", "sensors"]):
        assert main(["evaluate", *argv, "--episodes", "2", "--json"]) == 0
        got.append(json.loads(capsys.readouterr().out)["mean_return"])
    assert got[0] == pytest.approx(got[1], rel=1e-9)


def test_torpedo_training_smoke(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    res = train("sac", actuation="torpedo", seed=1, out=tmp_path / "run",
                hyperparams={**TINY_SAC, "eval_freq": 0}, progress=False, log_curves=False)
    box = gym.make("AUVStabilize-v0", actuation="torpedo").action_space
    assert res.model.action_space == box and box.shape != (6,)
    meta = json.loads((res.out / "metadata.json").read_text())
    assert meta["actuation"] == "torpedo" and meta["env_kwargs"]["actuation"] == "torpedo"
    from auv_gym.rl.policy import load_sb3_policy

    pol = load_sb3_policy(res.last_model)
    assert main(["evaluate", "--policy", str(res.last_model), "--episodes", "2"]) == 2
    assert "pass --actuation torpedo" in capsys.readouterr().err
    env = gym.make("AUVStabilize-v0", actuation="torpedo")
    o, _ = env.reset(seed=0)
    for _ in range(5):
        a = pol.select_action(o)
        assert box.contains(a)
        o, *_ = env.step(a)


@pytest.mark.parametrize("argv, option", [
    (["train", "--algo", "sac", "--actuation", "fins"], "--actuation"),
    (["train", "--algo", "sac", "--obs", "belief", "--randomize"], "--obs belief"),
    (["train", "--algo", "sac", "--obs", "belief", "--task", "AUVTrack-v0"], "--obs belief"),
    (["evaluate", "--policy", "lqg", "--obs", "belief"], "--obs belief"),
])
def test_bad_options_are_one_line_exit_2(argv: list[str], option: str,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert option in err and "\n" not in err and "Traceback" not in err, err


def test_task_table_pairs_episodes_and_reuses_unchanged_files(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from auv_gym.evaluation import evaluate_policy, load_policy
    from auv_gym.rl import task_table
    from auv_gym.rl.evaluate_table import MODELS_DIR

    model = str(MODELS_DIR / "sac_auvstabilize.zip")
    table = task_table.compute_task_table("belief", {"sac": [model]}, episodes=2, seed=4,
                                          reps=100, references=["lqg"], progress=False)
    # the same episodes played by hand: LQG on the readings, the model on the belief
    got = {}
    for spec, obs in (("lqg", "sensors"), (model, "belief")):
        env = make_env(obs=obs)
        got[obs] = evaluate_policy(env, load_policy(spec, env), 2, 4,
                                   episode_returns=True)["returns"]
    run = table["methods"]["sac"]["runs"][0]
    assert table["references"]["lqg"]["returns"] == got["sensors"]
    assert run["returns"] == got["belief"]
    assert run["vs_reference"]["mean"] == pytest.approx(
        np.mean(np.subtract(got["belief"], got["sensors"])), rel=1e-12)

    def no_run(*a: object, **k: object) -> None:
        raise AssertionError("re-evaluated an unchanged policy")

    monkeypatch.setattr(task_table, "episode_returns", no_run)
    again = task_table.compute_task_table("belief", {"sac": [model]}, episodes=2, seed=4,
                                          reps=100, references=["lqg"], progress=False,
                                          reuse=json.loads(json.dumps(table)))
    assert again["methods"]["sac"]["runs"][0]["returns"] == run["returns"]
    assert task_table.reusable_runs(table, "belief", 3, 4) == {}  # other episodes: none
