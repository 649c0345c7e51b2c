"""Train the shipped RL policies and export them to ``auv_gym/rl/models/`` (documented command).

For each ``--algo`` (default: sac, ppo) this runs exactly

    auv-gym train --algo ALGO --seed SEED [--noise NOISE] [--hyperparams HP]
                  --out results/runs/NAME-SEED --no-progress

(``--noise`` only when not paper-high; ``--hyperparams`` only when given, default
``auv_gym/rl/hyperparams/ALGO.yml``; ``NAME`` is ALGO or the stem of HP, e.g.
``sac_centered``), then copies the run's best
model (best deterministic evaluation) and its VecNormalize statistics to
``auv_gym/rl/models/ALGO_auvstabilize{.zip,_vecnormalize.pkl}`` with a ``.json`` beside them
recording the seed, the commands, the package versions, the training time and the sha256
of the model and its statistics (which the loader checks). ``--suffix`` is appended to the
exported name: give one for any variant, or it overwrites the shipped default model.

With ``--export-only`` it skips training and exports existing runs.

Usage:
    .venv/bin/python scripts/train_baselines.py [--algo sac --algo ppo] [--seed 0]
        [--hyperparams FILE] [--noise paper-high] [--suffix _NAME] [--export-only]

The shipped policies came from (see their .json):
    .venv/bin/python scripts/train_baselines.py --algo sac \
        --hyperparams auv_gym/rl/hyperparams/sac_centered.yml
    .venv/bin/python scripts/train_baselines.py --algo ppo
    .venv/bin/python scripts/train_baselines.py --algo sac \
        --hyperparams auv_gym/rl/hyperparams/sac_centered.yml --noise force-proportional \
        --suffix _forceprop

(then re-saved for plain ``SAC.load`` by ``scripts/migrate_models.py``; a new run is saved
that way directly).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from auv_gym.cli import main as cli_main
from auv_gym.rl.train import export_model

MODELS = Path(__file__).resolve().parents[1] / "auv_gym" / "rl" / "models"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", action="append", choices=("sac", "ppo"), default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", default="paper-high")
    p.add_argument("--hyperparams", default=None,
                   help="YAML (default auv_gym/rl/hyperparams/ALGO.yml; one --algo only)")
    p.add_argument("--suffix", default="", help="appended to the exported name")
    p.add_argument("--export-only", action="store_true")
    args = p.parse_args(argv)
    cmd = " ".join(shlex.quote(a) for a in [".venv/bin/python", "scripts/train_baselines.py",
                                            *(sys.argv[1:] if argv is None else argv)])
    algos = args.algo or ["sac", "ppo"]
    if args.hyperparams is not None and len(algos) != 1:
        p.error("--hyperparams: give exactly one --algo with it")
    for algo in algos:
        name = algo if args.hyperparams is None else Path(args.hyperparams).stem
        out = f"results/runs/{name}-{args.seed}" + (f"-{args.noise}"
                                                     if args.noise != "paper-high" else "")
        train_argv = ["train", "--algo", algo, "--seed", str(args.seed)]
        if args.noise != "paper-high":
            train_argv += ["--noise", args.noise]
        if args.hyperparams is not None:
            train_argv += ["--hyperparams", args.hyperparams]
        train_argv += ["--out", out, "--no-progress"]
        if not args.export_only:
            print("auv-gym " + " ".join(train_argv), flush=True)
            rc = cli_main(train_argv)
            if rc != 0:
                return rc
        meta = export_model(out, MODELS / f"{algo}_auvstabilize{args.suffix}", command=cmd)
        print(f"exported {out}/best_model.zip -> auv_gym/rl/models/{algo}_auvstabilize"
              f"{args.suffix}.zip (step {meta['exported'].get('timestep')}, trained "
              f"{meta['wall_time_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
