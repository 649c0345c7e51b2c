"""Why the particle filters lose one dvl-outliers run at N = 100 (README, estimation).

Draws the table's truth (dvl-outliers, 3 s, 100 runs, seed 0), finds the run, and prints
its first DVL reading's residual in inlier σ, the exact posterior probability that this
reading is an outlier (Gaussian prior N(m0, P0) of v, the two-component noise), and the
RBPF's mean NEES (t >= 0.2 s) on that run alone by particle count, for a few estimator
seeds:

    PYTHONPATH=$PWD .venv/bin/python scripts/outlier_run.py [--run 3] [--particles 300,3000]
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from scipy.stats import multivariate_normal

from auv_gym.estimators.bench import make_estimator
from auv_gym.estimators.metrics import nees
from auv_gym.estimators.runner import run_filter
from auv_gym.estimators.scenarios import bench_scenario
from auv_gym.estimators.truth import simulate_truth


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", type=int, default=3)
    ap.add_argument("--particles", default="300,3000")
    ap.add_argument("--seeds", default="1,2,3")
    args = ap.parse_args()
    sc = bench_scenario("dvl-outliers").replace(t_end=3.0)
    tr = simulate_truth(sc, 100, seed=0)
    i, s = args.run, sc.sensors.dvl
    k0 = np.searchsorted(tr.times, tr.sensor_times["dvl"][0] - 1e-9)
    z0 = tr.measurements["dvl"][i, 0]
    res = np.linalg.norm(z0 - tr.states[i, k0, :3]) / s.sigma[0]
    y = z0 - tr.x0_mean[:3]  # 0.2 s of drift from the prior mean is negligible here
    Pv = tr.P0[:3, :3]
    p_in = (1 - s.outlier_prob) * multivariate_normal.pdf(y, cov=Pv + s.R_inlier)
    p_out = s.outlier_prob * multivariate_normal.pdf(
        y, cov=Pv + s.R_inlier * s.outlier_scale**2)
    print(f"run {i}: first DVL reading (t = {tr.sensor_times['dvl'][0]:g} s) is "
          f"{res:.1f} inlier σ off; P(outlier | reading) = {p_out / (p_in + p_out):.4f}")
    print(f"load average {os.getloadavg()[0]:.1f}")
    for n in (int(v) for v in args.particles.split(",")):
        out = []
        for seed in (int(v) for v in args.seeds.split(",")):
            est = make_estimator("rbpf", sc, n_particles=n, seed=seed)
            r = run_filter(est, tr.times, tr.run_measurements(i), sc.sensors, tr.x0_mean,
                           tr.P0)
            out.append(float(nees(r.x, r.P, tr.states[i])[tr.times >= 0.2].mean()))
        print(f"rbpf {n:5d} particles: mean NEES on run {i} per seed "
              f"{', '.join(f'{v:.1f}' for v in out)}")


if __name__ == "__main__":
    main()
