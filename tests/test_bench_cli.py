"""``auv-gym bench estimators``: the JSON rows, the files of --out, the Rerun recording read
back against an independent recomputation, the results the issue asks for, bad input.

The oracles are the library's own building blocks run directly (simulate_truth with the same
seed, run_filter/run_estimator, evaluate), which tests/test_estimators.py checks against
eq. 5, filterpy's textbook update and χ² laws; here they show that the command reports
exactly those numbers. The consistency and accuracy assertions use the setting where
tests/test_estimators.py shows they hold (N = 20, 4 s, seed 2024).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _est_runs import shared_runs, shared_truths

from auv_gym import rerun_log as rl
from auv_gym.cli import main
from auv_gym.dynamics import STATE_NAMES
from auv_gym.estimators import (
    chi2_bounds,
    evaluate,
    make_estimator,
    nees,
    run_estimator,
    run_filter,
    simulate_truth,
)
from auv_gym.estimators.report import (
    BENCH_SCENARIOS,
    ROW_KEYS,
    bench_scenario,
    run_closure,
)
from auv_gym.estimators.runner import run_open_loop
from auv_gym.estimators.timing import ukf_speedup
from auv_gym.estimators.truth import default_t_min

ISSUE_KEYS = {"scenario", "estimator", "rmse", "rmse_linear", "rmse_angular", "anees",
              "anees_bounds",
              "frac_in_bounds", "anis", "us_per_predict", "us_per_update"}
SMALL = ["--runs", "3", "--seed", "7", "--t-end", "1", "--scenario", "paper-high",
         "--scenario", "gyro-only", "--estimators", "predictor,ekf2,ukf", "--mc-paths", "300",
         "--closure-times", "2", "--ukf-steps", "2", "--ukf-repeats", "1"]


def run_cli(capsys, argv):
    rc = main(["bench", "estimators", *argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """One small run through the CLI with --json and --out (computed once)."""
    out_dir = tmp_path_factory.mktemp("bench") / "out"
    with pytest.MonkeyPatch.context() as mp:
        import io
        import sys

        buf = io.StringIO()
        mp.setattr(sys, "stdout", buf)
        rc = main(["bench", "estimators", *SMALL, "--json", "--out", str(out_dir)])
    return rc, json.loads(buf.getvalue()), out_dir


@pytest.fixture(scope="module")
def truth_small():
    sc = bench_scenario("paper-high").replace(t_end=1.0)
    return simulate_truth(sc, 3, seed=7)


def test_json_rows_have_the_issue_keys_and_one_row_per_pair(small):
    rc, doc, _ = small
    assert rc == 0
    assert set(doc) == {"rows", "paired", "per_run", "predictor_check", "closure_check",
                        "ukf_speedup", "settings"}
    # Per-run scores: the pooled RMSE² is their mean (every run has the same times).
    for r, pr in zip(doc["rows"], doc["per_run"]):
        assert (pr["scenario"], pr["estimator"]) == (r["scenario"], r["estimator"])
        assert len(pr["nees"]) == 3
        assert np.mean(pr["mse_linear"]) == pytest.approx(r["rmse_linear"] ** 2)
        assert np.mean(pr["nees"]) == pytest.approx(r["anees"])
    # Paired: ukf against ekf2 (the predictor is open-loop), three scores per scenario.
    assert [(d["scenario"], d["a"], d["b"], d["score"]) for d in doc["paired"]] == [
        (s, "ukf", "ekf2", k) for s in ("paper-high", "gyro-only")
        for k in ("mse_linear", "mse_angular", "nees")]
    pairs = [(r["scenario"], r["estimator"]) for r in doc["rows"]]
    assert pairs == [(s, e) for s in ("paper-high", "gyro-only")
                     for e in ("predictor", "ekf2", "ukf")]
    for r in doc["rows"]:
        assert ISSUE_KEYS <= set(r) and set(r) == set(ROW_KEYS)
        assert list(r["rmse"]) == list(STATE_NAMES)
        lo, hi = r["anees_bounds"]
        assert (lo, hi) == pytest.approx(chi2_bounds(6, 3))
        assert 0.0 <= r["frac_in_bounds"] <= 1.0
        assert r["us_per_predict"] > 0 and r["us_per_update"] > 0
    gyro_only = [r for r in doc["rows"] if r["scenario"] == "gyro-only"]
    assert all(set(r["anis"]) == {"gyro"} for r in gyro_only)
    assert doc["settings"]["runs"] == 3 and doc["settings"]["seed"] == 7
    assert doc["settings"]["command"].startswith("auv-gym bench estimators --runs 3")
    # gyro-only has paper-high's model and prior: one Monte Carlo check serves both.
    assert [c["scenario"] for c in doc["predictor_check"]] == ["paper-high"]
    assert [c["scenario"] for c in doc["closure_check"]] == ["paper-high"]
    sp = doc["ukf_speedup"]
    assert sp["max_abs_diff_x"] == 0.0 and sp["max_abs_diff_P"] == 0.0 and sp["speedup"] > 0


def test_rows_equal_the_library_on_the_same_truth(small, truth_small):
    _, doc, _ = small
    truth = truth_small
    sc = truth.scenario
    rows = {r["estimator"]: r for r in doc["rows"] if r["scenario"] == "paper-high"}
    for name in ("ekf2", "ukf", "predictor"):
        # The predictor the slow way: a full run per truth run (the command runs it once).
        # The default scoring window starts after the first full set of readings (0.2 s:
        # the first DVL reading).
        assert r_tmin(rows[name]) == pytest.approx(0.2)
        m = evaluate(run_estimator(make_estimator(name, sc), truth), truth, t_min=0.2)
        r = rows[name]
        np.testing.assert_allclose([r["rmse"][s] for s in STATE_NAMES], m.rmse, rtol=1e-12)
        assert r["rmse_linear"] == pytest.approx(m.rmse_linear, rel=1e-12)
        assert r["rmse_angular"] == pytest.approx(m.rmse_angular, rel=1e-12)
        assert r["anees"] == pytest.approx(m.nees.mean, rel=1e-9)
        assert r["frac_in_bounds"] == m.nees.fraction_inside
        for s, c in m.nis.items():
            assert r["anis"][s] == pytest.approx(c.mean, rel=1e-9)
            assert r["anis_frac_in_bounds"][s] == c.fraction_inside
        assert r["log_likelihood"] == pytest.approx(m.log_likelihood, rel=1e-9)


def r_tmin(row):
    return row["t_min"]


def test_open_loop_runner_equals_the_full_runner(truth_small):
    truth = truth_small
    pred = make_estimator("predictor", truth.scenario)
    a, b = run_open_loop(pred, truth), run_estimator(pred, truth)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.P, b.P, rtol=0, atol=1e-18)
    for s in b.nis:
        np.testing.assert_allclose(a.nis[s], b.nis[s], rtol=1e-10)
        np.testing.assert_allclose(a.log_likelihood[s], b.log_likelihood[s], rtol=1e-10)
    # A filter changes its belief at an update: the open-loop shortcut refuses it.
    with pytest.raises(ValueError, match="not open-loop"):
        run_open_loop(make_estimator("ekf2", truth.scenario), truth)


def test_out_dir_has_table_json_plots_and_recordings(small):
    _, doc, out = small
    assert json.loads((out / "results.json").read_text()) == doc
    table = (out / "table.md").read_text()
    body = [ln for ln in table.splitlines() if ln.startswith("| paper-high | ")
            or ln.startswith("| gyro-only | ")]
    # 6 benchmark rows, 2 paired rows (ukf vs ekf2), then 3 check rows (paper-high), 1
    # closure row (paper-high) and its row against the exact Fokker-Planck moments.
    assert len(body) == 6 + 2 + 3 + 1 + 1
    assert "### Paired differences (same truth runs)" in table
    assert "Against the exact moments of the Fokker–Planck equation" in table
    assert doc["closure_check"][0]["exact"]["resolved"] == [True]
    assert "UKF predict" in table and doc["settings"]["command"] in table
    for name in ("paper-high", "gyro-only"):
        for kind in ("rmse", "anees"):
            png = out / f"{name}-{kind}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        ok, msg = rl.verify(out / f"{name}.rrd")
        assert ok, msg


def test_recording_reads_back_as_run_0(small, truth_small):
    _, _, out = small
    truth = truth_small
    sc = truth.scenario
    r = rl.RecordingReader(out / "paper-high.rrd")
    ents = r.entity_paths()
    T = truth.times.size
    for i in range(len(STATE_NAMES)):
        t, v = r.scalars(rl.state_entity(i), "sim_time")
        assert t.size == T
        np.testing.assert_allclose(t, truth.times, atol=1e-9)
        np.testing.assert_array_equal(v, truth.states[0, :, i])
    for name in ("predictor", "ekf2", "ukf"):
        run = run_filter(make_estimator(name, sc), truth.times, truth.run_measurements(0),
                         sc.sensors, truth.x0_mean, truth.P0)
        for i in range(6):
            base = rl.state_entity(i, rl.estimate_root(name))
            assert {f"{base}/mean", f"{base}/lower", f"{base}/upper"} <= ents
            _, m = r.scalars(f"{base}/mean", "sim_time")
            _, up = r.scalars(f"{base}/upper", "sim_time")
            assert m.size == T
            np.testing.assert_allclose(m, run.x[:, i], rtol=0, atol=1e-15)
            np.testing.assert_allclose(up - m, 3 * np.sqrt(run.P[:, i, i]), rtol=1e-9)
        t, ne = r.scalars(f"nees/{name}/value", "sim_time")
        assert t.size == T
        np.testing.assert_allclose(ne, nees(run.x, run.P, truth.states[0]), rtol=1e-9)
        _, lo = r.scalars("nees/bounds/lower", "sim_time")  # logged once
        np.testing.assert_allclose(lo, chi2_bounds(6, 1)[0])
        # NIS of both sensors (both 3-D) at their update instants.
        tn, _ = r.scalars(f"nis/{name}/value", "sim_time")
        assert tn.size == sum(v.size for v in run.nis.values())
    views = {v["name"] for v in r.views()}
    assert {"NEES", "NIS"} <= views


@pytest.fixture(scope="module")
def consistency_run():
    """paper-low and paper-high, N = 20 runs of 4 s (seed 2024), scored as the command
    scores them (from the default t_min, the rows' keys): the runs are computed once per
    session and shared with tests/test_estimators.py (tests/_est_runs.py); that the
    command reports exactly the library's numbers on the same truth is
    test_rows_equal_the_library_on_the_same_truth."""
    truths = shared_truths()
    out = {}
    for (sc_name, est), runs in shared_runs().items():
        truth = truths[sc_name]
        d = evaluate(runs, truth, t_min=default_t_min(truth.sensors)).as_dict()
        out[sc_name, est] = {**d, "anees": d["anees"]["mean"],
                             "anees_bounds": d["anees"]["bounds"],
                             "frac_in_bounds": d["anees"]["fraction_inside"]}
    return out


@pytest.mark.parametrize("sc_name", ["paper-low", "paper-high"])
@pytest.mark.parametrize("est", ["ekf2", "ukf"])
def test_filters_consistent_and_far_better_than_predictor(consistency_run, sc_name, est):
    f, p = consistency_run[sc_name, est], consistency_run[sc_name, "predictor"]
    lo, hi = f["anees_bounds"]
    assert (lo, hi) == pytest.approx(chi2_bounds(6, 20))
    assert lo < f["anees"] < hi
    # The share of (strongly correlated) time steps inside: a majority (see
    # tests/test_estimators.py::test_filters_are_consistent for why not 95%).
    assert f["frac_in_bounds"] >= 0.6
    assert f["rmse_linear"] < p["rmse_linear"] / 4
    assert f["rmse_angular"] < p["rmse_angular"] / 4
    assert all(f["rmse"][s] < p["rmse"][s] / 3 for s in STATE_NAMES)
    assert f["repairs"] == 0 and f["failures"] == 0


def test_closure_holds_at_low_noise_and_departs_at_rough_sea():
    # The paper's section 4 setting (x0 known, P0 = 0, tau = 0) to 100 s, M paths. At
    # paper-low the law stays Gaussian: mean errors are within 4.5 standard errors and
    # variances within 4.5 times their sampling error sqrt(2/M) (12 values each). Ten times
    # paper-high the closure's mean is off by about 0.1 σ at 100 s, i.e. 0.1 √(2M) ≈ 9
    # standard errors with 2M paths (8.4 measured): beyond what the low-noise case shows,
    # with margin (at M paths, 6 expected, one seed of the kernel's streams gave 4.8).
    M = 4000
    # (exact=False: the comparison with the exact moments is
    # tests/test_estimators_exact.py::test_long_horizon_closure_check_against_the_exact_solution)
    low = run_closure(bench_scenario("paper-low"), [50.0, 100.0], n_paths=M, dt=0.02, seed=3,
                      exact=False)
    assert np.max(np.abs(low.check.mean_z)) < 4.5
    assert np.max(np.abs(low.check.rel_var_error)) < 4.5 * math.sqrt(2 / M)
    assert np.all((low.check.nees > low.check.nees_lower)
                  & (low.check.nees < low.check.nees_upper))
    rough = run_closure(bench_scenario("rough-sea"), [100.0], n_paths=2 * M, dt=0.02, seed=3,
                        exact=False)
    assert np.max(np.abs(rough.check.mean_z)) > 5.0


def test_ukf_speedup_compares_the_same_model():
    sp = ukf_speedup(bench_scenario("force-proportional"), steps=2, repeats=1, clock="cpu")
    assert sp["max_abs_diff_x"] == 0.0 and sp["max_abs_diff_P"] == 0.0
    assert sp["sigma_points"] == 13 and sp["speedup"] > 0
    with pytest.raises(ValueError, match="steps"):
        ukf_speedup(bench_scenario("force-proportional"), steps=0)
    with pytest.raises(ValueError, match="clock"):
        ukf_speedup(bench_scenario("force-proportional"), clock="sundial")


def test_scenarios_have_one_spelling():
    assert bench_scenario("force-proportional").noise.kind == "force-proportional"
    with pytest.raises(ValueError, match="renamed 'force-proportional'"):
        bench_scenario("thrust")
    assert bench_scenario("dvl-only").sensors.names == ("dvl",)
    assert bench_scenario("gyro-only").sensors.names == ("gyro",)
    assert bench_scenario("gyro-only").noise == bench_scenario("paper-high").noise
    assert list(BENCH_SCENARIOS)[:6] == ["paper-low", "paper-high", "rough-sea",
                                         "force-proportional",
                                         "dvl-only", "gyro-only"]  # the easy ones kept
    assert {"dvl-gaps", "tumble", "dvl-outliers"} <= set(BENCH_SCENARIOS)
    with pytest.raises(ValueError, match="unknown scenario"):
        bench_scenario("calm")


@pytest.mark.parametrize("argv, option", [
    (["--scenario", "calm"], "--scenario"),
    (["--scenario", "thrust"], "renamed 'force-proportional'"),
    (["--scenario", "paper-low,"], "--scenario"),
    (["--estimators", "kalman"], "--estimators"),
    (["--runs", "1"], "--runs"),
    (["--runs", "ten"], "--runs"),
    (["--seed", "-1"], "--seed"),
    (["--t-end", "0"], "--t-end"),
    (["--t-end", "1,2"], "--t-end"),
    (["--t-min", "-1"], "--t-min"),
    (["--t-min", "20"], "--t-min"),
    (["--mc-dt", "0.01,0.02"], "--mc-dt"),
    (["--estimators", "nosuchmodule:Filter"], "--estimators"),
    (["--estimators", "math:pi"], "--estimators"),
    (["--ref-particles", "5"], "--ref-particles"),
    (["--smc-particles", "5"], "--smc-particles"),
    (["--enkf-inflation", "0.5"], "--enkf-inflation"),
    (["--mc-paths", "1"], "--mc-paths"),
    (["--closure-times", "0,50"], "--closure-times"),
    (["--enkf-members", "3"], "--enkf-members"),
    (["--clock", "sundial"], "--clock"),
])
def test_bad_input_exits_2_naming_the_option(capsys, argv, option):
    rc, out, err = run_cli(capsys, argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and option in err


def test_smc_particles_reach_the_smc(capsys):
    # --smc-particles is the smc's particle count: the CLI's row equals the library's
    # smc with that count and the benchmark's seed for it, on the same truth runs.
    from auv_gym.estimators.bench import estimator_seed, run_seed

    rc, out, err = run_cli(capsys, ["--runs", "2", "--seed", "3", "--t-end", "0.4",
                                    "--scenario", "dvl-only", "--estimators", "smc",
                                    "--smc-particles", "40", "--mc-paths", "0",
                                    "--closure-times", "none", "--ukf-steps", "0", "--json"])
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["settings"]["smc_particles"] == 40
    sc = bench_scenario("dvl-only").replace(t_end=0.4)
    truth = simulate_truth(sc, 2, seed=3)
    base = estimator_seed(3, "smc")
    mse = []
    for r in range(2):
        est = make_estimator("smc", sc, n_particles=40, seed=run_seed(base, r))
        assert est.n == 40
        runs = run_estimator(est, truth.subset([r]))
        m = evaluate(runs, truth.subset([r]), t_min=doc["rows"][0]["t_min"])
        mse.append(m.rmse_linear ** 2)
    assert math.isclose(doc["rows"][0]["rmse_linear"], math.sqrt(np.mean(mse)), rel_tol=1e-9)


def test_help_lists_the_registries(capsys, monkeypatch):
    from auv_gym.estimators.registry import ESTIMATORS

    monkeypatch.setenv("COLUMNS", "10000")  # argparse would break names at their hyphens
    with pytest.raises(SystemExit) as exc:
        main(["bench", "estimators", "--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    flat = " ".join(out.split())
    for name in (*ESTIMATORS, *BENCH_SCENARIOS):
        assert name in flat
    assert "10% DVL outliers" in flat


def test_unwritable_out_exits_2_before_any_work(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, out, err = run_cli(capsys, ["--out", str(blocker / "sub")])
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--out" in err
    rc, out, err = run_cli(capsys, ["--out", str(blocker)])
    assert rc == 2 and out == "" and "--out" in err and "not a folder" in err
    mine = tmp_path / "mine"  # a folder of the user's own files is refused, not wiped
    mine.mkdir()
    (mine / "thesis.tex").write_text("x")
    rc, out, err = run_cli(capsys, ["--out", str(mine)])
    assert rc == 2 and out == "" and "--out" in err and (mine / "thesis.tex").exists()
