"""The multi-seed table (auv_gym.rl.seeds): paired episodes, scores, files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from auv_gym.rl.evaluate_table import DEFAULT_AGENTS
from auv_gym.rl.seeds import UNSEEN_VEHICLE, batch_returns, run_seeds_table

SAC = str(DEFAULT_AGENTS["sac"])


def test_unseen_vehicle_is_outside_the_randomization_box() -> None:
    from auv_gym.dynamics import PAPER_VEHICLE, VehicleParams
    from auv_gym.envs.randomize import Ranges

    r = Ranges()
    VehicleParams(**UNSEEN_VEHICLE)  # a rigid body
    m = UNSEEN_VEHICLE["mass"] / PAPER_VEHICLE.mass
    assert not r.mass_scale[0] <= m <= r.mass_scale[1]


def test_paired_episodes_and_scores(tmp_path: Path) -> None:
    kw = {"noise": "paper-high"}
    a = batch_returns("lqr", kw, episodes=4, seed=5)
    assert batch_returns("lqr", kw, episodes=4, seed=5) == a  # a seed fixes the batch
    assert batch_returns("lqr", kw, episodes=4, seed=6) != a
    table = run_seeds_table(tmp_path, {"sac": [SAC, SAC]}, episodes=4, seed=5, reps=100,
                            scenarios={"default": kw}, progress=False)
    cell = table["scenarios"]["default"]
    best = cell["best_classical"]
    ref = np.mean(cell["classical"][best]["returns"])
    assert cell["classical"]["lqr"]["returns"] == a["returns"]
    assert cell["classical"][best]["score"] == 1.0  # the reference against itself
    runs = cell["methods"]["sac"]["runs"]
    assert runs[0]["returns"] == runs[1]["returns"]  # deterministic policy, same episodes
    score = ref / np.mean(runs[0]["returns"])  # best classical mean cost / agent's
    assert runs[0]["score"] == pytest.approx(score, rel=1e-12)
    iqm = table["summary_by_scenario"]["default"]["sac"]["iqm"]
    assert iqm["value"] == pytest.approx(score) and iqm["lo"] == pytest.approx(score)
    gap = runs[0]["vs_best_classical"]["relative"]
    assert gap == pytest.approx(np.mean(np.subtract(runs[0]["returns"],
                                                    cell["classical"][best]["returns"]))
                                / abs(ref))
    on_disk = json.loads((tmp_path / "seeds.json").read_text())
    assert on_disk["summary"]["methods"]["sac"]["runs"] == {"default": 2}
    assert "| default |" in (tmp_path / "seeds.md").read_text()
    assert (tmp_path / "seeds.png").read_bytes()[:4] == b"\x89PNG"
