"""The closure-error map (auv_gym.closure_map, ``auv-gym closure-map``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_gym import closure_map
from auv_gym.cli import main


@pytest.mark.slow
def test_map_cells_and_files(tmp_path) -> None:
    cm = closure_map.compute(scales=[1.0], horizons=[10.0, 100.0], degree=6)
    assert cm.resolved.all()
    # eq. (10) at 100 s: the closure's P22 is 8.4% low (issue 11's independent RBMC)
    assert 0.075 < cm.error[0, 1, 1] < 0.095
    assert cm.error[:, 0, :6].max() < 0.01  # 10 s: within 1%
    assert closure_map.first_crossings(cm, 0.01)[1.0] == 100.0
    files = closure_map.write(cm, tmp_path / "map")
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    payload = json.loads(files["json"].read_text())
    np.testing.assert_allclose(payload["error"][0][1][1], cm.error[0, 1, 1])
    assert "passes 1% at" in files["md"].read_text()


def test_cli_refuses_a_foreign_folder_before_computing(tmp_path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("not auv_gym's")
    assert main(["closure-map", "--out", str(out), "--scales", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--out" in err
    assert main(["closure-map", "--out", str(tmp_path / "x"), "--scales", "-1"]) == 2
    assert "--scales" in capsys.readouterr().err
