"""The kernels' normal generator on 10⁸ draws (the issue's distribution check; the test
suite runs the same checks on 1.3×10⁶ draws, tests/test_rng.py).

Draws ``--draws`` normals (default 10⁸) from ``--streams`` path streams of the seed
contract (``auv_gym.integrators.stream_states``), as the Monte Carlo kernel draws them
(``auv_gym._rng.fill_columns``), in blocks, and accumulates without storing them:

- moments: mean, variance, skewness, excess kurtosis, each with its standard error under
  N(0, 1) (1/√n, √(2/n), √(6/n), √(24/n)) and the z-score;
- a chi-square test on 1,000 equiprobable bins (999 degrees of freedom);
- the Kolmogorov–Smirnov distance on a grid of 10⁴ points (the supremum over the grid, a
  lower bound of the exact statistic, within one grid step's probability of it) and its
  asymptotic p-value;
- tail frequencies beyond 1, 2, 3, r = 3.654 (the ziggurat's tail edge), 4, 4.5, 5 against
  2 Φ(-c), with binomial z-scores;
- cross-stream correlation of neighbouring streams (lag 0 and lag 1).

``--generator bm`` checks the Box–Muller alternative instead, ``--generator inv`` the
inversion one (Wichura's AS241 across SIMD lanes, ``auv_gym._rng_candidates.draw_lanes_inv``).
Prints a table; exit 0.

Usage: ``python scripts/check_rng.py [--draws 100000000] [--streams 1024]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy import stats

from auv_gym import _rng, _rng_candidates
from auv_gym.integrators import stream_states


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=100_000_000)
    ap.add_argument("--streams", type=int, default=1024)
    ap.add_argument("--generator", choices=("ziggurat", "bm", "inv"), default="ziggurat")
    ap.add_argument("--seed", type=int, default=2026)
    args = ap.parse_args(argv)
    L = args.streams
    rows = 4096
    blocks = max(1, args.draws // (rows * L))
    n = blocks * rows * L
    st = np.ascontiguousarray(stream_states(args.seed, L).T)
    draw = {"ziggurat": _rng.draw_columns, "bm": _rng_candidates.draw_lanes_bm,
            "inv": _rng_candidates.draw_lanes_inv}[args.generator]
    edges = stats.norm.ppf(np.linspace(0, 1, 1001))[1:-1]
    grid = np.linspace(-6, 6, 10_001)
    tails = np.array([1.0, 2.0, 3.0, _rng.ZIG_R, 4.0, 4.5, 5.0])
    counts = np.zeros(1000, dtype=np.int64)
    below = np.zeros(grid.size, dtype=np.int64)
    tail_n = np.zeros(tails.size, dtype=np.int64)
    s1 = s2 = s3 = s4 = 0.0
    c0 = c1 = 0.0
    t0 = time.perf_counter()
    for _ in range(blocks):
        z = draw(st, rows)
        flat = z.ravel()
        s1 += flat.sum()
        sq = flat * flat
        s2 += sq.sum()
        s3 += (sq * flat).sum()
        s4 += (sq * sq).sum()
        srt = np.sort(flat)
        counts += np.diff(np.searchsorted(srt, edges), prepend=0, append=flat.size)
        below += np.searchsorted(srt, grid, side="right")
        a = np.abs(flat)
        tail_n += np.array([np.count_nonzero(a > c) for c in tails])
        c0 += float(np.sum(z[:, :-1] * z[:, 1:]))
        c1 += float(np.sum(z[:-1, :-1] * z[1:, 1:]))
    wall = time.perf_counter() - t0
    mean = s1 / n
    var = s2 / n - mean**2
    skew = (s3 / n - 3 * mean * var - mean**3) / var**1.5
    kurt = (s4 / n - 4 * mean * s3 / n + 6 * mean**2 * s2 / n - 3 * mean**4) / var**2 - 3
    print(f"{args.generator}: {n:.3e} normals from {L} path streams (seed {args.seed}), "
          f"{wall:.1f} s, load average {os.getloadavg()[0]:.2f}")
    for name, val, se in (("mean", mean, 1 / np.sqrt(n)), ("variance - 1", var - 1,
                          np.sqrt(2 / n)), ("skewness", skew, np.sqrt(6 / n)),
                          ("excess kurtosis", kurt, np.sqrt(24 / n))):
        print(f"  {name:<16} {val:+.3e}  SE {se:.1e}  z = {val / se:+.2f}")
    chi = stats.chisquare(counts)
    print(f"  chi-square, 1000 equiprobable bins: {chi.statistic:.1f} on 999 dof, "
          f"p = {chi.pvalue:.3f}")
    d = np.max(np.abs(below / n - stats.norm.cdf(grid)))
    print(f"  KS distance on a 1e4-point grid: {d:.2e} (sqrt(n) D = {np.sqrt(n) * d:.3f}), "
          f"p = {stats.kstwobign.sf(np.sqrt(n) * d):.3f}")
    for c, k in zip(tails, tail_n):
        p = 2 * stats.norm.sf(c)
        se = np.sqrt(p * (1 - p) / n)
        print(f"  P(|z| > {c:.3f}) = {k / n:.4e}  (normal law {p:.4e}, z = "
              f"{(k / n - p) / se:+.2f})")
    m0 = blocks * rows * (L - 1)
    m1 = blocks * (rows - 1) * (L - 1)
    print(f"  neighbouring streams: corr lag 0 {c0 / m0:+.2e} (z = {c0 / np.sqrt(m0):+.2f}), "
          f"lag 1 {c1 / m1:+.2e} (z = {c1 / np.sqrt(m1):+.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
