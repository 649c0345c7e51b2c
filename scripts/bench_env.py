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

``--baseline DIR`` then times the single env and the native vector env of the package in
``DIR`` (e.g. ``git archive <commit> auv_gym | tar -x -C DIR``) and of this tree, each in
a fresh subprocess, interleaved for ``--rounds`` rounds, and prints after/before per
round and the median ratio (before and after side by side in one run).

Usage:
    .venv/bin/python scripts/bench_env.py [--num-envs 1024] [--seconds 2] [--repeats 3]
        [--scheme sra|em] [--clock wall|cpu] [--parallel] [--json]
        [--baseline DIR [--rounds 3]]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import gymnasium as gym
import numba
import numpy as np

import auv_gym  # noqa: F401  (registers AUVStabilize-v0)

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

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


def tree_rates(tree: str, args: argparse.Namespace) -> dict[str, float]:
    """Single-env and native-vector-env rates of the package in ``tree`` (a subprocess)."""
    env = {**os.environ, "PYTHONPATH": os.path.abspath(tree)}
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--num-envs",
           str(args.num_envs), "--seconds", str(args.seconds), "--repeats", str(args.repeats),
           "--scheme", args.scheme, "--clock", args.clock]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def before_after(args: argparse.Namespace) -> None:
    """Interleaved rounds of the baseline tree and this tree (see the module docstring)."""
    print(f"\nbefore/after, {args.rounds} interleaved rounds, fresh subprocess each "
          f"({args.clock} clock, best of {args.repeats} x {args.seconds:g} s); baseline = "
          f"{args.baseline}")
    ratios: dict[str, list[float]] = {"single": [], "native": []}
    for r in range(args.rounds):
        b = tree_rates(args.baseline, args)
        a = tree_rates(HERE, args)
        for k in ratios:
            ratios[k].append(a[k] / b[k])
        print(f"  round {r + 1}: single env {b['single']:10,.0f} -> {a['single']:10,.0f} "
              f"steps/s ({a['single'] / b['single']:.3f}x); native {args.num_envs} envs "
              f"{b['native']:12,.0f} -> {a['native']:12,.0f} env-steps/s "
              f"({a['native'] / b['native']:.3f}x); load {os.getloadavg()[0]:.2f}")
    print(f"  median after/before: single env {statistics.median(ratios['single']):.3f}x, "
          f"native vector env {statistics.median(ratios['native']):.3f}x")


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
    parser.add_argument("--baseline", metavar="DIR",
                        help="also time the single and native envs of the auv_gym package "
                             "in DIR against this tree, interleaved (see --rounds)")
    parser.add_argument("--rounds", type=int, default=3, help="rounds of --baseline")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    global CLOCK
    CLOCK = CLOCKS[args.clock]
    n, sec, rep = args.num_envs, args.seconds, args.repeats
    kw = {"scheme": args.scheme}
    if args.child:  # one tree's single and native rates, for --baseline
        single = single_env_rate("AUVStabilize-v0", sec, rep, **kw)
        native = vector_env_rate(gym.make_vec("AUVStabilize-v0", num_envs=n,
                                              vectorization_mode="vector_entry_point", **kw),
                                 sec, rep)
        print(json.dumps({"single": single, "native": native}))
        return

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
    if args.baseline:
        before_after(args)


if __name__ == "__main__":
    main()
