"""Reproduction of section 4 (SPEC §4): tables, figures, report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv_gym import paper
from auv_gym.dynamics import PAPER_X0
from auv_gym.noise import PAPER_HIGH, PAPER_LOW


@pytest.fixture(scope="module")
def rep():
    # Small but statistically meaningful: 4000 paths, coarse SRA step (order 1.5).
    return paper.reproduce(n_paths=4000, dt=0.05, scheme="sra", seed=7)


def test_transcribed_tables_are_consistent_with_erratum_4():
    # Table 3's second column is the second set: it scales as g² (×100) like tables 1-2.
    for i in range(3):
        low = np.array(paper.PAPER_TABLES["paper-low"][i][1:4])
        high = np.array(paper.PAPER_TABLES["paper-high"][i][1:4])
        np.testing.assert_allclose(high / low, 100.0, rtol=0.15)


def test_predictor_agrees_with_monte_carlo_where_the_closure_holds(rep):
    rows = paper.table_rows(rep)
    assert len(rows) == 3 * 2 * len(paper.PAPER_TIMES)
    # The closure holds for eq. (9) at all times and for eq. (10) up to 50 s; with eq. (10)
    # at 75-100 s it departs by ~8% (reported, see test below and report.md).
    z = [r["predictor_minus_mc_in_se"] for r in rows
         if r["predictor_minus_mc_in_se"] is not None
         and (r["noise"] == "paper-low" or r["time"] <= 50.0)]
    assert len(z) == 3 * 4 + 3 * 2
    # 18 roughly standard-normal scores: all within 4.5 sigma (family-wise ~1e-4 false alarm).
    assert max(abs(v) for v in z) < 4.5


def test_report_lists_every_entry_beyond_three_se(rep, tmp_path):
    rows = paper.table_rows(rep)
    report = paper.report_markdown(rep, [])
    off = [r for r in rows if r["predictor_minus_mc_in_se"] is not None
           and abs(r["predictor_minus_mc_in_se"]) > paper.Z_DEPARTURE]
    assert f"{len(off)} entries exceed" in report
    for r in off:
        assert f"{r['entry']}, {r['noise']}, t = {r['time']:g} s: predictor" in report


def test_total_speed_variance_identity(rep):
    # SPEC §1: E|v|^2 = |v0|^2 + (g1²+g2²+g3²) t for tau = 0, for predictor and MC alike.
    for name, noise in (("paper-low", PAPER_LOW), ("paper-high", PAPER_HIGH)):
        res = rep.sets[name]
        t = np.asarray(paper.PAPER_TIMES)
        expected = PAPER_X0[:3] @ PAPER_X0[:3] + sum(g * g for g in noise.gamma[:3]) * t
        pred = np.sum(res.predictor_mean[:, :3] ** 2, 1) + np.trace(
            res.predictor_cov[:, :3, :3], axis1=1, axis2=2)
        np.testing.assert_allclose(pred, expected, rtol=1e-8)
        mc = np.sum(res.mc_mean[:, :3] ** 2, 1) + np.trace(res.mc_cov[:, :3, :3], axis1=1,
                                                           axis2=2)
        # MC error of the E|v|^2 estimate: Var|v|^2 = 2 tr(C²) + 4 mᵀ C m for Gaussian v.
        c, m = res.mc_cov[:, :3, :3], res.mc_mean[:, :3]
        var = 2 * np.einsum("tij,tji->t", c, c) + 4 * np.einsum("ti,tij,tj->t", m, c, m)
        se = np.sqrt(var / 4000)
        assert np.all(np.abs(mc - expected) <= 5 * se + 1e-15)


def test_write_all(rep, tmp_path):
    files = paper.write_all(rep, tmp_path / "out")
    for i, name in enumerate(("vx", "vy", "vz", "p", "q", "r")):
        png = tmp_path / "out" / f"figure{i + 3}_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = files["report"].read_text()
    assert "tau = 0" in report and "Table 3" in report and "erratum" in report
    payload = json.loads(files["tables_json"].read_text())
    assert payload["settings"]["n_paths"] == 4000
    assert {r["entry"] for r in payload["rows"]} == {"P11", "P22", "P33"}


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_paths"):
        paper.reproduce(n_paths=1)
    with pytest.raises(ValueError, match="t_end"):
        paper.reproduce(n_paths=10, t_end=50.0)


def test_recordings_replay_the_figures(rep, tmp_path):
    from auv_gym import rerun_log as rl

    files = paper.write_all(rep, tmp_path)
    for name in ("paper-low", "paper-high"):
        path = files[name]
        ok, out = rl.verify(path)
        assert ok, out
        reader = rl.RecordingReader(path)
        assert reader.views(), "the simulation blueprint is saved with the recording"
        res = rep.sets[name]
        t, vx = reader.scalars("state/v/vx", timeline=rl.TIMELINE_TIME)
        assert len(t) == len(rep.path_times)
        np.testing.assert_array_equal(vx, rep.noise_free[:, 0])
        _, upper = reader.scalars("predict/v/vz/upper", timeline=rl.TIMELINE_TIME)
        np.testing.assert_allclose(
            upper, res.grid_pred_mean[:, 2] + 3 * np.sqrt(res.grid_pred_cov[:, 2, 2]),
            rtol=1e-12)
        _, mc = reader.scalars("mc/omega/r/mean", timeline=rl.TIMELINE_TIME)
        np.testing.assert_array_equal(mc, res.grid_mc_mean[:, 5])
        _, path0 = reader.scalars("mc/paths/v/vy/0", timeline=rl.TIMELINE_TIME)
        np.testing.assert_array_equal(path0, res.sample_path[:, 1])


def test_cli_rejects_an_unusable_out_before_computing(tmp_path, capsys):
    from auv_gym.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("x")
    for out in (str(blocker), str(blocker / "sub")):
        assert main(["paper", "--out", out, "--paths", "2"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--out" in err[0]


def test_exact_column_against_monte_carlo_and_closure(rep):
    """The "exact (Fokker–Planck)" column (SPEC §8): Monte Carlo agrees with it within its
    SE everywhere (including eq. 10 at 75–100 s, where the closure does not), and the
    report states the closure's error against it."""
    rows = paper.table_rows(rep)
    scored = [r for r in rows if r["mc_minus_exact_in_se"] is not None]
    assert len(scored) == 3 * 2 * 4
    assert max(abs(r["mc_minus_exact_in_se"]) for r in scored) < 4.5
    (p22,) = [r for r in rows if r["entry"] == "P22" and r["noise"] == "paper-high"
              and r["time"] == 100.0]
    assert -0.095 < p22["predictor_over_exact"] - 1.0 < -0.075  # the issue's −8.4%
    assert all(r["exact_error"] < 1e-3 * r["exact"] for r in scored)
    report = paper.report_markdown(rep, [])
    assert "Closure vs the exact solution" in report
    assert "exact (Fokker–Planck)" in paper.tables_markdown(rep)
