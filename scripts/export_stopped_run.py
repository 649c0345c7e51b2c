"""Keep the best model of a training run that was stopped before it finished.

``auv-gym train`` writes into a staging folder (``.NAME.XXXX.partial`` beside ``--out``)
that becomes ``--out`` only when the run ends; its EvalCallback has saved the best
deterministic evaluation so far there (``best_model.zip`` on the widened action box, and
``best_model_vecnormalize.pkl``). This copies both into ``DEST`` (a fresh folder, written
whole through :func:`auv_gym.outputs.staged_dir`), folds the action margin as a finished
run does (:func:`auv_gym.rl.train._fold_saved`), and writes ``metadata.json`` (the files'
hashes, which the loader checks, the evaluations so far, and ``"stopped": true``).

Usage:
    .venv/bin/python scripts/export_stopped_run.py PARTIAL_DIR DEST [--margin 0.1]
        [--note TEXT]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from gymnasium import spaces
    from stable_baselines3 import SAC

    from auv_gym.outputs import staged_dir
    from auv_gym.rl.policy import describe_models
    from auv_gym.rl.train import _fold_saved, package_versions

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("partial")
    p.add_argument("dest")
    p.add_argument("--margin", type=float, default=0.1)
    p.add_argument("--note", default="")
    args = p.parse_args(argv)
    src = Path(args.partial)
    if not (src / "best_model.zip").is_file():
        p.error(f"{src}: no best_model.zip (no evaluation yet)")
    with staged_dir(Path(args.dest), info={"command": " ".join(sys.argv)}) as stage:
        shutil.copyfile(src / "best_model.zip", stage / "best_model.zip")
        vn = src / "best_model_vecnormalize.pkl"
        if vn.is_file():
            shutil.copyfile(vn, stage / "best_model_vecnormalize.pkl")
        if args.margin:
            box = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
            _fold_saved(stage / "best_model.zip", SAC, args.margin, box)
        evals = None
        if (src / "evaluations.npz").is_file():
            with np.load(src / "evaluations.npz") as z:
                res = z["results"].mean(axis=1)
                evals = {"timesteps": z["timesteps"].tolist(), "mean_return": res.tolist(),
                         "best_timestep": int(z["timesteps"][int(np.argmax(res))]),
                         "best_mean_return": float(res.max())}
        meta = {"stopped": True, "from": str(src), "note": args.note, "eval": evals,
                "versions": package_versions(),
                "models": describe_models(stage, ["best_model.zip"])}
        (stage / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{args.dest}: best at step {evals and evals['best_timestep']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
