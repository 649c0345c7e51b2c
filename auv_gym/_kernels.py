"""Numba kernels of the fused Monte Carlo fast path (private; used by auv_gym.integrators).

One parallel kernel, :func:`run_chunks`, integrates fixed chunks of paths of the SDE
dx = a(x, tau) dt + b dB (eq. 3) with Euler–Maruyama or Rößler's SRA1 (the shared step
:func:`auv_gym._step.sde_step`), drawing its normal variates inside the kernel, and
accumulates the mean and covariance at the output times without ever storing a path
(streaming statistics).

Layout: a chunk's paths go in groups of :data:`LANES` integrated side by side, the state a
(6, LANES) array and the normals of :data:`BLOCK_STEPS` steps a (k·BLOCK_STEPS, LANES)
array, both indexed [component, lane], so every step loop runs over the lanes (SIMD, and
independent dependency chains).

Reproducibility: path ``p`` draws from its own xoshiro256++ stream (:mod:`auv_gym._rng`),
whose state the caller derives from the seed and ``p`` alone
(:func:`auv_gym.integrators.stream_states`); chunk ``c`` always holds paths
``c*chunk .. c*chunk+chunk-1`` and chunks are merged (Chan et al.'s pairwise update) in
chunk order after the parallel loop. So results depend on (seed, n_paths, inputs) only,
bit for bit: not on the number of threads, their scheduling, or how the caller splits
chunks into blocks; and a path's trajectory depends on (seed, p, inputs) only. All
arithmetic is float64 with fastmath off.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from auv_gym._rng import fill_columns
from auv_gym._step import EM, SRA, sde_step

# --- the fused Monte Carlo kernel -------------------------------------------------------
#: Paths integrated side by side (the lanes of every step loop). A chunk's last group may
#: be partial: its missing lanes are integrated (copies of the group's last path, with a
#: copy of its stream) and discarded.
LANES = 64
#: Steps whose normal variates are drawn in one go: a buffer of
#: BLOCK_STEPS * 12 * LANES floats (24 KiB, in L1).
BLOCK_STEPS = 4


@njit
def _em_steps(y, n, h, z, u, c, d):  # type: ignore[no-untyped-def]
    """n Euler–Maruyama steps of size h on the lanes y (6, L), in place.

    z (6 n, L) holds the normals, row 6 j + i for component i of step j; d = g √h.
    The step is :func:`auv_gym._step.sde_step` (drift of eq. 2, SPEC §1).
    """
    u = (u[0], u[1], u[2], u[3], u[4], u[5])
    c = (c[0], c[1], c[2])
    d = (d[0], d[1], d[2], d[3], d[4], d[5])
    # A trip count known only at run time (not the constant LANES) lets LLVM vectorize
    # the lane loop; with a constant it unrolls it into scalar code.
    L = y.shape[1]
    for j in range(n):
        o = 6 * j
        for l in range(L):
            y[0, l], y[1, l], y[2, l], y[3, l], y[4, l], y[5, l] = sde_step(
                EM, (y[0, l], y[1, l], y[2, l], y[3, l], y[4, l], y[5, l]), u, c, h, d,
                (z[o, l], z[o + 1, l], z[o + 2, l], z[o + 3, l], z[o + 4, l], z[o + 5, l]),
                None)


@njit
def _sra_steps(y, n, h, z, u, c, d):  # type: ignore[no-untyped-def]
    """n SRA1 steps of size h on the lanes y (6, L), in place.

    z (12 n, L): rows 12 j + i hold ξ_i (i < 6) and ζ_{i-6} (i >= 6) of step j; d = g √h.
    The step is :func:`auv_gym._step.sde_step`.
    """
    u = (u[0], u[1], u[2], u[3], u[4], u[5])
    c = (c[0], c[1], c[2])
    d = (d[0], d[1], d[2], d[3], d[4], d[5])
    L = y.shape[1]  # run-time trip count: the lane loop vectorizes (see _em_steps)
    for j in range(n):
        o = 12 * j
        for l in range(L):
            y[0, l], y[1, l], y[2, l], y[3, l], y[4, l], y[5, l] = sde_step(
                SRA, (y[0, l], y[1, l], y[2, l], y[3, l], y[4, l], y[5, l]), u, c, h, d,
                (z[o, l], z[o + 1, l], z[o + 2, l], z[o + 3, l], z[o + 4, l], z[o + 5, l]),
                (z[o + 6, l], z[o + 7, l], z[o + 8, l], z[o + 9, l], z[o + 10, l],
                 z[o + 11, l]))


@njit
def _steps(y, n, h, scheme, buf, st, u, c, g, d):  # type: ignore[no-untyped-def]
    """n steps of size h on the lanes y, drawing the normals BLOCK_STEPS steps at a time
    (each lane from its own stream, ``st`` (4, L)); ``d`` (6,) is scratch for g √h."""
    m = 6 if scheme == EM else 12
    sh = math.sqrt(h)
    for i in range(6):
        d[i] = g[i] * sh
    done = 0
    while done < n:
        nb = min(BLOCK_STEPS, n - done)
        fill_columns(st, buf, 0, m * nb)
        if scheme == EM:
            _em_steps(y, nb, h, buf, u, c, d)
        else:
            _sra_steps(y, nb, h, buf, u, c, d)
        done += nb


@njit(parallel=True, cache=True)
def draw_only(states: npt.NDArray[np.uint64], chunk: int, n_paths: int, steps: int,
              per_step: int) -> float:
    """The kernel's random numbers alone: every path's ``steps * per_step`` normals, drawn
    by the parallel loop of :func:`run_chunks` (same chunks, lanes, blocks, generator),
    with no arithmetic on them (the benchmarks' RNG-limited ceiling). Returns a checksum."""
    nchunks = -(-n_paths // chunk)
    L = LANES
    acc = np.zeros(nchunks)
    for b in prange(nchunks):
        p0 = b * chunk
        p1 = min(p0 + chunk, n_paths)
        st = np.empty((4, L), dtype=np.uint64)
        buf = np.empty((12 * BLOCK_STEPS, L))
        for q0 in range(p0, p1, L):
            nl = min(L, p1 - q0)
            for l in range(L):
                for q in range(4):
                    st[q, l] = states[q0 + min(l, nl - 1), q]
            done = 0
            while done < steps:
                nb = min(BLOCK_STEPS, steps - done)
                fill_columns(st, buf, 0, per_step * nb)
                acc[b] += buf[0, 0]
                done += nb
    return acc.sum()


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

    Within a chunk, paths go in groups of LANES integrated side by side; each path draws
    its normals from its own stream.

    Args:
        x0: initial states, (1, 6) (shared) or (n_paths, 6).
        u: tau ⊙ (1/m, 1/m, 1/m, 1/Ix, 1/Iy, 1/Iz), the input part of the drift (6,).
        c: Euler coefficients ((Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz) (3,).
        g: diagonal of b (6,).
        nsteps, hlast: output interval k is nsteps[k] steps: nsteps[k]-1 of ``dt`` then
            one of hlast[k] (none if nsteps[k] == 0).
        dt: the step.
        scheme: EM (0) or SRA (1).
        seeds: xoshiro256++ states of the block's paths, (paths of the block, 4): row
            ``p - c0 * chunk`` is path p's.
        c0: index of the block's first chunk.
        chunk: paths per chunk (any size; a multiple of LANES wastes no lane).
        n_paths: total number of paths.
        record: store every path's state at every output time into ``out``.
        out: (T, n_paths, 6) if ``record``, else unused.
        count, mean, m2: running statistics over the paths merged so far (1,), (T, 6),
            (T, 6, 6) (m2 = Σ (x - mean)(x - mean)ᵀ); updated in place, chunk by chunk.
    """
    nb = -(-seeds.shape[0] // chunk)  # the block's chunks (its last may be partial)
    T = nsteps.shape[0]
    L = LANES
    shared_x0 = x0.shape[0] == 1
    shift = np.zeros((nb, T, 6))
    s1 = np.zeros((nb, T, 6))
    s2 = np.zeros((nb, T, 6, 6))
    for b in prange(nb):
        p0 = (c0 + b) * chunk
        p1 = min(p0 + chunk, n_paths)
        st = np.empty((4, L), dtype=np.uint64)
        buf = np.empty((12 * BLOCK_STEPS, L))
        y = np.empty((6, L))
        d = np.empty(6)
        gd = np.empty(6)
        base = c0 * chunk
        for q0 in range(p0, p1, L):
            nl = min(L, p1 - q0)  # valid lanes of this group
            for l in range(L):
                pl = q0 + min(l, nl - 1)
                row = 0 if shared_x0 else pl
                for i in range(6):
                    y[i, l] = x0[row, i]
                for q in range(4):
                    st[q, l] = seeds[pl - base, q]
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
