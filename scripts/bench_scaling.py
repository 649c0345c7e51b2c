"""Scale-out figures of the executor seam (auv_gym.executors), measured side by side in
one run on a local Ray instance:

1. Monte Carlo throughput (path-steps/s) with 1 and 2 Ray workers (1 CPU, one numba
   thread each) and the ratio, beside the local fused kernel (numba, all threads);
   every run's mean and covariance are checked bitwise against the local run;
2. Ray's per-task overhead: the time per no-op task when many are in flight (what the
   driver pays per task: submit, schedule, fetch) and the round trip of one task;
3. the driver's merge cost per chunk (auv_gym.mc_distributed.merge_chunk);
4. the chunk size below which the overhead dominates: a task of w path-steps costs
   w / r (r the one-worker throughput) against the overhead o, so below w* = o·r the
   overhead is the larger part; and the expected time of the same run on 64 workers.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_scaling.py [--paths N] [--t-end T]
        [--repeats R] [--ray ADDRESS]

The load average is printed beside the figures: on a shared machine they are contended.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

import numpy as np


def _noop(shared: object, item: int) -> int:
    return item


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paths", type=int, default=2**14)
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", type=int, default=2000, help="no-op tasks for the overhead")
    ap.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="a running cluster (default: a local instance with 2 CPUs)")
    a = ap.parse_args()

    import ray

    from auv_gym import executors, mc_distributed
    from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
    from auv_gym.integrators import NUMBA_CHUNK, NumericalWarning, simulate
    from auv_gym.noise import PAPER_HIGH

    warnings.simplefilter("ignore", NumericalWarning)
    t0 = time.perf_counter()
    if a.ray is None:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    else:
        executors.RayExecutor(a.ray).start()
    print(f"Ray started in {time.perf_counter() - t0:.1f} s; cluster CPUs "
          f"{ray.cluster_resources().get('CPU')}; load average {os.getloadavg()}")

    kw = {"params": PAPER_VEHICLE, "noise": PAPER_HIGH, "x0": PAPER_X0, "tau": np.zeros(6),
          "times": [a.t_end / 2, a.t_end], "n_paths": a.paths, "dt": 0.01, "seed": 1}
    steps = round(a.t_end / 0.01)
    work = a.paths * steps
    ref = simulate(**kw)  # compiles / loads the kernel here
    one = executors.RayExecutor(max_workers=1)
    two = executors.RayExecutor(max_workers=2)
    for ex in (one, two):  # warm the workers (imports, kernel cache)
        simulate(executor=ex, **{**kw, "n_paths": 4 * NUMBA_CHUNK})
    times: dict[str, list[float]] = {"local (fused, all threads)": [], "ray, 1 worker": [],
                                     "ray, 2 workers": []}
    for _ in range(a.repeats):  # interleaved, so drifts in load hit all alike
        for name, ex in (("local (fused, all threads)", "local"), ("ray, 1 worker", one),
                         ("ray, 2 workers", two)):
            t = time.perf_counter()
            res = simulate(executor=ex, **kw)
            times[name].append(time.perf_counter() - t)
            assert np.array_equal(res.mean, ref.mean) and np.array_equal(res.cov, ref.cov)
    n_units = len(mc_distributed.plan_units(-(-a.paths // NUMBA_CHUNK) - 0, steps, 2))
    print(f"\nMonte Carlo: {a.paths} paths x {steps} steps = {work:.3g} path-steps, EM, "
          f"{n_units} tasks with 2 workers; median of {a.repeats} (s, path-steps/s); "
          "every result bitwise the local one")
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"  {k:28s} {v:8.3f} s  {work / v:10.3g} /s")
    speedup = med["ray, 1 worker"] / med["ray, 2 workers"]
    print(f"  2 workers / 1 worker: {speedup:.2f}x   load average {os.getloadavg()}")

    # per-task overhead
    t = time.perf_counter()
    list(executors.ordered_map(two, _noop, range(a.tasks), window=256))
    per_task = (time.perf_counter() - t) / a.tasks
    t = time.perf_counter()
    for i in range(50):
        list(executors.ordered_map(one, _noop, [i]))
    round_trip = (time.perf_counter() - t) / 50
    # driver merge per chunk
    T = 2
    mean, m2 = np.zeros((T, 6)), np.zeros((T, 6, 6))
    mb, m2b = np.full((T, 6), 0.1), np.full((T, 6, 6), 1e-3)
    n, reps = 0, 20000
    t = time.perf_counter()
    for _ in range(reps):
        n = mc_distributed.merge_chunk(n, mean, m2, NUMBA_CHUNK, mb, m2b)
    merge = (time.perf_counter() - t) / reps
    rate1 = work / med["ray, 1 worker"]
    w_star = per_task * rate1
    print(f"\nRay per-task overhead: {per_task * 1e3:.2f} ms per task with 256 in flight "
          f"(driver throughput {1 / per_task:.0f} tasks/s); round trip of one task "
          f"{round_trip * 1e3:.2f} ms; driver merge {merge * 1e6:.1f} µs per chunk of "
          f"{NUMBA_CHUNK} paths; load average {os.getloadavg()}")
    print(f"Overhead dominates below w* = o·r = {per_task:.2e} s x {rate1:.3g} /s = "
          f"{w_star:.3g} path-steps per task ({w_star / steps:.0f} paths of {steps} steps, "
          f"{w_star / steps / NUMBA_CHUNK:.1f} chunks)")

    # 64 workers on paper: the paper-scale run (1e9 paths, 1e4 steps)
    big_paths, big_steps = 10**9, 10**4
    units = mc_distributed.plan_units(big_paths // NUMBA_CHUNK, big_steps, 64)
    per_unit = (units[0][1] - units[0][0]) * NUMBA_CHUNK * big_steps
    compute = big_paths * big_steps / (64 * rate1)
    driver = len(units) * per_task + big_paths / NUMBA_CHUNK * merge
    print(f"\n64 workers, 1e9 paths x 1e4 steps: {len(units)} tasks of {per_unit:.3g} "
          f"path-steps ({per_unit / rate1:.2f} s each at r); compute {compute:.0f} s, "
          f"driver (submit + merge) {driver:.0f} s overlapping it; expected "
          f"{max(compute, driver) + per_unit / rate1:.0f} s, speed-up "
          f"{big_paths * big_steps / rate1 / (max(compute, driver) + per_unit / rate1):.1f}"
          " over one worker")
    ray.shutdown()


if __name__ == "__main__":
    main()
