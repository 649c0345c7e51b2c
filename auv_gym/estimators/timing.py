"""Batched UKF predict vs filterpy's stock per-sigma-point loop, measured side by side.

Both filters are the same :class:`~auv_gym.estimators.ukf.BatchedUKF` (same sigma points,
same RK4 flow of eq. 2, same Van Loan Q); ``batched=False`` switches its predict back to
filterpy's stock ``predict``, whose ``compute_process_sigmas`` loop calls ``fx(x, dt)`` once
per sigma point (the batched path: one vectorised flow of all points and the unscented
transform as array products). :func:`ukf_speedup` first checks that both give the same
prior, then times
``predict_to`` over many intervals (the two interleaved, median of repeats, so a change
of load on a shared machine hits both alike) and reports the ratio, for the whole predict
and for the process model (``compute_process_sigmas``) alone. Used by
``scripts/bench_ukf.py`` and ``auv-gym bench estimators``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from auv_gym.dynamics import Array
from auv_gym.estimators.truth import Scenario
from auv_gym.estimators.ukf import BatchedUKF

#: Clocks of :func:`ukf_speedup`: wall (perf_counter) or cpu (process time: steadier on a
#: shared, loaded machine).
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter,
                                          "cpu": time.process_time}


def _time_predicts(ukf: BatchedUKF, x0: Array, P0: Array, steps: int, dt: float,
                   clock: Callable[[], float]) -> float:
    """Seconds per ``predict_to`` call, over ``steps`` consecutive intervals of ``dt``."""
    ukf.reset(x0, P0)
    t0 = clock()
    for k in range(1, steps + 1):
        ukf.predict_to(k * dt)
    return (clock() - t0) / steps


def _time_process_model(ukf: BatchedUKF, x0: Array, P0: Array, steps: int, dt: float,
                        clock: Callable[[], float]) -> float:
    """Seconds per ``compute_process_sigmas`` call alone (the part that differs)."""
    ukf.reset(x0, P0)
    t0 = clock()
    for _ in range(steps):
        ukf.compute_process_sigmas(dt)
    return (clock() - t0) / steps


def ukf_speedup(sc: Scenario, steps: int = 400, repeats: int = 7, dt: float = 0.02,
                max_step: float = 0.02, clock: str = "wall") -> dict[str, Any]:
    """Time the batched UKF predict against filterpy's stock loop on scenario ``sc``'s model.

    Args:
        sc: the scenario (vehicle, noise, tau; the prior N(m0, P0) starts each repeat).
        steps: predicts per repeat, >= 1.
        repeats: repeats, >= 1 (the median is reported).
        dt: interval per predict, s (0.02 = the 50 Hz gyro).
        max_step: RK4 substep, s.
        clock: "wall" or "cpu" (:data:`CLOCKS`).

    Returns:
        JSON-ready dict: ``stock_loop_us_per_predict``, ``batched_us_per_predict``,
        ``speedup`` (their ratio), the same three for the process model alone
        (``*_process_model``, ``process_model_speedup``), ``max_abs_diff_x`` and
        ``max_abs_diff_P`` (the two priors after 10 intervals: the same model), and the
        settings (``scenario``, ``clock``, ``sigma_points``, ``dt_s``, ``rk4_substeps``,
        ``steps``, ``repeats``).

    Raises:
        ValueError: bad settings, naming the parameter.
    """
    for name, v in (("steps", steps), ("repeats", repeats)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    for name, f in (("dt", dt), ("max_step", max_step)):
        if not (np.isfinite(f) and f > 0):
            raise ValueError(f"{name} must be finite and > 0, got {f}")
    if clock not in CLOCKS:
        raise ValueError(f"clock must be one of {', '.join(CLOCKS)}, got {clock!r}")
    tick = CLOCKS[clock]
    make = {b: BatchedUKF(sc.params, sc.noise, sc.tau_array, max_step=max_step, batched=b)
            for b in (True, False)}
    for ukf in make.values():  # same model: the priors agree to round-off
        ukf.reset(sc.m0, sc.P0)
        ukf.predict_to(10 * dt)
    dx = float(np.max(np.abs(make[True].x - make[False].x)))
    dP = float(np.max(np.abs(make[True].P - make[False].P)))
    times: dict[bool, list[float]] = {True: [], False: []}
    fx_times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(repeats):  # interleaved, so load changes hit both alike
        for b in (False, True):
            times[b].append(_time_predicts(make[b], sc.m0, sc.P0, steps, dt, tick))
            fx_times[b].append(_time_process_model(make[b], sc.m0, sc.P0, steps, dt, tick))
    batched = statistics.median(times[True])
    stock = statistics.median(times[False])
    fx_batched = statistics.median(fx_times[True])
    fx_stock = statistics.median(fx_times[False])
    return {
        "scenario": sc.name,
        "clock": clock,
        "sigma_points": int(make[True].points_fn.num_sigmas()),
        "dt_s": float(dt),
        "rk4_substeps": int(np.ceil(dt / max_step - 1e-12)),
        "steps": int(steps),
        "repeats": int(repeats),
        "stock_loop_us_per_predict": stock * 1e6,
        "batched_us_per_predict": batched * 1e6,
        "speedup": stock / batched,
        "stock_loop_us_per_process_model": fx_stock * 1e6,
        "batched_us_per_process_model": fx_batched * 1e6,
        "process_model_speedup": fx_stock / fx_batched,
        "max_abs_diff_x": dx,
        "max_abs_diff_P": dP,
    }
