"""One place that checks inputs: the Python API uses these, the CLI wraps them.

Every checker takes the ``name`` of what it checks (a parameter such as ``"n_paths"``, or
an option such as ``"--paths"``) and puts it at the start of its message, so an error
always says which input is wrong and why::

    >>> integer("n_paths", 0, minimum=2)
    Traceback (most recent call last):
    ValueError: n_paths must be >= 2, got 0

Inputs are never cast silently: ``None``, ``bool``, complex numbers, strings and other
non-numbers raise :class:`InputTypeError`, which is both a ``TypeError`` (the right kind)
and a ``ValueError`` (what callers of this package have always caught); bad values raise
``ValueError``. Arrays come back as fresh float64 numpy arrays of the checked shape.

The command line parses text with the ``parse_*`` functions (a comma-separated list of
numbers, an integer, …), then applies the same checkers; :func:`auv_gym.cli.option`
turns them into argparse ``type=`` functions whose errors name the option (one line,
exit status 2, SPEC §5).
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

#: Largest step count a driver accepts: step indices are int64, and a run of more steps
#: than this (10¹⁵) would take years, so such a request is a mistake, not a job.
MAX_STEPS = 10**15


class InputTypeError(TypeError, ValueError):
    """An input of the wrong type (None, bool, complex, a string, …): a TypeError that
    ``except ValueError`` also catches."""


def _kind(value: Any) -> str:
    return type(value).__name__


def _reject_non_real(name: str, value: Any) -> None:
    if value is None or isinstance(value, (bool, np.bool_, str, bytes, complex,
                                           np.complexfloating)):
        raise InputTypeError(f"{name} must be a real number, got {_kind(value)} {value!r}")
    if not isinstance(value, numbers.Real):
        raise InputTypeError(f"{name} must be a real number, got {_kind(value)} {value!r}")


def real(name: str, value: Any, *, finite: bool = True) -> float:
    """A real number as a float (finite unless ``finite=False``)."""
    _reject_non_real(name, value)
    v = float(value)
    if finite and not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def positive(name: str, value: Any, *, strict: bool = True) -> float:
    """A finite real > 0 (``strict``) or >= 0."""
    v = real(name, value)
    if (v <= 0.0) if strict else (v < 0.0):
        raise ValueError(f"{name} must be {'>' if strict else '>='} 0, got {v}")
    return v


def bounded(name: str, value: Any, low: float | None = None, high: float | None = None,
            ) -> float:
    """A finite real in [low, high] (either bound may be None)."""
    v = real(name, value)
    if low is not None and v < low:
        raise ValueError(f"{name} must be >= {low}, got {v}")
    if high is not None and v > high:
        raise ValueError(f"{name} must be <= {high}, got {v}")
    return v


def integer(name: str, value: Any, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """A Python int (ints and numpy integers accepted; floats, bools, None refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise InputTypeError(f"{name} must be an integer, got {_kind(value)} {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {v}")
    return v


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """One of ``choices`` (exact string match)."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


def array(name: str, value: Any, shape: Sequence[int | None] | None = None, *,
          finite: bool = True, copy: bool = True) -> Array:
    """A real array as a new float64 array (``copy=False``: the input itself when it is
    one already); ``shape`` entries of None match any length.

    Refused: None, strings, bools, complex numbers, objects (anything numpy does not hold
    as an integer or float array), wrong shapes, and non-finite entries (``finite``).
    """
    if value is None:
        raise InputTypeError(f"{name} must be an array of real numbers, got None")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested sequences
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if raw.dtype.kind not in "iuf":
        what = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes",
                "O": "objects"}.get(raw.dtype.kind, str(raw.dtype))
        raise InputTypeError(f"{name} must be an array of real numbers, got {what}")
    arr = np.array(raw, dtype=np.float64) if copy else np.asarray(raw, dtype=np.float64)
    if shape is not None:
        want = tuple(shape)
        if arr.ndim != len(want) or any(w is not None and w != s
                                        for w, s in zip(want, arr.shape)):
            spelled = "(" + ", ".join("N" if w is None else str(w) for w in want) + \
                      ("," if len(want) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {spelled}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {_show(arr)}")
    return arr


def _show(arr: Array) -> str:
    return str(arr.tolist()) if arr.size <= 12 else f"an array of shape {arr.shape}"


def vec(name: str, value: Any, n: int) -> Array:
    """``n`` finite real numbers, shape (n,)."""
    return array(name, value, (n,))


def vec6(name: str, value: Any) -> Array:
    """Six finite real numbers (a state or a force/moment vector), shape (6,)."""
    return array(name, value, (6,))


def states(name: str, value: Any) -> Array:
    """A batch of states: a finite real array whose last axis has length 6."""
    arr = array(name, value)
    if arr.ndim == 0 or arr.shape[-1] != 6:
        raise ValueError(f"{name} must have last axis of length 6, got shape {arr.shape}")
    return arr


def nonnegative_vec(name: str, value: Any, n: int) -> Array:
    """``n`` finite reals >= 0 (noise intensities)."""
    arr = vec(name, value, n)
    if np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0, got {arr.tolist()}")
    return arr


def times(name: str, value: Any) -> Array:
    """Output times: a non-empty 1-D float64 array, finite, >= 0, non-decreasing (a
    scalar is one time)."""
    t = array(name, value, finite=False)
    if t.ndim == 0:
        t = t.reshape(1)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be finite, got {_show(t)}")
    if np.any(t < 0):
        raise ValueError(f"{name} must be >= 0, got min {t.min()}")
    if np.any(np.diff(t) < 0):
        raise ValueError(f"{name} must be sorted in non-decreasing order")
    return t


def psd(name: str, value: Any, n: int = 6, batch_shape: tuple[int, ...] = (), *,
        rtol: float = 1e-12) -> Array:
    """A symmetric positive semi-definite (…, n, n) matrix, symmetrized exactly.

    Asymmetry and negative eigenvalues are tolerated up to ``rtol`` times the largest
    entry (at least 1).
    """
    arr = array(name, value, (*batch_shape, n, n))
    scale = max(1.0, float(np.max(np.abs(arr)))) if arr.size else 1.0
    asym = float(np.max(np.abs(arr - np.swapaxes(arr, -1, -2)))) if arr.size else 0.0
    if asym > rtol * scale:
        raise ValueError(f"{name} must be symmetric (max |P - Pᵀ| = {asym:.3g})")
    arr = 0.5 * (arr + np.swapaxes(arr, -1, -2))
    if arr.size:
        lam = float(np.min(np.linalg.eigvalsh(arr)))
        if lam < -rtol * scale:
            raise ValueError(f"{name} must be positive semi-definite (smallest eigenvalue "
                             f"{lam:.3g})")
    return arr


def step_count(name: str, length: float, dt: float) -> int:
    """Steps of at most ``dt`` that cover ``length`` (ceil), refusing counts that overflow
    int64 or exceed :data:`MAX_STEPS`, and steps too small to advance time at all.

    Raises:
        ValueError: naming ``name`` (the step option or parameter) and the count.
    """
    if length <= 0.0:
        return 0
    ratio = length / dt
    if not math.isfinite(ratio) or ratio > MAX_STEPS:
        raise ValueError(f"{name} = {dt:g} s over {length:g} s needs {ratio:.3g} steps, "
                         f"more than the {MAX_STEPS:.0e} any run can take; use a larger "
                         "step or shorter times")
    if length + dt == length:
        raise ValueError(f"{name} = {dt:g} s is too small to advance time at t = "
                         f"{length:g} s (below the float64 resolution)")
    return math.ceil(ratio)


# --- text (command line) -----------------------------------------------------------------
def parse_floats(name: str, text: Any, count: int | None = None) -> list[float]:
    """'a,b,c' as finite floats; ``count`` enforces how many."""
    if not isinstance(text, str):
        raise InputTypeError(f"{name} must be text, got {_kind(text)}")
    parts = [p.strip() for p in text.split(",")]
    if any(p == "" for p in parts):
        raise ValueError(f"{name}: empty entry in {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"{name}: not a list of numbers: {text!r}") from None
    if count is not None and len(vals) != count:
        raise ValueError(f"{name}: expected {count} comma-separated numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{name}: numbers must be finite, got {text!r}")
    return vals


def parse_float(name: str, text: Any) -> float:
    """One finite number."""
    (v,) = parse_floats(name, text, 1)
    return v


def parse_int(name: str, text: Any, minimum: int | None = None,
              maximum: int | None = None) -> int:
    """A decimal integer (``'20000'``, ``'2_000'``; not ``'1e3'`` or ``'2.0'``)."""
    if not isinstance(text, str):
        raise InputTypeError(f"{name} must be text, got {_kind(text)}")
    try:
        v = int(text.strip())
    except ValueError:
        raise ValueError(f"{name}: expected an integer, got {text[:40]!r}") from None
    return integer(name, v, minimum, maximum)


def parse_times(name: str, text: Any) -> list[float]:
    """Output times: finite, >= 0, non-decreasing."""
    vals = parse_floats(name, text)
    if any(v < 0 for v in vals):
        raise ValueError(f"{name}: times must be >= 0, got {text!r}")
    if any(b < a for a, b in itertools.pairwise(vals)):
        raise ValueError(f"{name}: times must be in non-decreasing order, got {text!r}")
    return vals


__all__ = ["MAX_STEPS", "InputTypeError", "array", "bounded", "choice", "integer",
           "nonnegative_vec", "parse_float", "parse_floats", "parse_int", "parse_times",
           "positive", "psd", "real", "states", "step_count", "times", "vec", "vec6"]
