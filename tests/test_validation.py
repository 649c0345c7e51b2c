"""One validation module (auv_gym.validation): the API refuses what it must not cast."""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym import validation as V
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0, VehicleParams
from auv_gym.integrators import propagate, sample_paths, simulate
from auv_gym.moments import predict, propagate_moments
from auv_gym.noise import PAPER_LOW, AdditiveNoise

TAU0 = np.zeros(6)
NON_REAL = [None, True, 1 + 2j, "1.0", b"1", object()]


@pytest.mark.parametrize("value", NON_REAL)
def test_scalars_refuse_non_reals_with_a_type_error(value: object) -> None:
    for check in (V.real, V.positive):
        with pytest.raises(TypeError, match="dt must be a real number"):
            check("dt", value)
    with pytest.raises(TypeError, match="n must be an integer"):
        V.integer("n", value)


def test_the_type_error_is_also_a_value_error() -> None:
    with pytest.raises(ValueError):
        V.integer("n", 2.0)
    assert issubclass(V.InputTypeError, TypeError)


@pytest.mark.parametrize("value, what", [
    (None, "None"), ([True] * 6, "booleans"), ([1j] * 6, "complex"),
    (["1"] * 6, "strings"), ([object()] * 6, "objects"), ([[1, 2], [3]], "real numbers"),
])
def test_arrays_refuse_non_reals(value: object, what: str) -> None:
    with pytest.raises(ValueError, match=f"x0 .*{what}"):
        V.vec6("x0", value)


def test_shapes_and_values_are_named() -> None:
    with pytest.raises(ValueError, match=r"tau must have shape \(6,\), got \(7,\)"):
        V.vec6("tau", np.zeros(7))
    with pytest.raises(ValueError, match="P0 must be positive semi-definite"):
        V.psd("P0", -np.eye(6))
    with pytest.raises(ValueError, match=r"times must be sorted"):
        V.times("times", [2.0, 1.0])
    np.testing.assert_array_equal(V.times("times", 3), [3.0])
    assert V.integer("k", np.int64(4), 1) == 4 and isinstance(V.integer("k", 4), int)


@pytest.mark.parametrize("call", [
    lambda bad: simulate(PAPER_VEHICLE, PAPER_LOW, bad, TAU0, [1.0], 4, seed=0),
    lambda bad: simulate(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, bad, [1.0], 4, seed=0),
    lambda bad: sample_paths(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, bad, 1, seed=0),
    lambda bad: predict(PAPER_VEHICLE, PAPER_LOW, bad, TAU0, [1.0]),
    lambda bad: predict(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, [1.0], P0=[bad] * 6),
    lambda bad: AdditiveNoise(bad),
])
@pytest.mark.parametrize("bad", [None, [1j] * 6, ["a"] * 6, [True] * 6])
def test_the_api_raises_type_errors_for_non_real_arrays(call, bad) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(TypeError, match="must be"):
        call(bad)


@pytest.mark.parametrize("bad", [None, True, "2", 2.5, 1j])
def test_counts_seeds_and_steps_refuse_casts(bad: object) -> None:
    with pytest.raises(TypeError):
        simulate(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, [1.0], bad, seed=0)  # type: ignore[arg-type]
    if bad is not None:  # seed=None: fresh entropy
        with pytest.raises(TypeError):
            simulate(PAPER_VEHICLE, PAPER_LOW, PAPER_X0, TAU0, [1.0], 4, seed=bad)  # type: ignore[arg-type]
    if not isinstance(bad, float):
        with pytest.raises(TypeError):
            VehicleParams(bad, 5.46, 5.29, 5.72)  # type: ignore[arg-type]
        with pytest.raises(TypeError):
            propagate(np.zeros((2, 6)), TAU0, np.zeros(6), 1.0, bad, PAPER_VEHICLE,  # type: ignore[arg-type]
                      np.random.default_rng(0))
        with pytest.raises(TypeError):
            propagate_moments(PAPER_X0, np.zeros((6, 6)), TAU0, bad, PAPER_VEHICLE,  # type: ignore[arg-type]
                              PAPER_LOW)


def test_parsers_name_the_option() -> None:
    with pytest.raises(ValueError, match="--x0: expected 6 comma-separated numbers, got 2"):
        V.parse_floats("--x0", "1,2", 6)
    with pytest.raises(ValueError, match="--paths: expected an integer"):
        V.parse_int("--paths", "1e3")
    with pytest.raises(ValueError, match="--times: numbers must be finite"):
        V.parse_times("--times", "0,nan")
    assert V.parse_int("--paths", " 20_000 ") == 20000
