"""``auv-gym predict``: mean and covariance by the Gaussian-closure moment predictor
(eq. 5–8, SPEC §2, §5; ``--method closure``, the default) or exactly from the
Fokker–Planck equation (SPEC §8, :mod:`auv_gym.fokker_planck`; ``--method fokker-planck``).
Both print the same ``--json`` keys (SPEC §5).

``--rerun FILE.rrd`` also writes a Rerun recording (blueprint "simulation"; the printed
output is unchanged): the predictor's mean ± 3σ (``predict/<v|omega>/<s>/{mean,lower,
upper}``) and the noise-free trajectory (``state/…``), on ``--times`` plus about 1000
evenly spaced times up to the last one (:func:`auv_gym.commands._rerun.display_grid`);
``sim_time`` in seconds, ``step`` the index of the point on that grid. With
``--method fokker-planck`` the recording is :func:`auv_gym.rerun_fp.write_recording`'s:
the exact bands beside the predictor's, and the ω-density and E[v|ω] as coloured 3-D
point clouds over time.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

#: --method choices: name -> what it computes (the help text is generated from this).
METHODS: dict[str, str] = {
    "closure": "the paper's moment equations, eq. 5a/5b (Gaussian closure)",
    "fokker-planck": "exact moments from the Fokker-Planck equation (SPEC §8, no closure; "
                     "seconds to a minute)",
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym import validation as V
    from auv_gym.cli import add_model_options, option

    p = sub.add_parser(
        "predict",
        help="mean and covariance from the moment equations (eq. 5a/5b, Gaussian closure)",
        description="Solve the paper's moment equations (eq. 5a/5b; eq. 7 and the full "
                    "symmetric 6x6 P of eq. 8, with the errata of SPEC §3 corrected) for "
                    "constant forces, from a known initial state (P(0) = 0), and print the "
                    "mean and covariance at the requested times. The ODE is solved with "
                    "scipy's DOP853 (rtol 1e-10, atol 1e-13); P is checked to stay "
                    "positive semi-definite.",
        epilog="example: auv-gym predict --gamma paper-high --times 0,25,50,75,100 --json",
    )
    add_model_options(p)
    p.add_argument("--method", default="closure", choices=tuple(METHODS),
                   help="; ".join(f"{k}: {v}" for k, v in METHODS.items())
                   + " (default closure)")
    p.add_argument("--times", required=True, metavar="T1,T2,..",
                   type=option("--times", V.parse_times),
                   help="output times in s (>= 0, non-decreasing)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"times": [..], "mean": [[6]..], '
                        '"cov": [[[6]x6]..]} instead of a table')
    from auv_gym.commands._rerun import add_rerun_option

    add_rerun_option(p, "the predictor's mean ± 3σ and the noise-free trajectory")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import UsageError, model_from_args, moments_table, print_json
    from auv_gym.commands._rerun import rerun_path
    from auv_gym.moments import ClosureWarning, predict

    rerun = rerun_path("--rerun", args.rerun)
    model = model_from_args(args)
    times = args.times
    method = getattr(args, "method", "closure")
    try:
        if method == "fokker-planck":
            from auv_gym import fokker_planck

            try:
                sol = fokker_planck.predict(model["params"], model["noise"], model["x0"],
                                            model["tau"], times, grid_points=0)
            except ValueError as e:  # e.g. a degenerate ω-density: name the options
                raise UsageError(f"--gamma/--method: {e}") from None
            if rerun is not None:
                write_fp_recording(rerun, model, times)
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ClosureWarning)
                sol = predict(model["params"], model["noise"], model["x0"], model["tau"],
                              times)
            for w in caught:
                print(f"warning: predict: {w.message}", file=sys.stderr)
            if rerun is not None:
                with warnings.catch_warnings():  # said above
                    warnings.simplefilter("ignore", ClosureWarning)
                    write_recording(rerun, model, times)
        if rerun is not None:
            print(f"wrote {rerun}", file=sys.stderr)
    except RuntimeError as e:  # solver failure or loss of PSD: say so in one line
        print(f"error: predict: {e}", file=sys.stderr)
        return 1
    except ValueError as e:  # a horizon refused before running
        raise UsageError(f"--times: {e}") from None
    if args.json:
        print_json({"times": sol.times.tolist(), "mean": sol.mean.tolist(),
                    "cov": sol.cov.tolist()})
    else:
        gamma = ",".join(f"{g:g}" for g in model["noise"].gamma)
        title = (f"Exact moments (Fokker-Planck, SPEC §8), gamma = {gamma}"
                 if method == "fokker-planck" else
                 f"Moment predictor (eq. 5a/5b, Gaussian closure), gamma = {gamma}")
        print(moments_table(sol.times, sol.mean, sol.cov, title))
    return 0


def write_recording(path: Path, model: dict[str, Any], times: list[float]) -> Path:
    """The ``--rerun`` recording of a ``predict`` run (see the module docstring).

    Raises:
        RuntimeError: the predictor failed on the display grid.
        UsageError: the file cannot be written (names ``--rerun``).
    """
    from auv_gym import rerun_log as rl
    from auv_gym.commands._rerun import DISPLAY_POINTS, display_grid, write_failed
    from auv_gym.moments import predict
    from auv_gym.noise import NOISE_FREE

    params, noise, x0, tau = model["params"], model["noise"], model["x0"], model["tau"]
    t_end = max(times)
    grid = display_grid(times, t_end / DISPLAY_POINTS if t_end > 0 else 1.0)
    sol = predict(params, noise, x0, tau, grid)
    noise_free = predict(params, NOISE_FREE, x0, tau, grid).mean
    gamma = ",".join(f"{g:g}" for g in noise.gamma)
    try:
        with rl.Recording(path, blueprint="simulation",
                          recording_name=f"auv-gym predict, gamma = {gamma}") as rec:
            rl.log_states(rec, grid, noise_free, label="noise-free ")
            rl.log_moments(rec, grid, sol.mean, sol.cov, root=rl.PREDICT, label="predictor")
    except OSError as e:
        raise write_failed("--rerun", path, e) from None
    return path


def write_fp_recording(path: Path, model: dict[str, Any], times: list[float]) -> Path:
    """The ``--rerun`` recording of ``--method fokker-planck`` (see the module docstring)."""
    from auv_gym import rerun_fp
    from auv_gym.commands._rerun import DISPLAY_POINTS, display_grid, write_failed

    t_end = max(times)
    grid = display_grid(times, t_end / DISPLAY_POINTS if t_end > 0 else 1.0, max_points=200)
    try:
        return rerun_fp.write_recording(path, model, times, grid)
    except OSError as e:
        raise write_failed("--rerun", path, e) from None
