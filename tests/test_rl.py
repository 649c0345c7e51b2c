"""RL baselines: training CLI, save/load, reproducibility, the shipped policy, the table.

The training runs here are tiny (a few hundred steps, 16-unit networks) so the file stays
fast; they check the plumbing, not learning. Learning is checked on the shipped policy,
which must clearly beat the zero action on the same episodes.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

import auv_gym  # noqa: F401  (registers the env)
from auv_gym.cli import main
from auv_gym.evaluation import evaluate_policy, load_policy
from auv_gym.rerun_log import RecordingReader, partial_files
from auv_gym.rl.evaluate_table import DEFAULT_AGENTS, paired_difference, run_table
from auv_gym.rl.hparams import HYPERPARAMS_DIR, check_hyperparams
from auv_gym.rl.policy import detect_algo, load_sb3_policy
from auv_gym.rl.train import ENV_ID, linear_schedule, load_hyperparams, train

TINY = {
    "sac": {"n_timesteps": 300, "policy": "auv_gym.rl.sb3_policies.GainSACPolicy",
            "n_envs": 2,
            "normalize": {"norm_obs": True, "norm_reward": False},
            "eval_freq": 200, "n_eval_episodes": 2, "learning_starts": 100,
            "batch_size": 32, "buffer_size": 1000, "gradient_steps": 1,
            "learning_rate": "lin_0.001", "action_margin": 0.1,
            "policy_kwargs": {"net_arch": [16]}},
    "ppo": {"n_timesteps": 256, "policy": "MlpPolicy", "n_envs": 4,
            "normalize": {"norm_obs": True, "norm_reward": True},
            "eval_freq": 0, "n_steps": 32, "batch_size": 64, "n_epochs": 2,
            "policy_kwargs": {"net_arch": [16], "activation_fn": "tanh"}},
}


def _yaml(tmp_path: Path, algo: str) -> Path:
    p = tmp_path / f"{algo}.yml"
    p.write_text(yaml.safe_dump({ENV_ID: TINY[algo]}))
    return p


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny SAC run through the CLI: 300 steps, one evaluation at step 200."""
    tmp = tmp_path_factory.mktemp("sac")
    out = tmp / "run"
    rc = main(["train", "--algo", "sac", "--timesteps", "300", "--seed", "3", "--out",
               str(out), "--hyperparams", str(_yaml(tmp, "sac")), "--no-progress"])
    assert rc == 0
    return out


def test_shipped_hyperparams_are_keyed_by_env_id():
    for path in sorted(HYPERPARAMS_DIR.glob("*.yml")):
        algo = "ppo" if path.stem.startswith("ppo") else "sac"
        hp = load_hyperparams(algo, path=path)
        cfg = check_hyperparams(algo, hp)
        assert cfg["n_timesteps"] > 0 and cfg["eval_freq"] > 0, path
        # the project-only keys are outside the env id's entry (rl-zoo3 reads only that)
        raw = yaml.safe_load(path.read_text())
        assert not set(raw[ENV_ID]) & {"eval_freq", "n_eval_episodes", "action_margin"}
    with pytest.raises(ValueError, match="algo"):
        load_hyperparams("dqn")
    with pytest.raises(ValueError, match="no entry"):
        load_hyperparams("sac", env_id="CartPole-v1")


def test_cli_training_run_writes_models_stats_curves_metadata(sac_run: Path):
    for name in ("best_model.zip", "best_model_vecnormalize.pkl", "last_model.zip",
                 "last_model_vecnormalize.pkl", "evaluations.npz", "train.rrd",
                 "metadata.json"):
        assert (sac_run / name).is_file(), name
    assert not partial_files(sac_run / "train.rrd")  # the writer finished
    meta = json.loads((sac_run / "metadata.json").read_text())
    assert meta["algo"] == "sac" and meta["seed"] == 3 and meta["timesteps"] == 300
    assert meta["command"].startswith("auv-gym train --algo sac --timesteps 300 --seed 3")
    assert set(meta["versions"]) >= {"python", "numpy", "torch", "stable-baselines3",
                                     "gymnasium", "auv_gym"}
    assert meta["wall_time_s"] > 0 and meta["torch_threads"] == 1
    # the learning curve in the Rerun file is EvalCallback's own record (evaluations.npz)
    with np.load(sac_run / "evaluations.npz") as z:
        ts, res = z["timesteps"], z["results"]
    assert ts.tolist() == [200] and res.shape == (1, 2)
    t, v = RecordingReader(sac_run / "train.rrd").scalars("train/eval_mean_return")
    assert t.tolist() == ts.tolist()
    np.testing.assert_allclose(v, res.mean(axis=1), rtol=1e-6)
    assert meta["eval"]["best_mean_return"] == pytest.approx(float(res.mean()))


def test_saved_model_round_trip_gives_the_same_actions(tmp_path: Path):
    res = train("sac", seed=1, out=tmp_path / "run", hyperparams=TINY["sac"], eval_freq=0,
                progress=False, log_curves=False)
    assert res.best_model is None
    policy = load_sb3_policy(res.last_model)
    assert detect_algo(res.last_model) == "sac"
    obs = np.random.default_rng(0).uniform(-0.5, 0.5, (64, 6)).astype(np.float32)
    expected, _ = res.model.predict(res.vec_normalize.normalize_obs(obs), deterministic=True)
    # trained on the box widened by action_margin = 0.1, saved on the env's box with the
    # margin as the policy's action_gain: predict stays in [-1, 1]
    np.testing.assert_array_equal(res.model.action_space.high, np.ones(6, np.float32))
    assert res.model.policy.action_gain == pytest.approx(1.1)
    assert np.abs(expected).max() <= 1.0
    np.testing.assert_array_equal(policy.select_action(obs), expected)
    # one observation at a time, as the evaluation loop calls it
    np.testing.assert_allclose(policy.select_action(obs[5]), expected[5], atol=1e-6)
    np.testing.assert_array_equal(policy.vecnormalize.obs_rms.mean,
                                  res.vec_normalize.obs_rms.mean)
    assert policy.vecnormalize.training is False and policy.vecnormalize.norm_reward is False


def test_linear_schedule_and_bad_hyperparams(tmp_path: Path):
    sched = linear_schedule("lin_0.5", "learning_rate")
    assert sched(1.0) == 0.5 and sched(0.25) == 0.125
    assert linear_schedule(3e-4, "learning_rate") == 3e-4
    with pytest.raises(ValueError, match="learning_rate"):
        linear_schedule("cos_0.5", "learning_rate")
    with pytest.raises(ValueError, match="action_margin"):
        train("sac", hyperparams={**TINY["sac"], "action_margin": -1}, out=tmp_path,
              progress=False)
    with pytest.raises(ValueError, match="normalize"):
        train("sac", hyperparams={**TINY["sac"], "normalize": "yes"}, out=tmp_path,
              progress=False)


def test_centered_sac_policy_acts_zero_at_rest(tmp_path: Path):
    """CenteredSACPolicy: deterministic action exactly 0 at the rest observation (after
    training, whatever the weights), not elsewhere; and it saves and loads."""
    hp = {**TINY["sac"], "policy": "auv_gym.rl.sb3_policies:CenteredSACPolicy",
          "eval_freq": 0}
    for normalize in (False, {"norm_obs": True}):
        out = tmp_path / f"run-{bool(normalize)}"
        res = train("sac", seed=2, out=out, hyperparams={**hp, "normalize": normalize},
                    progress=False, log_curves=False)
        pol = load_sb3_policy(res.last_model)
        assert type(pol.model.policy).__name__ == "CenteredSACPolicy"
        assert (pol.vecnormalize is None) == (not normalize)
        # exactly zero at rest, with the statistics saved beside the model
        np.testing.assert_array_equal(pol.select_action(np.zeros(6)), np.zeros(6))
        obs = np.random.default_rng(1).uniform(-0.5, 0.5, (16, 6)).astype(np.float32)
        a = pol.select_action(obs)
        assert np.abs(a).max() > 1e-3
        expected, _ = res.model.predict(pol.normalize(obs), deterministic=True)
        np.testing.assert_array_equal(a, np.clip(expected, -1, 1))


def _params(model) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


def test_sac_training_is_reproducible_for_a_seed(tmp_path: Path):
    """Two tiny SAC runs (centered actor, VecNormalize, action margin, lr schedule, with
    gradient steps) from the same seed give bitwise equal weights and statistics."""
    hp = {**TINY["sac"], "policy": "auv_gym.rl.sb3_policies:CenteredSACPolicy",
          "eval_freq": 0}
    runs = [train("sac", seed=4, out=tmp_path / f"run{k}", hyperparams=hp, progress=False,
                  log_curves=False) for k in range(2)]
    a, b = (_params(r.model) for r in runs)
    assert a.keys() == b.keys() and "actor.rest_obs" in a
    for k in a:
        assert torch.equal(a[k], b[k]), k
    np.testing.assert_array_equal(runs[0].vec_normalize.obs_rms.mean,
                                  runs[1].vec_normalize.obs_rms.mean)


def test_an_n_step_sac_run_saves_and_loads(tmp_path: Path):
    """``n_steps: 2`` (SB3's NStepReplayBuffer, named in the saved model): the run's end
    (re-saving the best model on the env's box) and the project's loader read it; before
    the buffer class was on the loader's allowlist the run died after training."""
    hp = {**TINY["sac"], "policy": "auv_gym.rl.sb3_policies.CenteredSACPolicy",
          "n_steps": 2, "n_timesteps": 200, "eval_freq": 200}
    run = train("sac", seed=2, out=tmp_path / "run", hyperparams=hp, progress=False,
                log_curves=False)
    assert type(run.model.replay_buffer).__name__ == "NStepReplayBuffer"
    assert run.model.replay_buffer.n_steps == 2 and run.best_model is not None
    pol = load_sb3_policy(run.best_model)
    a = pol.select_action(np.full((3, 6), 0.1, dtype=np.float32))
    assert a.shape == (3, 6) and np.all(np.abs(a) <= 1.0)


def test_training_is_reproducible_for_a_seed(tmp_path: Path):
    runs = [train("ppo", seed=s, out=tmp_path / f"run{k}", hyperparams=TINY["ppo"],
                  progress=False, log_curves=False) for k, s in enumerate((5, 5, 6))]
    a, b, c = (_params(r.model) for r in runs)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert any(not torch.equal(a[k], c[k]) for k in a)  # another seed, another model
    np.testing.assert_array_equal(runs[0].vec_normalize.obs_rms.var,
                                  runs[1].vec_normalize.obs_rms.var)
    assert detect_algo(runs[0].last_model) == "ppo"
    # PPO's saved model round-trips too
    pol = load_sb3_policy(runs[0].last_model)
    obs = np.zeros((3, 6), dtype=np.float32) + 0.1
    expected, _ = runs[0].model.predict(runs[0].vec_normalize.normalize_obs(obs),
                                        deterministic=True)
    np.testing.assert_array_equal(pol.select_action(obs), expected)


def test_cli_rejects_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    for argv, option in [
        (["train", "--algo", "dqn"], "--algo"),
        (["train", "--algo", "sac", "--timesteps", "0"], "--timesteps"),
        (["train", "--algo", "sac", "--seed", "-1"], "--seed"),
        (["train", "--algo", "sac", "--noise", "storm"], "--noise"),
        (["train", "--algo", "sac", "--hyperparams", str(tmp_path / "none.yml")],
         "--hyperparams"),
        (["evaluate", "--policy", str(tmp_path / "missing.zip")], "--policy"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert option in err and "\n" not in err, err
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 model"):
        detect_algo(tmp_path / "junk.zip")


SHIPPED = DEFAULT_AGENTS["sac"]


def test_shipped_sac_policy_clearly_beats_the_zero_action():
    """On 5 episodes (seeds 0-4, the same for both policies) the shipped SAC policy's cost
    is below a tenth of the zero action's on every episode. Measured on seeds 0-99
    (auv_gym/rl/eval/table.md): mean return -595.8 for the zero action (the vehicle keeps
    tumbling for 30 s), -14.51 for LQR, -14.98 for the shipped SAC (3.3 % below LQR): a
    cost ratio of about 0.025, so 0.1 leaves a wide margin and still fails for any policy
    that does not stabilize the vehicle (a SAC run of only 4,000 steps scored about -75)."""
    assert SHIPPED.is_file(), "the shipped SAC policy is missing"
    meta = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert meta["algo"] == "sac" and "command" in meta and "versions" in meta
    returns = {}
    for name in ("zero", str(SHIPPED)):
        env = gym.wrappers.RecordEpisodeStatistics(gym.make(ENV_ID), buffer_length=5)
        res = evaluate_policy(env, load_policy(name, env), 5, seed=0)
        returns[name] = np.array(env.return_queue)
        assert res["failure_rate"] == 0.0
    ratio = returns[str(SHIPPED)] / returns["zero"]
    assert np.all(ratio > 0) and np.all(ratio < 0.1), ratio


def test_evaluate_cli_loads_a_model_file(sac_run: Path, capsys: pytest.CaptureFixture[str]):
    model = sac_run / "last_model.zip"
    assert main(["evaluate", "--policy", str(model), "--episodes", "2", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    env = gym.make(ENV_ID)
    direct = evaluate_policy(env, load_sb3_policy(model), 2, seed=0, policy_name=str(model))
    assert res == direct
    assert main(["evaluate", "--policy", str(model), "--obs", "sensors", "--episodes",
                 "2"]) == 2
    # refused before the env is built: the run's metadata says it was trained on the state
    assert "--obs:" in (err := capsys.readouterr().err) and "pass --obs state" in err


def test_paired_difference_against_hand_computation():
    a = [1.0, 2.0, 4.0]
    b = [2.0, 2.0, 2.0]
    d = paired_difference(a, b)
    # differences -1, 0, 2: mean 1/3, sd sqrt(7/3), t(0.975, 2) = 4.302652729911275
    half = 4.302652729911275 * np.sqrt(7 / 3) / np.sqrt(3)
    assert d["mean"] == pytest.approx(1 / 3)
    assert d["ci95"] == pytest.approx([1 / 3 - half, 1 / 3 + half])
    assert d["relative"] == pytest.approx(1 / 6)


def test_table_cells_equal_auv_gym_evaluate(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    table = run_table(tmp_path, {"zero": "zero", "lqr": "lqr"}, {"force-prop":
                      "force-proportional"}, episodes=2, seed=7, progress=False)
    cell = table["scenarios"]["force-prop"]["policies"]["lqr"]
    capsys.readouterr()
    assert main(["evaluate", "--policy", "lqr", "--episodes", "2", "--seed", "7", "--noise",
                 "force-proportional", "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    for key in ("mean_return", "ci95", "failure_rate", "rms_error", "control_energy"):
        assert cell[key] == ref[key], key
    assert table["scenarios"]["force-prop"]["best_classical"] == "lqr"
    vs = table["scenarios"]["force-prop"]["policies"]["zero"]["vs_best_classical"]
    zero = table["scenarios"]["force-prop"]["policies"]["zero"]
    assert vs["mean"] == pytest.approx(zero["mean_return"] - cell["mean_return"])
    for name in ("table.json", "table.md", "table.png", "episodes.rrd"):
        assert (tmp_path / name).is_file(), name
    md = (tmp_path / "table.md").read_text()
    assert "| force-prop | lqr |" in md and "(best classical)" in md
    rec = RecordingReader(tmp_path / "episodes.rrd")
    for name in ("zero", "lqr"):
        t, vx = rec.scalars(f"policy/{name}/state/v/vx", timeline="sim_time")
        assert t.size == 301 and t[-1] == pytest.approx(30.0)
        if name == "lqr":  # stabilized: the noise keeps it within a few mm/s of rest
            assert abs(vx[-1]) < 0.02
    # same seed, same initial state for both policies
    x0 = [rec.scalars(f"policy/{n}/state/v/vx", timeline="sim_time")[1][0]
          for n in ("zero", "lqr")]
    assert x0[0] == x0[1]


# ----- hyperparameter mistakes and staged outputs (issue 9) -------------------------------
_BASE = {"n_timesteps": 300, "policy": "MlpPolicy", "n_envs": 2, "learning_starts": 100,
         "batch_size": 32, "buffer_size": 1000, "policy_kwargs": {"net_arch": [16]}}


@pytest.mark.parametrize(("text", "key"), [
    ("AUVStabilize-v0: {n_timesteps: [1, 2", "not valid YAML"),
    ({"foo": 1}, "foo"),
    ({"batch_size": "big"}, "batch_size"),
    ({"n_envs": -3}, "n_envs"),
    ({"gamma": 2}, "gamma"),
    ({"learning_rate": "cos_0.1"}, "learning_rate"),
    ({"train_freq": [1, "hour"]}, "train_freq"),
    ({"normalize": {"norm_obs": 1}}, "normalize.norm_obs"),
    ({"normalize": {"clip": 5}}, "normalize.clip"),
    ({"policy_kwargs": "dict(activation_fn=nn.Evil)"}, "activation_fn"),
    ({"policy_kwargs": "dict(net_arch=__import__('os').system('touch PWNED'))"},
     "policy_kwargs.net_arch"),
    ({"policy": "os.system"}, "policy"),
    ({"policy": "no_such_module.Policy"}, "policy"),
    ({"env_wrapper": "gymnasium.wrappers.TimeLimit"}, "env_wrapper"),
    ({"auv-gym": {"eval_frq": 5}}, "eval_frq"),
    ({"auv-gym": {"action_margin": 0.1}}, "action_margin"),  # needs a GainSACPolicy
    ({"auv-gym": {"n_eval_episodes": 0}}, "n_eval_episodes"),
    ({"ent_coef": "auto_x"}, "ent_coef"),
    ({"target_entropy": [1]}, "target_entropy"),
])
def test_every_hyperparams_mistake_is_one_line_naming_the_key(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        text: object, key: str):
    monkeypatch.chdir(tmp_path)
    hp = tmp_path / "hp.yml"
    if isinstance(text, str):
        hp.write_text(text)
    else:
        entry, project = dict(_BASE), {}
        for k, v in text.items():
            if k == "auv-gym":
                project = v
            else:
                entry[k] = v
        doc = {ENV_ID: entry, **({"auv-gym": {ENV_ID: project}} if project else {})}
        hp.write_text(yaml.safe_dump(doc))
    out = tmp_path / "new" / "run"
    rc = main(["train", "--algo", "sac", "--out", str(out), "--hyperparams", str(hp),
               "--no-progress", "--no-rerun"])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert "--hyperparams" in err and key in err and "\n" not in err, err
    assert not (tmp_path / "new").exists()  # no folder, empty or not
    assert not (tmp_path / "PWNED").exists() and not Path("results").exists()


def test_the_algorithms_own_refusals_are_hyperparams_errors(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    hp = tmp_path / "hp.yml"
    hp.write_text(yaml.safe_dump({ENV_ID: {**TINY["ppo"], "n_steps": 1, "n_envs": 1}}))
    rc = main(["train", "--algo", "ppo", "--out", str(tmp_path / "new" / "run"),
               "--hyperparams", str(hp), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "PPO refused them" in err and "\n" not in err, err
    assert not (tmp_path / "new").exists()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_failed_run_keeps_the_previous_outputs(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch):
    from stable_baselines3 import PPO

    from auv_gym.rl.policy import sha256

    out = tmp_path / "run"
    res = train("ppo", seed=5, out=out, hyperparams=TINY["ppo"], progress=False,
                log_curves=False)
    before = _snapshot(out)
    meta = json.loads(before["metadata.json"])
    # metadata.json describes exactly the files beside it, with the models' hashes
    assert sorted(meta["files"]) == sorted(k for k in before if not k.startswith("."))
    entry = meta["models"]["last_model.zip"]
    assert entry["sha256"] == sha256(res.last_model)
    assert entry["vecnormalize_sha256"] == sha256(out / entry["vecnormalize"])
    assert "best_model.zip" not in meta["models"]  # no evaluation ran: no best model

    for exc in (RuntimeError("the disk is on fire"), KeyboardInterrupt()):
        def learn(self, *args, exc=exc, **kwargs):
            (Path(self.tensorboard_log or out.parent) / "junk").touch()
            raise exc

        monkeypatch.setattr(PPO, "learn", learn)
        with pytest.raises(type(exc)):
            train("ppo", seed=6, out=out, hyperparams=TINY["ppo"], progress=False,
                  log_curves=False)
        assert _snapshot(out) == before  # the previous run, byte for byte
        assert sorted(p.name for p in tmp_path.iterdir() if p.name != "junk") == ["run"]
    monkeypatch.undo()
    # a run that finishes replaces the old outputs whole
    train("ppo", seed=6, out=out, hyperparams=TINY["ppo"], progress=False, log_curves=False)
    assert json.loads((out / "metadata.json").read_text())["seed"] == 6
    assert load_sb3_policy(out / "last_model.zip").vecnormalize is not None


def test_train_refuses_a_foreign_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("do not delete")
    rc = main(["train", "--algo", "ppo", "--out", str(mine), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--out" in err and "\n" not in err
    assert (mine / "thesis.tex").read_text() == "do not delete"


def test_rerunning_the_table_rewrites_no_committed_byte(tmp_path: Path):
    """table.json / table.md / table.png of two runs are byte-identical (no wall times,
    10-digit floats); the returned table still has the wall times, for the progress line."""
    runs = []
    for k in range(2):
        table = run_table(tmp_path / f"t{k}", {"zero": "zero", "lqr": "lqr"},
                          {"default": "paper-high"}, episodes=2, seed=3, command="cmd",
                          progress=False)
        assert table["wall_time_s"] >= 0
        runs.append({n: (tmp_path / f"t{k}" / n).read_bytes()
                     for n in ("table.json", "table.md", "table.png")})
    assert runs[0] == runs[1]
    assert b"wall_time_s" not in runs[0]["table.json"]
