"""The ``auv-gym`` command line (SPEC §5). Thin: parses, validates, calls the library.

Each subcommand lives in :mod:`auv_gym.commands` as a module with
``add_parser(subparsers)`` (registers its options and ``set_defaults(run=...)``).
Bad input raises :class:`UsageError`, printed as one line, exit status 2; an output that
could not be written, :class:`WriteFailed` (one line, exit status 1); Ctrl-C exits 130.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auv_gym import validation as V

#: Subcommand modules under auv_gym.commands, in --help order.
COMMANDS = ("predict", "simulate", "derive", "paper", "view", "evaluate", "train", "bench",
            "closure_map", "sweep")


class UsageError(Exception):
    """Bad command-line input; the message names the option. Exit status 2."""


class WriteFailed(Exception):
    """An output could not be written (disk full, I/O error); nothing was left under its
    final name. One line, exit status 1."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def option(name: str, check: Callable[..., Any], *args: Any, **kwargs: Any,
           ) -> Callable[[str], Any]:
    """An argparse ``type=`` function: ``check(name, text, *args, **kwargs)`` from
    :mod:`auv_gym.validation`, its ValueError/TypeError turned into a UsageError that names
    the option ``name`` (one line, exit status 2)."""

    def parse(text: str) -> Any:
        try:
            return check(name, text, *args, **kwargs)
        except (TypeError, ValueError) as e:
            raise UsageError(str(e)) from None

    parse.__name__ = name.lstrip("-").replace("-", "_")
    return parse


def _usage(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    try:
        return fn(*args, **kwargs)
    except (TypeError, ValueError) as e:
        raise UsageError(str(e)) from None


def float_list(option: str, text: str, count: int | None = None) -> list[float]:
    """Parse 'a,b,c' into finite floats; ``count`` enforces how many. Names ``option``."""
    return _usage(V.parse_floats, option, str(text), count)


def times_list(option: str, text: str) -> list[float]:
    """Parse output times: finite, >= 0, non-decreasing."""
    return _usage(V.parse_times, option, str(text))


def _positive_number(name: str, text: str) -> float:
    return V.positive(name, V.parse_float(name, text))


def _positive_numbers(name: str, text: str, n: int) -> list[float]:
    vals = V.parse_floats(name, text, n)
    if any(v <= 0 for v in vals):
        raise ValueError(f"{name}: must be > 0, got {text}")
    return vals


def _gamma(name: str, text: str) -> Any:
    from auv_gym.noise import NOISE_PRESETS, AdditiveNoise

    if text in ("paper-low", "paper-high"):
        return NOISE_PRESETS[text]
    try:
        gamma = V.parse_floats(name, text, 6)
    except ValueError:
        raise ValueError(f"{name}: expected paper-low, paper-high or 6 comma-separated "
                         f"numbers, got {text!r}") from None
    if any(v < 0 for v in gamma):
        raise ValueError(f"{name}: noise intensities must be >= 0, got {text}")
    return AdditiveNoise(tuple(gamma))


#: The model options (SPEC §5): dest -> (option, argparse type).
MODEL_OPTIONS: dict[str, tuple[str, Callable[[str], Any]]] = {
    "mass": ("--mass", option("--mass", _positive_number)),
    "inertia": ("--inertia", option("--inertia", _positive_numbers, 3)),
    "x0": ("--x0", option("--x0", V.parse_floats, 6)),
    "force": ("--force", option("--force", V.parse_floats, 6)),
    "gamma": ("--gamma", option("--gamma", _gamma)),
}


def add_model_options(p: argparse.ArgumentParser) -> None:
    """The model options shared by ``predict`` and ``simulate`` (SPEC §5)."""
    t = {k: v[1] for k, v in MODEL_OPTIONS.items()}
    g = p.add_argument_group("model (defaults: the paper's vehicle, SPEC §1)")
    g.add_argument("--mass", default="123.8", metavar="M", type=t["mass"],
                   help="mass in kg (default 123.8)")
    g.add_argument("--inertia", default="5.46,5.29,5.72", metavar="IX,IY,IZ",
                   type=t["inertia"],
                   help="principal inertias in kg·m² (default 5.46,5.29,5.72)")
    g.add_argument("--x0", default="0.03,0.04,0.045,0.252,-0.189,0.147", metavar="v1,..,v6",
                   type=t["x0"],
                   help="initial state vx,vy,vz (m/s), p,q,r (rad/s) (default: the paper's)")
    g.add_argument("--force", default="0,0,0,0,0,0", metavar="X,Y,Z,K,M,N", type=t["force"],
                   help="constant forces (N) and moments (N·m) (default 0: the paper "
                        "does not state its forces)")
    g.add_argument("--gamma", default="paper-low", metavar="paper-low|paper-high|g1,..,g6",
                   type=t["gamma"],
                   help="additive noise intensities b = diag(g) (default paper-low, eq. 9)")


def model_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The model options as library objects; UsageError names the option.

    Values still in text form (a Namespace not made by :func:`add_model_options`' parser)
    are parsed here the same way.
    """
    from auv_gym.dynamics import VehicleParams

    vals = {}
    for dest, (_, parse) in MODEL_OPTIONS.items():
        v = getattr(args, dest)
        vals[dest] = parse(v) if isinstance(v, str) else v
    try:
        params = VehicleParams(vals["mass"], *vals["inertia"])
    except ValueError as e:  # the triangle inequality, or a reciprocal that overflows
        opt = "--mass" if str(e).startswith("mass") else "--inertia"
        raise UsageError(f"{opt}: {e}") from None
    return {"params": params, "x0": np.array(vals["x0"], dtype=np.float64),
            "tau": np.array(vals["force"], dtype=np.float64), "noise": vals["gamma"]}


def positive_int(option: str, text: str, minimum: int = 1) -> int:
    """Parse a decimal integer >= ``minimum`` (the commands' integer options)."""
    return _usage(V.parse_int, option, str(text), minimum)


def positive_float(option: str, text: str) -> float:
    """Parse one finite number > 0."""
    return _usage(V.positive, option, _usage(V.parse_float, option, str(text)))


def check_creatable(option: str, text: str, folder: Path) -> None:
    """UsageError (naming ``option``) unless ``folder`` exists as a writable folder or can
    be created: its nearest existing ancestor must be a writable folder. ``text`` is the
    user's spelling of the destination, for the message."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{option}: cannot create {text!r}: {str(existing)!r} is not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{option}: cannot write {text!r}: folder {str(existing)!r} is not "
                         "writable")


def output_folder(option: str, text: str | None) -> Path | None:
    """Validate and create an output folder before any work is done (None: not asked)."""
    if text is None:
        return None
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option}: {text!r} exists and is not a folder")
    check_creatable(option, text, path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UsageError(f"{option}: cannot create {text!r}: {err.strerror or err}") from None
    return path


def print_json(obj: Any) -> None:
    """Write one JSON object to stdout (non-finite numbers are an error, not NaN)."""
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")


def moments_table(times: Sequence[float], mean: np.ndarray, cov: np.ndarray,
                  title: str) -> str:
    """Readable table: time, mean of each state, and the standard deviations."""
    from auv_gym.dynamics import STATE_NAMES

    head = ["t [s]"] + [f"<{n}>" for n in STATE_NAMES] + [f"sd({n})" for n in STATE_NAMES]
    lines = [title, "  ".join(f"{h:>11}" for h in head)]
    for t, m, c in zip(times, mean, cov):
        sd = np.sqrt(np.clip(np.diag(c), 0.0, None))
        row = [f"{t:11.4g}"] + [f"{v:11.4e}" for v in m] + [f"{v:11.4e}" for v in sd]
        lines.append("  ".join(row))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="auv-gym",
        description="Stochastic AUV dynamics (Itô SDE, eq. 3), its moment predictor (eq. 5), "
                    "Gymnasium env, estimation and RL benchmarks.",
    )
    from auv_gym import __version__

    parser.add_argument("--version", action="version", version=f"auv-gym {__version__}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"auv_gym.commands.{name}").add_parser(sub)
    return parser


def _exit_now_if_a_sink_failed(status: int) -> None:
    """End the process at once (no at-exit handlers) if a Rerun file sink failed: Rerun's
    at-exit shutdown flushes every sink and can block for ever on a failed one (a full
    disk hung a CI run). Everything this command writes is already flushed or staged
    under a temporary name, so nothing is lost by skipping it."""
    rerun_log = sys.modules.get("auv_gym.rerun_log")
    if rerun_log is None or not rerun_log.sink_failed():
        return
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        words = sys.argv[1:] if argv is None else list(argv)
        for w in words:  # argparse drops a value "--" (--x0=--) and skips its type check
            if w.startswith("--") and w.endswith("=--"):
                raise UsageError(f"{w[:-3]}: expected a value, got '--'")
        args = parser.parse_args(words)
        return int(args.run(args) or 0)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except WriteFailed as e:
        print(f"error: {e}", file=sys.stderr)
        _exit_now_if_a_sink_failed(1)
        return 1
    except BrokenPipeError:
        return 1
    except KeyboardInterrupt:
        # Outputs are staged under temporary names: nothing partial has a final name.
        print("interrupted (Ctrl-C): stopped; no output was written under its final name",
              file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
