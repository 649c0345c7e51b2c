"""How many EnKF members (and how much inflation) make the EnKF consistent?

Runs the EnKF with several ensemble sizes and inflation factors on the same truth runs of a
scenario (paired: every configuration sees the same runs and readings) and prints ANEES
with its 95% χ² bounds, the share of times inside them, and the ANEES difference from the
largest ensemble with the least inflation, with its paired standard error (over runs).
Prints the load average, since the timings beside it are contended on a shared machine.

    .venv/bin/python scripts/bench_enkf_members.py --scenario paper-high --runs 20 \\
        --t-end 4 --members 50,200,1000 --inflation 1.0,1.02
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from auv_gym.estimators import chi2_bounds, evaluate, make_estimator, run_estimator
from auv_gym.estimators.bench import estimator_seed
from auv_gym.estimators.metrics import nees
from auv_gym.estimators.scenarios import bench_scenario
from auv_gym.estimators.truth import default_t_min, simulate_truth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper-high")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--t-end", type=float, default=4.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--members", default="50,200,1000")
    ap.add_argument("--inflation", default="1.0")
    a = ap.parse_args()
    sc = bench_scenario(a.scenario).replace(t_end=a.t_end)
    truth = simulate_truth(sc, a.runs, seed=a.seed)
    t_min = default_t_min(sc.sensors)
    keep = truth.times >= t_min - 1e-9
    lo, hi = chi2_bounds(6, a.runs)
    print(f"{sc.name}, N = {a.runs} runs of {a.t_end:g} s, seed {a.seed}, scored from "
          f"{t_min:g} s; 95% ANEES bounds {lo:.2f}-{hi:.2f}; load {os.getloadavg()[0]:.1f}")
    per_run: dict[tuple[int, float], np.ndarray] = {}
    rows = []
    for m in (int(v) for v in a.members.split(",")):
        for f in (float(v) for v in a.inflation.split(",")):
            t0 = time.perf_counter()
            est = make_estimator("enkf", sc, n_members=m, inflation=f,
                                 seed=estimator_seed(a.seed, f"enkf-{m}-{f}"))
            runs = run_estimator(est, truth)
            met = evaluate(runs, truth, t_min=t_min)
            per_run[m, f] = nees(runs.x[:, keep], runs.P[:, keep],
                                 truth.states[:, keep]).mean(axis=1)
            rows.append((m, f, met, time.perf_counter() - t0))
    # Reference: the largest ensemble with the least inflation.
    ref = per_run[max(per_run, key=lambda k: (k[0], -k[1]))]
    print("| members | inflation | ANEES | in bounds | Δ vs largest (paired SE) | "
          "RMSE v | s |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for m, f, met, wall in rows:
        d = per_run[m, f] - ref
        se = d.std(ddof=1) / np.sqrt(d.size) if d.size > 1 else float("nan")
        print(f"| {m} | {f:g} | {met.nees.mean:.2f} | {100 * met.nees.fraction_inside:.0f}% "
              f"| {d.mean():+.2f} ± {se:.2f} | {met.rmse_linear:.3e} | {wall:.0f} |")


if __name__ == "__main__":
    main()
