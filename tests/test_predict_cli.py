"""``auv-gym predict`` and ``auv-gym derive`` (SPEC §5), run in-process."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

import auv_gym.cli as cli
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, VehicleParams
from auv_gym.moments import predict
from auv_gym.noise import PAPER_HIGH, PAPER_LOW, AdditiveNoise


@pytest.fixture(autouse=True)
def _available_commands(monkeypatch: pytest.MonkeyPatch) -> None:
    # cli imports every module in COMMANDS; keep those that exist so that these tests
    # do not depend on commands still being written (the full tuple once all exist).
    present = tuple(n for n in cli.COMMANDS
                    if importlib.util.find_spec(f"auv_gym.commands.{n}") is not None)
    assert "predict" in present and "derive" in present
    monkeypatch.setattr(cli, "COMMANDS", present)


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_predict_json_schema_and_values(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(capsys, "predict", "--gamma", "paper-high",
                        "--times", "0,25,50,75,100", "--json")
    assert rc == 0 and err == ""
    assert out.endswith("\n") and out.count("\n") == 1  # exactly one JSON object
    obj = json.loads(out)
    assert set(obj) == {"times", "mean", "cov"}
    assert obj["times"] == [0.0, 25.0, 50.0, 75.0, 100.0]
    mean, cov = np.array(obj["mean"]), np.array(obj["cov"])
    assert mean.shape == (5, 6) and cov.shape == (5, 6, 6)
    ref = predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), obj["times"])
    np.testing.assert_array_equal(mean, ref.mean)
    np.testing.assert_array_equal(cov, ref.cov)
    np.testing.assert_array_equal(mean[0], PAPER_X0)
    assert np.all(cov[0] == 0) and np.all(np.diagonal(cov[1:], axis1=1, axis2=2) > 0)


def test_predict_model_options_reach_the_predictor(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(capsys, "predict", "--mass", "50", "--inertia", "2,3,4",
                      "--x0", "0.1,0,0,0.2,0.1,-0.1", "--force", "1,0,0,0,0.01,0",
                      "--gamma", "1e-3,1e-3,1e-3,1e-4,1e-4,1e-4", "--times", "10,20",
                      "--json")
    assert rc == 0
    obj = json.loads(out)
    ref = predict(VehicleParams(50.0, 2.0, 3.0, 4.0),
                  AdditiveNoise((1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4)),
                  [0.1, 0, 0, 0.2, 0.1, -0.1], [1, 0, 0, 0, 0.01, 0], [10.0, 20.0])
    np.testing.assert_array_equal(np.array(obj["mean"]), ref.mean)
    np.testing.assert_array_equal(np.array(obj["cov"]), ref.cov)
    # The default is paper-low (eq. 9) and the paper's vehicle and x0.
    rc, out, _ = _run(capsys, "predict", "--times", "30", "--json")
    ref = predict(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, np.zeros(6), [30.0])
    np.testing.assert_array_equal(np.array(json.loads(out)["cov"]), ref.cov)


def test_predict_table(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(capsys, "predict", "--times", "0,50,100")
    assert rc == 0
    lines = out.strip().splitlines()
    assert "Moment predictor" in lines[0]
    assert "<vx>" in lines[1] and "sd(r)" in lines[1]
    assert len(lines) == 5
    ref = predict(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, np.zeros(6), [100.0])
    last = [float(v) for v in lines[-1].split()]
    assert last[0] == 100.0
    np.testing.assert_allclose(last[1:7], ref.mean[0], rtol=1e-4)
    np.testing.assert_allclose(last[7:], ref.std[0], rtol=1e-4)


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--times", "-1,2"], "--times"),
        (["--times", "2,1"], "--times"),
        (["--times", "1,nan"], "--times"),
        (["--times", "1,,2"], "--times"),
        (["--times", "1", "--mass", "-3"], "--mass"),
        (["--times", "1", "--mass", "1,2"], "--mass"),
        (["--times", "1", "--inertia", "1,2"], "--inertia"),
        (["--times", "1", "--inertia", "1,-2,2"], "--inertia"),
        (["--times", "1", "--inertia", "1,1,5"], "--inertia"),  # triangle inequality
        (["--times", "1", "--x0", "1,2,3"], "--x0"),
        (["--times", "1", "--x0", "0,0,0,0,0,inf"], "--x0"),
        (["--times", "1", "--force", "1,2,3,4,5,6,7"], "--force"),
        (["--times", "1", "--gamma=-1,0,0,0,0,0"], "--gamma"),
        (["--times", "1", "--gamma", "1,2,3"], "--gamma"),
        (["--times", "1", "--gamma", "paper-medium"], "--gamma"),
        ([], "--times"),
    ],
)
def test_predict_bad_input_exits_2_naming_the_option(
    capsys: pytest.CaptureFixture[str], argv: list[str], option: str
) -> None:
    rc, out, err = _run(capsys, "predict", *argv)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and option in err, err


def test_predict_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["predict", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--mass", "--inertia", "--x0", "--force", "--gamma", "--times", "--json"):
        assert opt in out


@pytest.mark.parametrize("argv", [[], *([c.replace("_", "-")] for c in cli.COMMANDS),
                                  ["bench", "estimators"]])
def test_every_help_text_reads_as_written(capsys: pytest.CaptureFixture[str],
                                          argv: list[str]) -> None:
    # argparse %-formats argument help but not descriptions: a "%%" left in either shows.
    with pytest.raises(SystemExit) as exc:
        cli.main([*argv, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: auv-gym") and "%%" not in out and "%(" not in out


def test_derive_prints_the_corrected_equations(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(capsys, "derive")
    assert rc == 0
    assert "d<x6>/dt = N/Iz + (Ix - Iy)/Iz*(<x4>*<x5> + P45)" in out  # erratum 1 corrected
    assert "N/Ix" not in out
    assert sum(ln.strip().startswith("dP") for ln in out.splitlines()) == 21  # full 6×6
    assert "dP44/dt = 2*(Iy - Iz)/Ix*(P45*<x6> + P46*<x5>) + g4^2" in out
    rc, out, _ = _run(capsys, "derive", "--which", "mean")
    assert rc == 0 and "d<x1>/dt" in out and "dP" not in out
    rc, out, _ = _run(capsys, "derive", "--which", "cov", "--latex")
    assert rc == 0 and r"\frac{dP_{12}}{dt}" in out and "d<x1>" not in out
    rc, out, _ = _run(capsys, "derive", "--which", "mean", "--force-proportional")
    assert rc == 0 and "d<x6>/dt = N/Iz" in out


def test_derive_compare_paper_names_the_errata(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = _run(capsys, "derive", "--which", "mean", "--compare-paper")
    assert rc == 0
    assert "A6: DIFFERS: printed has N/Ix where the derivation has N/Iz" in out
    assert "erratum 1" in out and "erratum 2" in out and "erratum 3" in out
    for entry in ("A1", "A5", "B11", "B44", "B66"):
        assert f"{entry}: agrees with the derivation" in out


def test_derive_bad_choice_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = _run(capsys, "derive", "--which", "var")
    assert rc == 2 and "--which" in err and err.count("\n") == 1
