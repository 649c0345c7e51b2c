"""Fuzzing the command line's option parsing (issue 9): exit 0 or 2, one line on error,
never a traceback, never NaN in ``--json`` output.

In process (``auv_gym.cli.main``), a bounded number of examples. Values mix good numbers,
junk text, wrong counts, non-finite and extreme numbers; magnitudes that would make a
legitimate but long run are left out (the refusals for those have their own tests).
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from auv_gym import cli

JUNK = st.sampled_from(["", ",", "nan", "inf", "-inf", "1e400", "abc", "1,,2", " ", "0x10",
                        "1_0", "--", "paper-low", "１", "1e-400", "\x00", "None"])


def number(lo: float, hi: float) -> st.SearchStrategy[str]:
    return st.one_of(st.floats(lo, hi, allow_nan=False).map(repr),
                     st.integers(int(lo), int(hi)).map(str))


def numbers(k: int, lo: float, hi: float) -> st.SearchStrategy[str]:
    count = st.sampled_from([k, k, k, k - 1, k + 1, 1])
    return count.flatmap(lambda n: st.lists(number(lo, hi), min_size=n, max_size=n)
                         ).map(",".join)


def times() -> st.SearchStrategy[str]:
    sorted_times = st.lists(st.floats(0, 3, allow_nan=False), min_size=1, max_size=4).map(
        lambda ts: ",".join(repr(t) for t in sorted(ts)))
    return st.one_of(sorted_times, numbers(3, -5, 5), st.sampled_from(["0,1e20", "1e300"]),
                     JUNK)


def option(name: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), values.map(lambda v: [f"{name}={v}"]))


MODEL = st.tuples(
    option("--mass", st.one_of(number(-10, 500), JUNK)),
    option("--inertia", st.one_of(numbers(3, -1, 10), JUNK)),
    option("--x0", st.one_of(numbers(6, -2, 2), JUNK)),
    option("--force", st.one_of(numbers(6, -20, 20), JUNK)),
    option("--gamma", st.one_of(st.sampled_from(["paper-low", "paper-high", "rough"]),
                                numbers(6, -1e-3, 1e-2), JUNK)),
)
SIMULATE = st.tuples(
    option("--paths", st.one_of(st.integers(-3, 60).map(str), st.just(str(10**13)), JUNK)),
    option("--dt", st.one_of(st.sampled_from(["0.01", "0.05", "0.2", "1e-300", "0", "-1"]),
                             JUNK)),
    option("--scheme", st.sampled_from(["em", "sra", "rk4", ""])),
    option("--seed", st.one_of(st.integers(-2, 2**70).map(str), JUNK)),
    option("--backend", st.sampled_from(["numba", "numpy", "cuda"])),
    option("--rerun-paths", st.one_of(st.integers(-2, 3).map(str), JUNK)),
)


def _no_nan(text: str) -> object:
    def refuse(c: str) -> float:
        raise AssertionError(f"non-finite number {c} in --json output")
    return json.loads(text, parse_constant=refuse)


def _check(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse's own --help/--version only
        rc = e.code or 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err, (argv, err)
    if rc == 1 and argv[0] == "predict":  # the ODE solver gave up: a runtime failure
        assert err.startswith("error: predict:") and err.count("\n") == 1, (argv, err)
        return
    assert rc in (0, 2), (argv, rc, err)
    if rc == 2:
        assert out == "" and err.count("\n") == 1 and err.startswith("error: "), (argv, err)
        return
    if "--json" in argv:
        obj = _no_nan(out)
        assert isinstance(obj, dict) and {"times", "mean", "cov"} <= set(obj)
        assert all(math.isfinite(v) for row in obj["mean"] for v in row)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(model=MODEL, t=times(), json_flag=st.booleans())
def test_predict_options(capsys: pytest.CaptureFixture[str], model, t, json_flag) -> None:  # type: ignore[no-untyped-def]
    argv = ["predict", *[a for part in model for a in part], f"--times={t}"]
    _check(capsys, argv + (["--json"] if json_flag else []))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(model=MODEL, sim=SIMULATE, t=times(), json_flag=st.booleans())
def test_simulate_options(capsys: pytest.CaptureFixture[str], model, sim, t, json_flag) -> None:  # type: ignore[no-untyped-def]
    argv = ["simulate", *[a for part in (*model, *sim) for a in part], f"--times={t}"]
    if not any(a.startswith("--paths") for a in argv):
        argv.append("--paths=3")
    _check(capsys, argv + (["--json"] if json_flag else []))


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=st.lists(st.one_of(JUNK, st.sampled_from(
    ["predict", "simulate", "derive", "view", "bench", "--json", "--times", "--paths", "-x",
     "--mass", "--frobnicate", "=", "paper", "--out"])), max_size=5))
def test_arbitrary_words(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    if any(a in ("paper", "bench", "view") for a in argv):  # would run long jobs or a viewer
        argv = [a for a in argv if a not in ("paper", "bench", "view")]
    _check(capsys, argv)


@pytest.mark.parametrize("argv", [  # found by the fuzzer: argparse drops a value "--"
    ["simulate", "--paths=3", "--times=0", "--x0=--"],
    ["simulate", "--paths=--", "--times=0"],
    ["predict", "--times=1", "--inertia=--"],
])
def test_a_dash_dash_value_is_a_usage_error(capsys: pytest.CaptureFixture[str],
                                            argv: list[str]) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected a value" in err


@pytest.mark.parametrize("argv", [  # regressions: extreme times
    ["predict", "--times=1e300", "--gamma=0,0,0,0,0,0", "--x0=0,0,0,0,0,0"],
    ["predict", "--times=1e300"],  # refused before running (exit 2), not after minutes
    ["simulate", "--paths=3", "--times=1e300"],
])
def test_extreme_times(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    _check(capsys, argv)


@pytest.mark.parametrize("argv, option", [  # found by the fuzzer: 1/m overflowed to inf
    (["simulate", "--paths=3", "--times=0,1", "--mass=2.2e-309"], "--mass"),
    (["predict", "--times=1", "--inertia=1e-310,1e-310,1e-310"], "--inertia"),
])
def test_a_subnormal_mass_or_inertia_is_a_usage_error(
        capsys: pytest.CaptureFixture[str], argv: list[str], option: str) -> None:
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith(f"error: {option}: ") and "reciprocal" in err
    assert len(err.strip().splitlines()) == 1
