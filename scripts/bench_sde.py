"""Benchmark of the SDE fast path against a plain numpy Euler–Maruyama loop.

Prints path-steps per second at 10⁴ and 10⁵ paths, measured side by side in one run, for

- the plain numpy loop: ``em_step`` over all paths per step with
  ``rng.standard_normal`` (an honest vectorized baseline, not a per-path Python loop),
  and the same loop with ``sra1_step`` and ``brownian_increments``;
- the fused numba fast path, :func:`auv_gym.integrators.simulate` with
  ``backend="numba"`` (random numbers drawn in the kernel, all numba threads,
  streaming statistics included), for Euler–Maruyama and SRA1.

Timings are warm: the kernel's JIT compile (or cache load) happens before and is shown
separately. Each figure is the best of ``--repeat`` rounds by wall clock, the methods
interleaved within each round (the machine is shared); ``cpu/wall`` says how many cores
that run kept busy, and ``per CPU-s`` is the rate per CPU-second (path-steps/s divided by
cpu/wall), which other processes on the machine disturb less than the wall-clock rate.
Memory: the peak of Python/numpy allocations during each run (tracemalloc; numba's own
allocations inside the kernel are not traced, they are O(T) per chunk), and the
process's maximum resident set size at the end (resource.getrusage).

Targets (from the project's issue): fast EM >= 6x the numpy EM loop, fast SRA1 >= 3x.

Usage: ``python scripts/bench_sde.py [--quick] [--repeat K]``
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable

import numba
import numpy as np

from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import brownian_increments, em_step, simulate, sra1_step
from auv_gym.noise import PAPER_HIGH

DT = 0.01
TAU = np.zeros(6)
G = PAPER_HIGH.diag(TAU, PAPER_VEHICLE)


def numpy_em_loop(n: int, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.tile(PAPER_X0, (n, 1))
    sq = np.sqrt(DT)
    for _ in range(steps):
        x = em_step(x, TAU, G, DT, sq * rng.standard_normal((n, 6)), PAPER_VEHICLE)
    return x


def numpy_sra_loop(n: int, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.tile(PAPER_X0, (n, 1))
    for _ in range(steps):
        dW, dI = brownian_increments(rng, (n, 6), DT)
        x = sra1_step(x, TAU, G, DT, dW, dI, PAPER_VEHICLE)
    return x


def fast(scheme: str) -> Callable[[int, int], object]:
    def run(n: int, steps: int) -> object:
        return simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, TAU, [steps * DT], n, dt=DT,
                        scheme=scheme, seed=1, backend="numba")
    return run


def measure(methods: list[tuple[str, Callable[[int, int], object]]], n: int, steps: int,
            repeat: int) -> list[tuple[float, float, float]]:
    """Per method: (best path-steps/s, that run's CPU/wall ratio, peak traced MB).

    The methods run interleaved, round after round, so that a burst of load from other
    processes hits them alike; the best round of each is kept. The CPU/wall ratio is the
    number of cores the run kept busy: about 1 for the numpy loop, up to the numba
    thread count for the fast path, less when other processes compete for the cores.
    """
    best = [(np.inf, 0.0)] * len(methods)
    for _ in range(repeat):
        for i, (_, fn) in enumerate(methods):
            c0, t0 = time.process_time(), time.perf_counter()
            fn(n, steps)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if wall < best[i][0]:
                best[i] = (wall, cpu / wall)
    out = []
    for (_, fn), (wall, ratio) in zip(methods, best):
        tracemalloc.start()
        fn(n, max(1, steps // 10))
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out.append((n * steps / wall, ratio, peak / 2**20))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="10x fewer steps, one repeat")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure (best kept)")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else max(1, args.repeat)
    path_steps = 2_000_000 if args.quick else 10_000_000

    t0 = time.perf_counter()
    fast("em")(256, 10)
    fast("sra")(256, 10)
    jit = time.perf_counter() - t0

    print("SDE benchmark: paper vehicle, paper-high noise (eq. 10), tau = 0, dt = 0.01 s")
    print(f"numpy {np.__version__}, numba {numba.__version__}, numba threads = "
          f"{numba.get_num_threads()}; timings warm (first kernel calls incl. JIT "
          f"compile or cache load: {jit:.1f} s, excluded); best of {repeat}")
    head = (f"{'paths':>7} {'steps':>6}  {'method':<20} {'path-steps/s':>13} "
            f"{'vs numpy EM':>11} {'cpu/wall':>8} {'per CPU-s':>10} {'peak traced':>12}")
    print(head)
    print("-" * len(head))
    methods = [("numpy EM loop", numpy_em_loop), ("numpy SRA1 loop", numpy_sra_loop),
               ("fast EM (numba)", fast("em")), ("fast SRA1 (numba)", fast("sra"))]
    ratios: dict[tuple[int, str], float] = {}
    for n in (10_000, 100_000):
        steps = max(10, path_steps // n)
        results = measure(methods, n, steps, repeat)
        base = results[0][0]
        for (name, _), (rate, cores, peak) in zip(methods, results):
            ratios[(n, name)] = rate / base
            print(f"{n:>7} {steps:>6}  {name:<20} {rate:>13.3e} {rate / base:>10.2f}x "
                  f"{cores:>8.2f} {rate / cores:>10.2e} {peak:>9.1f} MB")
        sys.stdout.flush()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max resident set size of this process: {rss:.0f} MB")
    print("targets: fast EM >= 6x numpy EM, fast SRA1 >= 3x numpy EM")
    for n in (10_000, 100_000):
        em, sra = ratios[(n, "fast EM (numba)")], ratios[(n, "fast SRA1 (numba)")]
        print(f"  {n:>7} paths: EM {em:.1f}x ({'met' if em >= 6 else 'NOT met'}), "
              f"SRA1 {sra:.1f}x ({'met' if sra >= 3 else 'NOT met'}); SRA1 vs numpy SRA1 "
              f"loop {sra / ratios[(n, 'numpy SRA1 loop')]:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
