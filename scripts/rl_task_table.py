"""Multi-seed table of the partial-observation or torpedo agents against their classical
reference, on the same paired episodes (:mod:`auv_gym.rl.task_table`).

Usage:
    .venv/bin/python scripts/rl_task_table.py --setting belief|torpedo
        --method NAME=MODEL.zip[,MODEL.zip...] [--method ...] [--references lqg,...]
        [--episodes 100] [--seed 0] [--out auv_gym/rl/eval/tasks] [--reuse]

Writes ``<out>/<setting>.json`` and ``<out>/<setting>.md`` (the command heads the
Markdown); one line per evaluated policy on stderr. ``--reuse`` takes the evaluations of
policies already in ``<out>/<setting>.json`` (same files by sha256, same episodes and
seed) from it instead of re-running them.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from auv_gym.rl.task_table import SETTINGS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--setting", required=True, choices=list(SETTINGS))
    p.add_argument("--method", action="append", default=[], metavar="NAME=M1.zip,M2.zip",
                   help="a method and its runs' model files (one per training seed)")
    p.add_argument("--references", default=None,
                   help="comma-separated references of the setting (default: its default)")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    p.add_argument("--out", default="auv_gym/rl/eval/tasks")
    p.add_argument("--reuse", action="store_true",
                   help="reuse the evaluations already in <out>/<setting>.json")
    args = p.parse_args(argv)
    methods: dict[str, list[str]] = {}
    for m in args.method:
        name, sep, files = m.partition("=")
        paths = [f for f in files.split(",") if f]
        if not sep or not name or not paths:
            p.error(f"--method: expected NAME=MODEL.zip[,MODEL.zip...], got {m!r}")
        missing = [f for f in paths if not Path(f).is_file()]
        if missing:
            p.error(f"--method {name}: no such file: {missing[0]}")
        methods[name] = paths
    if args.episodes < 2:
        p.error(f"--episodes: must be >= 2, got {args.episodes}")
    refs = None if args.references is None else [r for r in args.references.split(",") if r]
    import torch

    torch.set_num_threads(1)
    import json

    from auv_gym.outputs import OutputError
    from auv_gym.rl.evaluate_table import write_json_and_markdown
    from auv_gym.rl.task_table import compute_task_table, markdown

    old = Path(args.out) / f"{args.setting}.json"
    reuse = json.loads(old.read_text()) if args.reuse and old.is_file() else None
    try:
        table = compute_task_table(args.setting, methods, args.episodes, args.seed,
                                   args.reps, refs, reuse=reuse)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    command = " ".join(shlex.quote(a) for a in
                       [".venv/bin/python", "scripts/rl_task_table.py",
                        *(sys.argv[1:] if argv is None else argv)])
    table["command"] = command
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        write_json_and_markdown(out, args.setting, table, markdown(table), command)
    except OutputError as e:
        print(f"error: --out: {e}", file=sys.stderr)
        return 2
    print(markdown(table))
    return 0


if __name__ == "__main__":
    sys.exit(main())
