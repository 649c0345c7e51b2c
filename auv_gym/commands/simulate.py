"""``auv-gym simulate``: Monte Carlo mean and covariance of the SDE (eq. 3; SPEC §1, §5).

Integrates ``--paths`` sample paths of dx = a(x, tau) dt + b dB with Euler–Maruyama or
Rößler's SRA1 (strong order 1.5 for this additive noise) and prints the empirical mean
and unbiased covariance at the requested times (streamed: paths are never stored).
``--paths`` must be at least 2: the unbiased covariance of a single path is undefined
(0/0), and the SPEC's JSON keys leave no room for a null.
"""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym.cli import add_model_options

    p = sub.add_parser(
        "simulate",
        help="Monte Carlo mean and covariance of the SDE (Euler–Maruyama or SRA1)",
        description="Simulate N sample paths of the Itô SDE dx = a(x, tau) dt + b dB "
                    "(eq. 3) from a known initial state with constant forces, and print "
                    "the empirical mean and unbiased covariance over the paths at the "
                    "requested times. The fused numba kernel (both cores, random numbers "
                    "drawn in the kernel) is the default backend; a seed reproduces the "
                    "result exactly, whatever the number of threads. Output times need "
                    "not be multiples of --dt (a last shorter step lands on each).",
        epilog="example: auv-gym simulate --gamma paper-high --paths 10000 "
               "--times 0,25,50,75,100 --scheme sra --seed 1 --json",
    )
    add_model_options(p)
    g = p.add_argument_group("simulation")
    g.add_argument("--paths", required=True, metavar="N",
                   help="number of sample paths (>= 2: the covariance needs two)")
    g.add_argument("--times", required=True, metavar="T1,T2,..",
                   help="output times in s (>= 0, non-decreasing)")
    g.add_argument("--dt", default="0.01", metavar="DT",
                   help="integration step in s (default 0.01)")
    g.add_argument("--scheme", default="em", choices=("em", "sra"),
                   help="em: Euler–Maruyama (strong order 1 here); sra: Rößler SRA1 "
                        "(strong order 1.5 for additive noise, weak bias O(dt²)) "
                        "(default em)")
    g.add_argument("--seed", default=None, metavar="S",
                   help="integer >= 0 for a reproducible run (default: fresh entropy, "
                        "shown in the table's title)")
    g.add_argument("--backend", default="numba", choices=("numba", "numpy"),
                   help="numba: fused parallel kernel; numpy: reference steps, same "
                        "statistics, different random numbers (default numba)")
    g.add_argument("--progress", action="store_true",
                   help="progress bar on stderr (default: only when stderr is a terminal)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"times": [..], "mean": [[6]..], '
                        '"cov": [[[6]x6]..], "paths": N} instead of a table')
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import (
        UsageError,
        model_from_args,
        moments_table,
        positive_float,
        positive_int,
        print_json,
        times_list,
    )
    from auv_gym.integrators import simulate

    model = model_from_args(args)
    times = times_list("--times", args.times)
    try:
        paths = positive_int("--paths", args.paths, minimum=1)
    except UsageError as e:
        raise UsageError(f"{e} (need at least 2 paths for a covariance)") from None
    if paths < 2:
        raise UsageError("--paths: must be >= 2: the unbiased covariance of one path is "
                         f"undefined, got {paths}")
    dt = positive_float("--dt", args.dt)
    seed = None if args.seed is None else positive_int("--seed", args.seed, minimum=0)
    progress = bool(args.progress or sys.stderr.isatty())
    try:
        res = simulate(model["params"], model["noise"], model["x0"], model["tau"], times,
                       paths, dt=dt, scheme=args.scheme, seed=seed, backend=args.backend,
                       progress=progress)
    except FloatingPointError as e:
        raise UsageError(f"--dt: {e}") from None
    if args.json:
        print_json({"times": res.times.tolist(), "mean": res.mean.tolist(),
                    "cov": res.cov.tolist(), "paths": res.paths})
    else:
        gamma = ",".join(f"{v:g}" for v in model["noise"].gamma)
        title = (f"Monte Carlo ({res.scheme}, dt = {res.dt:g} s, {res.paths} paths, "
                 f"seed = {res.seed}, {res.backend}), gamma = {gamma}")
        print(moments_table(res.times, res.mean, res.cov, title))
    return 0
