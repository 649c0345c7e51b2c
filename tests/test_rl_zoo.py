"""rl-zoo3 (the ``clients`` extra) trains and replays the env from a shipped YAML file.

Driven as its users do: ``rl_zoo3.train ... --conf-file`` on the shipped ``sac.yml``, the
default of ``auv-gym train`` (no project helper in between), then ``rl_zoo3.enjoy`` on its
output, then the project's loader on rl-zoo3's layout (``<env>/vecnormalize.pkl``, named by
``<env>/config.yml``). Both modules run as ``python -m`` runs them (``runpy.run_module`` as
``__main__``, ``sys.argv`` set), one after the other in one fresh interpreter, so that
torch and stable-baselines3 are imported once (most of the test's time). The run is tiny
(2,000 steps, a 16-unit net): it checks that the files are real rl-zoo3 files, not
learning.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rl_zoo3", reason="rl-zoo3 is in the 'clients' extra (make install)")

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "auv_gym" / "rl" / "hyperparams" / "sac.yml"
ZOO = ["--algo", "sac", "--env", "AUVStabilize-v0", "--gym-packages", "auv_gym"]


_MODULES = """
import json, runpy, sys
for argv in json.loads(sys.argv[1]):
    print("\\x1e" + argv[0], flush=True)  # a record separator before each module's output
    sys.argv = list(argv)
    runpy.run_module(argv[0], run_name="__main__", alter_sys=True)
"""


def _run(*commands: list[str], cwd: Path) -> list[str]:
    """Each ``[module, *args]`` run as ``python -m module args`` would, in turn, in one
    subprocess; the stdout of each."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", _MODULES, json.dumps(commands)], cwd=cwd,
                          env=env, text=True, capture_output=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    outs = proc.stdout.split("\x1e")[1:]
    assert [o.split("\n", 1)[0] for o in outs] == [c[0] for c in commands], proc.stdout
    return outs


@pytest.mark.slow
def test_rl_zoo3_trains_and_enjoys_the_shipped_yaml(tmp_path: Path):
    from stable_baselines3 import SAC

    from auv_gym.rl.policy import load_sb3_policy
    from auv_gym.rl.sb3_policies import CenteredSACPolicy

    logs = tmp_path / "logs"
    train, enjoy = _run(
        ["rl_zoo3.train", *ZOO, "-n", "2000", "--conf-file", str(CONF), "-f", str(logs),
         "--seed", "1", "--eval-freq", "-1", "--hyperparams", "learning_starts:1800",
         "batch_size:32", "buffer_size:3000", "n_envs:2", "policy_kwargs:dict(net_arch=[16])"],
        ["rl_zoo3.enjoy", *ZOO, "-f", str(logs), "--exp-id", "1", "-n", "300",
         "--no-render", "--deterministic"], cwd=tmp_path)
    run = logs / "sac" / "AUVStabilize-v0_1"
    model = run / "AUVStabilize-v0.zip"
    stats = run / "AUVStabilize-v0" / "vecnormalize.pkl"
    assert model.is_file() and stats.is_file()
    assert "Saving to" in train and "Mean reward" not in train
    assert "Mean reward" in enjoy and "Episode Length 300" in enjoy
    # rl-zoo3 resolved the policy class the YAML names; plain SB3 loads the result
    assert isinstance(SAC.load(str(model), device="cpu").policy, CenteredSACPolicy)
    # the project's loader recognises rl-zoo3's layout (config.yml says normalize)
    pol = load_sb3_policy(model)
    assert pol.vecnormalize is not None
    with stats.open("rb") as f:  # our own test's file: plain pickle as the oracle
        plain = pickle.load(f)
    np.testing.assert_array_equal(pol.vecnormalize.obs_rms.mean, plain.obs_rms.mean)
    (run / "AUVStabilize-v0" / "vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="rl-zoo3 config"):
        load_sb3_policy(model)
