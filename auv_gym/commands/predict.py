"""``auv-gym predict``: the Gaussian-closure moment predictor (eq. 5–8, SPEC §2, §5)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym.cli import add_model_options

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
    p.add_argument("--times", required=True, metavar="T1,T2,..",
                   help="output times in s (>= 0, non-decreasing)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"times": [..], "mean": [[6]..], '
                        '"cov": [[[6]x6]..]} instead of a table')
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import model_from_args, moments_table, print_json, times_list
    from auv_gym.moments import predict

    model = model_from_args(args)
    times = times_list("--times", args.times)
    try:
        sol = predict(model["params"], model["noise"], model["x0"], model["tau"], times)
    except RuntimeError as e:  # solver failure or loss of PSD: say so in one line
        print(f"error: predict: {e}", file=sys.stderr)
        return 1
    if args.json:
        print_json({"times": sol.times.tolist(), "mean": sol.mean.tolist(),
                    "cov": sol.cov.tolist()})
    else:
        gamma = ",".join(f"{g:g}" for g in model["noise"].gamma)
        print(moments_table(sol.times, sol.mean, sol.cov,
                            f"Moment predictor (eq. 5a/5b, Gaussian closure), gamma = {gamma}"))
    return 0
