"""Re-save the shipped models so that a plain ``SAC.load`` / ``PPO.load`` works (one-off).

What changes (the weights and the VecNormalize statistics do not):

- the policy class is ``auv_gym.rl.sb3_policies.CenteredSACPolicy`` (was the top-level
  ``baselines.sb3_policies``, a module name a user may not have);
- the SACs' action box is the env's ``[-1, 1]^6`` with ``action_gain = 1 + action_margin``
  (:func:`auv_gym.rl.sb3_policies.fold_action_margin`; was ``Box(-1.1, 1.1)``), which gives
  the same env actions;
- their VecNormalize statistics hold the env's action box too (``VecNormalize.load(path,
  venv)`` keeps the box it was pickled with);
- the learning-rate schedule is stable-baselines3's ``LinearSchedule`` (was a pickled
  function);
- ``<stem>.json`` gains the ``"models"`` entry (sha256 of the model and of its statistics)
  that :func:`auv_gym.rl.policy.load_sb3_policy` follows.

It checks that the deterministic actions on 4,096 random observations are bitwise those
of the old file (clipped to [-1, 1], as the env does) within 5e-7 (float32 rounding of
the two affine maps; measured: 0 for PPO, 1.2e-7 for the SACs).

Usage: ``.venv/bin/python scripts/migrate_models.py`` (run once on 2026-12-15; files already
migrated are left as they are).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

MODELS = Path(__file__).resolve().parents[1] / "auv_gym" / "rl" / "models"


def save_statistics(vn: object, path: Path) -> None:
    """``VecNormalize.save`` of statistics read without their venv."""
    import inspect
    import pickle

    from auv_gym.outputs import atomic_write

    vn.class_attributes = dict(inspect.getmembers(type(vn)))  # __getstate__ deletes these
    vn.returns = None
    atomic_write(path, pickle.dumps(vn))


def main() -> int:
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import FloatSchedule

    from auv_gym.rl.policy import SB3Policy, describe_models, detect_algo, load_sb3_policy
    from auv_gym.rl.safe_load import load_vecnormalize, read_model_data
    from auv_gym.rl.sb3_policies import CenteredSACPolicy, fold_action_margin
    from auv_gym.rl.train import linear_schedule

    obs = np.random.default_rng(0).uniform(-3, 3, (4096, 6)).astype(np.float32)
    for zp in sorted(MODELS.glob("*.zip")):
        meta_path = zp.with_suffix(".json")
        meta = json.loads(meta_path.read_text())
        data = read_model_data(zp)
        vn_path = zp.with_name(zp.stem + "_vecnormalize.pkl")
        algo = detect_algo(zp)
        if data["policy_class"].get("__module__") != "baselines.sb3_policies" and \
                "models" in meta:
            vn = load_vecnormalize(vn_path)
            box = (SAC if algo == "sac" else PPO).load(str(zp), device="cpu").action_space
            if vn.action_space != box:
                vn.action_space = box  # VecNormalize.load(..., venv) keeps its own box
                save_statistics(vn, vn_path)
                meta["models"] = describe_models(MODELS, [zp.name])
                meta["migrated"]["what"] += "; its VecNormalize on the env's action box"
                meta_path.write_text(json.dumps(meta, indent=2) + "\n")
                print(f"{zp.name}: statistics re-saved with the env's action box")
            else:
                print(f"{zp.name}: already migrated")
            continue
        hp = meta["hyperparams"]
        lr = linear_schedule(hp["learning_rate"], "learning_rate")
        custom = {"learning_rate": lr, "lr_schedule": FloatSchedule(lr)}
        if data["policy_class"].get("__module__") == "baselines.sb3_policies":
            custom["policy_class"] = CenteredSACPolicy
        cls = SAC if algo == "sac" else PPO
        model = cls.load(str(zp), device="cpu", custom_objects=custom)  # our own file
        vn = load_vecnormalize(vn_path)
        before = SB3Policy(model, vn).select_action(obs)
        margin = float(hp.get("action_margin", 0.0))
        fold_action_margin(model, margin)
        model.save(str(zp))
        if vn.action_space != model.action_space:
            vn.action_space = model.action_space  # VecNormalize.load keeps its own box
            save_statistics(vn, vn_path)
        meta["models"] = describe_models(MODELS, [zp.name])
        what = []
        if "policy_class" in custom:
            what.append("policy class auv_gym.rl.sb3_policies (was baselines.sb3_policies)")
        if margin:
            what.append(f"action box [-1, 1] with action_gain {1 + margin:g} (was widened "
                        f"by action_margin {margin:g})")
        what.append("LinearSchedule in place of a pickled function; weights and statistics "
                    "unchanged")
        meta["migrated"] = {"command": ".venv/bin/python scripts/migrate_models.py",
                            "what": "; ".join(what)}
        meta_path.write_text(json.dumps(meta, indent=2) + "\n")
        after = load_sb3_policy(zp).select_action(obs)
        diff = float(np.abs(before - after).max())
        if diff > 5e-7:  # float32 rounding of the two affine maps: a few ulps
            print(f"{zp.name}: actions changed (max {diff:.3g})")
            return 1
        print(f"{zp.name}: migrated; deterministic actions on {len(obs)} observations "
              f"within {diff:.3g} of the old file's")
    return 0


if __name__ == "__main__":
    sys.exit(main())
