"""Batched UKF predict vs filterpy's stock per-sigma-point loop, measured in one run.

Both filters are the same :class:`auv_gym.estimators.BatchedUKF` (same sigma points,
same RK4 flow of eq. 2, same Van Loan Q); ``batched=False`` switches its predict back to
filterpy's stock ``predict``, whose ``compute_process_sigmas`` loop calls ``fx(x, dt)`` once
per sigma point (the batched path: one vectorised flow of all points and the unscented
transform as array products). The measurement is
:func:`auv_gym.estimators.timing.ukf_speedup` (shared with
``auv-gym bench estimators``): it checks that both give the same prior, then times
``predict_to`` over many intervals (interleaved, median of repeats) and reports the ratio,
for the whole predict and for the process model (``compute_process_sigmas``) alone.

    .venv/bin/python scripts/bench_ukf.py [--steps 400] [--repeats 7] [--dt 0.02]
        [--max-step 0.02] [--clock wall|cpu] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys

from auv_gym.estimators import scenario
from auv_gym.estimators.timing import CLOCKS, ukf_speedup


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
    for name in ("steps", "repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1")
    if not (args.dt > 0 and args.max_step > 0):
        ap.error("--dt and --max-step must be > 0")
    out = ukf_speedup(scenario(args.scenario), steps=args.steps, repeats=args.repeats,
                      dt=args.dt, max_step=args.max_step, clock=args.clock)
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
    else:
        print(f"UKF predict on {out['scenario']}, {out['sigma_points']} sigma points, "
              f"interval {args.dt} s, {out['rk4_substeps']} RK4 substep(s), "
              f"{args.clock} clock")
        print(f"  filterpy stock per-sigma loop : {out['stock_loop_us_per_predict']:9.1f} µs")
        print(f"  batched (one vectorised call) : {out['batched_us_per_predict']:9.1f} µs")
        print(f"  speed-up                      : {out['speedup']:9.2f}×")
        print("  process model alone (compute_process_sigmas: sigma points and their flow; "
              "the rest of predict is Van Loan Q (shared), the UT and the checks):")
        print(f"    stock {out['stock_loop_us_per_process_model']:9.1f} µs, batched "
              f"{out['batched_us_per_process_model']:9.1f} µs, "
              f"speed-up {out['process_model_speedup']:.2f}×")
        print(f"  same prior: max|Δx| = {out['max_abs_diff_x']:.1e}, "
              f"max|ΔP| = {out['max_abs_diff_P']:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
