"""``auv-gym predict --method fokker-planck`` (SPEC §5 contract kept) and its recording."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_gym import fokker_planck as fp
from auv_gym import rerun_fp
from auv_gym import rerun_log as rl
from auv_gym.cli import main
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.noise import PAPER_HIGH

ARGS = ["predict", "--gamma", "paper-high", "--times", "0,5,12", "--json"]


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_same_json_keys_and_the_library_numbers(capsys) -> None:
    closure = _json(capsys, ARGS)
    exact = _json(capsys, [*ARGS, "--method", "fokker-planck"])
    assert set(exact) == set(closure) == {"times", "mean", "cov"}
    assert np.shape(exact["cov"]) == np.shape(closure["cov"]) == (3, 6, 6)
    want = fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [0, 5, 12],
                      grid_points=0)
    np.testing.assert_allclose(exact["cov"], want.cov, rtol=1e-12, atol=0)
    # at 12 s the closure still holds to ~1e-4 (an independent solver, eq. 5)
    sd = np.sqrt(np.diagonal(want.cov[-1]))
    rel = np.abs(np.asarray(closure["cov"][-1]) - want.cov[-1]) / np.outer(sd, sd)
    assert rel.max() < 1e-3
    assert exact["cov"][0] == [[0.0] * 6] * 6  # the point start at t = 0


def test_table_and_bad_input(capsys) -> None:
    assert main(["predict", "--gamma", "paper-high", "--times", "3", "--method",
                 "fokker-planck"]) == 0
    assert "Exact moments (Fokker-Planck" in capsys.readouterr().out
    assert main(["predict", "--times", "1", "--method", "exact"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--method" in err
    assert main(["predict", "--times", "2", "--method", "fokker-planck",
                 "--gamma", "1e-3,1e-3,1e-3,1e-3,0,0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--gamma" in err and "singular" in err


@pytest.mark.slow
def test_rerun_recording_holds_exact_bands_and_density(tmp_path, capsys) -> None:
    path = tmp_path / "fp.rrd"
    assert main(["predict", "--gamma", "paper-high", "--times", "0,6", "--method",
                 "fokker-planck", "--rerun", str(path)]) == 0
    capsys.readouterr()
    ok, out = rl.verify(path)
    assert ok, out
    reader = rl.RecordingReader(path)
    assert reader.views()
    t, upper = reader.scalars("fp/v/vy/upper", timeline=rl.TIMELINE_TIME)
    sol = fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), t,
                     error_estimate=False, grid_points=0)
    np.testing.assert_allclose(upper, sol.mean[:, 1] + 3 * sol.std[:, 1], rtol=1e-9)
    assert {rerun_fp.DENSITY_OMEGA, rerun_fp.DENSITY_V} <= reader.entity_paths()
    assert reader.num_rows(rerun_fp.DENSITY_OMEGA, timeline=rl.TIMELINE_TIME) >= 10
    assert "predict/v/vy/upper" in reader.entity_paths()
