"""Benchmark of the AUVStabilize envs, measured side by side in one run.

Prints steps/s of
  1. the single env, ``gymnasium.make("AUVStabilize-v0")`` (10 SDE substeps per step),
  2. Gymnasium's ``Pendulum-v1`` (same wrappers: TimeLimit, OrderEnforcing, PassiveEnvChecker),
  3. the native vector env at 1,024 envs (env-steps/s = steps/s × num_envs),
  4. Gymnasium's ``SyncVectorEnv`` over 1,024 single envs,
and the ratios against the targets of the project's issue:
  native vector ≥ 50× SyncVectorEnv; single env within 3× of Pendulum-v1
  (i.e. Pendulum steps/s ÷ single env steps/s ≤ 3).

Each figure is the best of ``--repeats`` timed runs of ``--seconds`` each (wall clock,
``time.perf_counter``, or with ``--clock cpu`` this process's CPU time, which is steadier
when other jobs share the cores), after a warm-up; actions are random, drawn before
timing. Episodes that end are reset (single envs) or autoreset (vector envs), as in
training.

Usage:
    .venv/bin/python scripts/bench_env.py [--num-envs 1024] [--seconds 2] [--repeats 3]
        [--scheme sra|em] [--clock wall|cpu] [--parallel] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import gymnasium as gym
import numba
import numpy as np

import auv_gym  # noqa: F401  (registers AUVStabilize-v0)

CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}
CLOCK = time.perf_counter


def _rate(step: Callable[[int], None], seconds: float, repeats: int, per_call: int) -> float:
    """Best calls/s × per_call over ``repeats`` runs of about ``seconds`` each (CLOCK)."""
    # calibrate the number of calls for one run
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < 0.2:
        step(n)
        n += 1
    calls = max(1, int(n * seconds / 0.2))
    best = 0.0
    for _ in range(repeats):
        t0 = CLOCK()
        for k in range(calls):
            step(k)
        best = max(best, calls / (CLOCK() - t0))
    return best * per_call


def single_env_rate(env_id: str, seconds: float, repeats: int, **kwargs: object) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(1000)]

    def step(k: int) -> None:
        _, _, terminated, truncated, _ = env.step(actions[k % 1000])
        if terminated or truncated:
            env.reset()

    for k in range(2000):  # warm-up (numba dispatch, caches)
        step(k)
    rate = _rate(step, seconds, repeats, 1)
    env.close()
    return rate


def vector_env_rate(envs: gym.vector.VectorEnv, seconds: float, repeats: int) -> float:
    envs.reset(seed=0)
    envs.action_space.seed(0)
    actions = [envs.action_space.sample() for _ in range(8)]

    def step(k: int) -> None:
        envs.step(actions[k % 8])

    for k in range(5):
        step(k)
    rate = _rate(step, seconds, repeats, envs.num_envs)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=2.0, help="per timed run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scheme", default="sra", choices=["sra", "em"],
                        help="SDE scheme of the AUV envs (default sra, the env's default)")
    parser.add_argument("--parallel", action="store_true",
                        help="also time the native vector env with parallel=True (rows in "
                             "numba threads); pays only on otherwise idle cores")
    parser.add_argument("--clock", default="wall", choices=sorted(CLOCKS),
                        help="wall: time.perf_counter (default); cpu: time.process_time, "
                             "steps per CPU-second of this process, steadier on a shared "
                             "machine")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    global CLOCK
    CLOCK = CLOCKS[args.clock]
    n, sec, rep = args.num_envs, args.seconds, args.repeats
    kw = {"scheme": args.scheme}

    single = single_env_rate("AUVStabilize-v0", sec, rep, **kw)
    pendulum = single_env_rate("Pendulum-v1", sec, rep)
    native = vector_env_rate(
        gym.make_vec("AUVStabilize-v0", num_envs=n, vectorization_mode="vector_entry_point",
                     **kw), sec, rep)
    native_par = None
    if args.parallel:
        native_par = vector_env_rate(
            gym.make_vec("AUVStabilize-v0", num_envs=n, vectorization_mode="vector_entry_point",
                         parallel=True, **kw), sec, rep)
    sync = vector_env_rate(
        gym.vector.SyncVectorEnv([lambda: gym.make("AUVStabilize-v0", **kw)] * n), sec, rep)

    res = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
                   f"python {platform.python_version()}, numpy {np.__version__}",
        "load_average_1min": os.getloadavg()[0],
        "scheme": args.scheme,
        "clock": args.clock,
        "num_envs": n,
        "single_env_steps_per_s": single,
        "pendulum_v1_steps_per_s": pendulum,
        "native_vector_env_steps_per_s": native,
        "native_vector_env_parallel_steps_per_s": native_par,
        "numba_threads": numba.get_num_threads(),
        "sync_vector_env_steps_per_s": sync,
        "pendulum_over_single": pendulum / single,
        "native_over_sync": native / sync,
        "target_single_within_3x_of_pendulum": bool(pendulum / single <= 3.0),
        "target_native_50x_sync": bool(native / sync >= 50.0),
    }
    if args.json:
        print(json.dumps(res))
        return
    print(f"AUVStabilize-v0 env benchmark ({res['machine']}; load average "
          f"{res['load_average_1min']:.1f}; scheme {args.scheme}; {args.clock} clock, best of "
          f"{rep} x {sec:g} s)")
    print(f"  single env (gymnasium.make)        {single:12,.0f} steps/s")
    print(f"  Pendulum-v1 (gymnasium.make)       {pendulum:12,.0f} steps/s")
    print(f"  native vector env, {n:5d} envs      {native:12,.0f} env-steps/s")
    if native_par is not None:
        print(f"  native, parallel ({res['numba_threads']} threads)    {native_par:12,.0f} "
              f"env-steps/s   (x{native_par / sync:.1f} sync)")
    print(f"  SyncVectorEnv,     {n:5d} envs      {sync:12,.0f} env-steps/s")
    ok1 = "met" if res["target_single_within_3x_of_pendulum"] else "NOT met"
    ok2 = "met" if res["target_native_50x_sync"] else "NOT met"
    print(f"  Pendulum / single = {pendulum / single:6.2f}   (target <= 3: {ok1})")
    print(f"  native / sync     = {native / sync:6.1f}   (target >= 50: {ok2})")


if __name__ == "__main__":
    main()
