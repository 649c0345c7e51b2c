"""Numba kernels of the fused Monte Carlo fast path (private; used by auv_gym.integrators).

One parallel kernel, :func:`run_chunks`, integrates fixed chunks of paths of the SDE
dx = a(x, tau) dt + b dB (eq. 3) with Euler–Maruyama or Rößler's SRA1 (the shared step
:func:`auv_gym._step.sde_step`), drawing its normal variates inside the kernel, and
accumulates the mean and covariance at the output times without ever storing a path
(streaming statistics).

Layout: a chunk's paths are integrated one after the other, each path's whole trajectory
with its six states and its generator's four state words in registers: every step draws
its 6 (EM) or 12 (SRA1) normals (:func:`auv_gym._rng.normal_pp`) and applies the step, with
no buffer in memory. The step's arithmetic (a dependency chain from one step to the next)
overlaps with the next step's draws, which do not depend on it, so the kernel runs close
to the cost of its random numbers alone (:func:`draw_only`, the same loop without the
arithmetic). (The previous layout, 64 paths side by side in [component, lane] arrays with
the normals of 4 steps drawn into a buffer first, gave the same bits and ran 10–20 %
slower: the normals went through memory and the short lane loops' overhead did not
overlap with the draws.)

Reproducibility: path ``p`` draws from its own xoshiro256++ stream (:mod:`auv_gym._rng`),
whose state the caller derives from the seed and ``p`` alone
(:func:`auv_gym.integrators.stream_states`); chunk ``c`` always holds paths
``c*chunk .. c*chunk+chunk-1``, its sums are accumulated in path order, and chunks are
merged (Chan et al.'s pairwise update) in chunk order after the parallel loop. So results
depend on (seed, n_paths, inputs) only, bit for bit: not on the number of threads, their
scheduling, or how the caller splits chunks into blocks; and a path's trajectory depends
on (seed, p, inputs) only. All arithmetic is float64 with fastmath off.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit, prange

from auv_gym._rng import normal_pp
from auv_gym._step import EM, SRA, sde_step


# --- the fused Monte Carlo kernel -------------------------------------------------------
@njit
def _em_path(n, h, x, u, c, d, s0, s1, s2, s3, zb):  # type: ignore[no-untyped-def]
    """n Euler–Maruyama steps of size h of one path: x (6-tuple) and its stream's state
    (s0..s3) in registers; per step the normals ξ1..ξ6 in the stream's order (into the
    scratch zb (12,), which stays in L1) and :func:`auv_gym._step.sde_step` (drift of
    eq. 2, SPEC §1; d = g √h). Returns (x, s0, s1, s2, s3).

    The draws are a loop around one inlined :func:`~auv_gym._rng.normal_pp` (six inlined
    copies compile several times slower and ran no faster)."""
    for _ in range(n):
        for i in range(6):
            zb[i], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
        x = sde_step(EM, x, u, c, h, d, (zb[0], zb[1], zb[2], zb[3], zb[4], zb[5]), None)
    return x, s0, s1, s2, s3


@njit
def _sra_path(n, h, x, u, c, d, s0, s1, s2, s3, zb):  # type: ignore[no-untyped-def]
    """:func:`_em_path` for SRA1: per step ξ1..ξ6 then ζ1..ζ6."""
    for _ in range(n):
        for i in range(12):
            zb[i], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
        x = sde_step(SRA, x, u, c, h, d, (zb[0], zb[1], zb[2], zb[3], zb[4], zb[5]),
                     (zb[6], zb[7], zb[8], zb[9], zb[10], zb[11]))
    return x, s0, s1, s2, s3


@njit(parallel=True, cache=True)
def draw_only(states: npt.NDArray[np.uint64], chunk: int, n_paths: int, steps: int,
              per_step: int) -> float:
    """The kernel's random numbers alone: every path's ``steps * per_step`` normals, drawn
    by the parallel loop of :func:`run_chunks` (same chunks, path after path, stream state
    in registers, same generator) and summed, with no other arithmetic on them (the
    benchmarks' RNG-limited ceiling). Returns the sum (a checksum)."""
    nchunks = -(-n_paths // chunk)
    acc = np.zeros(nchunks)
    for b in prange(nchunks):
        p0 = b * chunk
        p1 = min(p0 + chunk, n_paths)
        for p in range(p0, p1):
            s0, s1, s2, s3 = states[p, 0], states[p, 1], states[p, 2], states[p, 3]
            a = 0.0
            for _ in range(steps * per_step):
                z, s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
                a += z
            acc[b] += a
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

    Within a chunk, paths are integrated one after the other (see the module docstring);
    each path draws its normals from its own stream.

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
        chunk: paths per chunk (any size).
        n_paths: total number of paths.
        record: store every path's state at every output time into ``out``.
        out: (T, n_paths, 6) if ``record``, else unused.
        count, mean, m2: running statistics over the paths merged so far (1,), (T, 6),
            (T, 6, 6) (m2 = Σ (x - mean)(x - mean)ᵀ); updated in place, chunk by chunk.
    """
    nb = -(-seeds.shape[0] // chunk)  # the block's chunks (its last may be partial)
    T = nsteps.shape[0]
    shared_x0 = x0.shape[0] == 1
    shift = np.zeros((nb, T, 6))
    s1 = np.zeros((nb, T, 6))
    s2 = np.zeros((nb, T, 6, 6))
    ut = (u[0], u[1], u[2], u[3], u[4], u[5])
    ct = (c[0], c[1], c[2])
    sq = math.sqrt(dt)
    dd = (g[0] * sq, g[1] * sq, g[2] * sq, g[3] * sq, g[4] * sq, g[5] * sq)  # d = g √h
    base = c0 * chunk
    for b in prange(nb):
        p0 = (c0 + b) * chunk
        p1 = min(p0 + chunk, n_paths)
        dv = np.empty(6)
        zb = np.empty(12)
        for p in range(p0, p1):
            row = 0 if shared_x0 else p
            x = (x0[row, 0], x0[row, 1], x0[row, 2], x0[row, 3], x0[row, 4], x0[row, 5])
            q = p - base
            r0, r1, r2, r3 = seeds[q, 0], seeds[q, 1], seeds[q, 2], seeds[q, 3]
            for k in range(T):
                n = nsteps[k]
                if n > 0:
                    hl = hlast[k]
                    sl = math.sqrt(hl)
                    dl = (g[0] * sl, g[1] * sl, g[2] * sl, g[3] * sl, g[4] * sl, g[5] * sl)
                    if scheme == EM:
                        x, r0, r1, r2, r3 = _em_path(n - 1, dt, x, ut, ct, dd, r0, r1, r2,
                                                     r3, zb)
                        x, r0, r1, r2, r3 = _em_path(1, hl, x, ut, ct, dl, r0, r1, r2, r3,
                                                     zb)
                    else:
                        x, r0, r1, r2, r3 = _sra_path(n - 1, dt, x, ut, ct, dd, r0, r1, r2,
                                                      r3, zb)
                        x, r0, r1, r2, r3 = _sra_path(1, hl, x, ut, ct, dl, r0, r1, r2, r3,
                                                      zb)
                if record:
                    for i in range(6):
                        out[k, p, i] = x[i]
                if p == p0:
                    # Shift of this chunk's sums: its first path (no cancellation).
                    for i in range(6):
                        shift[b, k, i] = x[i]
                for i in range(6):
                    dv[i] = x[i] - shift[b, k, i]
                for i in range(6):
                    s1[b, k, i] += dv[i]
                    for j in range(6):
                        s2[b, k, i, j] += dv[i] * dv[j]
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
