"""``auv-gym train``: train a stable-baselines3 agent on a task of the suite.

    auv-gym train --algo sac|ppo [--task ID] [--actuation A] [--obs state|sensors|belief]
                  [--randomize]
                  [--timesteps N] [--seed S] [--noise NOISE] [--out DIR]
                  [--hyperparams FILE] [--eval-freq N] [--eval-episodes N] [--threads N]
                  [--no-progress] [--no-rerun]

Thin: validates the options and calls :func:`auv_gym.rl.train.train` (see there for what
goes into ``DIR``: best and last models with their VecNormalize statistics,
evaluations.npz, the learning curves in train.rrd, metadata.json). The run is written into
a staging folder that replaces ``DIR`` only when it has finished; every mistake in the
hyperparameter file is one line naming the key, exit 2, before anything is created.
Needs the ``rl`` extra.
"""

from __future__ import annotations

import argparse
import shlex
from typing import Any

from auv_gym.cli import UsageError, positive_int


def add_parser(subparsers: Any) -> None:
    from auv_gym.envs.tasks import TASKS
    from auv_gym.evaluation import ENV_ID, NOISE_CHOICES

    p = subparsers.add_parser(
        "train",
        help="train a SAC or PPO agent (stable-baselines3) on a task (AUVStabilize-v0)",
        description="Train a stable-baselines3 agent on a task of the suite (default "
                    "AUVStabilize-v0) with the rl-zoo3 hyperparameters of "
                    "auv_gym/rl/hyperparams/<algo>.yml (the task's entry), "
                    "periodic deterministic evaluation, and the best and last models "
                    "saved with their normalization statistics into --out (written "
                    "whole when the run has finished; a failed run keeps the previous "
                    "outputs). A hyperparameter file naming a policy module.Class "
                    "imports that module: it is trusted like code.",
    )
    p.add_argument("--algo", required=True, metavar="sac|ppo", help="the algorithm")
    p.add_argument("--task", default=ENV_ID, metavar="|".join(TASKS),
                   help=f"the task (default {ENV_ID})")
    from auv_gym.envs.actuation import ACTUATIONS

    p.add_argument("--actuation", default="wrench", metavar="|".join(ACTUATIONS),
                   help="the env's actuation (default wrench; torpedo: surge + fin "
                        "moments, underactuated)")
    p.add_argument("--obs", default="state", metavar="state|sensors|belief",
                   help="observation: the true state (default), the sensor readings, or "
                        "belief: the readings through LQG's EKF, the agent seeing its mean "
                        "(auv_gym.rl.belief; AUVStabilize-v0, not with --randomize)")
    p.add_argument("--randomize", action="store_true",
                   help="domain randomization while training (vehicle mass/inertia "
                        "+-20%%, noise preset x [0.7, 1.4], an OU current half the time, "
                        "initial box x [0.5, 1.5]; auv_gym.envs.randomize); evaluations "
                        "stay on the nominal env of --noise")
    p.add_argument("--timesteps", default=None, metavar="N",
                   help="environment steps (default: n_timesteps of the YAML)")
    p.add_argument("--seed", default="0", metavar="S", help="seed of everything (default 0)")
    p.add_argument("--noise", default="paper-high", metavar="|".join(NOISE_CHOICES),
                   help="process noise of the training env (default paper-high, eq. 10)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output directory (default results/runs/<algo>-<seed>)")
    p.add_argument("--hyperparams", default=None, metavar="FILE",
                   help="rl-zoo3 YAML keyed by env id, project-only keys under "
                        "'auv-gym' (default auv_gym/rl/hyperparams/<algo>.yml)")
    p.add_argument("--eval-freq", default=None, metavar="N",
                   help="timesteps between deterministic evaluations, 0 = none "
                        "(default: the YAML's eval_freq)")
    p.add_argument("--eval-episodes", default=None, metavar="N",
                   help="episodes per evaluation (default: the YAML's n_eval_episodes)")
    p.add_argument("--threads", default="1", metavar="N",
                   help="torch threads (default 1: reproducible and fastest for small MLPs)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-rerun", action="store_true",
                   help="do not write the learning curves to DIR/train.rrd")
    p.set_defaults(run=run)


def _nonneg_int(option: str, text: str | None) -> int | None:
    if text is None:
        return None
    return positive_int(option, text, minimum=0)


def _command_line(args: argparse.Namespace) -> str:
    """The command as parsed (what metadata.json records), options in a fixed order."""
    parts = ["auv-gym", "train", "--algo", args.algo]
    if args.task != "AUVStabilize-v0":
        parts += ["--task", args.task]
    if args.actuation != "wrench":
        parts += ["--actuation", args.actuation]
    if args.obs != "state":
        parts += ["--obs", args.obs]
    if args.randomize:
        parts.append("--randomize")
    for opt, val in (("--timesteps", args.timesteps), ("--seed", args.seed),
                     ("--noise", args.noise), ("--out", args.out),
                     ("--hyperparams", args.hyperparams), ("--eval-freq", args.eval_freq),
                     ("--eval-episodes", args.eval_episodes), ("--threads", args.threads)):
        if val is not None:
            parts += [opt, str(val)]
    parts += [flag for flag, on in (("--no-progress", args.no_progress),
                                    ("--no-rerun", args.no_rerun)) if on]
    return " ".join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:
    from auv_gym.envs.tasks import TASKS
    from auv_gym.evaluation import NOISE_CHOICES

    if args.algo not in ("sac", "ppo"):
        raise UsageError(f"--algo: expected sac or ppo, got {args.algo!r}")
    if args.task not in TASKS:
        raise UsageError(f"--task: expected one of {', '.join(TASKS)}, got {args.task!r}")
    if args.obs not in ("state", "sensors", "belief"):
        raise UsageError(f"--obs: expected state, sensors or belief, got {args.obs!r}")
    from auv_gym.envs.actuation import ACTUATIONS

    if args.actuation not in ACTUATIONS:
        raise UsageError(f"--actuation: expected one of {', '.join(ACTUATIONS)}, "
                         f"got {args.actuation!r}")
    if args.obs == "belief" and args.randomize:
        raise UsageError("--obs belief: cannot be combined with --randomize (the filter "
                         "uses the nominal vehicle and noise)")
    if args.obs == "belief" and args.task != "AUVStabilize-v0":
        raise UsageError(f"--obs belief: only AUVStabilize-v0 (the pose tasks' filter is "
                         f"not wrapped), got --task {args.task}")
    timesteps = None if args.timesteps is None else positive_int("--timesteps", args.timesteps)
    seed = positive_int("--seed", args.seed, minimum=0)
    if args.noise not in NOISE_CHOICES:
        raise UsageError(f"--noise: expected one of {', '.join(NOISE_CHOICES)}, "
                         f"got {args.noise!r}")
    eval_freq = _nonneg_int("--eval-freq", args.eval_freq)
    eval_episodes = (None if args.eval_episodes is None
                     else positive_int("--eval-episodes", args.eval_episodes))
    threads = positive_int("--threads", args.threads)
    from auv_gym.outputs import OutputError, check_replaceable

    if args.out is not None:  # fail fast on a bad folder; nothing is created before the run
        try:
            check_replaceable(args.out)
        except OutputError as e:
            raise UsageError(f"--out: {e}") from None
    try:
        from auv_gym.rl.train import HyperparamsError, load_hyperparams, train
    except ImportError as e:  # stable-baselines3 / torch missing
        raise UsageError(f"--algo: training needs the 'rl' extra ({e})") from None
    try:
        hp = load_hyperparams(args.algo, env_id=args.task, path=args.hyperparams)
    except ValueError as e:
        raise UsageError(f"--hyperparams: {str(e).removeprefix('hyperparams: ')}") from None
    command = _command_line(args)
    try:
        res = train(args.algo, timesteps=timesteps, seed=seed, noise=args.noise,
                    out=args.out, hyperparams=hp, eval_freq=eval_freq,
                    n_eval_episodes=eval_episodes, progress=not args.no_progress,
                    log_curves=not args.no_rerun, torch_threads=threads, command=command,
                    task=args.task, obs=args.obs, randomize=args.randomize,
                    actuation=args.actuation)
    except HyperparamsError as e:
        raise UsageError(f"--hyperparams: {str(e).removeprefix('hyperparams: ')}") from None
    except OutputError as e:
        raise UsageError(f"--out: {e}") from None
    meta = res.metadata
    print(f"trained {args.algo} for {meta['timesteps']} steps in {meta['wall_time_s']:.1f} s "
          f"-> {res.out}")
    ev = meta.get("eval") or {}
    if "best_mean_return" in ev:
        print(f"best deterministic evaluation: mean return {ev['best_mean_return']:.3f} "
              f"at step {ev['best_timestep']} ({ev['episodes']} episodes)")
    return 0
