"""Monte Carlo kernel layouts against their RNG ceiling, one thread, side by side.

Issue 16's item 3 asks for EM and SRA1 at >= 85 % of the ceiling set by their own
normal generator. This script measures, in one process on one thread (process CPU time,
best of ``--repeat`` interleaved rounds, ``--paths`` paths x ``--steps`` steps of the
paper-like step with tau = 0), for each scheme:

- ``draw only``: the ceiling, every path's normals drawn path after path with its
  stream's state in registers and summed (as ``auv_gym._kernels.draw_only``);
- ``paths``: the committed layout (``auv_gym._kernels._em_path`` / ``_sra_path``: a path's
  six states and four stream words in registers, draws and step interleaved);
- ``lanes S=…``: the alternative, ``--paths`` paths side by side: a block of S steps'
  normals drawn stream by stream into a [normal, lane] buffer (``fill_columns``'s order),
  then the S steps as loops over the lanes (which the compiler vectorizes), states in a
  [component, lane] array;
- ``arithmetic only``: the lane loops on a fixed buffer (what the step itself costs when
  vectorized, with no draws).

Every layout is first checked to give the committed kernel's final states bit for bit.
Prints ns per path-step and each layout's fraction of the ceiling, and the load average.

Usage: ``python scripts/bench_kernel_layout.py [--paths 64] [--steps 400] [--repeat 5]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numba
import numpy as np
from numba import njit

from auv_gym._kernels import _em_path, _sra_path
from auv_gym._rng import normal_pp
from auv_gym._step import EM, SRA, sde_step
from auv_gym.integrators import stream_states


def lane_steps(scheme: int, S: int):  # type: ignore[no-untyped-def]
    """S steps of the states X [component, lane] on the buffered normals zb [normal, lane]
    as loops over the lanes (inlined into both lane layouts below)."""
    per = 6 if scheme == EM else 12

    @njit(inline="always")
    def steps(X, zb, h, u, c, d):  # type: ignore[no-untyped-def]
        L = X.shape[1]
        for s in range(S):
            o = s * per
            for l in range(L):
                x = (X[0, l], X[1, l], X[2, l], X[3, l], X[4, l], X[5, l])
                z = (zb[o, l], zb[o + 1, l], zb[o + 2, l], zb[o + 3, l], zb[o + 4, l],
                     zb[o + 5, l])
                w = z if scheme == EM else (zb[o + 6, l], zb[o + 7, l], zb[o + 8, l],
                                            zb[o + 9, l], zb[o + 10, l], zb[o + 11, l])
                X[0, l], X[1, l], X[2, l], X[3, l], X[4, l], X[5, l] = sde_step(
                    scheme, x, u, c, h, d, z, w)

    return steps


def lanes_kernel(scheme: int, S: int):  # type: ignore[no-untyped-def]
    """The lane layout with blocks of S steps (see the module docstring)."""
    per = 6 if scheme == EM else 12
    steps = lane_steps(scheme, S)

    @njit
    def run(st, x0, nsteps, h, u, c, d):  # type: ignore[no-untyped-def]
        L = st.shape[1]
        X = np.empty((6, L))
        for l in range(L):
            for i in range(6):
                X[i, l] = x0[i]
        zb = np.empty((S * per, L))
        for _ in range(nsteps // S):
            for l in range(L):
                s0, s1, s2, s3 = st[0, l], st[1, l], st[2, l], st[3, l]
                for k in range(S * per):
                    zb[k, l], s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
                st[0, l], st[1, l], st[2, l], st[3, l] = s0, s1, s2, s3
            steps(X, zb, h, u, c, d)
        return X

    return run


def arithmetic_only(scheme: int, S: int):  # type: ignore[no-untyped-def]
    """The lane loops of :func:`lanes_kernel` on a fixed buffer of normals."""
    steps = lane_steps(scheme, S)

    @njit
    def run(X, zb, nblocks, h, u, c, d):  # type: ignore[no-untyped-def]
        for _ in range(nblocks):
            steps(X, zb, h, u, c, d)

    return run


def paths_kernel(scheme: int):  # type: ignore[no-untyped-def]
    """The committed layout: path after path, :func:`auv_gym._kernels._em_path`."""

    @njit
    def run(st, x0, nsteps, h, u, c, d):  # type: ignore[no-untyped-def]
        L = st.shape[1]
        X = np.empty((6, L))
        zb = np.empty(12)
        for l in range(L):
            x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5])
            s0, s1, s2, s3 = st[0, l], st[1, l], st[2, l], st[3, l]
            if scheme == EM:
                x, s0, s1, s2, s3 = _em_path(nsteps, h, x, u, c, d, s0, s1, s2, s3, zb)
            else:
                x, s0, s1, s2, s3 = _sra_path(nsteps, h, x, u, c, d, s0, s1, s2, s3, zb)
            st[0, l], st[1, l], st[2, l], st[3, l] = s0, s1, s2, s3
            for i in range(6):
                X[i, l] = x[i]
        return X

    return run


@njit
def draw_only(st, nsteps, per):  # type: ignore[no-untyped-def]
    """The ceiling: the normals alone, path after path, state in registers."""
    acc = 0.0
    for l in range(st.shape[1]):
        s0, s1, s2, s3 = st[0, l], st[1, l], st[2, l], st[3, l]
        a = 0.0
        for _ in range(nsteps * per):
            z, s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
            a += z
        acc += a
    return acc


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--paths", type=int, default=64)
    ap.add_argument("--steps", type=int, default=400, help="a multiple of 16")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    L, nsteps = args.paths, args.steps - args.steps % 16
    st0 = np.ascontiguousarray(stream_states(3, L).T)
    x0 = np.array([1.0, 0.1, -0.2, 0.05, 0.02, -0.03])
    h = 0.01
    u = (0.0,) * 6
    c = (0.1, -0.2, 0.1)
    d = (0.05, 0.05, 0.05, 0.01, 0.01, 0.01)
    print(f"kernel layouts, one thread, {L} paths x {nsteps} steps, process CPU time, best "
          f"of {args.repeat}; start: load average {os.getloadavg()[0]:.2f}")
    for scheme, per, name in ((EM, 6, "EM"), (SRA, 12, "SRA1")):
        fns = {"paths (committed)": paths_kernel(scheme)}
        for S in (4, 8, 16):
            fns[f"lanes S={S}"] = lanes_kernel(scheme, S)
        ref = fns["paths (committed)"](st0.copy(), x0, nsteps, h, u, c, d)
        for k, f in fns.items():
            if not np.array_equal(f(st0.copy(), x0, nsteps, h, u, c, d), ref):
                raise AssertionError(f"{name} {k} differs from the committed kernel")
        arith = arithmetic_only(scheme, 8)
        X = np.tile(x0[:, None], (1, L))
        zb = np.random.default_rng(0).standard_normal((8 * per, L))
        arith(X.copy(), zb, 1, h, u, c, d)
        draw_only(st0.copy(), 1, per)
        best = dict.fromkeys([*fns, "arithmetic only (lanes S=8)", "draw only"], np.inf)
        for _ in range(args.repeat):
            for k, f in fns.items():
                t0 = time.process_time()
                f(st0.copy(), x0, nsteps, h, u, c, d)
                best[k] = min(best[k], time.process_time() - t0)
            t0 = time.process_time()
            arith(X.copy(), zb, nsteps // 8, h, u, c, d)
            best["arithmetic only (lanes S=8)"] = min(best["arithmetic only (lanes S=8)"],
                                                      time.process_time() - t0)
            t0 = time.process_time()
            draw_only(st0.copy(), nsteps, per)
            best["draw only"] = min(best["draw only"], time.process_time() - t0)
        cap = best["draw only"]
        for k, t in best.items():
            frac = "" if k.startswith("arith") else f"  {cap / t:5.0%} of the ceiling"
            print(f"  {name:<5} {k:<28} {t / (L * nsteps) * 1e9:7.2f} ns/path-step{frac}")
    print(f"end: load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
