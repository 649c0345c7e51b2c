"""Truth runs and filter runs shared by tests/test_estimators.py and tests/test_bench_cli.py.

Both check consistency and accuracy in the same setting (paper-low and paper-high, N = 20
runs of 4 s, seed 2024; predictor, ekf2, ukf). They used to draw and run it each (the CLI
test through ``auv-gym bench estimators``, about as long again); here it is computed once
per test session. That the command reports exactly these numbers for the same truth is
tests/test_bench_cli.py::test_rows_equal_the_library_on_the_same_truth.
"""

from __future__ import annotations

from functools import lru_cache

from auv_gym.estimators import make_estimator, run_estimator, scenario, simulate_truth
from auv_gym.estimators.runner import run_open_loop

N_RUNS = 20
T_END = 4.0
SEED = 2024
SCENARIOS = ("paper-low", "paper-high")


@lru_cache(maxsize=1)
def shared_truths():
    """{scenario: TruthSet} of the setting above."""
    return {name: simulate_truth(scenario(name).replace(t_end=T_END), N_RUNS, seed=SEED)
            for name in SCENARIOS}


@lru_cache(maxsize=1)
def shared_runs():
    """{(scenario, estimator): EstimatorRuns} for predictor (open-loop), ekf2 and ukf."""
    out = {}
    for sc_name, truth in shared_truths().items():
        sc = truth.scenario
        for est in ("ekf2", "ukf"):
            out[sc_name, est] = run_estimator(make_estimator(est, sc), truth)
        out[sc_name, "predictor"] = run_open_loop(make_estimator("predictor", sc), truth)
    return out
