"""The evaluation table of the RL baselines against the classical controllers.

Zero action, LQR, feedback linearization and the shipped SAC / PPO agents
(``auv_gym/rl/models``; ``sac-fp`` is the same SAC configuration trained under
force-proportional noise) on four scenarios (default ``paper-high`` noise, rough sea =
10 × ``paper-high``, force-proportional noise, the time-correlated OU disturbance),
``--episodes`` episodes each on seeds ``--seed …``; writes ``table.json``, ``table.md``,
``table.png`` and ``episodes.rrd`` (one episode per policy side by side) into ``--out``.
See :mod:`auv_gym.rl.evaluate_table` for the metrics.

Usage:
    .venv/bin/python scripts/eval_table.py [--episodes 100] [--seed 0] [--out auv_gym/rl/eval]
        [--policy NAME=SPEC ...] [--scenarios default,rough-sea,force-prop,correlated]
        [--ray [ADDRESS]]

``--ray [ADDRESS]`` runs the cells as Ray tasks (the same numbers but the wall times).
"""

from __future__ import annotations

import argparse
import shlex
import sys

from auv_gym.rl.evaluate_table import CLASSICAL, DEFAULT_AGENTS, SCENARIOS, run_table


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=100, help="episodes per cell (default 100)")
    p.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    p.add_argument("--out", default="auv_gym/rl/eval",
                   help="output directory (default auv_gym/rl/eval, committed)")
    p.add_argument("--policy", action="append", default=None, metavar="NAME=SPEC",
                   help="a policy to compare (repeatable; default: zero, lqr, fl and the "
                        "shipped agents); SPEC is zero|lqr|fl or a model .zip")
    p.add_argument("--scenarios", default=",".join(SCENARIOS),
                   help=f"comma-separated subset of {','.join(SCENARIOS)}")
    from auv_gym.executors import ExecutorError, add_ray_option, ray_executor_from_option

    add_ray_option(p, "the cells")
    args = p.parse_args(argv)
    try:
        executor = ray_executor_from_option(args.ray)
        if args.ray is not None:
            executor.start()  # an address that cannot be reached: refused before any work
    except ExecutorError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.episodes < 2:
        p.error("--episodes: must be >= 2")
    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if bad or not names:
        p.error(f"--scenarios: unknown {bad}; known: {', '.join(SCENARIOS)}")
    policies = None
    if args.policy:
        policies = {}
        for item in args.policy:
            name, sep, spec = item.partition("=")
            if not sep or not name or not spec:
                p.error(f"--policy: expected NAME=SPEC, got {item!r}")
            policies[name] = spec
    else:
        policies = {c: c for c in CLASSICAL}
        policies.update({n: str(m) for n, m in DEFAULT_AGENTS.items() if m.is_file()})
    cmd = " ".join(shlex.quote(a) for a in [".venv/bin/python", "scripts/eval_table.py",
                                            *(sys.argv[1:] if argv is None else argv)])
    table = run_table(args.out, policies, {s: SCENARIOS[s] for s in names}, args.episodes,
                      args.seed, command=cmd, executor=executor)
    print(open(f"{args.out}/table.md").read())
    print(f"wrote {args.out}/table.json, table.md, table.png, episodes.rrd "
          f"({table['wall_time_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
