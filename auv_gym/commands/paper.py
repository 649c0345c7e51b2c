"""``auv-gym paper``: reproduce the paper's section 4 (SPEC §4) into a folder."""

from __future__ import annotations

import argparse
import sys

from auv_gym import validation as V


def _dt(name: str, text: str) -> float:
    dt = V.positive(name, V.parse_float(name, text))
    if dt > 1.0:
        raise ValueError(f"{name}: must be <= 1 s for a meaningful SDE step, got {dt}")
    return dt


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym.cli import option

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
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created; written whole into a staging folder "
                        "beside it and switched in when complete, so a kill leaves the "
                        "previous results; a non-empty folder not written by auv-gym is "
                        "refused)")
    p.add_argument("--paths", default="20000", metavar="N",
                   type=option("--paths", V.parse_int, 2),
                   help="Monte Carlo paths per noise set (default 20000)")
    p.add_argument("--dt", default="0.01", metavar="DT", type=option("--dt", _dt),
                   help="SDE step in s, <= 1 (default 0.01)")
    p.add_argument("--scheme", default="sra", choices=("em", "sra"),
                   help="SDE scheme: em (Euler-Maruyama) or sra (Rossler SRA1, strong order "
                        "1.5; default)")
    p.add_argument("--seed", default="2009", metavar="S", type=option("--seed", V.parse_int, 0),
                   help="random seed (default 2009)")
    p.add_argument("--progress", action="store_true", help="progress bars on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import UsageError
    from auv_gym.outputs import OutputError, check_replaceable, staged_dir
    from auv_gym.paper import reproduce, tables_markdown, write_all

    n_paths, dt, seed = args.paths, args.dt, args.seed
    try:  # before any work: a bad destination fails at once
        out = check_replaceable(args.out)
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    rep = reproduce(n_paths=n_paths, dt=dt, scheme=args.scheme, seed=seed,
                    progress=args.progress or sys.stderr.isatty())
    info = {"command": "auv-gym paper", "paths": n_paths, "dt": dt, "scheme": args.scheme,
            "seed": seed}
    try:
        with staged_dir(out, info=info) as stage:
            files = write_all(rep, stage)
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    except OSError as e:  # disk full, permissions: the previous results are untouched
        print(f"error: --out: cannot write {str(out)!r}: {e.strerror or e}; nothing was "
              "changed there", file=sys.stderr)
        return 1
    print(tables_markdown(rep))
    print(f"wrote {len(files)} files to {out}/ (report: {out / files['report'].name})")
    return 0
