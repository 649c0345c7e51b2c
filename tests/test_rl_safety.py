"""Model files do not run code; broken ones are one-line errors; shipped ones load plainly.

The crafted payloads are real: each test first shows that plain ``pickle`` /
``cloudpickle`` *does* write the marker file when it unpickles the payload (so the test
could fail), then that :func:`auv_gym.rl.policy.load_sb3_policy` and ``auv-gym evaluate``
do not.
"""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
import torch

import auv_gym  # noqa: F401  (registers the env)
from auv_gym.cli import main
from auv_gym.rl.evaluate_table import DEFAULT_AGENTS, MODELS_DIR
from auv_gym.rl.policy import (
    MissingNormalizationWarning,
    describe_models,
    load_sb3_policy,
    resolve_vecnormalize,
)
from auv_gym.rl.safe_load import UnsafeFileError, load_vecnormalize, restricted_loads

MODELS = DEFAULT_AGENTS["sac"].parent


class _Payload:
    """Unpickled, writes ``marker`` (through ``builtins.exec``)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('ran')",))


def _payload(marker: Path) -> bytes:
    data = pickle.dumps(_Payload(marker))
    pickle.loads(data)  # the control: plain unpickling runs it
    assert marker.read_text() == "ran"
    marker.unlink()
    return data


def _copy_model(tmp: Path, stem: str = "ppo_auvstabilize") -> Path:
    for suffix in (".zip", ".json", "_vecnormalize.pkl"):
        shutil.copyfile(MODELS / (stem + suffix), tmp / (stem + suffix))
    return tmp / (stem + ".zip")


def _rewrite_field(model: Path, dest: Path, field: str, payload: bytes) -> Path:
    """``model`` with the pickle of ``data[field]`` replaced by ``payload``."""
    with zipfile.ZipFile(model) as z:
        members = {n: z.read(n) for n in z.namelist()}
    data = json.loads(members["data"])
    data[field] = {":type:": "<class 'x'>",
                   ":serialized:": base64.b64encode(payload).decode()}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(dest, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    return dest


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err.strip()


def test_crafted_model_field_does_not_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    marker = tmp_path / "marker"
    payload = _payload(marker)
    src = _copy_model(tmp_path)
    for field in ("policy_class", "observation_space", "policy_kwargs"):
        bad = _rewrite_field(src, tmp_path / f"evil_{field}.zip", field, payload)
        cloudpickle.loads(payload)  # what SB3's own loader would do with the field
        assert marker.exists()
        marker.unlink()
        with pytest.raises(UnsafeFileError, match=rf"{field}.*builtins\.exec"):
            load_sb3_policy(bad, vecnormalize=False)
        rc, err = _cli(["evaluate", "--policy", str(bad), "--episodes", "2"], capsys)
        assert rc == 2 and "--policy" in err and "builtins.exec" in err and "\n" not in err
        assert not marker.exists()


def test_crafted_schedule_is_not_run_and_the_policy_still_loads(tmp_path: Path):
    """A schedule field (code in older files) is replaced, not unpickled."""
    marker = tmp_path / "marker"
    src = _copy_model(tmp_path)
    bad = _rewrite_field(src, tmp_path / "evil_lr.zip", "learning_rate", _payload(marker))
    pol = load_sb3_policy(bad, vecnormalize=MODELS / "ppo_auvstabilize_vecnormalize.pkl")
    assert not marker.exists()
    assert repr(pol.model.learning_rate) == "NotLoadedSchedule('learning_rate')"
    ref = load_sb3_policy(src)
    obs = np.random.default_rng(0).normal(size=(8, 6)).astype(np.float32)
    np.testing.assert_array_equal(pol.select_action(obs), ref.select_action(obs))


def test_planted_statistics_are_never_picked_up_nor_run(tmp_path: Path):
    marker = tmp_path / "marker"
    payload = _payload(marker)
    model = _copy_model(tmp_path, "sac_auvstabilize")
    # a planted rl-zoo3-style pickle beside a model whose metadata names its statistics
    (tmp_path / "vecnormalize.pkl").write_bytes(payload)
    pol = load_sb3_policy(model)
    assert not marker.exists()
    assert pol.vecnormalize is not None
    # the named statistics swapped for the payload: the hash refuses them unread
    named = tmp_path / "sac_auvstabilize_vecnormalize.pkl"
    named.write_bytes(payload)
    with pytest.raises(ValueError, match="sha256 differs"):
        load_sb3_policy(model)
    # given explicitly, they are read through the allowlist: refused, not run
    with pytest.raises(UnsafeFileError, match=r"builtins\.exec"):
        load_sb3_policy(model, vecnormalize=named)
    with pytest.raises(UnsafeFileError):
        restricted_loads(payload)
    assert not marker.exists()


def test_normalization_must_be_named_and_present(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]):
    model = _copy_model(tmp_path, "sac_auvstabilize")
    stats = tmp_path / "sac_auvstabilize_vecnormalize.pkl"
    stats.unlink()  # the metadata names it: missing statistics refuse the model
    with pytest.raises(ValueError, match="trained with observation normalization"):
        load_sb3_policy(model)
    rc, err = _cli(["evaluate", "--policy", str(model), "--episodes", "2"], capsys)
    assert rc == 2 and "normalization" in err and "\n" not in err
    # without metadata, statistics beside the model are refused until named
    shutil.copyfile(MODELS / "sac_auvstabilize_vecnormalize.pkl", stats)
    (tmp_path / "sac_auvstabilize.json").unlink()
    with pytest.raises(ValueError, match="no metadata names it"):
        load_sb3_policy(model)
    assert resolve_vecnormalize(model, stats) == stats
    assert resolve_vecnormalize(model, False) is None
    # nothing at all: a loud warning, and it runs without normalization
    stats.unlink()
    with pytest.warns(MissingNormalizationWarning, match="normalization"):
        assert load_sb3_policy(model).vecnormalize is None
    # a model file its metadata does not describe is refused
    meta = {"models": describe_models(MODELS, ["sac_auvstabilize.zip"])}
    (tmp_path / "sac_auvstabilize.json").write_text(json.dumps(meta))
    shutil.copyfile(MODELS / "sac_auvstabilize_forceprop.zip", model)
    with pytest.raises(ValueError, match="metadata does not describe"):
        load_sb3_policy(model)


def test_broken_model_files_are_one_line_errors(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]):
    from stable_baselines3 import PPO

    cases = {}
    cases["garbage"] = tmp_path / "garbage.zip"
    cases["garbage"].write_bytes(np.random.default_rng(0).bytes(4096))
    cases["foreign pickle"] = tmp_path / "foreign.zip"
    cases["foreign pickle"].write_bytes(pickle.dumps({"weights": [1, 2, 3]}))
    cases["zip without data"] = tmp_path / "nodata.zip"
    with zipfile.ZipFile(cases["zip without data"], "w") as z:
        z.writestr("policy.pth", b"x")
    src = _copy_model(tmp_path)
    cases["truncated weights"] = tmp_path / "truncated.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(cases["truncated weights"], "w") as z:
        for n in zin.namelist():
            z.writestr(n, zin.read(n)[:50] if n == "policy.pth" else zin.read(n))
    model = PPO.load(str(src), device="cpu")  # our own shipped file
    with torch.no_grad():
        next(iter(model.policy.parameters())).view(-1)[0] = float("nan")
    cases["NaN weights"] = tmp_path / "nan.zip"
    model.save(str(cases["NaN weights"]))
    for what, path in cases.items():
        with pytest.raises(ValueError):
            load_sb3_policy(path, vecnormalize=False)
        rc, err = _cli(["evaluate", "--policy", str(path), "--episodes", "2"], capsys)
        assert rc == 2, what
        assert err.startswith("auv-gym evaluate: --policy") or "--policy" in err, (what, err)
        assert "\n" not in err and "Traceback" not in err, (what, err)
    assert "NaN" in _cli(["evaluate", "--policy", str(cases["NaN weights"])], capsys)[1]


def test_statistics_file_checks(tmp_path: Path):
    stats = MODELS / "sac_auvstabilize_vecnormalize.pkl"
    vn = load_vecnormalize(stats, obs_dim=6)
    assert vn.training is False and vn.norm_reward is False
    with pytest.raises(ValueError, match="6-D observations"):
        load_vecnormalize(stats, obs_dim=12)
    other = tmp_path / "other.pkl"
    other.write_bytes(pickle.dumps(np.arange(3)))
    with pytest.raises(ValueError, match="not VecNormalize statistics"):
        load_vecnormalize(other)
    other.write_bytes(b"\x80\x05garbage")
    with pytest.raises(ValueError, match="not a readable pickle"):
        load_vecnormalize(other)


SHIPPED_MODELS = sorted(MODELS_DIR.glob("*.zip"))


def test_every_shipped_model_is_tested():
    assert {p.name for p in DEFAULT_AGENTS.values()} <= {p.name for p in SHIPPED_MODELS}
    assert len(SHIPPED_MODELS) >= 4  # sac, ppo, sac-fp, sac robust


@pytest.mark.parametrize("name", [p.name for p in SHIPPED_MODELS])
def test_shipped_models_load_with_plain_sb3_and_act_inside_the_box(name: str):
    """``SAC.load(path, env=env)`` / ``PPO.load`` with ``VecNormalize.load`` (SB3's own
    way, no project helper): the spaces match the env's, every predicted action lies in
    the env's box, and one episode's return equals the project loader's on the same seed."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from auv_gym.evaluation import make_env

    path = MODELS_DIR / name
    cls = PPO if "ppo" in path.name else SAC
    side = json.loads(path.with_suffix(".json").read_text())  # the env it was trained on
    setting = {"actuation": side.get("actuation") or "wrench", "obs": side.get("obs") or "state"}

    def env_of() -> gym.Env:
        return make_env(side.get("env_id", "AUVStabilize-v0"), **setting)

    venv = VecNormalize.load(str(path.with_name(path.stem + "_vecnormalize.pkl")),
                             DummyVecEnv([env_of]))
    venv.training, venv.norm_reward = False, False
    model = cls.load(str(path), env=venv, device="cpu")
    box = env_of().action_space
    assert model.action_space == box and venv.action_space == box
    venv.seed(0)
    obs, total, done = venv.reset(), 0.0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        assert box.contains(action[0].astype(np.float32)), action
        obs, _, dones, _ = venv.step(action)
        total += float(venv.get_original_reward()[0])
        done = bool(dones[0])
    env, pol = env_of(), load_sb3_policy(path)
    o, info = env.reset(seed=0)
    ours, done = 0.0, False
    while not done:
        o, r, term, trunc, info = env.step(pol.select_action(o, info))
        ours, done = ours + float(r), term or trunc
    assert total == pytest.approx(ours, rel=1e-3)
