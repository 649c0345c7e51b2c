"""Start-up time of the command line, side by side with bare imports (issue 16).

Runs each command ``--repeats`` times, interleaved (so load changes hit all alike), as a
fresh process, and prints the median and minimum wall time of each and the ratios the
targets are stated in:

* ``auv-gym --help``  against ``python -c "import numpy"``            (target <= 3x)
* ``auv-gym predict`` against ``python -c "import numpy, scipy.integrate"`` (target <= 1.5x)

Usage: ``PYTHONPATH=$PWD .venv/bin/python scripts/bench_startup.py [--repeats 15]
[--baseline DIR]``; ``--baseline`` also times the same two commands with ``auv_gym``
imported from DIR (e.g. ``git archive main auv_gym | tar -x -C DIR``: the code before).
The load average is printed beside the figures: on a shared machine they are contended.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

PY = sys.executable
CASES = {
    "numpy": [PY, "-c", "import numpy"],
    "numpy+scipy.integrate": [PY, "-c", "import numpy, scipy.integrate"],
    "auv-gym --help": [PY, "-m", "auv_gym.cli", "--help"],
    "auv-gym predict": [PY, "-m", "auv_gym.cli", "predict", "--times", "0,25,50,75,100",
                        "--json"],
}
RATIOS = (("auv-gym --help", "numpy", 3.0), ("auv-gym predict", "numpy+scipy.integrate", 1.5))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--baseline", default=None, metavar="DIR",
                    help="also time the commands with auv_gym imported from DIR")
    args = ap.parse_args()
    cases = {k: (v, None) for k, v in CASES.items()}
    if args.baseline:
        tree = os.path.abspath(args.baseline)
        if not os.path.isfile(os.path.join(tree, "auv_gym", "__init__.py")):
            ap.error(f"--baseline {args.baseline}: no auv_gym/__init__.py in it (pass the "
                     "folder that holds the auv_gym package)")
        env = dict(os.environ, PYTHONPATH=tree)
        # -P: without it ``python -m`` puts the working directory first on sys.path, and
        # run from a checkout's root the "baseline" imported that checkout.
        where = subprocess.run([PY, "-P", "-c", "import auv_gym; print(auv_gym.__file__)"],
                               env=env, capture_output=True, text=True, check=True)
        if not where.stdout.strip().startswith(tree + os.sep):
            raise RuntimeError(f"--baseline {tree}: the child imported {where.stdout}")
        for k in ("auv-gym --help", "auv-gym predict"):
            cases[f"{k} (baseline)"] = ([PY, "-P", *CASES[k][1:]], env)
    times: dict[str, list[float]] = {k: [] for k in cases}
    for cmd, env in cases.values():  # warm the file cache and numba's on-disk cache once
        subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True,
                       env=env)
    for _ in range(args.repeats):
        for name, (cmd, env) in cases.items():
            t0 = time.perf_counter()
            subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           check=True, env=env)
            times[name].append(time.perf_counter() - t0)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"({os.cpu_count()} CPUs), {args.repeats} interleaved repeats")
    for name, ts in times.items():
        print(f"  {name:35s} median {statistics.median(ts):.3f} s   min {min(ts):.3f} s")
    ratios = list(RATIOS)
    if args.baseline:
        ratios += [(f"{a} (baseline)", b, t) for a, b, t in RATIOS]
    for a, b, target in ratios:
        med = statistics.median(times[a]) / statistics.median(times[b])
        lo = min(times[a]) / min(times[b])
        print(f"  {a} / {b}: {med:.2f}x (median), {lo:.2f}x (min); target <= {target:g}x")


if __name__ == "__main__":
    main()
