"""Held sensor readings for the sensor observation mode, batched over env rows.

The sensors of SPEC §6 (:mod:`auv_gym.sensors`: DVL on (vx, vy, vz), gyro on (p, q, r))
sample at their own instants ``t_k = k / f`` (k = 1, 2, … after each reset). After a control
step ``(t, t + Δ]`` each sensor's reading is its *latest* sample in that interval if there is
one (it is then "fresh"), else the reading held from before. A sample instant that falls
inside a substep is served by the state at the first substep boundary at or after it (with
the defaults, 5 Hz and 50 Hz on a 0.01 s substep grid, every instant is a boundary). At
reset every enabled sensor takes one reading of the initial state (fresh), so the first
observation is informative. A switched-off sensor reads 0 and is never fresh.
"""

from __future__ import annotations

import numpy as np

from auv_gym.dynamics import STATE_DIM, Array
from auv_gym.sensors import SensorSuite

# Same tolerance, in samples, as auv_gym.sensors.Sensor.count.
_TICK_TOL = 1e-9


class HeldSensors:
    """Last-sample-held readings and freshness flags of N rows.

    Attributes:
        readings: (N, 6) float64, the held reading of each state component.
        fresh: (N, 6) bool, True where the component's sensor sampled during the last step.
    """

    def __init__(self, suite: SensorSuite, num_rows: int, control_dt: float,
                 substeps: int) -> None:
        self.suite = suite
        self.control_dt = control_dt
        self.substeps = substeps
        self.readings = np.zeros((num_rows, STATE_DIM))
        self.fresh = np.zeros((num_rows, STATE_DIM), dtype=bool)
        self._sensors = [
            (s, np.asarray(s.indices), np.asarray(s.sigma), s.rate_hz) for s in suite.sensors
        ]

    def reset_rows(self, rows: Array, x: Array, z: Array) -> None:
        """Initial reading of the states x (R, 6) for the row indices rows, normals z (R, 6)."""
        self.readings[rows] = 0.0
        self.fresh[rows] = False
        for _, idx, sigma, _ in self._sensors:
            self.readings[np.ix_(rows, idx)] = x[:, idx] + sigma * z[:, idx]
            self.fresh[np.ix_(rows, idx)] = True

    def update(self, steps_before: Array, traj: Array, z: Array) -> None:
        """Sample over the control step just taken.

        Args:
            steps_before: (N,) control steps completed by each row before this one.
            traj: (N, substeps + 1, 6) states at the substep boundaries of this step.
            z: (N, 6) standard normals for the measurement noise.
        """
        t0 = steps_before * self.control_dt
        t1 = (steps_before + 1) * self.control_dt
        h = self.control_dt / self.substeps
        self.fresh[:] = False
        for _, idx, sigma, rate in self._sensors:
            k1 = np.floor(t1 * rate + _TICK_TOL)
            fired = k1 > np.floor(t0 * rate + _TICK_TOL)
            if not np.any(fired):
                continue
            ts = k1 / rate
            j = np.ceil((ts - t0) / h - _TICK_TOL).astype(np.intp)
            np.clip(j, 1, self.substeps, out=j)
            rows = np.flatnonzero(fired)
            xs = traj[rows, j[rows]]
            self.readings[np.ix_(rows, idx)] = xs[:, idx] + sigma * z[rows][:, idx]
            self.fresh[np.ix_(rows, idx)] = True
