"""``auv-gym simulate`` (SPEC §5): JSON schema, agreement with the library, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_gym import cli
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import simulate
from auv_gym.noise import PAPER_HIGH, PAPER_LOW, AdditiveNoise

BASE = ["simulate", "--paths", "400", "--times", "0,0.5,2.25", "--seed", "3"]


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_json_schema_and_agreement_with_the_library(
        capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(capsys, [*BASE, "--scheme", "sra", "--json"])
    assert rc == 0, err
    assert out.count("\n") == 1
    obj = json.loads(out)
    assert set(obj) == {"times", "mean", "cov", "paths"}
    assert obj["times"] == [0.0, 0.5, 2.25]
    assert obj["paths"] == 400
    mean, cov = np.array(obj["mean"]), np.array(obj["cov"])
    assert mean.shape == (3, 6) and cov.shape == (3, 6, 6)
    np.testing.assert_array_equal(mean[0], PAPER_X0)
    np.testing.assert_array_equal(cov[0], 0.0)
    for c in cov[1:]:
        np.testing.assert_array_equal(c, c.T)
        assert np.linalg.eigvalsh(c).min() > 0
    # Defaults of SPEC §5: the paper's vehicle and x0, tau = 0, gamma = paper-low.
    lib = simulate(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, np.zeros(6), [0, 0.5, 2.25], 400,
                   dt=0.01, scheme="sra", seed=3)
    np.testing.assert_array_equal(mean, lib.mean)
    np.testing.assert_array_equal(cov, lib.cov)
    # Same seed, same output, to the last digit.
    assert _run(capsys, [*BASE, "--scheme", "sra", "--json"])[1] == out


def test_cli_statistics_satisfy_the_speed_identity(capsys: pytest.CaptureFixture[str]) -> None:
    """E|v|² = |v0|² + (g1²+g2²+g3²) t (SPEC §1) from the printed mean and covariance,
    within 4 SE; SE from the Gaussian variance of |v|²: 2 tr(Σ²) + 4 μᵀΣμ."""
    g = (0.05, 0.04, 0.05, 0.01, 0.01, 0.01)
    n = 6000
    rc, out, err = _run(capsys, ["simulate", "--paths", str(n), "--times", "3",
                                 "--gamma", ",".join(map(str, g)), "--scheme", "sra",
                                 "--seed", "11", "--json"])
    assert rc == 0, err
    obj = json.loads(out)
    mu, S = np.array(obj["mean"][0])[:3], np.array(obj["cov"][0])[:3, :3]
    ev2 = mu @ mu + (n - 1) / n * np.trace(S)
    exact = PAPER_X0[:3] @ PAPER_X0[:3] + (g[0] ** 2 + g[1] ** 2 + g[2] ** 2) * 3.0
    se = np.sqrt((2 * np.trace(S @ S) + 4 * mu @ S @ mu) / n)
    assert abs(ev2 - exact) <= 4 * se
    assert (exact - PAPER_X0[:3] @ PAPER_X0[:3]) > 10 * se  # the test has power


def test_table_without_json_and_numpy_backend(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(capsys, [*BASE, "--gamma", "paper-high", "--backend", "numpy",
                                 "--dt", "0.02"])
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert lines[0].startswith("Monte Carlo (em, dt = 0.02 s, 400 paths, seed = 3, numpy)")
    assert "0.004,0.002,0.004,0.001,0.001,0.0008" in lines[0]
    assert len(lines) == 2 + 3
    assert "sd(vx)" in lines[1]


def test_progress_bar_goes_to_stderr_only(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(capsys, [*BASE, "--progress", "--json"])
    assert rc == 0
    assert set(json.loads(out)) == {"times", "mean", "cov", "paths"}
    assert "path" in err  # tqdm's bar (unit "path")


def test_custom_model_options_reach_the_simulation(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["simulate", "--paths", "50", "--times", "0.7", "--seed", "1", "--mass", "50",
            "--inertia", "2,3,4", "--x0", "0.1,0,0,0,0,0.5", "--force", "1,0,0,0,0,0.2",
            "--gamma", "0.01,0.01,0.01,0.002,0.002,0.002", "--dt", "0.005", "--json"]
    rc, out, err = _run(capsys, argv)
    assert rc == 0, err
    from auv_gym.dynamics import VehicleParams

    lib = simulate(VehicleParams(50.0, 2.0, 3.0, 4.0),
                   AdditiveNoise((0.01, 0.01, 0.01, 0.002, 0.002, 0.002)),
                   np.array([0.1, 0, 0, 0, 0, 0.5]), np.array([1.0, 0, 0, 0, 0, 0.2]),
                   [0.7], 50, dt=0.005, seed=1)
    np.testing.assert_array_equal(np.array(json.loads(out)["mean"]), lib.mean)


@pytest.mark.parametrize(("extra", "option"), [
    (["--mass", "-1"], "--mass"),
    (["--mass", "1,2"], "--mass"),
    (["--inertia", "5,5"], "--inertia"),
    (["--inertia", "-5,5,5"], "--inertia"),
    (["--inertia", "1,1,5"], "--inertia"),  # triangle inequality
    (["--x0", "1,2,3"], "--x0"),
    (["--x0", "nan,0,0,0,0,0"], "--x0"),
    (["--force", "1,2,3,4,5,inf"], "--force"),
    (["--gamma", "0.1,0.1,0.1,0.1,0.1,-0.1"], "--gamma"),
    (["--gamma", "paper-medium"], "--gamma"),
    (["--times", "-1,2"], "--times"),
    (["--times", "2,1"], "--times"),
    (["--times", "1,nan"], "--times"),
    (["--paths", "1"], "--paths"),
    (["--paths", "0"], "--paths"),
    (["--paths", "many"], "--paths"),
    (["--dt", "0"], "--dt"),
    (["--dt", "-0.1"], "--dt"),
    (["--dt", "inf"], "--dt"),
    (["--seed", "-4"], "--seed"),
    (["--seed", "1.5"], "--seed"),
    (["--scheme", "rk4"], "--scheme"),
])
def test_bad_input_exits_2_with_one_line_naming_the_option(
        capsys: pytest.CaptureFixture[str], extra: list[str], option: str) -> None:
    argv = ["simulate", "--paths", "10", "--times", "1", "--seed", "0", "--json"]
    # later occurrences of an option override earlier ones
    rc, out, err = _run(capsys, argv + extra)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and option in err, err


def test_divergence_is_reported_as_a_dt_error(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(capsys, ["simulate", "--paths", "2", "--times", "60", "--dt", "0.5",
                                 "--inertia", "1,2,2.5", "--x0", "50,50,50,50,50,50",
                                 "--json"])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "--dt" in err


def test_console_script(tmp_path: Path) -> None:
    exe = Path(sys.executable).parent / "auv-gym"
    res = subprocess.run([str(exe), *BASE, "--gamma", "paper-high", "--json"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    obj = json.loads(res.stdout)
    lib = simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [0, 0.5, 2.25], 400,
                   seed=3)
    np.testing.assert_array_equal(np.array(obj["cov"]), lib.cov)
    assert res.stderr == ""  # not a terminal: no progress bar
    bad = subprocess.run([str(exe), "simulate", "--paths", "1", "--times", "1"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and "--paths" in bad.stderr
