"""µs per predict and per update of the PF and RBPF against the EKF and UKF, in one run.

Every estimator starts from the same prior of a scenario and runs the same schedule of
``--steps`` gyro intervals (predict over 0.02 s, then one gyro update; a DVL update every
tenth step); the estimators are interleaved, each timed ``--repeats`` times, and the median
is printed with the ratio to the EKF. ``--clock cpu`` (process time) is steadier on a
shared machine; the load average is printed beside the figures.

    .venv/bin/python scripts/bench_particles.py --particles 300,500,1000 --clock cpu
"""

from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

from auv_gym.estimators import make_estimator
from auv_gym.estimators.scenarios import bench_scenario
from auv_gym.estimators.timing import CLOCKS
from auv_gym.sensors import dvl, gyro


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper-high")
    ap.add_argument("--particles", default="300,500,1000")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    a = ap.parse_args()
    sc = bench_scenario(a.scenario)
    tick = CLOCKS[a.clock]
    g, d = gyro(), dvl()
    rng = np.random.default_rng(0)
    zs = sc.m0 + rng.standard_normal((a.steps, 6)) * 1e-3
    names = [("ekf2", {}), ("ukf", {})]
    for n in (int(v) for v in a.particles.split(",")):
        names += [("pf", {"n_particles": n}), ("rbpf", {"n_particles": n})]
    ests = [(f"{k}{'' if not o else '-' + str(o['n_particles'])}",
             make_estimator(k, sc, **o)) for k, o in names]
    res: dict[str, dict[str, list[float]]] = {k: {"p": [], "u": []} for k, _ in ests}
    for _ in range(a.repeats):
        for label, est in ests:
            est.reset(sc.m0, sc.P0)
            tp = tu = 0.0
            nu = 0
            for k in range(a.steps):
                c = tick()
                est.predict_to((k + 1) * 0.02)
                tp += tick() - c
                c = tick()
                est.update(g, zs[k, 3:])
                nu += 1
                if k % 10 == 9:
                    est.update(d, zs[k, :3])
                    nu += 1
                tu += tick() - c
            res[label]["p"].append(tp / a.steps)
            res[label]["u"].append(tu / nu)
    base_p = statistics.median(res["ekf2"]["p"])
    base_u = statistics.median(res["ekf2"]["u"])
    print(f"{sc.name}: {a.steps} gyro intervals of 0.02 s (DVL every 10th), median of "
          f"{a.repeats}, {a.clock} clock, load {os.getloadavg()[0]:.1f} (contended if > 2)")
    print("| estimator | µs/predict | × ekf2 | µs/update | × ekf2 |")
    print("|---|---:|---:|---:|---:|")
    for label, _ in ests:
        p = statistics.median(res[label]["p"])
        u = statistics.median(res[label]["u"])
        print(f"| {label} | {p * 1e6:.0f} | {p / base_p:.1f} | {u * 1e6:.0f} | "
              f"{u / base_u:.1f} |")


if __name__ == "__main__":
    main()
