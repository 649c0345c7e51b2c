"""Numba kernels of the fused Monte Carlo fast path (private; used by auv_gym.integrators).

One parallel kernel, :func:`run_chunks`, integrates fixed chunks of paths of the SDE
dx = a(x, tau) dt + b dB (eq. 3) with Euler–Maruyama or Rößler's SRA1, drawing its
normal variates inside the kernel, and accumulates the mean and covariance at the output
times without ever storing a path (streaming statistics).

Reproducibility: chunk ``c`` always holds paths ``c*chunk .. c*chunk+chunk-1`` and draws
from its own xoshiro256** generator, whose state the caller derives from the seed and
``c`` alone (:func:`auv_gym.integrators.chunk_states`); chunks are merged (Chan et al.'s
pairwise update) in chunk order after the parallel loop. So results depend on (seed,
n_paths, inputs) only, bit for bit: not on the number of threads, their scheduling, or
how the caller splits chunks into blocks.

Random numbers: xoshiro256** (Blackman & Vigna 2018, reference C code transcribed) and the
256-layer ziggurat of Marsaglia & Tsang (2000) for the normal law, laid out as numpy's
``random_standard_normal`` (52-bit mantissa, 8-bit layer index, sign bit, exponential
tail beyond r = 3.654…). All arithmetic is float64 with fastmath off, so the drift
below produces the same numbers as :func:`auv_gym.dynamics.drift`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from auv_gym._step import EM, SRA, sde_step

# --- xoshiro256** -----------------------------------------------------------------------
_U1 = np.uint64(1)
_U5 = np.uint64(5)
_U7 = np.uint64(7)
_U8 = np.uint64(8)
_U9 = np.uint64(9)
_U11 = np.uint64(11)
_U17 = np.uint64(17)
_U45 = np.uint64(45)
_U64 = np.uint64(64)
_U255 = np.uint64(255)
_MASK52 = np.uint64(0x000FFFFFFFFFFFFF)
_TWO_M53 = 1.0 / 9007199254740992.0


@njit(inline="always")
def _rotl(x: np.uint64, k: np.uint64) -> np.uint64:
    return (x << k) | (x >> (_U64 - k))


@njit(inline="always")
def _next(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """One xoshiro256** output and the new state (Blackman & Vigna's ``next``)."""
    result = _rotl(s1 * _U5, _U7) * _U9
    t = s1 << _U17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, _U45)
    return result, s0, s1, s2, s3


@njit(inline="always")
def _uniform(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """A double in [0, 1) from the top 53 bits."""
    r, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    return np.float64(r >> _U11) * _TWO_M53, s0, s1, s2, s3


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


@njit
def _normal_slow(idx, rabs, x, s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """The ziggurat's rare branch (about 0.7% of draws): wedge test, tail, or retry."""
    ki, wi, fi = ZIG_KI, ZIG_WI, ZIG_FI
    while True:
        if idx == 0:
            # Tail beyond ZIG_R (Marsaglia 1964), as in numpy.
            while True:
                v1, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
                v2, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
                xx = -math.log1p(-v1) / ZIG_R
                yy = -math.log1p(-v2)
                if yy + yy > xx * xx:
                    if ((rabs >> _U8) & _U1) != 0:
                        return -(ZIG_R + xx), s0, s1, s2, s3
                    return ZIG_R + xx, s0, s1, s2, s3
        else:
            v, s0, s1, s2, s3 = _uniform(s0, s1, s2, s3)
            if (fi[idx - 1] - fi[idx]) * v + fi[idx] < math.exp(-0.5 * x * x):
                return x, s0, s1, s2, s3
        # Rejected: a fresh draw.
        r, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
        idx = np.intp(r & _U255)
        r = r >> _U8
        rabs = (r >> _U1) & _MASK52
        x = np.float64(np.int64(rabs)) * wi[idx]
        if (r & _U1) != 0:
            x = -x
        if rabs < ki[idx]:
            return x, s0, s1, s2, s3


@njit(inline="always")
def _normal(s0, s1, s2, s3):  # type: ignore[no-untyped-def]
    """A standard normal variate and the new generator state (ziggurat).

    One 64-bit draw: 8 bits pick the layer, 1 bit the sign, 52 bits the abscissa; the
    fast path (inside the layer's rectangle) is kept branch-light and inlined, the rest
    is :func:`_normal_slow`. The tables are read as globals (frozen constants): passed as
    arguments they would cost a reference-count update per draw.
    """
    ki, wi = ZIG_KI, ZIG_WI
    r, s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    idx = np.intp(r & _U255)
    r = r >> _U8
    rabs = (r >> _U1) & _MASK52
    x = np.float64(np.int64(rabs)) * wi[idx]  # rabs < 2**52: exact via int64
    if (r & _U1) != 0:
        x = -x
    if rabs < ki[idx]:
        return x, s0, s1, s2, s3  # about 99.3% of the draws
    return _normal_slow(idx, rabs, x, s0, s1, s2, s3)


@njit(cache=True)
def draw_normals(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.float64]:
    """``n`` standard normals from the kernel's generator; ``state`` (4 uint64) advances.

    Exposed so the generator can be tested against the normal law on its own.
    """
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n)
    for i in range(n):
        out[i], s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out


@njit(cache=True)
def draw_raw(state: npt.NDArray[np.uint64], n: int) -> npt.NDArray[np.uint64]:
    """``n`` raw xoshiro256** outputs; ``state`` advances (for testing the generator)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    out = np.empty(n, dtype=np.uint64)
    for i in range(n):
        out[i], s0, s1, s2, s3 = _next(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
    return out


# --- the fused Monte Carlo kernel -------------------------------------------------------
#: Paths integrated side by side: the step loops run over lanes, which LLVM vectorizes
#: (and which are independent dependency chains). A chunk's last group may be partial;
#: its missing lanes are integrated (copies of the group's last path) and discarded.
LANES = 16
#: Steps whose normal variates are drawn in one go: a buffer of
#: BLOCK_STEPS * 12 * LANES floats (12 KiB, in L1).
BLOCK_STEPS = 8


@njit
def _fill(buf, n, st):  # type: ignore[no-untyped-def]
    """buf[:n] = n standard normals; the generator state ``st`` (4 uint64) advances."""
    s0, s1, s2, s3 = st[0], st[1], st[2], st[3]
    for i in range(n):
        buf[i], s0, s1, s2, s3 = _normal(s0, s1, s2, s3)
    st[0], st[1], st[2], st[3] = s0, s1, s2, s3


@njit
def _em_steps(y, n, h, z, u, c, d):  # type: ignore[no-untyped-def]
    """n Euler–Maruyama steps of size h on the lanes y (6, LANES), in place.

    z holds 6 * LANES normals per step, laid out [step][component][lane]; d = g √h.
    The step is :func:`auv_gym._step.sde_step` (drift of eq. 2, SPEC §1).
    """
    u = (u[0], u[1], u[2], u[3], u[4], u[5])
    c = (c[0], c[1], c[2])
    d = (d[0], d[1], d[2], d[3], d[4], d[5])
    # A trip count known only at run time (not the constant LANES) lets LLVM vectorize
    # the lane loop; with a constant it unrolls it into scalar code (3x slower).
    L = y.shape[1]
    r1, r2, r3, r4, r5, r6 = y[0], y[1], y[2], y[3], y[4], y[5]
    for j in range(n):
        o = 6 * L * j
        for l in range(L):
            r1[l], r2[l], r3[l], r4[l], r5[l], r6[l] = sde_step(
                EM, (r1[l], r2[l], r3[l], r4[l], r5[l], r6[l]), u, c, h, d,
                (z[o + l], z[o + L + l], z[o + 2 * L + l], z[o + 3 * L + l],
                 z[o + 4 * L + l], z[o + 5 * L + l]), None)


@njit
def _sra_steps(y, n, h, z, u, c, d):  # type: ignore[no-untyped-def]
    """n SRA1 steps of size h on the lanes y (6, LANES), in place.

    z holds 12 * LANES normals per step, [step][ξ1..ξ6, ζ1..ζ6][lane]; d = g √h.
    The step is :func:`auv_gym._step.sde_step`.
    """
    u = (u[0], u[1], u[2], u[3], u[4], u[5])
    c = (c[0], c[1], c[2])
    d = (d[0], d[1], d[2], d[3], d[4], d[5])
    L = y.shape[1]  # run-time trip count: the lane loop vectorizes (see _em_steps)
    r1, r2, r3, r4, r5, r6 = y[0], y[1], y[2], y[3], y[4], y[5]
    for j in range(n):
        o = 12 * L * j
        for l in range(L):
            r1[l], r2[l], r3[l], r4[l], r5[l], r6[l] = sde_step(
                SRA, (r1[l], r2[l], r3[l], r4[l], r5[l], r6[l]), u, c, h, d,
                (z[o + l], z[o + L + l], z[o + 2 * L + l], z[o + 3 * L + l],
                 z[o + 4 * L + l], z[o + 5 * L + l]),
                (z[o + 6 * L + l], z[o + 7 * L + l], z[o + 8 * L + l], z[o + 9 * L + l],
                 z[o + 10 * L + l], z[o + 11 * L + l]))


@njit
def _steps(y, n, h, scheme, buf, st, u, c, g, d):  # type: ignore[no-untyped-def]
    """n steps of size h on the lanes y, drawing the normals BLOCK_STEPS steps at a time.

    ``d`` (6,) is scratch for g √h."""
    m = 6 * LANES if scheme == EM else 12 * LANES
    sh = math.sqrt(h)
    for i in range(6):
        d[i] = g[i] * sh
    done = 0
    while done < n:
        nb = min(BLOCK_STEPS, n - done)
        _fill(buf, m * nb, st)
        if scheme == EM:
            _em_steps(y, nb, h, buf, u, c, d)
        else:
            _sra_steps(y, nb, h, buf, u, c, d)
        done += nb


@njit(parallel=True, cache=True, fastmath=False)
def run_chunks(
    x0: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    c: npt.NDArray[np.float64],
    g: npt.NDArray[np.float64],
    nsteps: npt.NDArray[np.int64],
    hlast: npt.NDArray[np.float64],
    dt: float,
    scheme: int,
    seeds: npt.NDArray[np.uint64],
    c0: int,
    chunk: int,
    n_paths: int,
    record: bool,
    out: npt.NDArray[np.float64],
    count: npt.NDArray[np.int64],
    mean: npt.NDArray[np.float64],
    m2: npt.NDArray[np.float64],
) -> None:
    """Integrate chunks ``c0 .. c0 + len(seeds) - 1`` and merge their statistics.

    Within a chunk, paths go in groups of LANES integrated side by side; each group
    draws its normals from the chunk's generator, in order.

    Args:
        x0: initial states, (1, 6) (shared) or (n_paths, 6).
        u: tau ⊙ (1/m, 1/m, 1/m, 1/Ix, 1/Iy, 1/Iz), the input part of the drift (6,).
        c: Euler coefficients ((Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz) (3,).
        g: diagonal of b (6,).
        nsteps, hlast: output interval k is nsteps[k] steps: nsteps[k]-1 of ``dt`` then
            one of hlast[k] (none if nsteps[k] == 0).
        dt: the step.
        scheme: EM (0) or SRA (1).
        seeds: xoshiro256** states of the block's chunks, (n_block, 4).
        c0: index of the block's first chunk.
        chunk: paths per chunk (any size; a multiple of LANES wastes no lane).
        n_paths: total number of paths.
        record: store every path's state at every output time into ``out``.
        out: (T, n_paths, 6) if ``record``, else unused.
        count, mean, m2: running statistics over the paths merged so far (1,), (T, 6),
            (T, 6, 6) (m2 = Σ (x - mean)(x - mean)ᵀ); updated in place, chunk by chunk.
    """
    nb = seeds.shape[0]
    T = nsteps.shape[0]
    L = LANES
    shared_x0 = x0.shape[0] == 1
    shift = np.zeros((nb, T, 6))
    s1 = np.zeros((nb, T, 6))
    s2 = np.zeros((nb, T, 6, 6))
    for b in prange(nb):
        p0 = (c0 + b) * chunk
        p1 = min(p0 + chunk, n_paths)
        st = seeds[b].copy()
        buf = np.empty(12 * L * BLOCK_STEPS)
        y = np.empty((6, L))
        d = np.empty(6)
        gd = np.empty(6)
        for q0 in range(p0, p1, L):
            nl = min(L, p1 - q0)  # valid lanes of this group
            for l in range(L):
                row = 0 if shared_x0 else q0 + min(l, nl - 1)
                for i in range(6):
                    y[i, l] = x0[row, i]
            for k in range(T):
                n = nsteps[k]
                if n > 0:
                    _steps(y, n - 1, dt, scheme, buf, st, u, c, g, gd)
                    _steps(y, 1, hlast[k], scheme, buf, st, u, c, g, gd)
                for l in range(nl):
                    p = q0 + l
                    if record:
                        for i in range(6):
                            out[k, p, i] = y[i, l]
                    if p == p0:
                        # Shift of this chunk's sums: its first path (no cancellation).
                        for i in range(6):
                            shift[b, k, i] = y[i, l]
                    for i in range(6):
                        d[i] = y[i, l] - shift[b, k, i]
                    for i in range(6):
                        s1[b, k, i] += d[i]
                        for j in range(6):
                            s2[b, k, i, j] += d[i] * d[j]
    # Merge the chunks in chunk order (Chan, Golub & LeVeque 1979): deterministic.
    delta = np.empty(6)
    for b in range(nb):
        p0 = (c0 + b) * chunk
        nbp = min(p0 + chunk, n_paths) - p0
        na = count[0]
        ntot = na + nbp
        for k in range(T):
            for i in range(6):
                mb = shift[b, k, i] + s1[b, k, i] / nbp
                delta[i] = mb - mean[k, i]
                mean[k, i] = mean[k, i] + delta[i] * nbp / ntot
            for i in range(6):
                for j in range(6):
                    m2b = s2[b, k, i, j] - s1[b, k, i] * s1[b, k, j] / nbp
                    m2[k, i, j] = m2[k, i, j] + m2b + delta[i] * delta[j] * (na * nbp / ntot)
        count[0] = ntot
