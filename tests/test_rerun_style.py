"""Recordings that read at a glance: blueprint settings and series styles, read back.

Everything is read from the written ``.rrd`` through Rerun's own reader
(:class:`auv_gym.rerun_log.RecordingReader`), i.e. what the viewer will get.
"""

from __future__ import annotations

import os
import subprocess
import sys
import zlib

import numpy as np
import pytest

from auv_gym import rerun_log as rl
from auv_gym import rerun_style as style
from auv_gym.dynamics import INPUT_NAMES, STATE_NAMES

BLACK = 0x000000FF  # Rerun stores colours as 0xRRGGBBAA


def rgba(color) -> int:
    r, g, b, *a = color
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


def write(tmp_path, name, blueprint, log=lambda rec: None):
    path = tmp_path / f"{name}.rrd"
    with rl.Recording(path, blueprint=blueprint) as rec:
        log(rec)
    return rl.RecordingReader(path)


def series_views(reader):
    return [v for v in reader.views() if v["kind"] == "TimeSeries"]


# --- colours --------------------------------------------------------------------------
def test_estimator_colours_are_fixed_for_known_names_and_distinct():
    known = ["predictor", "mc", "ekf1", "ekf2", "ukf", "enkf"]
    colors = [style.estimator_color(n) for n in known]
    assert len(set(colors)) == len(known)
    assert style.TRUTH_COLOR not in colors and style.PATH_COLOR[:3] not in colors


def test_a_new_estimator_gets_a_stable_colour_in_every_process():
    names = ["iukf_sr", "my-filter", "pf2", "ckf"]
    here = [style.estimator_color(n) for n in names]
    code = ("from auv_gym.rerun_style import estimator_color as c; "
            f"print([c(n) for n in {names!r}])")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env={**os.environ, "PYTHONHASHSEED": "123"})
    assert other.stdout.strip() == str(here)  # not Python's salted hash
    for n, c in zip(names, here):
        assert c == style.FALLBACK_COLORS[zlib.crc32(n.encode()) % len(style.FALLBACK_COLORS)]
        assert c not in style.ESTIMATOR_COLORS.values()


def test_one_colour_per_quantity_for_states_and_inputs():
    for i, (s, u) in enumerate(zip(STATE_NAMES, INPUT_NAMES)):
        assert style.quantity_color(s) == style.quantity_color(u) == style.quantity_color(i)
    assert len(set(style.QUANTITY_COLORS)) == 6
    with pytest.raises(ValueError, match=r"^name:"):
        style.quantity_color("w")


def test_episode_series_share_one_colour_per_quantity_across_panels(tmp_path):
    n = 5
    rng = np.random.default_rng(0)

    def log(rec):
        rl.log_episode(rec, 0.1 * np.arange(n), rng.normal(size=(n, 6)),
                       actions=rng.uniform(-1, 1, (n - 1, 6)), tau=rng.normal(size=(n - 1, 6)),
                       observations=rng.normal(size=(n, 6)), obs_names=list(STATE_NAMES))

    r = write(tmp_path, "ep", "episode", log)
    for i, (s, u) in enumerate(zip(STATE_NAMES, INPUT_NAMES)):
        c = rgba(style.quantity_color(i))
        assert r.static(f"action/{u}", "SeriesLines:colors") == [c]  # X in Action ...
        assert r.static(rl.tau_entity(i), "SeriesLines:colors") == [c]  # ... and in Force
        assert r.static(rl.state_entity(i), "SeriesLines:colors") == [c]
        assert r.static(f"obs/{s}", "SeriesLines:colors") == [c]


def test_estimates_nees_nis_in_the_estimators_colour_and_bounds_once(tmp_path):
    t = np.linspace(0, 2, 21)
    cov = np.tile(np.eye(6) * 1e-2, (21, 1, 1))
    names = ["ekf2", "ukf", "newfilter"]

    def log(rec):
        rl.log_states(rec, t, np.zeros((21, 6)), label="truth ")
        for nm in names:
            rl.log_estimate(rec, nm, t, np.zeros((21, 6)), cov, nees=np.ones(21),
                            nees_bounds=(0.5, 2.0), nis=np.ones(3), nis_times=t[:3],
                            nis_bounds=(0.1, 3.0))
        rl.log_estimate(rec, "enkf", t, np.zeros((21, 6)), cov, nees=np.ones(21),
                        nees_bounds=(0.4, 2.5))  # other bounds: kept, under its own name

    r = write(tmp_path, "est", rl.default_blueprint("estimation", estimators=names), log)
    for nm in names:
        c = rgba(style.estimator_color(nm))
        for i in range(6):
            base = rl.state_entity(i, rl.estimate_root(nm))
            assert r.static(f"{base}/mean", "SeriesLines:colors") == [c]
            lo = r.static(f"{base}/lower", "SeriesLines:colors")[0]
            assert lo >> 8 == c >> 8 and lo & 0xFF == style.BAND_ALPHA  # same hue, translucent
            # one legend name for mean and bounds
            assert {r.static(f"{base}/{p}", "SeriesLines:names")[0]
                    for p in rl.BAND_PARTS} == {f"{nm} (mean ±3σ)"}
        assert r.static(f"nees/{nm}/value", "SeriesLines:colors") == [c]
        assert r.static(f"nis/{nm}/value", "SeriesPoints:colors") == [c]
    ents = r.entity_paths()
    bounds = {e for e in ents if e.endswith(("/lower", "/upper")) and e.startswith("nees/")}
    assert bounds == {"nees/bounds/lower", "nees/bounds/upper", "nees/enkf/lower",
                      "nees/enkf/upper"}
    assert {e for e in ents if e.startswith("nis/") and not e.endswith("value")} == {
        "nis/bounds/lower", "nis/bounds/upper"}
    np.testing.assert_array_equal(r.scalars("nees/bounds/upper", "sim_time")[1], 2.0)
    np.testing.assert_array_equal(r.scalars("nees/enkf/lower", "sim_time")[1], 0.4)
    with pytest.raises(ValueError, match="reserved"):
        rl.log_estimate(rl.Recording(tmp_path / "x.rrd"), "bounds", t, np.zeros((21, 6)), cov)


def test_truth_is_black_in_every_comparison_panel(tmp_path):
    for kind in ("estimation", "simulation"):
        r = write(tmp_path, kind, rl.default_blueprint(kind, estimators=["ekf1"]))
        panels = {v["name"]: v for v in series_views(r)}
        for i, (nm, unit) in enumerate(zip(STATE_NAMES, rl.STATE_UNITS)):
            over = panels[f"{nm} [{unit}]"]["overrides"]
            assert over[rl.state_entity(i)]["SeriesLines:colors"] == [BLACK]


def test_monte_carlo_at_a_few_times_as_points_and_grey_thin_paths(tmp_path):
    few, many = np.linspace(0, 100, 6), np.linspace(0, 100, 500)
    cov6, cov500 = np.tile(np.eye(6), (6, 1, 1)), np.tile(np.eye(6), (500, 1, 1))

    def log(rec):
        rl.log_moments(rec, few, np.zeros((6, 6)), cov6, root=rl.MC)
        rl.log_moments(rec, many, np.zeros((500, 6)), cov500, root=rl.PREDICT)
        rl.log_sample_paths(rec, many, np.zeros((3, 500, 6)))

    r = write(tmp_path, "sim", "simulation", log)
    mc = rl.state_entity(0, rl.MC)
    assert r.static(f"{mc}/mean", "SeriesPoints:colors") == [rgba(style.estimator_color("mc"))]
    assert r.static(f"{mc}/lower", "SeriesPoints:markers") is not None
    with pytest.raises(KeyError):
        r.static(f"{mc}/mean", "SeriesLines:colors")
    pred = rl.state_entity(0, rl.PREDICT)
    assert r.static(f"{pred}/mean", "SeriesLines:colors") == [
        rgba(style.estimator_color("predictor"))]
    for j in range(3):
        ent = f"{rl.state_entity(4, rl.MC_PATHS)}/{j}"
        assert r.static(ent, "SeriesLines:colors") == [rgba(style.PATH_COLOR)]
        assert r.static(ent, "SeriesLines:widths") == [style.PATH_WIDTH]
        assert r.static(ent, "SeriesLines:names") == ["sample paths"]


# --- blueprints -----------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["episode", "simulation", "estimation", "training"])
def test_every_plot_shows_the_whole_run_with_a_legend_in_a_corner(tmp_path, kind):
    r = write(tmp_path, kind, rl.default_blueprint(kind, estimators=["ekf1"]))
    views = series_views(r)
    assert views
    for v in views:
        props = v["properties"]
        # both ends unbounded (not Rerun's cursor-following window), not linked
        assert props["TimeAxis:view_range"] == [{"start": None, "end": None}]
        assert props["TimeAxis:link"] == [1]  # Independent
        assert props["PlotLegend:corner"] == [2]  # RightTop
    grids = [v for v in views if v["name"].split(" [")[0] in STATE_NAMES]
    if kind in ("simulation", "estimation"):
        shown = {v["name"] for v in grids if v["properties"]["PlotLegend:visible"] == [True]}
        assert shown == {"vx [m/s]"}  # one legend per grid: the colours are shared


def test_episode_tabs_keep_units_apart_and_forces_in_order(tmp_path):
    r = write(tmp_path, "ep", rl.default_blueprint("episode"))
    by_name = {v["name"]: v for v in series_views(r)}
    assert by_name["Action: force X Y Z [-1, 1]"]["contents"] == [
        f"$origin/{n}" for n in "XYZ"]
    assert by_name["Action: moment K M N [-1, 1]"]["contents"] == [
        f"$origin/{n}" for n in "KMN"]
    obs = {n: v for n, v in by_name.items() if n.startswith("Observation")}
    assert set(obs) == {"Observation: linear velocity [m/s]",
                        "Observation: angular velocity [rad/s]"}
    assert obs["Observation: linear velocity [m/s]"]["contents"] == [
        f"$origin/{n}" for n in ("vx", "vy", "vz")]
    sensors = [f"{n}_reading" for n in STATE_NAMES] + [f"{n}_fresh" for n in STATE_NAMES]
    r = write(tmp_path, "ep2", rl.default_blueprint("episode", obs_names=sensors,
                                                    action_names=["t0", "t1"]))
    names = {v["name"] for v in series_views(r)}
    assert {"Observation: linear velocity [m/s]", "Observation: angular velocity [rad/s]",
            "Observation: sensor freshness [0/1]", "Action"} <= names


def test_the_3d_camera_starts_back_from_the_hull(tmp_path):
    r = write(tmp_path, "ep", rl.default_blueprint("episode"))
    (v,) = [v for v in r.views() if v["kind"] == "3D"]
    pos = np.asarray(v["properties"]["EyeControls3D:position"][0])
    target = np.asarray(v["properties"]["EyeControls3D:look_target"][0])
    distance = np.linalg.norm(pos - target)
    # the hull's 1.6 m length spans about 2 atan(0.8 / d) of the view: < 15° (the default
    # vertical field of view is 55°) keeps it near a fifth of the view, not 80%
    assert np.degrees(2 * np.arctan(rl.BODY_HALF_SIZES[0] / distance)) < 15
    assert pos[2] < 0  # above the vehicle (NED: z down), and up is up
    assert v["properties"]["EyeControls3D:eye_up"] == [[0.0, 0.0, -1.0]]
    assert v["properties"]["EyeControls3D:tracking_entity"] == ["/world/auv"]


def test_the_recorder_builds_its_blueprint_from_its_names(tmp_path):
    sensors = [f"{n}_reading" for n in STATE_NAMES] + [f"{n}_fresh" for n in STATE_NAMES]
    rec = rl.EpisodeRecorder(tmp_path, obs_names=sensors)
    rec.begin(time=0.0, state=np.zeros(6), obs=np.zeros(12))
    rec.step(time=0.1, state=np.zeros(6), obs=np.zeros(12), action=np.zeros(6), reward=0.0)
    (path,) = [rec.end()]
    names = {v["name"] for v in series_views(rl.RecordingReader(path))}
    assert "Observation: sensor freshness [0/1]" in names
