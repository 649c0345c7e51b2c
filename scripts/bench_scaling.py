"""Scale-out figures of the executor seam (auv_gym.executors), measured side by side in
one run on a local Ray instance with 2 CPUs (or on a cluster given by ``--ray``):

1. Monte Carlo throughput (path-steps/s) with 1 and 2 Ray workers (1 CPU, one numba
   thread each) and their ratio (the issue's target: >= 1.8x), beside the local fused
   kernel with one thread and with all threads; every run's mean and covariance are
   checked bitwise against the local run. Each worker is warmed first (imports, the
   kernel loaded from numba's cache) and its process checked to be a distinct one; the
   tasks are ~0.5 s of one thread each; the driver's own OpenMP threads wait passively,
   so on 2 cores the two workers have the machine to themselves. Beside the wall-clock
   ratio: the CPU time the worker processes obtained (cores obtained = CPU-s / wall-s) and
   the throughput per worker CPU-second, which separates "the machine was shared" from
   "the seam lost time";
2. Ray's per-task overhead o: the time per no-op task with 256 in flight (what the driver
   pays per task: submit, schedule, fetch) and the round trip of one task;
3. the driver's merge cost per chunk (auv_gym.mc_distributed.merge_chunk);
4. the task size below which the overhead dominates: a task of w path-steps costs w / r
   (r the throughput of one thread, measured locally: no overhead in it) against o, so
   below w* = o·r the overhead is the larger part; checked by measuring 2-worker
   efficiency with tasks of one chunk and 10 to 1000 steps (w = 1.3e3 to 1.3e5
   path-steps); and the expected time of the paper-scale run on 64 workers from o, r
   and the merge cost.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_scaling.py [--paths N] [--t-end T]
        [--repeats R] [--ray ADDRESS]

The last line is the ratio (``2 workers / 1 worker: X.XXx``). The load average is printed
beside the figures: on a shared machine they are contended.
"""

from __future__ import annotations

import argparse
import os

# the driver's numba (OpenMP) threads must not spin while the workers compute; set before
# numba loads libgomp (Ray's workers inherit it: one thread each, no effect there)
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import statistics
import time
import warnings

import numpy as np


def _noop(shared: object, item: int) -> int:
    return item


def _warm(kw: dict, item: int) -> int:
    """Load the kernel in this worker (from numba's cache) and hold its CPU a moment, so
    that two of these run in two distinct worker processes; returns the pid."""
    from auv_gym.integrators import NumericalWarning, simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericalWarning)
        simulate(**kw)
    time.sleep(0.5)
    return os.getpid()


def _cpu_seconds(pids: list[int]) -> float | None:
    """User + system CPU time of these (local) processes, or None if one is not here."""
    try:
        import psutil

        return sum(sum(psutil.Process(p).cpu_times()[:2]) for p in pids)
    except Exception:  # a cluster's workers are not on this machine
        return None


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paths", type=int, default=2**15)
    ap.add_argument("--t-end", type=float, default=40.0, help="s, at dt = 0.01")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", type=int, default=2000, help="no-op tasks for the overhead")
    ap.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="a running cluster (default: a local instance with 2 CPUs)")
    a = ap.parse_args()

    import numba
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
          f"{ray.cluster_resources().get('CPU')}; {load()}")

    kw = {"params": PAPER_VEHICLE, "noise": PAPER_HIGH, "x0": PAPER_X0, "tau": np.zeros(6),
          "times": [a.t_end / 2, a.t_end], "n_paths": a.paths, "dt": 0.01, "seed": 1}
    steps = round(a.t_end / 0.01)
    work = a.paths * steps
    ref = simulate(**kw)  # compiles / loads the kernel here
    one = executors.RayExecutor(max_workers=1)
    two = executors.RayExecutor(max_workers=2)
    tiny = {**kw, "n_paths": NUMBA_CHUNK, "times": [0.1, 0.2]}
    pids = sorted(set(executors.ordered_map(two, _warm, range(2), shared=tiny)))
    for ex in (one, two):  # the distributed path once in each (unit_stats, the store)
        simulate(executor=ex, **{**kw, "n_paths": 8 * NUMBA_CHUNK, "times": [0.5, 1.0]})
    print(f"workers warmed: processes {pids} ({len(pids)} distinct)")
    # 2 workers as a user gets them: on the local 2-CPU instance the default executor
    # (8 tasks in flight, so a worker never waits for the driver's round trip); on a
    # cluster, max_workers=2 (2 in flight). One worker: 1 in flight (its wait is measured:
    # "ray, 1 worker vs local 1 thread").
    two_run = executors.RayExecutor() if a.ray is None else two
    threads = numba.get_num_threads()
    runs = {"local, 1 thread": "local", f"local, fused, {threads} threads": "local",
            "ray, 1 worker": one, "ray, 2 workers": two_run}
    times: dict[str, list[float]] = {k: [] for k in runs}
    cpu: dict[str, list[float]] = {k: [] for k in runs if k.startswith("ray")}
    for _ in range(a.repeats):  # interleaved, so drifts in load hit all alike
        for name, ex in runs.items():
            numba.set_num_threads(1 if name == "local, 1 thread" else threads)
            c0 = _cpu_seconds(pids)
            t = time.perf_counter()
            res = simulate(executor=ex, **kw)
            times[name].append(time.perf_counter() - t)
            c1 = _cpu_seconds(pids)
            if name in cpu and c0 is not None and c1 is not None:
                cpu[name].append(c1 - c0)
            assert np.array_equal(res.mean, ref.mean) and np.array_equal(res.cov, ref.cov)
    numba.set_num_threads(threads)
    n_units = len(mc_distributed.plan_units(-(-a.paths // NUMBA_CHUNK), steps, 2))
    print(f"\nMonte Carlo: {a.paths} paths x {steps} steps = {work:.3g} path-steps, EM, "
          f"{n_units} tasks of {work / n_units:.3g} path-steps with 2 workers; median of "
          f"{a.repeats} interleaved rounds; every result bitwise the local one; {load()}")
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        extra = ""
        if cpu.get(k):
            c = statistics.median(cpu[k])
            extra = (f"   workers' CPU {c:6.2f} s = {c / v:4.2f} cores obtained, "
                     f"{work / c:9.3g} path-steps per CPU-s")
        print(f"  {k:24s} {v:8.3f} s  {work / v:10.3g} /s{extra}")
    rate1 = work / med["local, 1 thread"]  # r: one thread's compute, no overhead
    print(f"  ray, 1 worker vs local 1 thread: "
          f"{med['ray, 1 worker'] / med['local, 1 thread']:.3f}x the time")
    if cpu.get("ray, 1 worker") and cpu.get("ray, 2 workers"):
        per1 = work / statistics.median(cpu["ray, 1 worker"])
        per2 = work / statistics.median(cpu["ray, 2 workers"])
        print(f"  per worker CPU-second, 2 workers / 1 worker: {per2 / per1:.3f} (1.0: the "
              "seam loses nothing; the wall ratio is then the cores the workers obtained)")

    # per-task overhead: many in flight (throughput), and one at a time (latency)
    many = executors.RayExecutor()
    list(executors.ordered_map(many, _noop, range(200), window=256))
    t = time.perf_counter()
    list(executors.ordered_map(many, _noop, range(a.tasks), window=256))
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
    w_star = per_task * rate1
    print(f"\nRay per-task overhead o: {per_task * 1e3:.2f} ms per task with 256 in flight "
          f"(driver throughput {1 / per_task:.0f} tasks/s); round trip of one task "
          f"{round_trip * 1e3:.2f} ms; driver merge {merge * 1e6:.1f} µs per chunk of "
          f"{NUMBA_CHUNK} paths; {load()}")
    print(f"Overhead dominates below w* = o·r = {per_task:.2e} s x {rate1:.3g} /s = "
          f"{w_star:.3g} path-steps per task ({w_star / NUMBA_CHUNK:.0f} steps of one chunk "
          f"of {NUMBA_CHUNK} paths)")
    # measured: 2 workers on tasks of one chunk and s steps (w = 128 s path-steps)
    saved = mc_distributed.UNIT_WORK
    try:
        for s in (10, 100, 1000):
            mc_distributed.UNIT_WORK = NUMBA_CHUNK * s  # one chunk per task
            n_tasks = 64 if s < 1000 else 16
            kws = {**kw, "n_paths": n_tasks * NUMBA_CHUNK, "times": [s * 0.01 / 2, s * 0.01]}
            simulate(executor=two_run, **kws)
            t = time.perf_counter()
            simulate(executor=two_run, **kws)
            el = time.perf_counter() - t
            w = NUMBA_CHUNK * s
            print(f"  tasks of w = {w:8.3g} path-steps (w/w* = {w / w_star:7.2f}): "
                  f"2-worker efficiency {n_tasks * w / el / (2 * rate1):6.1%} "
                  f"({el / n_tasks * 1e3:.2f} ms per task)")
    finally:
        mc_distributed.UNIT_WORK = saved

    # 64 workers on paper: the paper-scale run (1e9 paths, 1e4 steps)
    big_paths, big_steps = 10**9, 10**4
    units = mc_distributed.plan_units(big_paths // NUMBA_CHUNK, big_steps, 64)
    per_unit = (units[0][1] - units[0][0]) * NUMBA_CHUNK * big_steps
    compute = big_paths * big_steps / (64 * rate1) * (1 + per_task * rate1 / per_unit)
    driver = len(units) * per_task + big_paths / NUMBA_CHUNK * merge
    total = max(compute, driver) + per_unit / rate1
    print(f"\n64 workers, 1e9 paths x 1e4 steps at r: {len(units)} tasks of {per_unit:.3g} "
          f"path-steps ({per_unit / rate1:.2f} s each; o/task {per_task * rate1 / per_unit:.2%}"
          f"); compute {compute:.0f} s, driver (submit + merge) {driver:.0f} s overlapping "
          f"it; expected {total:.0f} s, speed-up "
          f"{big_paths * big_steps / rate1 / total:.1f} over one worker")
    print(f"\n2 workers / 1 worker: {med['ray, 1 worker'] / med['ray, 2 workers']:.2f}x "
          f"(target >= 1.8x); {load()}")
    ray.shutdown()


if __name__ == "__main__":
    main()
