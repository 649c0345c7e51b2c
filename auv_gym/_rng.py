"""The random number generator of the numba kernels (private).

The generator of the Monte Carlo kernel (:mod:`auv_gym._kernels`) and of the native vector
env (:mod:`auv_gym.envs.rng`): **xoshiro256++** (Blackman & Vigna, "Scrambled linear
pseudorandom number generators", ACM TOMS 47 (2021); reference C code transcribed) for the
bits and the 256-layer, 52-bit **ziggurat** of Marsaglia & Tsang (J. Stat. Softw. 5 (2000))
for the normal law, laid out as numpy's ``random_standard_normal`` (8-bit layer index, sign
bit, 52-bit abscissa, Marsaglia's exponential tail beyond r = 3.654…): :func:`normal_pp`,
and :func:`fill_columns` for L streams (one per path or env row), stream by stream with its
state in registers.

Seed contract (Monte Carlo): path ``p`` of a run with entropy ``s`` draws its normals from
the xoshiro256++ stream whose state is the words ``4p .. 4p+3`` of
``PCG64(SeedSequence(s))`` (:func:`auv_gym.integrators.stream_states`), in its step order
(per step: ξ1..ξ6 for Euler–Maruyama, ξ1..ξ6 then ζ1..ζ6 for SRA1). So a path is a
function of (seed, p) alone, whatever the thread count or n_paths.

The generators measured against this one for issue 16 (Box–Muller and inversion across
SIMD lanes, the previous xoshiro256**) live in :mod:`auv_gym._rng_candidates`, used only by
the benchmarks and tests.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

_U1 = np.uint64(1)
_U8 = np.uint64(8)
_U11 = np.uint64(11)
_U17 = np.uint64(17)
_U23 = np.uint64(23)
_U45 = np.uint64(45)
_U64 = np.uint64(64)
_U255 = np.uint64(255)
_MASK52 = np.uint64(0x000FFFFFFFFFFFFF)
_TWO_M53 = 1.0 / 9007199254740992.0


@njit(inline="always")
def rotl(x: np.uint64, k: np.uint64) -> np.uint64:
    """x rotated left by k bits (0 < k < 64)."""
    return (x << k) | (x >> (_U64 - k))


@njit(inline="always")
def advance(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """The state transition of xoshiro256 (the linear engine ++ and ** share)."""
    t = s1 << _U17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = rotl(s3, _U45)
    return s0, s1, s2, s3


@njit(inline="always")
def next_pp(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """One xoshiro256++ output and the new state (Blackman & Vigna's ``next``)."""
    result = rotl(s0 + s3, _U23) + s0
    s0, s1, s2, s3 = advance(s0, s1, s2, s3)
    return result, s0, s1, s2, s3


# --- 256-layer ziggurat for N(0, 1) -----------------------------------------------------
ZIG_R = 3.6541528853610087963519472518
#: Area of each layer (and of the base strip with the tail): r f(r) + ∫_r^∞ f, f = e^{-x²/2}.
_ZIG_V = ZIG_R * math.exp(-0.5 * ZIG_R**2) + math.sqrt(math.pi / 2) * math.erfc(
    ZIG_R / math.sqrt(2.0))


def ziggurat_tables() -> tuple[
    npt.NDArray[np.uint64], npt.NDArray[np.float64], npt.NDArray[np.float64]
]:
    """Tables (ki, wi, fi) of the 256-layer ziggurat (Marsaglia & Tsang 2000), 52-bit.

    Same construction as the tables in numpy's ``ziggurat_constants.h`` (which agree
    with these to about 1e-15 relative).
    """
    m1 = 2.0**52
    ki = np.zeros(256, dtype=np.uint64)
    wi = np.zeros(256)
    fi = np.zeros(256)
    dn = tn = ZIG_R
    q = _ZIG_V / math.exp(-0.5 * dn * dn)
    ki[0] = np.uint64(int(dn / q * m1))
    ki[1] = 0
    wi[0] = q / m1
    wi[255] = dn / m1
    fi[0] = 1.0
    fi[255] = math.exp(-0.5 * dn * dn)
    for i in range(254, 0, -1):
        dn = math.sqrt(-2.0 * math.log(_ZIG_V / dn + math.exp(-0.5 * dn * dn)))
        ki[i + 1] = np.uint64(int(dn / tn * m1))
        tn = dn
        fi[i] = math.exp(-0.5 * dn * dn)
        wi[i] = dn / m1
    return ki, wi, fi


ZIG_KI, ZIG_WI, ZIG_FI = ziggurat_tables()


@njit(inline="always")
def zig_layer(r):  # type: ignore[no-untyped-def]
    """The ziggurat's first step on one 64-bit output r: (idx, rabs, sign, x).

    8 bits pick the layer idx, 1 bit the sign, 52 bits the abscissa rabs; x = ±rabs·w[idx]
    is the normal when ``rabs < ZIG_KI[idx]`` (inside the layer's rectangle, about 99.3 %
    of draws), else the rare branch decides. The tables are read as globals (frozen
    constants: no reference counting per draw).
    """
    idx = np.intp(r & _U255)
    r = r >> _U8
    sign = (r & _U1) != 0
    rabs = (r >> _U1) & _MASK52
    x = np.float64(np.int64(rabs)) * ZIG_WI[idx]  # rabs < 2**52: exact via int64
    if sign:
        x = -x
    return idx, rabs, sign, x


def make_rare(nxt):  # type: ignore[no-untyped-def]
    """The ziggurat's rare branch on the bit source ``nxt`` (wedge test, tail, retry)."""

    @njit(inline="always")
    def uniform(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
        r, s0, s1, s2, s3 = nxt(s0, s1, s2, s3)
        return np.float64(r >> _U11) * _TWO_M53, s0, s1, s2, s3

    @njit
    def rare(idx, rabs, sign, x, s0, s1, s2, s3):  # type: ignore[no-untyped-def]
        fi = ZIG_FI
        while True:
            if idx == 0:
                # Tail beyond ZIG_R (Marsaglia 1964), as in numpy.
                while True:
                    v1, s0, s1, s2, s3 = uniform(s0, s1, s2, s3)
                    v2, s0, s1, s2, s3 = uniform(s0, s1, s2, s3)
                    xx = -math.log1p(-v1) / ZIG_R
                    yy = -math.log1p(-v2)
                    if yy + yy > xx * xx:
                        if sign:
                            return -(ZIG_R + xx), s0, s1, s2, s3
                        return ZIG_R + xx, s0, s1, s2, s3
            else:
                v, s0, s1, s2, s3 = uniform(s0, s1, s2, s3)
                if (fi[idx - 1] - fi[idx]) * v + fi[idx] < math.exp(-0.5 * x * x):
                    return x, s0, s1, s2, s3
            # Rejected: a fresh draw.
            r, s0, s1, s2, s3 = nxt(s0, s1, s2, s3)
            idx, rabs, sign, x = zig_layer(r)
            if rabs < ZIG_KI[idx]:
                return x, s0, s1, s2, s3

    return rare


_rare_pp = make_rare(next_pp)


@njit(inline="always")
def normal_pp(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """A standard normal from xoshiro256++ and the new state (the ziggurat).

    One 64-bit draw (:func:`zig_layer`); the fast path is inlined, the rest is the rare
    branch.
    """
    r, s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
    idx, rabs, sign, x = zig_layer(r)
    if rabs < ZIG_KI[idx]:
        return x, s0, s1, s2, s3
    return _rare_pp(idx, rabs, sign, x, s0, s1, s2, s3)


@njit(inline="always")
def fill_columns(st, out, row0, nrows):  # type: ignore[no-untyped-def]
    """``out[row0 + k, l]`` = stream l's next normal (ziggurat), for k < nrows, every l.

    ``st`` (4, L) uint64: the L streams' xoshiro256++ states, advanced; ``out`` (rows, L).
    Stream by stream, its state in registers (the generator of the kernels)."""
    for l in range(st.shape[1]):
        s0, s1, s2, s3 = st[0, l], st[1, l], st[2, l], st[3, l]
        for k in range(row0, row0 + nrows):
            out[k, l], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
        st[0, l], st[1, l], st[2, l], st[3, l] = s0, s1, s2, s3


@njit(inline="always")
def fill_stream(state, i, out):  # type: ignore[no-untyped-def]
    """Fill the 1-D array ``out`` with normals (ziggurat) of stream i of ``state`` (N, 4),
    updated."""
    s0, s1, s2, s3 = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    for a in range(out.shape[0]):
        out[a], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
    state[i, 0], state[i, 1], state[i, 2], state[i, 3] = s0, s1, s2, s3


@njit(cache=True)
def draw_normals(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """``n`` standard normals (ziggurat) from one xoshiro256++ stream; ``state`` (4,)
    advances."""
    st = state.reshape(1, 4)
    out = np.empty(n)
    fill_stream(st, 0, out)
    return out


@njit(cache=True)
def draw_columns(states: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """(n, L) normals of the L streams ``states`` (4, L), as the kernels draw them
    (:func:`fill_columns`)."""
    out = np.empty((n, states.shape[1]))
    fill_columns(states, out, 0, n)
    return out


@njit(cache=True)
def draw_raw(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.uint64]:
    """``n`` raw outputs of xoshiro256++; ``state`` advances (for testing the generator
    against its C code)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n, dtype=np.uint64)
    for i in range(n):
        out[i], s0, s1, s2, s3 = next_pp(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out
