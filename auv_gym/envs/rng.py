"""Per-row random streams for the native vector env: xoshiro256++ with a ziggurat normal.

The vector env needs ~10⁵ standard normals per control step (1,024 rows × 10 substeps ×
12), which a single ``np.random.Generator`` serializes. Here each row owns a stream, so
rows can be filled independently (and in parallel) with results that do not depend on
thread scheduling. Every stream is seeded from the env's ``self.np_random`` (64-bit words
drawn with ``Generator.integers``), so seeding still goes only through ``self.np_random``.

The generator is the Monte Carlo kernel's (:mod:`auv_gym._rng`): xoshiro256++ (Blackman &
Vigna, ACM TOMS 47 (2021)) for the bits and the 256-layer, 52-bit ziggurat of Marsaglia &
Tsang (J. Stat. Softw. 5 (2000)) in the form NumPy's ``Generator.standard_normal`` uses;
one implementation serves both. A state must not be all zero.

The tests check the normals against the N(0, 1) law (moments, a Kolmogorov–Smirnov test,
tail mass) and the streams' mutual independence.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auv_gym._rng import ZIG_R, fill_columns, normal_pp

#: Right edge of the ziggurat's base layer (beyond it the tail algorithm draws).
ZIGGURAT_R = ZIG_R


def seed_streams(rng: np.random.Generator, rows: int) -> np.ndarray:
    """(rows, 4) uint64 xoshiro256++ states drawn from ``rng`` (never all zero)."""
    s = rng.integers(0, np.iinfo(np.uint64).max, size=(rows, 4), dtype=np.uint64,
                     endpoint=True)
    zero = ~s.any(axis=1)
    s[zero, 0] = np.uint64(1)
    return s


@njit(cache=True)
def fill_row(state, i, out):  # pragma: no cover - compiled
    """Fill the 2-D array out with standard normals from stream i of state (N, 4), updated."""
    s0, s1, s2, s3 = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            out[a, b], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
    state[i, 0], state[i, 1], state[i, 2], state[i, 3] = s0, s1, s2, s3


@njit(cache=True)
def fill_rows(state, out):  # pragma: no cover - compiled
    """Fill out[i] (out is (N, M) or (N, A, B)) with standard normals from stream i."""
    for i in range(out.shape[0]):
        fill_row(state, i, out[i].reshape(-1, out[i].shape[-1]))


@njit(cache=True)
def fill_block(state, i0, zb, st):  # pragma: no cover - compiled
    """Fill zb (A, B, L) with normals of streams i0, ..., i0 + L - 1: ``zb[a, b, l]`` gets
    stream i0 + l's normals in the order of :func:`fill_row` into a (A, B) array.

    The same variates as :func:`fill_row` row by row (the generator's
    :func:`~auv_gym._rng.fill_columns`, each stream's state in registers, writing its lane
    of the lane-last buffer). ``st`` (4, L) uint64 is scratch; state (N, 4) is updated.
    """
    nl = zb.shape[2]
    for l in range(nl):
        for q in range(4):
            st[q, l] = state[i0 + l, q]
    fill_columns(st, zb.reshape(zb.shape[0] * zb.shape[1], nl), 0, zb.shape[0] * zb.shape[1])
    for l in range(nl):
        for q in range(4):
            state[i0 + l, q] = st[q, l]
