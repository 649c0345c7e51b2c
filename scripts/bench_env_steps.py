"""Steady A/B micro-benchmark of the env layer: process CPU time of fixed work.

Times 20,000 steps of ``gymnasium.make("AUVStabilize-v0")`` (random actions, resets as
needed) and 300 steps of the native vector env at 1,024 envs, by ``time.process_time``
(less disturbed by other jobs than wall time). Run it alternately in two trees to compare
them, e.g.::

    for i in 1 2 3; do (cd OLD && PYTHONPATH=$PWD .venv/bin/python scripts/bench_env_steps.py);
                       (cd NEW && PYTHONPATH=$PWD .venv/bin/python scripts/bench_env_steps.py); done
"""

from __future__ import annotations

import os
import time

import gymnasium as gym
import numpy as np

import auv_gym  # noqa: F401  (registers the ids)


def main() -> None:
    env = gym.make("AUVStabilize-v0")
    env.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (4096, 6)).astype(np.float32)
    for k in range(500):
        if env.step(acts[k])[2]:
            env.reset()
    t0 = time.process_time()
    for k in range(20000):
        _, _, te, tr, _ = env.step(acts[k % 4096])
        if te or tr:
            env.reset()
    single = 20000 / (time.process_time() - t0)
    venv = gym.make_vec("AUVStabilize-v0", num_envs=1024, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    a = np.random.default_rng(1).uniform(-1, 1, (1024, 6))
    for _ in range(20):
        venv.step(a)
    t0 = time.process_time()
    for _ in range(300):
        venv.step(a)
    vec = 300 * 1024 / (time.process_time() - t0)
    print(f"load {os.getloadavg()[0]:.1f}: single {single:,.0f} steps/s  native "
          f"{vec:,.0f} env-steps/s")


if __name__ == "__main__":
    main()
