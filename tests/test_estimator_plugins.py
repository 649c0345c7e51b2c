"""User estimators and scenarios: the README's own-filter example run as written, plug-ins by
module path and entry point, factories and instances, scenario files, sensors with gaps and
outliers, independent seed streams, and Stone Soup's UKF as a peer on the same runs."""

from __future__ import annotations

import json
import math
import re
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from auv_gym.cli import main
from auv_gym.estimators import evaluate, make_estimator, run_estimator, simulate_truth
from auv_gym.estimators.bench import benchmark
from auv_gym.estimators.ekf import ContinuousDiscreteEKF
from auv_gym.estimators.metrics import nees
from auv_gym.estimators.registry import ENTRY_POINT_GROUP, resolve
from auv_gym.estimators.scenarios import (
    ScenarioFileError,
    bench_scenario,
    load_scenario_file,
    scenario_from_dict,
)
from auv_gym.estimators.truth import default_t_min, seed_stream
from auv_gym.sensors import Sensor, SensorSuite

README = Path(__file__).resolve().parents[1] / "README.md"

PLUGIN = textwrap.dedent('''
    import numpy as np
    from auv_gym.estimators import Estimator
    from auv_gym.moments import propagate_moments

    class LinearKF(Estimator):
        name = "plug-kf"

        def _reset(self, x0, P0):
            self.x, self.P = x0, P0

        def _predict(self, dt):
            self.x, self.P = propagate_moments(self.x, self.P, self.tau, dt, self.params,
                                               self.noise)

        def _update(self, sensor, z):
            H, R = sensor.H, sensor.R
            y, S = z - H @ self.x, H @ self.P @ H.T + R
            K = self.P @ H.T @ np.linalg.inv(S)
            self.x, self.P = self.x + K @ y, (np.eye(6) - K @ H) @ self.P
            return y, S
''')


def readme_example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- own-filter example -->\s*```python\n(.*?)```", text, re.S)
    assert m, "README lost its own-filter example"
    return m.group(1)


def test_readme_own_filter_example_runs_and_matches_the_ekf(tmp_path, monkeypatch):
    code = readme_example()
    assert len(code.strip().splitlines()) <= 30
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "readme_example"}
    exec(compile(code, "README.md", "exec"), ns)
    out = tmp_path / "my-results"
    table = (out / "table.md").read_text()
    assert "| paper-high | my-kf |" in table and "| paper-high | ekf2 |" in table
    for f in ("paper-high-rmse.png", "paper-high-anees.png", "paper-high.rrd",
              "results.json"):
        assert (out / f).stat().st_size > 0
    rows = {r["estimator"]: r for r in json.loads((out / "results.json").read_text())["rows"]}
    # The example is eq. 5 plus the textbook Kalman update: the EKF's numbers.
    assert rows["my-kf"]["rmse_linear"] == pytest.approx(rows["ekf2"]["rmse_linear"], rel=1e-6)
    assert rows["my-kf"]["anees"] == pytest.approx(rows["ekf2"]["anees"], rel=1e-6)


@pytest.fixture()
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "myplug.py").write_text(PLUGIN)
    dist = tmp_path / "myplug-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myplug\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n"
                                           "plugkf = myplug:LinearKF\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    sys.modules.pop("myplug", None)


def test_plugins_by_module_path_entry_point_factory_and_instance(plugin_dir):
    sc = bench_scenario("paper-high").replace(t_end=1.0)
    truth = simulate_truth(sc, 2, seed=4)
    by_path = resolve("myplug:LinearKF")
    assert by_path.name == "plug-kf"
    by_ep = resolve("plugkf")
    assert by_ep.name == "plugkf"
    ekf = ContinuousDiscreteEKF(sc.params, sc.noise, sc.tau_array, name="mine")

    def factory(s, **kw):
        return ContinuousDiscreteEKF(s.params, s.noise, s.tau_array, name="fac", **kw)

    res = benchmark(sc, ["ekf2", "myplug:LinearKF", "plugkf", ekf, factory], truth=truth)
    assert list(res.metrics) == ["ekf2", "plug-kf", "plugkf", "mine", "factory"]
    ref = res.metrics["ekf2"]
    for name in ("plug-kf", "plugkf", "mine", "factory"):
        np.testing.assert_allclose(res.metrics[name].rmse, ref.rmse, rtol=1e-6)
    with pytest.raises(ValueError, match="distinct"):
        benchmark(sc, ["ekf2", "ekf2"], truth=truth)
    with pytest.raises(ValueError, match="not an auv_gym Estimator"):
        resolve("json:JSONDecoder")


def test_cli_runs_a_plugin_by_module_path(plugin_dir, capsys):
    rc = main(["bench", "estimators", "--runs", "2", "--t-end", "0.6", "--scenario",
               "paper-high", "--estimators", "ekf2,myplug:LinearKF", "--mc-paths", "0",
               "--closure-times", "none", "--ukf-steps", "0", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert [r["estimator"] for r in doc["rows"]] == ["ekf2", "plug-kf"]


SCENARIO_YAML = """
name: my-dive
horizon: 2
noise: {gamma: [4e-3, 2e-3, 4e-3, 1e-3, 1e-3, 8e-4]}
prior: {mean: [0.5, 0, 0, 0.1, 0, 0], std: [0.05, 0.05, 0.05, 0.02, 0.02, 0.02]}
sensors:
  dvl: {rate_hz: 2, sigma: 0.02, gaps: [[0.4, 1.2]], outlier_prob: 0.05, outlier_scale: 20}
  gyro: off
"""


def test_scenario_file_round_trip_and_cli(tmp_path, capsys):
    f = tmp_path / "dive.yml"
    f.write_text(SCENARIO_YAML)
    sc = load_scenario_file(f)
    assert sc.name == "my-dive" and sc.t_end == 2.0 and sc.sensors.gyro is None
    d = sc.sensors.dvl
    assert d.rate_hz == 2.0 and d.sigma == (0.02,) * 3 and d.gaps == ((0.4, 1.2),)
    assert d.outlier_prob == 0.05 and d.outlier_scale == 20.0
    np.testing.assert_allclose(d.sample_times(2.0), [1.5, 2.0])  # 0.5, 1.0 in the gap
    assert sc.x0_mean[0] == 0.5 and sc.noise.gamma[3] == 1e-3
    rc = main(["bench", "estimators", "--runs", "2", "--scenario-file", str(f),
               "--estimators", "ekf2", "--mc-paths", "0", "--closure-times", "none",
               "--ukf-steps", "0", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and [r["scenario"] for r in doc["rows"]] == ["my-dive"]
    assert doc["rows"][0]["t_min"] == pytest.approx(1.5)  # the first reading after the gap


@pytest.mark.parametrize("doc, key", [
    ({"horizon": 2}, "name"),
    ({"name": "x", "horizon": -1}, "horizon"),
    ({"name": "x", "horizn": 2}, "scenario.horizn"),
    ({"name": "x", "noise": "storm"}, "noise"),
    ({"name": "x", "noise": {"gamma": [1, 2]}}, "noise.gamma"),
    ({"name": "x", "prior": {"std": [0, 1, 1, 1, 1, 1]}}, "prior.std"),
    ({"name": "x", "sensors": {"dvl": {"rate_hz": -5}}}, "sensors.dvl.rate_hz"),
    ({"name": "x", "sensors": {"dvl": {"gaps": [[3, 1]]}}}, "sensors.dvl.gaps"),
    ({"name": "x", "sensors": {"dvl": {"outlier_prob": 2}}}, "sensors.dvl.outlier_prob"),
    ({"name": "x", "sensors": {"sonar": {}}}, "sensors.sonar"),
    ({"name": "x", "tau": [1, 2, 3, 4, 5, "a"]}, "tau"),
])
def test_scenario_file_errors_name_the_key(doc, key):
    with pytest.raises(ScenarioFileError, match=re.escape(key)):
        scenario_from_dict(doc)


def test_bad_scenario_file_is_one_line_exit_2(tmp_path, capsys):
    f = tmp_path / "bad.yml"
    f.write_text("name: x\nsensors: {dvl: {rate_hz: 0}}\n")
    rc = main(["bench", "estimators", "--scenario-file", str(f)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "sensors.dvl.rate_hz" in err
    (tmp_path / "broken.yml").write_text("name: [x\n")
    rc = main(["bench", "estimators", "--scenario-file", str(tmp_path / "broken.yml")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "YAML" in err


def test_sensor_gaps_count_matches_the_schedule():
    s = Sensor("dvl", (0, 1, 2), 5.0, 0.01, gaps=((1.0, 3.0), (3.5, 7.25)))
    times = s.sample_times(10.0)
    assert not np.any((times > 1.0 + 1e-9) & (times <= 3.0 + 1e-9))
    assert not np.any((times > 3.5 + 1e-9) & (times <= 7.25 + 1e-9))
    for t in np.linspace(0, 10, 137):
        assert s.count(t) == int(np.sum(times <= t + 1e-9))
    assert s.first_time() == pytest.approx(0.2)
    assert Sensor("d", (0,), 1.0, 0.1, gaps=((0.0, 4.5),)).first_time() == 5.0
    assert default_t_min(SensorSuite(dvl=Sensor("dvl", (0, 1, 2), 1.0, 0.01,
                                                gaps=((0.0, 2.5),)))) == 3.0


def test_outlier_noise_has_its_stated_law():
    s = Sensor("dvl", (0, 1, 2), 5.0, 0.01, outlier_prob=0.1, outlier_scale=30.0)
    rng = np.random.default_rng(8)
    v = s.measure(np.zeros((200_000, 6)), rng)
    var = v.var(axis=0)
    # R is the mixture's covariance ((1 - p) + p k²) σ²; the variance's standard error is
    # sqrt(E v⁴ - σ⁴)/√n with E v⁴ = 3 σ⁴ ((1 - p) + p k⁴).
    R = np.diag(s.R)
    se = np.sqrt(3 * 1e-8 * (0.9 + 0.1 * 30**4) - R**2) / math.sqrt(v.shape[0])
    assert np.all(np.abs(var - R) < 4.5 * se)
    # The exact density is the two-component mixture (scipy as the oracle).
    y = rng.standard_normal((5, 3)) * 0.05
    mix = (0.9 * stats.multivariate_normal(np.zeros(3), s.R_inlier).pdf(y)
           + 0.1 * stats.multivariate_normal(np.zeros(3), s.R_inlier * 900).pdf(y))
    np.testing.assert_allclose(s.log_likelihood(y), np.log(mix), rtol=1e-10)


def test_checks_and_estimators_draw_from_their_own_seed_streams():
    truth_x0 = np.random.default_rng(np.random.SeedSequence(0).spawn(4)[0]).standard_normal(6)
    draws = {p: np.random.default_rng(seed_stream(0, p).spawn(2)[0]).standard_normal(6)
             for p in ("predictor-check", "closure-check", "reference")}
    for d in draws.values():
        assert not np.allclose(d, truth_x0)
    assert len({tuple(d) for d in draws.values()}) == 3
    # The stream keys are children no truth stream uses.
    assert seed_stream(0, "predictor-check").spawn_key[0] >= 2**31


def test_stone_soup_ukf_agrees_with_the_projects_ukf_on_the_same_runs():
    pytest.importorskip("stonesoup", reason="optional extra stonesoup not installed")
    sc = bench_scenario("paper-high").replace(t_end=1.0)
    truth = simulate_truth(sc, 2, seed=3)
    ss = run_estimator(make_estimator("stonesoup-ukf", sc), truth)
    ours = run_estimator(make_estimator("ukf", sc), truth)
    # Stone Soup's sigma points, unscented transform and Kalman update (its own code) on
    # the same transition model: the same posterior to round-off.
    assert np.max(np.sqrt(nees(ours.x, ours.P, ss.x))) < 1e-6
    np.testing.assert_allclose(ss.P, ours.P, rtol=1e-6, atol=1e-16)
    for s in ours.nis:
        np.testing.assert_allclose(ss.nis[s], ours.nis[s], rtol=1e-6)
    a, b = evaluate(ss, truth), evaluate(ours, truth)
    assert a.nees.mean == pytest.approx(b.nees.mean, rel=1e-6)
