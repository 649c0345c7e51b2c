"""``auv-gym paper``: reproduce the paper's section 4 (SPEC §4) into a folder."""

from __future__ import annotations

import argparse
import sys


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce section 4: tables 1-3 (predictor, Monte Carlo and the exact "
             "Fokker-Planck solution vs the paper), figures 3-8, a report",
        description="Reproduce the paper's section 4: tables 1-3 side by side with the paper's "
                    "numbers (ratio columns) from the moment predictor (eq. 5), from Monte "
                    "Carlo of the SDE (eq. 3) and exactly from the Fokker-Planck equation "
                    "(SPEC §8, column \"exact (Fokker-Planck)\"), figures 3-8 as PNG, and "
                    "report.md saying where the numbers differ and why, with the closure's "
                    "error against the exact solution. Forces are zero (the paper does not "
                    "state them).",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    p.add_argument("--paths", default="20000", metavar="N",
                   help="Monte Carlo paths per noise set (default 20000)")
    p.add_argument("--dt", default="0.01", metavar="DT", help="SDE step in s (default 0.01)")
    p.add_argument("--scheme", default="sra", choices=("em", "sra"),
                   help="SDE scheme: em (Euler-Maruyama) or sra (Rossler SRA1, strong order "
                        "1.5; default)")
    p.add_argument("--seed", default="2009", metavar="S", help="random seed (default 2009)")
    p.add_argument("--progress", action="store_true", help="progress bars on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import UsageError, output_folder, positive_float, positive_int
    from auv_gym.paper import reproduce, tables_markdown, write_all

    n_paths = positive_int("--paths", args.paths, minimum=2)
    dt = positive_float("--dt", args.dt)
    if dt > 1.0:
        raise UsageError(f"--dt: must be <= 1 s for a meaningful SDE step, got {dt}")
    seed = positive_int("--seed", args.seed, minimum=0)
    out = output_folder("--out", args.out)
    rep = reproduce(n_paths=n_paths, dt=dt, scheme=args.scheme, seed=seed,
                    progress=args.progress or sys.stderr.isatty())
    files = write_all(rep, out)
    print(tables_markdown(rep))
    print(f"wrote {len(files)} files to {out}/ (report: {files['report']})")
    return 0
