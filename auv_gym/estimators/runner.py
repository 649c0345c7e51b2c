"""Run any :class:`~auv_gym.estimators.base.Estimator` over truth runs (SPEC §6).

:func:`run_filter` walks one run: the merged schedule of the evaluation times and the
sensor instants (:meth:`auv_gym.sensors.SensorSuite.events`); at each instant it predicts
to it, applies the updates of the sensors that fire there (in the suite's order, DVL
first) and records the belief at evaluation times. Wall times of every predict and every
update are measured here, the same way for all estimators.
:func:`run_estimator` repeats this over the N runs of a :class:`TruthSet`;
:func:`run_open_loop` does the same in one run for an estimator that ignores readings.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.estimators.base import TIME_TOL, Estimator, check_belief
from auv_gym.estimators.truth import TruthSet, index_of
from auv_gym.sensors import Sensor, SensorSuite


@dataclass(frozen=True)
class FilterRun:
    """One estimator on one run.

    Attributes:
        times: evaluation times (T,).
        x: belief means at those times (after any update there), (T, 6).
        P: belief covariances, (T, 6, 6).
        nis: per sensor, NIS of each update (K,).
        log_likelihood: per sensor, predictive log-density of each reading (K,).
        predict_wall: wall time of each predict step, s (one per interval).
        update_wall: wall time of each update, s.
        repairs: covariance repairs in this run.
        failures: numerically failed (rolled-back) steps in this run.
    """

    times: Array
    x: Array
    P: Array
    nis: dict[str, Array]
    log_likelihood: dict[str, Array]
    predict_wall: Array
    update_wall: Array
    repairs: int
    failures: int


def run_filter(estimator: Estimator, times: npt.ArrayLike, measurements: dict[str, Array],
               sensors: SensorSuite, x0_mean: npt.ArrayLike, P0: npt.ArrayLike) -> FilterRun:
    """Run ``estimator`` from N(x0_mean, P0) at times[0] through one run's readings.

    Args:
        estimator: any estimator (it is reset first).
        times: evaluation times, sorted, (T,).
        measurements: per enabled sensor of ``sensors``, readings (K, dim) at that sensor's
            instants ``sensor.sample_times(times[-1])``; a sensor without an entry is
            not used.
        sensors: the suite whose schedule the readings follow.
        x0_mean, P0: the prior at times[0].

    Returns:
        The :class:`FilterRun`.
    """
    t_eval = np.asarray(times, dtype=np.float64)
    if t_eval.ndim != 1 or t_eval.size == 0 or np.any(np.diff(t_eval) < 0):
        raise ValueError("times must be a non-empty sorted 1-D array")
    x0, P0 = check_belief(x0_mean, P0)
    t0, t_end = float(t_eval[0]), float(t_eval[-1])
    used = [s for s in sensors.sensors if s.name in measurements]
    for s in used:
        z = np.asarray(measurements[s.name])
        if z.shape != (s.count(t_end), s.dim):
            raise ValueError(f"measurements[{s.name!r}] must have shape "
                             f"{(s.count(t_end), s.dim)}, got {z.shape}")
    def keep(s: Sensor | None) -> Sensor | None:
        return s if s is not None and s.name in measurements else None

    suite = SensorSuite(dvl=keep(sensors.dvl), gyro=keep(sensors.gyro))
    events = [(t, fired) for t, fired in suite.events(t_end) if t > t0 + TIME_TOL]

    estimator.reset(x0, P0, t0)
    T = t_eval.size
    xs = np.empty((T, STATE_DIM))
    Ps = np.empty((T, STATE_DIM, STATE_DIM))
    nis: dict[str, list[float]] = {s.name: [] for s in used}
    ll: dict[str, list[float]] = {s.name: [] for s in used}
    pw: list[float] = []
    uw: list[float] = []
    clock = time.perf_counter

    i_eval, i_ev = 0, 0
    while i_eval < T or i_ev < len(events):
        te = t_eval[i_eval] if i_eval < T else np.inf
        tm = events[i_ev][0] if i_ev < len(events) else np.inf
        t = min(te, tm)
        if t > estimator.t + TIME_TOL:
            c = clock()
            estimator.predict_to(t)
            pw.append(clock() - c)
        if abs(tm - t) <= TIME_TOL:
            for s in events[i_ev][1]:
                z = measurements[s.name][s.count(t) - 1]
                c = clock()
                inn = estimator.update(s, z)
                uw.append(clock() - c)
                nis[s.name].append(inn.nis)
                ll[s.name].append(inn.log_likelihood)
            i_ev += 1
        if abs(te - t) <= TIME_TOL:
            xs[i_eval] = estimator.x
            Ps[i_eval] = estimator.P
            i_eval += 1
    return FilterRun(
        times=t_eval, x=xs, P=Ps,
        nis={k: np.asarray(v) for k, v in nis.items()},
        log_likelihood={k: np.asarray(v) for k, v in ll.items()},
        predict_wall=np.asarray(pw), update_wall=np.asarray(uw),
        repairs=int(estimator.repairs), failures=int(estimator.failures),
    )


@dataclass(frozen=True)
class EstimatorRuns:
    """One estimator over the N runs of a truth set (the input of the metrics).

    Attributes:
        name: the estimator's label.
        times: evaluation times (T,).
        x: (N, T, 6) means; P: (N, T, 6, 6) covariances.
        nis, log_likelihood: per sensor, (N, K).
        sensor_dims: per sensor, its measurement dimension.
        predict_wall, update_wall: all step wall times pooled over runs, s.
        repairs, failures: per run, (N,).
    """

    name: str
    times: Array
    x: Array
    P: Array
    nis: dict[str, Array]
    log_likelihood: dict[str, Array]
    sensor_dims: dict[str, int]
    predict_wall: Array
    update_wall: Array
    repairs: npt.NDArray[np.int64]
    failures: npt.NDArray[np.int64]


def _check_suite(truth: TruthSet, sensors: SensorSuite | None) -> SensorSuite:
    suite = truth.sensors if sensors is None else sensors
    for s in suite.sensors:
        if s.name not in truth.measurements:
            raise ValueError(f"sensor {s.name!r} has no readings in this truth set")
        if s != getattr(truth.sensors, s.name):
            raise ValueError(f"sensor {s.name!r} differs from the one the readings came from")
    return suite


def run_estimator(estimator: Estimator, truth: TruthSet,
                  sensors: SensorSuite | None = None,
                  on_run: Callable[[], object] | None = None) -> EstimatorRuns:
    """Run one estimator (reset per run) over every run of ``truth``.

    Args:
        estimator: the estimator.
        truth: the truth set (paths and readings).
        sensors: the sensors to use, default the truth's; a suite with a sensor switched
            off uses the remaining readings of the same truth runs.
        on_run: called (no arguments) after each run, e.g. to advance a progress bar.
    """
    suite = _check_suite(truth, sensors)
    runs = []
    for i in range(truth.n_runs):
        meas = {s.name: truth.measurements[s.name][i] for s in suite.sensors}
        runs.append(run_filter(estimator, truth.times, meas, suite, truth.x0_mean, truth.P0))
        if on_run is not None:
            on_run()
    names = [s.name for s in suite.sensors]
    return EstimatorRuns(
        name=estimator.name,
        times=truth.times,
        x=np.stack([r.x for r in runs]),
        P=np.stack([r.P for r in runs]),
        nis={n: np.stack([r.nis[n] for r in runs]) for n in names},
        log_likelihood={n: np.stack([r.log_likelihood[n] for r in runs]) for n in names},
        sensor_dims={s.name: s.dim for s in suite.sensors},
        predict_wall=np.concatenate([r.predict_wall for r in runs]),
        update_wall=np.concatenate([r.update_wall for r in runs]),
        repairs=np.array([r.repairs for r in runs], dtype=np.int64),
        failures=np.array([r.failures for r in runs], dtype=np.int64),
    )


def run_open_loop(estimator: Estimator, truth: TruthSet,
                  sensors: SensorSuite | None = None) -> EstimatorRuns:
    """:func:`run_estimator` for an estimator whose belief ignores the readings.

    The moment predictor never conditions on a reading, so its belief (x, P) is the same
    in every run: it is run once (on run 0, through :func:`run_filter`, which also
    measures its step times) and every run's readings are scored against that belief,
    vectorised: at a sensor instant t the prior is N(x(t), P(t)) (t is an evaluation
    time), y = z - H x(t), S = H P(t) Hᵀ + R, NIS = yᵀ S⁻¹ y and
    log N(y; 0, S), as :func:`~auv_gym.estimators.base.innovation_stats` computes them
    (for a biased sensor S also has the bias's prior variance, ``Sensor.bias_var``).
    The result equals :func:`run_estimator`'s to round-off (tested), at the cost of one
    run. Repairs and failures of the single run are reported for every run.

    Raises:
        ValueError: the estimator changed its belief at an update (it is not open-loop).
    """
    suite = _check_suite(truth, sensors)
    meas0 = {s.name: truth.measurements[s.name][0] for s in suite.sensors}
    one = run_filter(estimator, truth.times, meas0, suite, truth.x0_mean, truth.P0)
    n = truth.n_runs
    nis: dict[str, Array] = {}
    ll: dict[str, Array] = {}
    for s in suite.sensors:
        idx = index_of(truth.times, truth.sensor_times[s.name])
        cols = list(s.indices)
        hx = one.x[idx][:, cols]  # (K, d)
        S = one.P[idx][:, cols][:, :, cols] + s.R  # (K, d, d)
        y = truth.measurements[s.name] - hx  # (N, K, d)
        L = np.linalg.cholesky(S)
        w0 = np.linalg.solve(L, y[0][..., None])[..., 0]
        if not np.allclose(np.sum(w0 * w0, axis=-1), one.nis[s.name], rtol=1e-9,
                           atol=1e-12, equal_nan=True):
            raise ValueError(f"{estimator.name} is not open-loop: its belief changed at a "
                             f"{s.name} update")
        if s.biased:  # the bias's prior spread at each instant (the predictor's knowledge)
            S = S + s.bias_var(truth.sensor_times[s.name])[:, None, None] * np.eye(s.dim)
            L = np.linalg.cholesky(S)
        w = np.linalg.solve(np.broadcast_to(L, (n, *L.shape)), y[..., None])[..., 0]
        v = np.sum(w * w, axis=-1)
        logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
        nis[s.name] = v
        ll[s.name] = -0.5 * (v + logdet + s.dim * math.log(2.0 * math.pi))
    return EstimatorRuns(
        name=estimator.name,
        times=truth.times,
        x=np.repeat(one.x[None], n, axis=0),
        P=np.repeat(one.P[None], n, axis=0),
        nis=nis,
        log_likelihood=ll,
        sensor_dims={s.name: s.dim for s in suite.sensors},
        predict_wall=one.predict_wall,
        update_wall=one.update_wall,
        repairs=np.full(n, one.repairs, dtype=np.int64),
        failures=np.full(n, one.failures, dtype=np.int64),
    )
