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

import math
from dataclasses import dataclass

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


# ----- pose sensors of the pose tasks ------------------------------------------------------
#: Freshness flags the pose sensors add to a pose task's sensor observation.
POSE_FLAGS = ("position_fix_fresh", "depth_fresh", "ahrs_fresh")
#: Standard normals the pose sensors draw per control step: 2 (fix N, E), 1 (depth), 3 (AHRS).
POSE_SENSOR_NORMALS = 6


@dataclass(frozen=True)
class PoseSensorSuite:
    """The pose sensors of the pose tasks' ``obs_mode="sensors"`` (rates Hz, noise σ).

    - position fix (acoustic, USBL-like) of north and east: ``fix_rate_hz`` = 1 Hz,
      σ = ``fix_sigma`` = 0.1 m per axis;
    - depth sensor (pressure) of down: ``depth_rate_hz`` = 10 Hz, σ = 0.02 m;
    - attitude and heading reference (AHRS): ``ahrs_rate_hz`` = 20 Hz, the attitude
      rotated by a random rotation vector of σ = ``ahrs_sigma`` = 0.01 rad per axis.

    A sample instant ``k / f`` that falls in a control step ``(t, t + Δ]`` is served by the
    pose at the step's end (the pose is integrated per substep but kept per step), and the
    reading is held until the next sample; at reset each sensor reads the initial pose.
    """

    fix_rate_hz: float = 1.0
    fix_sigma: float = 0.1
    depth_rate_hz: float = 10.0
    depth_sigma: float = 0.02
    ahrs_rate_hz: float = 20.0
    ahrs_sigma: float = 0.01

    def __post_init__(self) -> None:
        for name in ("fix_rate_hz", "fix_sigma", "depth_rate_hz", "depth_sigma",
                     "ahrs_rate_hz", "ahrs_sigma"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"PoseSensorSuite.{name} must be a finite number > 0, got {v!r}")


class HeldPoseSensors:
    """Held pose readings of N rows (see :class:`PoseSensorSuite`).

    Attributes:
        position: (N, 3) NED position estimate (north, east from the fix; down from depth).
        quaternion: (N, 4) attitude estimate (AHRS).
        fresh: (N, 3) bool, per :data:`POSE_FLAGS`.
    """

    def __init__(self, suite: PoseSensorSuite, num_rows: int, control_dt: float) -> None:
        self.suite = suite
        self.control_dt = control_dt
        self.position = np.zeros((num_rows, 3))
        self.quaternion = np.zeros((num_rows, 4))
        self.quaternion[:, 0] = 1.0
        self.fresh = np.zeros((num_rows, 3), dtype=bool)

    def _read(self, rows: Array, pose: Array, z: Array, which: Array) -> None:
        from auv_gym.envs.kinematics import quat_exp, quat_multiply

        s = self.suite
        fix, dep, ahrs = which[:, 0], which[:, 1], which[:, 2]
        r = rows[fix]
        self.position[r, :2] = pose[fix, :2] + s.fix_sigma * z[fix, 0:2]
        r = rows[dep]
        self.position[r, 2] = pose[dep, 2] + s.depth_sigma * z[dep, 2]
        r = rows[ahrs]
        self.quaternion[r] = quat_multiply(pose[ahrs, 3:], quat_exp(s.ahrs_sigma * z[ahrs, 3:6]))
        self.fresh[rows] = which

    def reset_rows(self, rows: Array, pose: Array, z: Array) -> None:
        """Initial readings of the poses (R, 7) of rows, normals z (R, 6)."""
        self._read(np.asarray(rows), pose, z, np.ones((len(rows), 3), dtype=bool))

    def update(self, steps_before: Array, pose: Array, z: Array) -> None:
        """Sample over the control step just taken (poses (N, 7) at its end, z (N, 6))."""
        t0 = steps_before * self.control_dt
        t1 = (steps_before + 1) * self.control_dt
        s = self.suite
        which = np.stack([
            np.floor(t1 * f + _TICK_TOL) > np.floor(t0 * f + _TICK_TOL)
            for f in (s.fix_rate_hz, s.depth_rate_hz, s.ahrs_rate_hz)], axis=1)
        self.fresh[:] = False
        self._read(np.arange(pose.shape[0]), pose, z, which)
