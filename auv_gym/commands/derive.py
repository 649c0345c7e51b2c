"""``auv-gym derive``: the moment equations derived symbolically (eq. A.2 → eq. 7–8)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "derive",
        help="derive the moment equations (eq. 7-8) symbolically; compare with the paper",
        description="Derive the mean (eq. 5a/7) and covariance (eq. 5b/8, all 21 entries) "
                    "equations with sympy: the Kolmogorov backward operator (eq. A.2) applied "
                    "to x_i and x_i x_j, expectations in raw moments, Gaussian closure of the "
                    "third moments (Isserlis), dP_ij = dE[x_i x_j] - <x_i>d<x_j> - "
                    "<x_j>d<x_i>. --compare-paper diffs the result against eq. 7 and eq. 8 "
                    "as printed and names the errata (SPEC §3).",
    )
    p.add_argument("--which", choices=("mean", "cov", "all"), default="all",
                   help="which equations to print (default all)")
    p.add_argument("--latex", action="store_true", help="print LaTeX instead of plain text")
    p.add_argument("--compare-paper", action="store_true",
                   help="also compare with the paper's eq. 7 and eq. 8 as printed")
    p.add_argument("--force-proportional", action="store_true",
                   help="derive with force-proportional noise b = diag(gX X/m, ..., gN N/Iz) "
                        "instead of additive b = diag(g1..g6)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.symbolic import render_comparison, render_equations

    print(render_equations(args.which, latex=args.latex,
                           force_proportional=args.force_proportional))
    if args.compare_paper:
        print()
        print(render_comparison(latex=args.latex))
    return 0
