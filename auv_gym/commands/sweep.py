"""``auv-gym sweep``: training seeds × tasks × algorithms as independent trials
(:mod:`auv_gym.sweep`), Ray tasks with ``--ray``; resumable; statistics on the finished
trials (:mod:`auv_gym.rl.stats`).

    auv-gym sweep --algos sac,ppo --seeds 0-9 [--tasks AUVStabilize-v0,..] --out DIR
                  [--timesteps N] [--noise NAME] [--eval-episodes N]
                  [--hyperparams ALGO=FILE]... [--ray [ADDRESS]]

Running the same command again after an interruption (Ctrl-C, a killed worker, a lost
node) runs only the trials without a score file; each trial folder is what ``auv-gym
train`` writes, staged, so an interrupted trial leaves nothing under its final name.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from auv_gym.cli import UsageError, positive_int


def _seeds(text: str) -> list[int]:
    """'0-9', '1,3,5' or a mix ('0-3,7')."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise UsageError(f"--seeds: expected seeds like 0-9 or 1,3,5, got {text!r}"
                             ) from None
        if a < 0 or b < a:
            raise UsageError(f"--seeds: a range must be LO-HI with 0 <= LO <= HI, got "
                             f"{part!r}")
        out += [s for s in range(a, b + 1) if s not in out]
    if not out:
        raise UsageError("--seeds: no seed given")
    return out


def add_parser(subparsers: Any) -> None:
    from auv_gym.commands._executor import add_ray_option
    from auv_gym.evaluation import ENV_ID, NOISE_CHOICES

    p = subparsers.add_parser(
        "sweep",
        help="train seeds × tasks × algorithms (Ray tasks with --ray), resumable, with "
             "IQM / bootstrap statistics",
        description="Train every (algorithm, task, seed) with the library function of "
                    "'auv-gym train' into DIR/<task>/<algo>-<seed>, score each last model "
                    "against the best classical controller on the same evaluation "
                    "episodes, and write DIR/summary.json (IQM, median, mean, optimality "
                    "gap with 95% stratified-bootstrap intervals, performance profile). "
                    "Run it again to resume: finished trials are kept.",
    )
    p.add_argument("--algos", default="sac", metavar="sac,ppo",
                   help="algorithms (default sac)")
    p.add_argument("--tasks", default=ENV_ID, metavar="ID,..",
                   help=f"tasks (default {ENV_ID})")
    p.add_argument("--seeds", default="0-4", metavar="0-9|1,3,5",
                   help="training seeds (default 0-4)")
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep folder")
    p.add_argument("--timesteps", default=None, metavar="N",
                   help="environment steps per trial (default: the YAML's n_timesteps)")
    p.add_argument("--noise", default="paper-high", metavar="|".join(NOISE_CHOICES),
                   help="process noise of training and evaluation (default paper-high)")
    p.add_argument("--eval-episodes", default="10", metavar="N",
                   help="evaluation episodes per trial and reference (default 10)")
    p.add_argument("--hyperparams", action="append", default=[], metavar="ALGO=FILE",
                   help="rl-zoo3 YAML for one algorithm (default "
                        "auv_gym/rl/hyperparams/<algo>.yml); repeat per algorithm")
    add_ray_option(p, "the trials")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from auv_gym.commands._executor import executor_from_args
    from auv_gym.evaluation import NOISE_CHOICES
    from auv_gym.outputs import OutputError

    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    for a in algos:
        if a not in ("sac", "ppo"):
            raise UsageError(f"--algos: expected sac or ppo, got {a!r}")
    if not algos:
        raise UsageError("--algos: no algorithm given")
    tasks = [t.strip().removeprefix("auv_gym:") for t in args.tasks.split(",") if t.strip()]
    seeds = _seeds(args.seeds)
    if args.noise not in NOISE_CHOICES:
        raise UsageError(f"--noise: expected one of {', '.join(NOISE_CHOICES)}, "
                         f"got {args.noise!r}")
    timesteps = None if args.timesteps is None else positive_int("--timesteps",
                                                                 args.timesteps)
    episodes = positive_int("--eval-episodes", args.eval_episodes, minimum=2)
    try:
        from auv_gym import sweep as S
        from auv_gym.rl.train import load_hyperparams
    except ImportError as e:
        raise UsageError(f"--algos: training needs the 'rl' extra ({e})") from None
    try:
        S.check_tasks(tasks)
    except ValueError as e:
        raise UsageError(f"--tasks: {str(e).removeprefix('tasks: ')}") from None
    hp: dict[str, Any] = {}
    for item in args.hyperparams:
        algo, sep, path = item.partition("=")
        if not sep or algo not in algos:
            raise UsageError(f"--hyperparams: expected ALGO=FILE with ALGO one of "
                             f"{', '.join(algos)}, got {item!r}")
        try:
            hp[algo] = load_hyperparams(algo, path=path)
        except ValueError as e:
            raise UsageError(f"--hyperparams: {e}") from None
    settings = S.SweepSettings(timesteps=timesteps, noise=args.noise,
                               eval_episodes=episodes, hyperparams=hp)
    executor = executor_from_args(args)
    try:
        summary = S.run_sweep(algos, tasks, seeds, args.out, settings, executor=executor,
                              log=lambda line: print(line, file=sys.stderr))
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    tr = summary["trials"]
    print(f"sweep: {tr['total']} trials ({tr['run']} run now, {tr['reused']} reused) -> "
          f"{args.out}/summary.json")
    for algo, st in summary["statistics"]["methods"].items():
        iqm = st["iqm"]
        print(f"{algo}: IQM normalized score {iqm['value']:.3f} "
              f"[{iqm['lo']:.3f}, {iqm['hi']:.3f}] (95% stratified bootstrap)")
    return 0
