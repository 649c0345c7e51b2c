"""Batched UKF predict vs filterpy's stock per-sigma-point loop, measured in one run.

Both filters are the same :class:`auv_gym.estimators.BatchedUKF` (same sigma points,
same RK4 flow of eq. 2, same Van Loan Q); ``batched=False`` only switches its process
step back to filterpy's ``compute_process_sigmas`` loop, which calls ``fx(x, dt)`` once per
sigma point. The script checks that both give the same prior, then times
``predict_to`` over many intervals (interleaved, median of repeats) and prints the ratio,
for the whole predict and for the process model (``compute_process_sigmas``) alone.

    .venv/bin/python scripts/bench_ukf.py [--steps 400] [--repeats 7] [--dt 0.02]
        [--max-step 0.02] [--clock wall|cpu] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from auv_gym.estimators import BatchedUKF, scenario

CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}
clock = time.perf_counter


def time_predicts(ukf: BatchedUKF, x0: np.ndarray, P0: np.ndarray, steps: int,
                  dt: float) -> float:
    """Seconds per predict_to call, over ``steps`` consecutive intervals of ``dt``."""
    ukf.reset(x0, P0)
    t0 = clock()
    for k in range(1, steps + 1):
        ukf.predict_to(k * dt)
    return (clock() - t0) / steps


def time_process_model(ukf: BatchedUKF, x0: np.ndarray, P0: np.ndarray, steps: int,
                       dt: float) -> float:
    """Seconds per ``compute_process_sigmas`` call alone (the part that differs)."""
    ukf.reset(x0, P0)
    t0 = clock()
    for _ in range(steps):
        ukf.compute_process_sigmas(dt)
    return (clock() - t0) / steps


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-high")
    ap.add_argument("--steps", type=int, default=400, help="predicts per repeat")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--dt", type=float, default=0.02, help="interval per predict, s "
                    "(0.02 = the 50 Hz gyro)")
    ap.add_argument("--max-step", type=float, default=0.02, help="RK4 substep, s")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                    help="wall (perf_counter) or cpu (process time: steadier on a shared, "
                         "loaded machine)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    global clock
    clock = CLOCKS[args.clock]
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1")
    if not (args.dt > 0 and args.max_step > 0):
        ap.error("--dt and --max-step must be > 0")

    sc = scenario(args.scenario)
    make = {b: BatchedUKF(sc.params, sc.noise, sc.tau_array, max_step=args.max_step,
                          batched=b) for b in (True, False)}
    # Same model: the priors agree to round-off.
    for ukf in make.values():
        ukf.reset(sc.m0, sc.P0)
        ukf.predict_to(10 * args.dt)
    dx = float(np.max(np.abs(make[True].x - make[False].x)))
    dP = float(np.max(np.abs(make[True].P - make[False].P)))

    times: dict[bool, list[float]] = {True: [], False: []}
    fx_times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(args.repeats):  # interleaved, so load changes hit both alike
        for b in (False, True):
            times[b].append(time_predicts(make[b], sc.m0, sc.P0, args.steps, args.dt))
            fx_times[b].append(time_process_model(make[b], sc.m0, sc.P0, args.steps,
                                                  args.dt))
    batched = statistics.median(times[True])
    stock = statistics.median(times[False])
    fx_batched = statistics.median(fx_times[True])
    fx_stock = statistics.median(fx_times[False])
    out = {
        "scenario": sc.name,
        "clock": args.clock,
        "sigma_points": make[True].points_fn.num_sigmas(),
        "dt_s": args.dt,
        "rk4_substeps": int(np.ceil(args.dt / args.max_step - 1e-12)),
        "stock_loop_us_per_predict": stock * 1e6,
        "batched_us_per_predict": batched * 1e6,
        "speedup": stock / batched,
        "stock_loop_us_per_process_model": fx_stock * 1e6,
        "batched_us_per_process_model": fx_batched * 1e6,
        "process_model_speedup": fx_stock / fx_batched,
        "max_abs_diff_x": dx,
        "max_abs_diff_P": dP,
    }
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
    else:
        print(f"UKF predict on {sc.name}, {out['sigma_points']} sigma points, "
              f"interval {args.dt} s, {out['rk4_substeps']} RK4 substep(s), "
              f"{args.clock} clock")
        print(f"  filterpy stock per-sigma loop : {out['stock_loop_us_per_predict']:9.1f} µs")
        print(f"  batched (one vectorised call) : {out['batched_us_per_predict']:9.1f} µs")
        print(f"  speed-up                      : {out['speedup']:9.2f}×")
        print("  process model alone (compute_process_sigmas; the rest of predict — Van Loan "
              "Q, sigma points, UT, checks — is shared):")
        print(f"    stock {fx_stock * 1e6:9.1f} µs, batched {fx_batched * 1e6:9.1f} µs, "
              f"speed-up {out['process_model_speedup']:.2f}×")
        print(f"  same prior: max|Δx| = {dx:.1e}, max|ΔP| = {dP:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
