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


def test_merge_and_json_round_trip() -> None:
    """Scales are independent solves: merging two maps equals the map over both."""
    hz = np.array([10.0, 100.0])
    rng = np.random.default_rng(3)

    def part(scales):
        n = len(scales)
        err = rng.uniform(1e-4, 0.2, size=(n, 2, 7))
        err[0, 1, 2] = np.nan
        return closure_map.ClosureMap(np.array(scales), hz, err, err * 1e-3,
                                      np.isfinite(err).all(axis=2), {f"{scales[0]:g}": "x"})

    a, b = part([1.0, 5.0]), part([0.3])
    m = closure_map.merge([a, b])
    np.testing.assert_array_equal(m.scales, [0.3, 1.0, 5.0])
    np.testing.assert_array_equal(m.error[1:], a.error)
    np.testing.assert_array_equal(m.error[0], b.error[0])
    assert not m.resolved[1, 1] and set(m.notes) == {"1", "0.3"}
    back = closure_map.from_json(json.loads(json.dumps(closure_map.to_json(m),
                                                       allow_nan=False)))
    np.testing.assert_array_equal(back.error, m.error)
    np.testing.assert_array_equal(back.resolved, m.resolved)
