"""RL on every task of the suite: a short ``learn`` per algorithm and task, domain
randomized and sensor-observation training, and the saved models loaded by plain SB3.

The runs are tiny (a few hundred steps, 16-unit networks): they check the plumbing (the
task's spaces reach SB3, the models save, load and act inside the task's box), not
learning."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import auv_gym  # noqa: F401  (registers the envs)
from auv_gym.cli import main
from auv_gym.envs.tasks import TASKS
from auv_gym.rl.train import train

TINY = {
    "sac": {"n_timesteps": 160, "policy": "auv_gym.rl.sb3_policies.GainSACPolicy",
            "n_envs": 2, "normalize": {"norm_obs": True, "norm_reward": False},
            "eval_freq": 0, "n_eval_episodes": 2, "learning_starts": 100,
            "batch_size": 32, "buffer_size": 1000, "gradient_steps": 1,
            "action_margin": 0.1, "policy_kwargs": {"net_arch": [16]}},
    "ppo": {"n_timesteps": 128, "policy": "MlpPolicy", "n_envs": 2,
            "normalize": {"norm_obs": True, "norm_reward": True},
            "eval_freq": 0, "n_steps": 32, "batch_size": 32, "n_epochs": 1,
            "policy_kwargs": {"net_arch": [16]}},
}


def _plain_load_acts_in_box(path: Path, env_id: str, algo: str, **env_kwargs) -> None:
    """SB3's own loading (``SAC.load`` / ``PPO.load`` with ``VecNormalize.load``): spaces
    equal the task's, and deterministic actions lie in the task's action box."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize.load(str(path.with_name(path.stem + "_vecnormalize.pkl")),
                             DummyVecEnv([lambda: gym.make(env_id, **env_kwargs)]))
    venv.training = False
    model = (SAC if algo == "sac" else PPO).load(str(path), env=venv, device="cpu")
    box = gym.make(env_id, **env_kwargs).action_space
    assert model.action_space == box
    venv.seed(1)
    obs = venv.reset()
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert box.contains(action[0].astype(np.float32)), action
        obs, _, _, _ = venv.step(action)


@pytest.mark.parametrize("env_id", sorted(TASKS))
@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_short_learn_per_algorithm_and_task(tmp_path: Path, algo: str, env_id: str) -> None:
    res = train(algo, task=env_id, seed=1, out=tmp_path / "run", hyperparams=TINY[algo],
                progress=False, log_curves=False)
    assert res.model.num_timesteps >= TINY[algo]["n_timesteps"]
    meta = json.loads((res.out / "metadata.json").read_text())
    assert meta["env_id"] == env_id and meta["obs"] == "state"
    obs_dim = gym.make(env_id).observation_space.shape
    assert res.model.observation_space.shape == obs_dim
    _plain_load_acts_in_box(res.last_model, env_id, algo)


def test_domain_randomized_training_is_reproducible_and_records_its_ranges(
        tmp_path: Path) -> None:
    import torch

    runs = [train("sac", seed=2, out=tmp_path / f"run{k}", hyperparams=TINY["sac"],
                  progress=False, log_curves=False, randomize=True) for k in range(2)]
    a, b = (r.model.policy.state_dict() for r in runs)
    for k in a:  # same seed, same draws, same weights (bitwise)
        assert torch.equal(a[k], b[k]), k
    res = runs[0]
    meta = json.loads((res.out / "metadata.json").read_text())
    assert meta["randomization"]["mass_scale"] == [0.8, 1.2]
    env = res.model.get_env()
    # every row is a DomainRandomizedEnv that drew its own vehicle
    rows = env.unwrapped.envs if hasattr(env.unwrapped, "envs") else env.venv.venv.envs
    masses = {r.draw["vehicle"].mass for r in rows}
    assert len(masses) == len(rows)
    _plain_load_acts_in_box(res.last_model, "AUVStabilize-v0", "sac")


def test_sensor_observation_training_and_cli_task(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import yaml

    hp = tmp_path / "ppo.yml"
    hp.write_text(yaml.safe_dump({"AUVTrack-v0": TINY["ppo"]}))
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--task", "AUVTrack-v0", "--obs", "sensors",
               "--hyperparams", str(hp), "--out", str(out), "--no-progress", "--no-rerun"])
    assert rc == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["env_id"] == "AUVTrack-v0" and meta["obs"] == "sensors"
    assert "--task AUVTrack-v0 --obs sensors" in meta["command"]
    _plain_load_acts_in_box(out / "last_model.zip", "AUVTrack-v0", "ppo", obs_mode="sensors")
    capsys.readouterr()
    for argv, option in [(["train", "--algo", "ppo", "--task", "AUVFly-v0"], "--task"),
                         (["train", "--algo", "ppo", "--obs", "pixels"], "--obs")]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert option in err and "\n" not in err, err
