"""An ensemble Kalman filter whose members follow the SDE (SPEC §6), with inflation.

:class:`SDEEnsembleKF` is a filterpy ``EnsembleKalmanFilter`` whose members are propagated
by the project's SDE integrator (:func:`auv_gym.integrators.propagate`, Rößler SRA1 by
default): each member is a sample path of eq. 3 with its own Brownian increments, so the
forecast ensemble carries the full non-Gaussian law of the SDE (no linearization, no
closure, no added Q). Its approximations are the Gaussian (linear-update) analysis step and
the finite ensemble. It is *not* a reference posterior: at 200 members without inflation it
is measurably overconfident (the sampling error of the gain and of the ensemble covariance
shrinks the spread); ``inflation`` > 1 multiplies the forecast anomalies (x_i - x̄) by that
factor before each analysis (Anderson & Anderson 1999). The benchmark's reference
posterior is the RBPF (:mod:`auv_gym.estimators.rbpf`).

Differences from filterpy 2.0.0's own ``predict``/``update`` (which are overridden):

* all members move in one batched call instead of filterpy's per-member ``fx`` loop, and
  the process noise is the SDE's own, not ``multivariate_normal(0, Q)`` after ``fx``;
* every random draw comes from the estimator's ``numpy.random.Generator`` (filterpy uses
  the global ``numpy.random`` state), so runs are reproducible;
* the analysis is the stochastic EnKF with perturbed observations (Burgers et al. 1998),
  vectorised; the reported covariance ``P`` is the sample covariance of the analysed
  ensemble (filterpy reports ``P - K S Kᵀ``, which the members do not have).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from filterpy.kalman import EnsembleKalmanFilter

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.integrators import propagate
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


class SDEEnsembleKF(Estimator, EnsembleKalmanFilter):
    """Stochastic EnKF with members propagated as SDE sample paths.

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        n_members: ensemble size, >= 10.
        dt: largest SDE step, s.
        scheme: "sra" (default) or "em".
        inflation: multiplicative inflation of the forecast anomalies, >= 1 (1: none).
        seed: seed of the estimator's generator, drawn from at reset (initial members),
            predict (Brownian increments) and update (perturbed observations); successive
            runs of one estimator object continue the stream (the benchmark builds one
            per truth run, seeded by ``bench.run_seed``, so each run is reproducible
            alone).
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 n_members: int = 200, dt: float = 0.01, scheme: str = "sra",
                 inflation: float = 1.0, seed: int | None = 0, name: str = "enkf") -> None:
        Estimator.__init__(self, params, noise, tau)
        if isinstance(n_members, bool) or not isinstance(n_members, int | np.integer) \
                or n_members < 10:
            raise ValueError(f"n_members must be an integer >= 10, got {n_members!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt}")
        if scheme not in ("sra", "em"):
            raise ValueError(f"scheme must be 'sra' or 'em', got {scheme!r}")
        if not (np.isfinite(inflation) and inflation >= 1):
            raise ValueError(f"inflation must be finite and >= 1, got {inflation}")
        self.inflation = float(inflation)
        self.rng = np.random.default_rng(seed)
        self.sde_dt = float(dt)
        self.scheme = scheme
        self.g = noise.diag(self.tau, params)
        EnsembleKalmanFilter.__init__(self, x=np.zeros(STATE_DIM), P=np.eye(STATE_DIM),
                                      dim_z=3, dt=dt, N=int(n_members),
                                      hx=lambda x: x[:3], fx=lambda x, _dt: x)
        self.name = name

    def initialize(self, x, P):  # type: ignore[no-untyped-def]
        """Draw the members from N(x, P) with the estimator's generator."""
        x = np.asarray(x, dtype=np.float64)
        P = np.asarray(P, dtype=np.float64)
        lam, V = np.linalg.eigh(0.5 * (P + P.T))
        root = V * np.sqrt(np.clip(lam, 0.0, None))
        self.sigmas = x + self.rng.standard_normal((self.N, STATE_DIM)) @ root.T
        self.x = x.copy()
        self.P = P.copy()
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    def _moments(self) -> None:
        self.x = self.sigmas.mean(axis=0)
        d = self.sigmas - self.x
        self.P = d.T @ d / (self.N - 1)

    def _reset(self, x0: Array, P0: Array) -> None:
        self.initialize(x0, P0)

    def _predict(self, dt: float) -> None:
        """Every member advances along its own SDE path (one batched call)."""
        self.sigmas = propagate(self.sigmas, self.tau, self.g, dt, self.sde_dt, self.params,
                                self.rng, scheme=self.scheme)
        self._moments()
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        """Perturbed-observation analysis; returns the ensemble innovation (y, S)."""
        N = self.N
        R = sensor.R
        if self.inflation != 1.0:
            m = self.sigmas.mean(axis=0)
            self.sigmas = m + self.inflation * (self.sigmas - m)
        hs = self.sigmas[:, list(sensor.indices)]
        z_mean = hs.mean(axis=0)
        dx = self.sigmas - self.sigmas.mean(axis=0)
        dz = hs - z_mean
        S = dz.T @ dz / (N - 1) + R
        Pxz = dx.T @ dz / (N - 1)
        K = np.linalg.solve(S, Pxz.T).T
        e = self.rng.standard_normal((N, sensor.dim)) * np.sqrt(np.diag(R))
        self.sigmas = self.sigmas + (z + e - hs) @ K.T
        y = z - z_mean
        self.K, self.S, self.SI, self.z = K, S, np.linalg.inv(S), z.copy()
        self._moments()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        return y, S

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        super()._set_belief(x, P, changed)
        if changed:  # repaired or rolled back: the members must match the belief again
            self.initialize(x, P)
