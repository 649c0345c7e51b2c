"""MPC variants on AUVStabilize/torpedo, paired on the same native-vector-env rows (seed 0):
the default (one Gauss-Newton iteration per step, 20 intervals of 0.3 s), two iterations, a
9 s horizon, beside the torpedo law; prints each mean return and the paired differences
from the default with a normal 95 % interval.

Usage: .venv/bin/python scripts/mpc_torpedo_variants.py [ROWS]   (default 20)
"""
import os
import sys
import time

import gymnasium as gym
import numpy as np

import auv_gym  # noqa: F401
from auv_gym.control import make_controller
from auv_gym.control.mpc import MPCController

rows = int(sys.argv[1]) if len(sys.argv) > 1 else 20
variants = [("torpedo law", lambda v: make_controller("torpedo", v)),
            ("mpc it=1 (default)", lambda v: MPCController.from_env(v)),
            ("mpc it=2", lambda v: MPCController.from_env(v, iterations=2)),
            ("mpc horizon 30 (9 s)", lambda v: MPCController.from_env(v, horizon=30))]
rets = {}
for name, mk in variants:
    venv = gym.make_vec("AUVStabilize-v0", num_envs=rows, vectorization_mode="vector_entry_point",
                        actuation="torpedo")
    ctrl = mk(venv)
    obs, info = venv.reset(seed=0)
    ret, alive, t0 = np.zeros(rows), np.ones(rows, bool), time.time()
    for _ in range(300):
        obs, r, term, trunc, info = venv.step(ctrl.select_action(obs, info))
        ret[alive] += r[alive]
        alive &= ~(term | trunc)
    rets[name] = ret
    extra = ctrl.timing() if hasattr(ctrl, "timing") else {}
    print(f"{name}: mean {ret.mean():.1f} ± {ret.std(ddof=1)/np.sqrt(rows):.1f} (SE), "
          f"{time.time()-t0:.0f} s, ms/row-step {extra.get('ms_per_row_step', float('nan')):.1f}, "
          f"load {os.getloadavg()[0]:.1f}", flush=True)
base = rets["mpc it=1 (default)"]
for name, r in rets.items():
    d = r - base
    half = 1.96 * d.std(ddof=1) / np.sqrt(rows)
    print(f"paired {name} - mpc it=1: {d.mean():.2f} ± {half:.2f} (95%)")
