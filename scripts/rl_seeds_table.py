"""Multi-seed statistics of RL agents beside the classical controllers (rliable method).

Every model of every ``--method`` plays the same ``--episodes`` paired episodes per
scenario as LQR and feedback linearization (default, rough sea, force-proportional,
correlated, unseen vehicle); scores normalized against the best classical controller;
IQM, median, mean and optimality gap with stratified bootstrap 95 % intervals and
performance profiles (:mod:`auv_gym.rl.seeds`, :mod:`auv_gym.rl.stats`). Writes
``seeds.json``, ``seeds.md`` and ``seeds.png`` into ``--out``.

Usage:
    .venv/bin/python scripts/rl_seeds_table.py --method sac=RUN0/best_model.zip,RUN1/... \
        [--method sac-robust=...] [--episodes 100] [--seed 0] [--out auv_gym/rl/eval/seeds] \
        [--scenarios default,rough-sea,...]

A method's runs are comma-separated model files, or run folders (their best_model.zip).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from auv_gym.rl.seeds import SEED_SCENARIOS, run_seeds_table


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--method", action="append", required=True, metavar="NAME=RUNS",
                   help="a method and its runs (comma-separated model files or run "
                        "folders; repeatable)")
    p.add_argument("--episodes", type=int, default=100, help="paired episodes (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes (default 0)")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap resamples (default 2000)")
    p.add_argument("--out", default="auv_gym/rl/eval/seeds",
                   help="output directory (default auv_gym/rl/eval/seeds, committed)")
    p.add_argument("--scenarios", default=",".join(SEED_SCENARIOS), metavar="A,B,...",
                   help="comma-separated scenarios (default all: "
                        f"{', '.join(SEED_SCENARIOS)})")
    args = p.parse_args(argv)
    scenarios = args.scenarios.split(",")
    unknown = [s for s in scenarios if s not in SEED_SCENARIOS]
    if unknown or not scenarios:
        p.error(f"--scenarios: unknown {', '.join(unknown)}; known: "
                f"{', '.join(SEED_SCENARIOS)}")
    if args.episodes < 2:
        p.error("--episodes: must be >= 2")
    methods: dict[str, list[str]] = {}
    for item in args.method:
        name, sep, runs = item.partition("=")
        if not sep or not name or not runs:
            p.error(f"--method: expected NAME=RUNS, got {item!r}")
        files = []
        for r in runs.split(","):
            f = Path(r) / "best_model.zip" if Path(r).is_dir() else Path(r)
            if not f.is_file():
                p.error(f"--method {name}: no model file {f}")
            files.append(str(f))
        methods[name] = files
    command = " ".join(shlex.quote(a) for a in ["scripts/rl_seeds_table.py",
                                                *(sys.argv[1:] if argv is None else argv)])
    run_seeds_table(args.out, methods, episodes=args.episodes, seed=args.seed,
                    reps=args.reps, command=command,
                    scenarios={s: SEED_SCENARIOS[s] for s in scenarios})
    print((Path(args.out) / "seeds.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
