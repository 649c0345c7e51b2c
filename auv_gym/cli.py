"""The ``auv-gym`` command line (SPEC §5). Thin: parses, validates, calls the library.

Each subcommand lives in :mod:`auv_gym.commands` as a module with
``add_parser(subparsers)`` (registers its options and ``set_defaults(run=...)``).
Bad input raises :class:`UsageError`, printed as one line, exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Subcommand modules under auv_gym.commands, in --help order.
COMMANDS = ("predict", "simulate", "derive", "paper", "view", "evaluate", "train", "bench",
            "closure_map")


class UsageError(Exception):
    """Bad command-line input; the message names the option. Exit status 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (no usage dump) with exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def float_list(option: str, text: str, count: int | None = None) -> list[float]:
    """Parse 'a,b,c' into finite floats; ``count`` enforces how many. Names ``option``."""
    parts = [p.strip() for p in str(text).split(",")]
    if any(p == "" for p in parts):
        raise UsageError(f"{option}: empty entry in {text!r}")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f"{option}: not a list of numbers: {text!r}") from None
    if count is not None and len(vals) != count:
        raise UsageError(f"{option}: expected {count} comma-separated numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise UsageError(f"{option}: numbers must be finite, got {text!r}")
    return vals


def times_list(option: str, text: str) -> list[float]:
    """Parse output times: finite, >= 0, non-decreasing."""
    vals = float_list(option, text)
    if any(v < 0 for v in vals):
        raise UsageError(f"{option}: times must be >= 0, got {text!r}")
    if any(b < a for a, b in itertools.pairwise(vals)):
        raise UsageError(f"{option}: times must be in non-decreasing order, got {text!r}")
    return vals


def add_model_options(p: argparse.ArgumentParser) -> None:
    """The model options shared by ``predict`` and ``simulate`` (SPEC §5)."""
    g = p.add_argument_group("model (defaults: the paper's vehicle, SPEC §1)")
    g.add_argument("--mass", default="123.8", metavar="M", help="mass in kg (default 123.8)")
    g.add_argument("--inertia", default="5.46,5.29,5.72", metavar="IX,IY,IZ",
                   help="principal inertias in kg·m² (default 5.46,5.29,5.72)")
    g.add_argument("--x0", default="0.03,0.04,0.045,0.252,-0.189,0.147", metavar="v1,..,v6",
                   help="initial state vx,vy,vz (m/s), p,q,r (rad/s) (default: the paper's)")
    g.add_argument("--force", default="0,0,0,0,0,0", metavar="X,Y,Z,K,M,N",
                   help="constant forces (N) and moments (N·m) (default 0: the paper "
                        "does not state its forces)")
    g.add_argument("--gamma", default="paper-low", metavar="paper-low|paper-high|g1,..,g6",
                   help="additive noise intensities b = diag(g) (default paper-low, eq. 9)")


def model_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Validate the model options into library objects; UsageError names the option."""
    from auv_gym.dynamics import VehicleParams
    from auv_gym.noise import NOISE_PRESETS, AdditiveNoise

    (mass,) = float_list("--mass", args.mass, 1)
    inertia = float_list("--inertia", args.inertia, 3)
    if mass <= 0:
        raise UsageError(f"--mass: must be > 0, got {mass}")
    if any(i <= 0 for i in inertia):
        raise UsageError(f"--inertia: inertias must be > 0, got {args.inertia}")
    try:
        params = VehicleParams(mass, *inertia)
    except ValueError as e:
        raise UsageError(f"--inertia: {e}") from None
    x0 = np.array(float_list("--x0", args.x0, 6))
    tau = np.array(float_list("--force", args.force, 6))
    if args.gamma in ("paper-low", "paper-high"):
        noise = NOISE_PRESETS[args.gamma]
    else:
        try:
            gamma = float_list("--gamma", args.gamma, 6)
        except UsageError:
            raise UsageError(
                f"--gamma: expected paper-low, paper-high or 6 comma-separated numbers, "
                f"got {args.gamma!r}") from None
        if any(v < 0 for v in gamma):
            raise UsageError(f"--gamma: noise intensities must be >= 0, got {args.gamma}")
        noise = AdditiveNoise(tuple(gamma))
    return {"params": params, "x0": x0, "tau": tau, "noise": noise}


def positive_int(option: str, text: str, minimum: int = 1) -> int:
    try:
        v = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{option}: expected an integer, got {text!r}") from None
    if v < minimum:
        raise UsageError(f"{option}: must be >= {minimum}, got {v}")
    return v


def positive_float(option: str, text: str) -> float:
    (v,) = float_list(option, text, 1)
    if v <= 0:
        raise UsageError(f"{option}: must be > 0, got {v}")
    return v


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
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"auv_gym.commands.{name}").add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return int(args.run(args) or 0)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 1


if __name__ == "__main__":
    sys.exit(main())
