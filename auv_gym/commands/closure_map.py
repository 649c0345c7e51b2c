"""``auv-gym closure-map``: where the Gaussian closure holds (:mod:`auv_gym.closure_map`)."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym.closure_map import HORIZONS, SCALES

    p = sub.add_parser(
        "closure-map",
        help="the Gaussian closure's error against the exact Fokker-Planck moments over "
             "horizon x noise scale (figure and tables)",
        description="Relative error of the Gaussian closure's (eq. 5) variances and mean "
                    "against the exact moments of the Fokker-Planck equation (SPEC §8) for "
                    "the paper's vehicle and x0 (tau = 0), over horizon x noise scale "
                    "(scale x eq. 10), with the lines where it passes 1% and 10%. Writes "
                    "closure_map.png, closure_map.md and closure_map.json into --out "
                    "(staged: the folder is switched in whole on success). One exact solve "
                    "per noise scale; minutes.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scales", default=",".join(f"{s:g}" for s in SCALES),
                   metavar="S1,S2,..", help="noise scales x eq. (10) (default %(default)s)")
    p.add_argument("--horizons", default=",".join(f"{h:g}" for h in HORIZONS),
                   metavar="T1,T2,..", help="horizons in s, > 0 (default %(default)s)")
    p.add_argument("--degree", default="10", metavar="D",
                   help="Hermite degree of the exact solver (default 10)")
    p.add_argument("--max-nfev", default="40000", metavar="N",
                   help="per noise scale, give up the exact solve after N evaluations and "
                        "mark the later horizons unresolved (default 40000)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import UsageError, float_list, positive_int, times_list
    from auv_gym.closure_map import compute, first_crossings_markdown, write
    from auv_gym.outputs import OutputError, check_replaceable

    scales = float_list("--scales", args.scales)
    if any(s <= 0 for s in scales):
        raise UsageError(f"--scales: must be > 0, got {args.scales!r}")
    horizons = times_list("--horizons", args.horizons)
    if any(h <= 0 for h in horizons) or len(set(horizons)) != len(horizons):
        raise UsageError(f"--horizons: must be > 0 and increasing, got {args.horizons!r}")
    degree = positive_int("--degree", args.degree, minimum=6)
    max_nfev = positive_int("--max-nfev", args.max_nfev, minimum=100)
    try:
        check_replaceable(args.out)
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    cm = compute(sorted(scales), horizons, degree=degree,
                 progress=lambda m: print(m, file=sys.stderr), max_nfev=max_nfev)
    try:
        files = write(cm, args.out)
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    print(first_crossings_markdown(cm))
    print(f"wrote {', '.join(str(f) for f in files.values())}")
    return 0
