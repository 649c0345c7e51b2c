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

Then, at 10⁵ paths, the random numbers alone: the RNG-limited ceiling of each scheme
(the kernel's own parallel loop, chunks, path after path and generator, drawing exactly
the normals the scheme needs, 6 or 12 per path-step, and summing them, with no other
arithmetic: ``auv_gym._kernels.draw_only``) and each fast scheme's rate as a fraction of
it, the two timed interleaved (best of max(3, repeat) rounds each); and the
cost of one normal on all numba threads for the generators drawn the same way (chunks
in parallel, 1,152 normals per fill): the kernels' xoshiro256++ + ziggurat (one stream per
path, stream by stream), the previous xoshiro256** + ziggurat (one stream per chunk, the
generator before), and the candidates drawn across SIMD lanes (64 streams advanced in one
loop): the same ziggurat in two passes (:func:`fill_zig_two_pass`, the same numbers),
inversion by Wichura's AS241 (``auv_gym._rng_candidates.fill_lanes_inv``), Box–Muller
(``auv_gym._rng_candidates.fill_lanes_bm``), and the bits alone (the floor of any lane generator),
with each one's speed-up over the kernels' generator (issue 16's target: >= 2x).

``--baseline DIR`` also times the fast EM and SRA1 paths (per CPU-second) of another
tree (e.g. ``DIR`` = ``git archive <commit> auv_gym | tar -x -C DIR``) in a subprocess,
interleaved with this tree's rounds, so before and after are measured side by side in one
run. The load average is printed at the start and at the end (the machine may be shared).

Targets (from the project's issues): fast EM >= 6x the numpy EM loop, fast SRA1 >= 3x;
EM and SRA1 >= 85% of their RNG-limited ceiling.

Usage: ``python scripts/bench_sde.py [--quick] [--repeat K] [--baseline DIR]
[--only generators]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable

import numba
import numpy as np
from numba import njit, prange

from auv_gym import _kernels, _rng, _rng_candidates
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import (
    NUMBA_CHUNK,
    brownian_increments,
    em_step,
    simulate,
    sra1_step,
    stream_states,
)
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


FILL = 1152  # normals per fill in the generator comparison (EM's 4 steps x 6 x 48)


@njit(parallel=True, cache=True)
def _per_chunk_starstar(states, fills, bufs):  # type: ignore[no-untyped-def]
    """The previous generator: one xoshiro256** stream per chunk, scalar ziggurat.
    ``bufs`` (64, FILL): the caller's, so that no fill's stores are dead code."""
    acc = np.zeros(states.shape[0])
    for b in prange(states.shape[0]):
        s0, s1, s2, s3 = states[b, 0], states[b, 1], states[b, 2], states[b, 3]
        buf = bufs[b].reshape(FILL)
        for _ in range(fills):
            for i in range(FILL):
                buf[i], s0, s1, s2, s3 = _rng_candidates.normal_ss(s0, s1, s2, s3)
            acc[b] += buf[0]
    return acc.sum()


def _per_chunk_lanes(fill):  # type: ignore[no-untyped-def]
    """A parallel loop over 64 work items, each filling (FILL // L, L) normals of its L
    streams (4, L) with ``fill`` (an ``_rng`` fill: ``fill_columns`` or
    ``fill_lanes_bm``), ``fills`` times, into the caller's ``bufs`` (64, FILL // L, L)
    (memory the loop does not own, so that no fill's stores are dead code: with a local
    buffer the compiler dropped the bits-alone fill's conversions)."""

    @njit(parallel=True, error_model="numpy")
    def run(states, fills, bufs):  # type: ignore[no-untyped-def]
        acc = np.zeros(states.shape[0])
        for b in prange(states.shape[0]):
            st = states[b].copy()
            buf = bufs[b]
            for _ in range(fills):
                fill(st, buf, 0, buf.shape[0])
                acc[b] += buf[0, 0]
        return acc.sum()

    return run


#: the kernels' generator: streams of 64 paths, stream by stream
_per_chunk_columns = _per_chunk_lanes(_rng.fill_columns)
#: xoshiro256++ + Box–Muller across 64 SIMD lanes
_per_chunk_bm = _per_chunk_lanes(_rng_candidates.fill_lanes_bm)

_U255, _U8, _U1 = np.uint64(255), np.uint64(8), np.uint64(1)
_M52 = np.uint64((1 << 52) - 1)


@njit(inline="always")
def fill_zig_two_pass(st, out, row0, nrows):  # type: ignore[no-untyped-def]
    """The kernels' ziggurat in two passes per row (issue 16's fallback candidate): pass 1
    across the L lanes with no branch (bits, layer index, the two table look-ups, which
    the compiler makes AVX-512 gathers, the candidate and its accept test), pass 2 scalar
    over the rejected lanes (~1.2 %), each continuing its own stream with the rare branch
    at once. So every stream gets exactly :func:`auv_gym._rng.fill_columns`'s numbers
    (checked in :func:`generator_costs`)."""
    L = st.shape[1]
    a0, a1, a2, a3 = st[0], st[1], st[2], st[3]
    raw = np.empty(L, dtype=np.uint64)
    for k in range(row0, row0 + nrows):
        o = out[k]
        nrej = 0
        for l in range(L):
            s0, s1, s2, s3 = a0[l], a1[l], a2[l], a3[l]
            r, s0, s1, s2, s3 = _rng.next_pp(s0, s1, s2, s3)
            a0[l], a1[l], a2[l], a3[l] = s0, s1, s2, s3
            raw[l] = r
            idx = np.intp(r & _U255)
            r = r >> _U8
            rabs = (r >> _U1) & _M52
            x = np.float64(np.int64(rabs)) * _rng.ZIG_WI[idx]
            o[l] = -x if (r & _U1) != 0 else x
            nrej += 0 if rabs < _rng.ZIG_KI[idx] else 1
        if nrej:
            for l in range(L):
                r = raw[l]
                idx = np.intp(r & _U255)
                r = r >> _U8
                rabs = (r >> _U1) & _M52
                if rabs >= _rng.ZIG_KI[idx]:
                    o[l], a0[l], a1[l], a2[l], a3[l] = _rng._rare_pp(
                        idx, rabs, (r & _U1) != 0, o[l], a0[l], a1[l], a2[l], a3[l])


@njit(inline="always")
def fill_bits_only(st, out, row0, nrows):  # type: ignore[no-untyped-def]
    """The floor of every lane generator: xoshiro256++ across the lanes and a 53-bit
    uniform, no normal transform (not normals: for the cost table only)."""
    L = st.shape[1]
    a0, a1, a2, a3 = st[0], st[1], st[2], st[3]
    for k in range(row0, row0 + nrows):
        o = out[k]
        for l in range(L):
            s0, s1, s2, s3 = a0[l], a1[l], a2[l], a3[l]
            r, s0, s1, s2, s3 = _rng.next_pp(s0, s1, s2, s3)
            a0[l], a1[l], a2[l], a3[l] = s0, s1, s2, s3
            o[l] = np.float64(np.int64(r >> np.uint64(11))) * 2.0**-53


@njit(inline="always")
def fill_inv(st, out, row0, nrows):  # type: ignore[no-untyped-def]
    """:func:`auv_gym._rng_candidates.fill_lanes_inv` with its scratch."""
    pb = np.empty(nrows * st.shape[1])
    ti = np.empty(nrows * st.shape[1], dtype=np.int64)
    _rng_candidates.fill_lanes_inv(st, out, row0, nrows, pb, ti)


#: the same ziggurat, two passes across 64 SIMD lanes
_per_chunk_zig2 = _per_chunk_lanes(fill_zig_two_pass)
#: xoshiro256++ + inversion (AS241) across 64 SIMD lanes
_per_chunk_inv = _per_chunk_lanes(fill_inv)
#: xoshiro256++ bits across 64 SIMD lanes (no normal transform)
_per_chunk_bits = _per_chunk_lanes(fill_bits_only)

KERNELS_GEN = "xoshiro256++ + ziggurat, per path (kernels)"


@njit(error_model="numpy")
def _draw_lanes(fill, st, n):  # type: ignore[no-untyped-def]
    out = np.empty((n, st.shape[1]))
    fill(st, out, 0, n)
    return out


def generator_costs(total: int, repeat: int) -> dict[str, tuple[float, float]]:
    """(ns per normal by wall clock on all numba threads, CPU-ns per normal: process CPU
    time per normal, the steadier figure on a shared machine) of the generators, best of
    repeat each, interleaved; 64 parallel work items as the kernel's chunks. The two-pass
    ziggurat is first checked to give the kernels' generator's numbers, bit for bit."""
    lanes = 64
    ss = stream_states(7, 64)
    cols = np.ascontiguousarray(stream_states(7, 64 * lanes).reshape(64, lanes, 4)
                                .transpose(0, 2, 1))
    a, b = cols[0].copy(), cols[0].copy()
    if not np.array_equal(_draw_lanes(fill_zig_two_pass, a, 4000),
                          _rng.draw_columns(b, 4000)) or not np.array_equal(a, b):
        raise AssertionError("two-pass ziggurat differs from fill_columns")
    fills = max(1, total // (64 * FILL))
    fns = {"xoshiro256** + ziggurat, per chunk (before)": (_per_chunk_starstar, ss),
           KERNELS_GEN: (_per_chunk_columns, cols),
           "xoshiro256++ + ziggurat, two passes, SIMD lanes": (_per_chunk_zig2, cols),
           "xoshiro256++ + inversion (AS241), SIMD lanes": (_per_chunk_inv, cols),
           "xoshiro256++ + Box-Muller, SIMD lanes": (_per_chunk_bm, cols),
           "xoshiro256++ bits alone, SIMD lanes (floor)": (_per_chunk_bits, cols)}
    bufs = {k: np.zeros((64, FILL)) if st is ss else np.zeros((64, FILL // lanes, lanes))
            for k, (fn, st) in fns.items()}
    for name, (fn, st) in fns.items():
        fn(st.copy(), 1, bufs[name])
    best = {k: [np.inf, np.inf] for k in fns}
    for _ in range(repeat):
        for name, (fn, st) in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn(st.copy(), fills, bufs[name])
            b = best[name]
            b[0] = min(b[0], time.perf_counter() - t0)
            b[1] = min(b[1], time.process_time() - c0)
    return {k: (w / (64 * FILL * fills) * 1e9, c / (64 * FILL * fills) * 1e9)
            for k, (w, c) in best.items()}


def ceiling(n: int, steps: int, scheme: str, per_step: int,
            repeat: int) -> tuple[float, float, float, float]:
    """(ceiling path-steps/s, its per CPU-s, kernel path-steps/s, its per CPU-s): the
    kernel's parallel loop drawing only the normals (the states drawn as simulate draws
    them, inside the timing) and the fast scheme itself, interleaved round by round (so
    a burst of load hits both alike), best of repeat each."""
    _kernels.draw_only(stream_states(1, 256), NUMBA_CHUNK, 256, 4, per_step)
    best = [np.inf] * 4
    for _ in range(repeat):
        for i, fn in ((0, lambda: _kernels.draw_only(stream_states(1, n), NUMBA_CHUNK, n,
                                                     steps, per_step)),
                      (2, lambda: fast(scheme)(n, steps))):
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t0)
            best[i + 1] = min(best[i + 1], time.process_time() - c0)
    cap, cap_cpu, rate, rate_cpu = (n * steps / b for b in best)
    return cap, cap_cpu, rate, rate_cpu


_BASELINE = """
import json, sys, time
import numpy as np
import auv_gym
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import simulate
from auv_gym.noise import PAPER_HIGH
n, steps = int(sys.argv[1]), int(sys.argv[2])
out = {}
for scheme in ("em", "sra"):
    simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [0.1], 256, dt=0.01,
             scheme=scheme, seed=1, backend="numba")
    t0 = time.process_time()
    simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, np.zeros(6), [steps * 0.01], n, dt=0.01,
             scheme=scheme, seed=1, backend="numba")
    out[scheme] = n * steps / (time.process_time() - t0)
out["package"] = auv_gym.__file__
print(json.dumps(out))
"""


def baseline_rates(tree: str, n: int, steps: int) -> dict[str, float]:
    """Fast EM / SRA1 path-steps per CPU-s of the package in ``tree`` (a subprocess,
    warm). ``-P``: without it ``python -c`` puts the working directory first on sys.path,
    and run from a checkout's root the child timed that checkout instead of ``tree``."""
    tree = os.path.abspath(tree)
    env = {**os.environ, "PYTHONPATH": tree}
    res = subprocess.run([sys.executable, "-P", "-c", _BASELINE, str(n), str(steps)],
                         env=env, capture_output=True, text=True, check=True)
    out = json.loads(res.stdout.strip().splitlines()[-1])
    if not out.pop("package").startswith(tree + os.sep):
        raise RuntimeError(f"--baseline {tree}: the child imported another auv_gym")
    return out


def load() -> str:
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="10x fewer steps, one repeat")
    ap.add_argument("--repeat", type=int, default=None,
                    help="runs per figure, best kept (default 3; 1 with --quick)")
    ap.add_argument("--baseline", metavar="DIR", help="also time this tree's fast paths "
                    "(a directory holding an auv_gym package), interleaved")
    ap.add_argument("--only", choices=("generators",), default=None,
                    help="print only the generator table (ns per normal)")
    args = ap.parse_args(argv)
    if args.baseline and not os.path.isfile(os.path.join(args.baseline, "auv_gym",
                                                         "__init__.py")):
        ap.error(f"--baseline {args.baseline}: no auv_gym/__init__.py in it (pass the "
                 "folder that holds the auv_gym package)")
    repeat = max(1, args.repeat) if args.repeat else (1 if args.quick else 3)
    path_steps = 2_000_000 if args.quick else 10_000_000

    if args.only == "generators":
        _print_generators(path_steps, repeat)
        print(f"end: {load()}")
        return 0
    t0 = time.perf_counter()
    fast("em")(256, 10)
    fast("sra")(256, 10)
    jit = time.perf_counter() - t0

    print("SDE benchmark: paper vehicle, paper-high noise (eq. 10), tau = 0, dt = 0.01 s")
    print(f"start: {load()} ({os.cpu_count()} CPUs)")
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

    n = 100_000
    steps = max(10, path_steps // n)
    print(f"\nRNG-limited ceiling at {n} paths x {steps} steps (the kernel's loop drawing "
          "only the normals; the kernel timed interleaved with it), best of", max(repeat, 3))
    for name, sch, per in (("fast EM (numba)", "em", 6), ("fast SRA1 (numba)", "sra", 12)):
        cap, cap_cpu, rate, rate_cpu = ceiling(n, steps, sch, per, max(repeat, 3))
        print(f"  {name:<18} ceiling {cap:.3e} path-steps/s ({per} normals/step), "
              f"{cap_cpu:.3e} per CPU-s; kernel {rate:.3e}, {rate_cpu:.3e} per CPU-s: "
              f"{rate / cap:.0%} of the ceiling by wall clock, {rate_cpu / cap_cpu:.0%} per "
              f"CPU-s (target >= 85%, judged per CPU-s, the steadier figure on a shared "
              f"machine: {'met' if rate_cpu / cap_cpu >= 0.85 else 'NOT met'})")
    _print_generators(path_steps, repeat)
    if args.baseline:
        print(f"\nbefore/after at {n} paths x {steps} steps, path-steps per CPU-s, "
              f"interleaved, best of {repeat}: baseline = {args.baseline}")
        best = {"before": {"em": 0.0, "sra": 0.0}, "after": {"em": 0.0, "sra": 0.0}}
        for _ in range(repeat):
            b = baseline_rates(args.baseline, n, steps)
            a = {sch: n * steps / _cpu_timed(fast(sch), n, steps) for sch in ("em", "sra")}
            for k, v in (("before", b), ("after", a)):
                for sch in ("em", "sra"):
                    best[k][sch] = max(best[k][sch], v[sch])
        for sch, label in (("em", "EM"), ("sra", "SRA1")):
            bb, aa = best["before"][sch], best["after"][sch]
            print(f"  fast {label:<5} before {bb:.3e}  after {aa:.3e}  after/before "
                  f"{aa / bb:.2f}")
    print(f"end: {load()}")
    return 0


def _print_generators(path_steps: int, repeat: int) -> None:
    print("\nns per normal: wall clock on all numba threads / process CPU time per normal "
          f"(CPU-ns), best of {repeat} ({load()})")
    costs = generator_costs(4 * path_steps, repeat)
    ref = costs["xoshiro256** + ziggurat, per chunk (before)"][1]
    kern = costs[KERNELS_GEN][1]
    for name, (ns, cns) in costs.items():
        print(f"  {name:<50} {ns:6.3f} ns {cns:6.3f} CPU-ns  ({ref / cns:.2f}x the previous "
              f"generator, {kern / cns:.2f}x the kernels', per CPU-ns)")
    cands = {k: v[1] for k, v in costs.items()
             if k not in (KERNELS_GEN, "xoshiro256** + ziggurat, per chunk (before)")
             and "floor" not in k}
    win = min(cands, key=cands.__getitem__)
    speed = kern / cands[win]
    print(f"  target: a generator >= 2x faster per normal than the kernels' (per CPU-ns): "
          f"best candidate {win} at {speed:.2f}x ({'met' if speed >= 2 else 'NOT met'})")


def _cpu_timed(fn: Callable[[int, int], object], n: int, steps: int) -> float:
    """CPU seconds of this process (all its threads) for fn(n, steps)."""
    t0 = time.process_time()
    fn(n, steps)
    return time.process_time() - t0


if __name__ == "__main__":
    sys.exit(main())
