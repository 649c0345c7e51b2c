"""Scenarios of the estimation benchmark: the easy ones (where methods agree) and the hard
ones (where they should not), and custom scenarios from a YAML file.

:data:`BENCH_SCENARIOS` maps a name to a factory and a one-line description (the CLI's
``--scenario`` choices and help come from it). The easy scenarios are the library's
``paper-low``, ``paper-high``, ``rough-sea``, ``force-proportional`` and the sensor subsets
``dvl-only``/``gyro-only`` on paper-high's truth. The hard ones model what real AUV
operations produce and the Gaussian closure cannot represent:

``dvl-gaps``
    No gyro (a vehicle with only a DVL, or a failed IMU), DVL at 1 Hz, bottom lock lost
    for 15 s and then for 20 s (mid-water, over a trench), in a rolling sea (paper-high's
    linear noise, ten times its angular noise: wave-induced moments). The vehicle surveys
    at about 1 m/s while it turns (ω ≈ 0.35 rad/s, known to 0.05 rad/s); the beliefs are
    scored every 0.5 s, inside the gaps too. Across a gap the velocity
    is rotated by a poorly known ω for tens of seconds: |v| is kept but its direction
    spreads on a sphere, a curved ("banana") law that no Gaussian represents; the
    mechanism that breaks the Gaussian closure.
``tumble``
    Unknown initial tumble (ω prior σ = 0.3 rad/s, 15 times the default), no gyro, DVL at
    5 Hz, vehicle at 0.5 m/s: ω is only seen through the rotation of v (dv/dt = -ω × v),
    the component along v not at all at first.
``fast-tumble``
    A fast, unknown initial tumble (ω prior σ = 1 rad/s ≈ 57 °/s per axis, 50 times the
    default: a vehicle released at the surface from a ship or a launcher, or spinning
    after a thruster fault) seen by a DVL alone at 1 Hz (the ping rate of a long-range
    DVL in deep water), vehicle at 0.5 m/s, 10 s from the release. Between two readings v
    turns by up to a few radians about a poorly known axis: the predicted velocity is
    spread on a sphere, far from any Gaussian. Chosen by measurement among variants
    (README): ``tumble`` with the DVL at 1 Hz, or with ω σ 1 rad/s at 5 Hz, ties.
``dvl-outliers``
    Both sensors, but 10% of the DVL readings are outliers with 30 times the noise
    (returns from fish, bubbles, the surface): heavy-tailed readings. Gaussian filters are
    told the noise's true covariance (the best a linear filter can use); the particle
    filters use its exact mixture density.
``gyro-bias``
    A low-cost MEMS gyro (50 Hz, σ 1e-3 rad/s) whose bias is unknown at the start
    (turn-on bias σ 0.01 rad/s per axis, 0.57 °/s) and drifts as a random walk
    (5e-4 rad/s/√s: temperature, bias instability), with the DVL at 5 Hz, on the turning
    1 m/s survey of ``dvl-gaps`` in paper-high's sea, 30 s. The filters estimate the bias
    in an augmented 9-D state (:mod:`auv_gym.estimators.augmented`); it is seen only
    through the dynamics: the DVL sees v rotated by the true ω, the gyro ω + b.

A custom scenario comes from a YAML file (:func:`load_scenario_file`, ``--scenario-file``)::

    name: my-dive            # required
    horizon: 30              # s (t_end)
    noise: paper-high        # a preset, or {gamma: [6 numbers]}, or
                             # {force_proportional: [6 numbers]}
    tau: [0, 0, 0, 0, 0, 0]  # N, N·m
    prior: {mean: [6 numbers], std: [6 numbers]}
    sensors:
      dvl: {rate_hz: 1, sigma: 0.01, gaps: [[10, 25]], outlier_prob: 0.05,
            outlier_scale: 20}
      gyro: off              # or {rate_hz: .., sigma: .., bias_std: .., bias_walk: ..}

Every key is checked; an error names it (``sensors.dvl.rate_hz: must be > 0 …``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auv_gym.dynamics import PAPER_X0, STATE_DIM
from auv_gym.estimators.truth import DEFAULT_P0_STD, Scenario, scenario
from auv_gym.noise import (
    NOISE_PRESETS,
    PAPER_HIGH,
    AdditiveNoise,
    ForceProportionalNoise,
    NoiseModel,
)
from auv_gym.sensors import Sensor, SensorSuite, dvl, gyro

#: paper-high's linear noise with ten times its angular noise (wave-induced moments).
ROLLING_SEA = AdditiveNoise((4e-3, 2e-3, 4e-3, 1e-2, 1e-2, 8e-3))
#: The survey kinematics of ``dvl-gaps`` and ``gyro-bias`` (1 m/s, turning at 0.35 rad/s).
SURVEY_X0 = (1.0, 0.1, 0.05, 0.25, -0.19, 0.15)


def _dvl_gaps() -> Scenario:
    return Scenario(
        "dvl-gaps", noise=ROLLING_SEA,
        x0_mean=SURVEY_X0,
        P0_std=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05), t_end=60.0, eval_dt=0.5,
        sensors=SensorSuite(dvl=Sensor("dvl", (0, 1, 2), 1.0, 0.01,
                                       gaps=((10.0, 25.0), (35.0, 55.0))), gyro=None))


def _tumble() -> Scenario:
    return Scenario(
        "tumble", noise=PAPER_HIGH, x0_mean=(0.5, 0.1, 0.05, 0.0, 0.0, 0.0),
        P0_std=(0.05, 0.05, 0.05, 0.3, 0.3, 0.3), t_end=20.0,
        sensors=SensorSuite(dvl=dvl(), gyro=None))


def _fast_tumble() -> Scenario:
    return Scenario(
        "fast-tumble", noise=PAPER_HIGH, x0_mean=(0.5, 0.1, 0.05, 0.0, 0.0, 0.0),
        P0_std=(0.05, 0.05, 0.05, 1.0, 1.0, 1.0), t_end=10.0,
        sensors=SensorSuite(dvl=Sensor("dvl", (0, 1, 2), 1.0, 0.01), gyro=None))


def _dvl_outliers() -> Scenario:
    return scenario("paper-high").replace(
        name="dvl-outliers",
        sensors=SensorSuite(dvl=Sensor("dvl", (0, 1, 2), 5.0, 0.01, outlier_prob=0.1,
                                       outlier_scale=30.0), gyro=gyro()))


def _gyro_bias() -> Scenario:
    return Scenario(
        "gyro-bias", noise=PAPER_HIGH, x0_mean=SURVEY_X0,
        P0_std=(0.05, 0.05, 0.05, 0.02, 0.02, 0.02), t_end=30.0,
        sensors=SensorSuite(dvl=dvl(), gyro=Sensor("gyro", (3, 4, 5), 50.0, 1e-3,
                                                    bias_std=0.01, bias_walk=5e-4)))


@dataclass(frozen=True)
class ScenarioSpec:
    """A benchmark scenario: how to build it and one line about it."""

    factory: Callable[[], Scenario]
    help: str


#: name -> scenario, in report order (easy ones first). CLI choices come from it.
BENCH_SCENARIOS: dict[str, ScenarioSpec] = {
    "paper-low": ScenarioSpec(lambda: scenario("paper-low"), "eq. 9 noise, both sensors"),
    "paper-high": ScenarioSpec(lambda: scenario("paper-high"), "eq. 10 noise, both sensors"),
    "rough-sea": ScenarioSpec(lambda: scenario("rough-sea"), "10 × eq. 10"),
    "force-proportional": ScenarioSpec(lambda: scenario("force-proportional"),
                                       "force-proportional noise under a constant force"),
    "dvl-only": ScenarioSpec(lambda: scenario("paper-high").replace(
        name="dvl-only", sensors=SensorSuite(gyro=None)), "paper-high, DVL alone"),
    "gyro-only": ScenarioSpec(lambda: scenario("paper-high").replace(
        name="gyro-only", sensors=SensorSuite(dvl=None)), "paper-high, gyro alone"),
    "dvl-gaps": ScenarioSpec(_dvl_gaps, "no gyro, 1 Hz DVL with bottom-lock gaps of "
                             "15 and 20 s, turning at 1 m/s (hard)"),
    "tumble": ScenarioSpec(_tumble, "unknown initial tumble (ω σ 0.3 rad/s), DVL only "
                           "(hard)"),
    "fast-tumble": ScenarioSpec(_fast_tumble, "fast unknown tumble (ω σ 1 rad/s), DVL "
                                "only at 1 Hz (hard)"),
    "dvl-outliers": ScenarioSpec(_dvl_outliers, "paper-high, 10% DVL outliers at 30 σ "
                                 "(hard)"),
    "gyro-bias": ScenarioSpec(_gyro_bias, "MEMS gyro with an unknown, drifting bias "
                              "(augmented state), DVL 5 Hz, turning at 1 m/s (hard)"),
}
#: Former names, refused with a pointer to the one spelling (no aliases: one name each).
RENAMED_SCENARIOS = {"thrust": "force-proportional"}
#: The scenarios chosen to separate methods.
HARD_SCENARIOS = ("dvl-gaps", "tumble", "fast-tumble", "dvl-outliers", "gyro-bias")


def bench_scenario(name: str) -> Scenario:
    """The benchmark scenario ``name`` (a key of :data:`BENCH_SCENARIOS`)."""
    if name not in BENCH_SCENARIOS:
        hint = (f" (renamed {RENAMED_SCENARIOS[name]!r})" if name in RENAMED_SCENARIOS
                else "")
        raise ValueError(f"unknown scenario {name!r}{hint}; known: "
                         f"{', '.join(BENCH_SCENARIOS)}")
    return BENCH_SCENARIOS[name].factory()


# ---------------------------------------------------------------------------------------
# Scenario files
# ---------------------------------------------------------------------------------------
class ScenarioFileError(ValueError):
    """A scenario file is not valid; the message names the key."""


def _vec(key: str, v: Any, n: int = STATE_DIM) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise ScenarioFileError(f"{key}: expected a list of {n} numbers, got {v!r}")
    try:
        out = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ScenarioFileError(f"{key}: expected numbers, got {v!r}") from None
    if any(x != x or x in (float("inf"), float("-inf")) for x in out) or any(
            isinstance(x, bool) for x in v):
        raise ScenarioFileError(f"{key}: numbers must be finite, got {v!r}")
    return out


def _num(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioFileError(f"{key}: expected a number, got {v!r}")
    return float(v)


def _mapping(key: str, v: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ScenarioFileError(f"{key}: expected a mapping, got {v!r}")
    extra = sorted(str(k) for k in v if k not in allowed)
    if extra:
        raise ScenarioFileError(f"{key}.{extra[0]}: unknown key; allowed: "
                                f"{', '.join(sorted(allowed))}")
    return v


def _noise(v: Any) -> NoiseModel:
    if isinstance(v, str):
        if v not in NOISE_PRESETS:
            raise ScenarioFileError(f"noise: unknown preset {v!r}; known: "
                                    f"{', '.join(NOISE_PRESETS)}")
        return NOISE_PRESETS[v]
    d = _mapping("noise", v, {"gamma", "force_proportional"})
    if len(d) != 1:
        raise ScenarioFileError("noise: give exactly one of gamma, force_proportional")
    (kind, val), = d.items()
    g = _vec(f"noise.{kind}", val)
    if any(x < 0 for x in g):
        raise ScenarioFileError(f"noise.{kind}: must be >= 0, got {val!r}")
    try:
        return AdditiveNoise(g) if kind == "gamma" else ForceProportionalNoise(g)
    except ValueError as err:
        raise ScenarioFileError(f"noise.{kind}: {err}") from None


_SENSOR_KEYS = {"rate_hz", "sigma", "gaps", "outlier_prob", "outlier_scale", "bias_std",
                "bias_walk"}


def _sensor(name: str, v: Any) -> Sensor | None:
    key = f"sensors.{name}"
    if v is False or v is None or v == "off":
        return None
    base = dvl() if name == "dvl" else gyro()
    if v is True or v == "on":
        return base
    d = _mapping(key, v, _SENSOR_KEYS)
    kw: dict[str, Any] = {"rate_hz": base.rate_hz, "sigma": base.sigma[0]}
    for k in ("rate_hz", "sigma", "outlier_prob", "outlier_scale", "bias_std", "bias_walk"):
        if k in d:
            kw[k] = _num(f"{key}.{k}", d[k])
    if "gaps" in d:
        gaps = d["gaps"]
        if not isinstance(gaps, list):
            raise ScenarioFileError(f"{key}.gaps: expected a list of [start, end], got "
                                    f"{gaps!r}")
        kw["gaps"] = tuple(_vec(f"{key}.gaps[{i}]", g, 2) for i, g in enumerate(gaps))
    try:
        return Sensor(name, base.indices, **kw)
    except ValueError as err:
        # The sensor's own message names the field (dvl.rate_hz ...): prefix "sensors.".
        raise ScenarioFileError(f"sensors.{err}") from None


_TOP_KEYS = {"name", "horizon", "noise", "tau", "prior", "sensors"}


def scenario_from_dict(doc: Any) -> Scenario:
    """A :class:`Scenario` from a parsed scenario file (module docstring)."""
    d = _mapping("scenario", doc, _TOP_KEYS)
    if "name" not in d or not isinstance(d["name"], str) or not d["name"].strip():
        raise ScenarioFileError("name: required, a non-empty string")
    kw: dict[str, Any] = {"name": d["name"].strip()}
    if "horizon" in d:
        t = _num("horizon", d["horizon"])
        if not (t > 0 and t < float("inf")):
            raise ScenarioFileError(f"horizon: must be finite and > 0, got {d['horizon']!r}")
        kw["t_end"] = t
    kw["noise"] = _noise(d["noise"]) if "noise" in d else PAPER_HIGH
    if "tau" in d:
        kw["tau"] = _vec("tau", d["tau"])
    if "prior" in d:
        pr = _mapping("prior", d["prior"], {"mean", "std"})
        kw["x0_mean"] = _vec("prior.mean", pr["mean"]) if "mean" in pr else tuple(
            float(x) for x in PAPER_X0)
        std = _vec("prior.std", pr["std"]) if "std" in pr else DEFAULT_P0_STD
        if any(s <= 0 for s in std):
            raise ScenarioFileError(f"prior.std: must be > 0, got {list(std)}")
        kw["P0_std"] = std
    if "sensors" in d:
        sd = _mapping("sensors", d["sensors"], {"dvl", "gyro"})
        kw["sensors"] = SensorSuite(dvl=_sensor("dvl", sd.get("dvl", True)),
                                    gyro=_sensor("gyro", sd.get("gyro", True)))
    try:
        return Scenario(**kw)
    except ValueError as err:
        raise ScenarioFileError(str(err)) from None


def load_scenario_file(path: str | Path) -> Scenario:
    """Read and validate a YAML scenario file (module docstring)."""
    import yaml

    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise ScenarioFileError(f"cannot read {str(p)!r}: {err.strerror or err}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ScenarioFileError(f"{str(p)!r} is not valid YAML{where}") from None
    return scenario_from_dict(doc)
