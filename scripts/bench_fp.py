"""Benchmark of the exact Fokker–Planck moment solver (SPEC §8) against Monte Carlo.

In one run: the paper's case (eq. 10, tau = 0, 0–100 s) solved exactly, with its time, the
achieved errors of the three exact identities of SPEC §1 (on their noise-driven
increments), ∫ f and its own error estimate; then Monte Carlo (the project's SRA1
kernel, dt = 0.01 s) on ``--paths`` paths: its time, its agreement with the exact
variances in standard errors at 25–100 s, and the path count (and extrapolated time)
it would need for a standard error in the variances as small as the exact solver's
error estimate. Timings are wall clock on a shared machine: the load average is printed.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_fp.py [--paths 100000] [--degree 10]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from auv_gym import fokker_planck as fp
from auv_gym.dynamics import PAPER_VEHICLE, PAPER_X0
from auv_gym.integrators import simulate
from auv_gym.moments import predict as closure
from auv_gym.noise import PAPER_HIGH

TIMES = [0.0, 25.0, 50.0, 75.0, 100.0]


def identity_errors(sol: fp.FokkerPlanckSolution) -> dict[str, float]:
    """Max relative error of the SPEC §1 identities' increments over t > 0."""
    g = np.asarray(PAPER_HIGH.gamma)
    inertia = PAPER_VEHICLE.inertia
    t = sol.times[1:]
    got = sol.expected_invariants(PAPER_VEHICLE)
    x0 = PAPER_X0
    exact = {"E|v|^2": ((g[:3] ** 2).sum() * t, (x0[:3] ** 2).sum(), "speed_sq"),
             "E[sum I^2 w^2]": ((inertia**2 * g[3:] ** 2).sum() * t,
                                (inertia**2 * x0[3:] ** 2).sum(), "angmom_sq"),
             "E[sum I w^2]": ((inertia * g[3:] ** 2).sum() * t,
                              (inertia * x0[3:] ** 2).sum(), "energy2")}
    return {k: float(np.max(np.abs((got[key][1:] - start) / inc - 1.0)))
            for k, (inc, start, key) in exact.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=20_000, help="Monte Carlo paths")
    ap.add_argument("--degree", type=int, default=fp.DEFAULT_DEGREE)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    load = os.getloadavg()
    print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"on {os.cpu_count()} CPUs (timings are contended wall clock)")
    tau = np.zeros(6)
    fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, tau, [2.0], degree=6,
               grid_points=0)  # warm-up (imports, basis tables)
    t0 = time.perf_counter()
    sol = fp.predict(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, tau, TIMES, degree=args.degree,
                     grid_points=0)
    t_fp = time.perf_counter() - t0
    ids = identity_errors(sol)
    rel = sol.relative_error_cov()[1:]
    var_err = np.max(np.diagonal(sol.error_cov[1:], axis1=1, axis2=2)
                     / np.diagonal(sol.cov[1:], axis1=1, axis2=2))
    print(f"\nexact (Fokker-Planck, degree {args.degree} + degree {sol.degree_coarse} error "
          f"run, {sol.n_modes} functions x 10 fields): {t_fp:.1f} s, {sol.nfev} evaluations")
    print(f"  |int f - 1| max            {np.max(np.abs(sol.mass - 1.0)):.1e}")
    for k, v in ids.items():
        print(f"  identity {k:<17} increment rel. error {v:.1e}")
    print(f"  reported error estimate: variances {var_err:.1e} (relative), cov entries "
          f"{rel.max():.1e} (of sd_i sd_j); start error {sol.start_error:.1e}")
    cl = closure(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, tau, TIMES)
    err = np.diagonal(cl.cov[-1]) / np.diagonal(sol.cov[-1]) - 1.0
    print("  closure error at 100 s, P11..P66: " + ", ".join(f"{e:+.2%}" for e in err))

    t0 = time.perf_counter()
    mc = simulate(PAPER_VEHICLE, PAPER_HIGH, PAPER_X0, tau, TIMES, args.paths, dt=0.01,
                  scheme="sra", seed=args.seed)
    t_mc = time.perf_counter() - t0
    se = np.diagonal(mc.cov, axis1=1, axis2=2) * math.sqrt(2.0 / (args.paths - 1))
    z = (np.diagonal(mc.cov, axis1=1, axis2=2) - np.diagonal(sol.cov, axis1=1, axis2=2))[1:] \
        / se[1:]
    zc = (np.diagonal(mc.cov, axis1=1, axis2=2) - np.diagonal(cl.cov, axis1=1, axis2=2))[1:] \
        / se[1:]
    print(f"\nMonte Carlo (SRA1, dt = 0.01 s, {args.paths} paths): {t_mc:.1f} s")
    print(f"  (MC - exact) / SE over the variances at 25-100 s: max |z| = "
          f"{np.max(np.abs(z)):.2f}   (MC - closure) / SE: max |z| = "
          f"{np.max(np.abs(zc)):.2f}")
    need = 2.0 / max(var_err, 1e-300) ** 2
    print(f"  paths for a variance SE of {var_err:.1e} (relative, = sqrt(2/N)): "
          f"{need:.2e}, about {t_mc * need / args.paths:.2e} s at this rate "
          f"({t_mc * need / args.paths / t_fp:.1e} x the exact solver)")
    load = os.getloadavg()
    print(f"\nload average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
