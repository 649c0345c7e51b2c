"""Per-row random streams for the native vector env: xoshiro256** with a ziggurat normal.

The vector env needs ~10⁵ standard normals per control step (1,024 rows × 10 substeps ×
12), which a single ``np.random.Generator`` serializes. Here each row owns a stream, so
rows can be filled independently (and in parallel) with results that do not depend on
thread scheduling. Every stream is seeded from the env's ``self.np_random`` (64-bit words
drawn with ``Generator.integers``), so seeding still goes only through ``self.np_random``.

- Uniform bits: xoshiro256** (Blackman & Vigna, "Scrambled linear pseudorandom number
  generators", ACM TOMS 47 (2021)), 256-bit state, period 2²⁵⁶ - 1; a state must not be
  all zero.
- Normals: the ziggurat method of Marsaglia & Tsang (J. Stat. Softw. 5 (2000)) with 256
  layers and 52-bit mantissas, in the form NumPy's ``Generator.standard_normal`` uses
  (right tail of the base strip by Marsaglia's exponential rejection). The tables are
  built here from the layer edge ``r`` and the common area ``v``.

The tests check the normals against the N(0, 1) law (moments, a Kolmogorov–Smirnov test,
tail mass) and the streams' mutual independence.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Right edge of the base layer and the common area of the 256 ziggurat layers.
ZIGGURAT_R = 3.6541528853610088
ZIGGURAT_V = 0.00492867323399


def ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ki, wi, fi): acceptance thresholds (uint64), widths / 2⁵², and f(x_i) = e^{-x_i²/2}.

    Layer i spans [0, x_i] with x_255 = r; ``ki[i] = ⌊2⁵² x_{i-1} / x_i⌋`` is the
    fraction of the layer inside the next one (accept at once), ``wi[i] = x_i / 2⁵²``.
    Layer 0 is the base strip of area v, including the tail beyond r.
    """
    m = 2.0**52
    dn = tn = ZIGGURAT_R
    vn = ZIGGURAT_V
    ki = np.zeros(256, dtype=np.uint64)
    wi = np.zeros(256)
    fi = np.zeros(256)
    q = vn / math.exp(-0.5 * dn * dn)
    ki[0] = np.uint64(int((dn / q) * m))
    ki[1] = np.uint64(0)
    wi[0] = q / m
    wi[255] = dn / m
    fi[0] = 1.0
    fi[255] = math.exp(-0.5 * dn * dn)
    for i in range(254, 0, -1):
        dn = math.sqrt(-2.0 * math.log(vn / dn + math.exp(-0.5 * dn * dn)))
        ki[i + 1] = np.uint64(int((dn / tn) * m))
        tn = dn
        fi[i] = math.exp(-0.5 * dn * dn)
        wi[i] = dn / m
    return ki, wi, fi


_ki, _wi, _fi = ziggurat_tables()
#: The tables as the fill functions take them: ki as int64 (all < 2⁵²), the widths signed
#: and doubled, ``WI[k] = ±wi[k mod 256]`` (minus for k >= 256), so that 9 random bits pick
#: layer and sign with one load and no (unpredictable) branch.
KI = _ki.astype(np.int64)
WI = np.concatenate([_wi, -_wi])
FI = _fi


def seed_streams(rng: np.random.Generator, rows: int) -> np.ndarray:
    """(rows, 4) uint64 xoshiro256** states drawn from ``rng`` (never all zero)."""
    s = rng.integers(0, np.iinfo(np.uint64).max, size=(rows, 4), dtype=np.uint64,
                     endpoint=True)
    zero = ~s.any(axis=1)
    s[zero, 0] = np.uint64(1)
    return s


@njit(cache=True, inline="always")
def _rotl(x, k):  # pragma: no cover - compiled
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit(cache=True, inline="always")
def _next(s0, s1, s2, s3):  # pragma: no cover - compiled
    """One xoshiro256** output and the next state."""
    r = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return r, s0, s1, s2, s3


@njit(cache=True)
def _slow_path(idx, neg, x, s0, s1, s2, s3, fi):  # pragma: no cover - compiled
    """The rare (~1 %) ziggurat cases; returns (accepted, x, state).

    Base strip (idx 0): the tail beyond r by Marsaglia's exponential rejection, always
    accepted. Other layers: the wedge, accepted if a uniform height lies under the density.
    """
    inv_r = 1.0 / ZIGGURAT_R
    two_m53 = 1.0 / 9007199254740992.0
    if idx == 0:
        while True:
            u1, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
            u2, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
            xx = -inv_r * math.log1p(-float(np.int64(u1 >> np.uint64(11))) * two_m53)
            yy = -math.log1p(-float(np.int64(u2 >> np.uint64(11))) * two_m53)
            if yy + yy > xx * xx:
                break
        return True, (-(ZIGGURAT_R + xx) if neg else ZIGGURAT_R + xx), s0, s1, s2, s3
    u, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    y = fi[idx] + (fi[idx - 1] - fi[idx]) * (float(np.int64(u >> np.uint64(11))) * two_m53)
    return y < math.exp(-0.5 * x * x), x, s0, s1, s2, s3


@njit(cache=True, inline="always")
def fill_row(state, i, out, ki, wi, fi):  # pragma: no cover - compiled
    """Fill the 2-D array out with standard normals from stream i of state (N, 4), updated.

    Per draw: 8 bits pick the layer, the 9th the sign, 52 bits the magnitude
    ``x = rabs · w_layer``; accepted at once if ``rabs < ki[layer]``.
    """
    mask52 = np.uint64(0x000FFFFFFFFFFFFF)
    s0, s1, s2, s3 = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    for a in range(out.shape[0]):
        for b in range(out.shape[1]):
            while True:
                r, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
                k9 = np.int64(r & np.uint64(0x1FF))
                idx = k9 & 0xFF
                rabs = np.int64((r >> np.uint64(9)) & mask52)
                x = float(rabs) * wi[k9]
                if rabs < ki[idx]:
                    break  # inside the next layer up: accept (~99 % of draws)
                ok, x, s0, s1, s2, s3 = _slow_path(idx, k9 >= 256, x, s0, s1, s2, s3, fi)
                if ok:
                    break
            out[a, b] = x
    state[i, 0], state[i, 1], state[i, 2], state[i, 3] = s0, s1, s2, s3


@njit(cache=True)
def fill_rows(state, out, ki, wi, fi):  # pragma: no cover - compiled
    """Fill out[i] (out is (N, M) or (N, A, B)) with standard normals from stream i."""
    for i in range(out.shape[0]):
        fill_row(state, i, out[i].reshape(-1, out[i].shape[-1]), ki, wi, fi)
