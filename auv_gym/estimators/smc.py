"""Resample-move SMC on the noise path: a particle filter whose moves are exact MCMC.

The particle filters of :mod:`~auv_gym.estimators.particle` and
:mod:`~auv_gym.estimators.rbpf` survive a precise reading by a *regularized* step: the
prior cloud is smoothed by a Gaussian kernel (Silverman's bandwidth) before it is
conditioned. That keeps the prior's mean and covariance but widens a curved predictive, so
where the predictive is far from Gaussian (``fast-tumble``: a velocity spread on a sphere)
both filters end up conservative (README: ANEES 4.8 against E[NEES] = 6 for the exact
posterior, unchanged from 2000 to 8000 particles). This filter replaces the kernel by
moves that leave the exact posterior invariant.

**Parametrization.** A particle is the whole noise path that produced it: the standard
normals z₀ of its initial state x₀ = m₀ + L₀ z₀ (N(m₀, P₀) = L₀ L₀ᵀ) and the standard
normals ξ of every Rößler SRA1 substep since (the scheme and increments of
:func:`~auv_gym.estimators.particle.sra1_substeps`, the truth's, dt ≤ 0.01 s). The state is
a deterministic function x(t; z₀, ξ) of them, and all of (z₀, ξ) have the prior N(0, I), so
the filtering target after readings y₁ … y_k is

    π_k(z₀, ξ) ∝ N(z₀; 0, I) N(ξ; 0, I) Π_j p(y_j | x(t_j; z₀, ξ))

(the readings' exact densities, :meth:`~auv_gym.sensors.Sensor.log_likelihood`, a mixture
with outliers). Its marginal at x(t_k) is the exact filtering posterior of the
time-discretized model.

**A reading** is assimilated by adaptive tempering (Neal 2001; Jasra, Stephens, Doucet &
Tsagaris 2011; Chopin 2002's resample-move): the weights are raised by exp(Δφ λ), λ the
new reading's log-likelihood, with Δφ the largest step (bisection) that keeps the
effective sample size at ``ess_resample · N``; then the particles are resampled
(systematic) and moved by ``moves`` rounds of two Metropolis–Hastings kernels that leave
π_{k-1} · p(y_k | ·)^φ invariant:

* a random walk on z₀ with the particles' own covariance of z₀ scaled by s
  (2.38 / √6 at first: Roberts & Rosenthal), accepted with the full target ratio;
* a preconditioned Crank–Nicolson move on ξ, ξ' = √(1 - β²) ξ + β η (Cotter, Roberts,
  Stuart & White 2013), reversible for the prior N(0, I), so accepted with the likelihood
  ratio alone, whatever the path's length.

s and β are adapted between rounds from the acceptance rates (towards 0.2–0.4), which uses
the population, not the particle's own past, so each round's kernel is still exact. Until
φ reaches 1 the loop repeats; a reading that leaves the effective sample size above the
threshold only reweights. Nothing here is a kernel approximation: the filter is exact as N
grows, up to the SDE's time step, and unlike the regularized filters it has no bandwidth
that shrinks only ∝ N^(-1/10).

**Cost.** Each move re-runs the path from its origin through every reading
(:meth:`PathSMC._replay`), so a move at time t costs O(t / dt) per particle, and the path
is stored (12 numbers per particle and substep). Past ``lag`` seconds the oldest part of
the path is frozen: the states at the cut become the particles' origin, and only the later
noise is moved. Moving a block of the target's variables given the others is still an exact
(Gibbs-type) kernel; it just mixes less, since frozen parts change only by resampling.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from auv_gym._rng import normal_pp
from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.particle import (
    _chol_psd,
    check_particle_options,
    ess,
    normalized,
    predictive_innovation,
    sra1_substeps,
    systematic_resample,
    weighted_moments,
)
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor

#: Stages a reading may take before the rest of it is assimilated in one step (a guard:
#: each stage multiplies the remaining likelihood's ESS by ``ess_resample``).
MAX_STAGES = 200


@njit(cache=True)
def pcn_proposal(nb: Array, a: float, b: float, st: npt.NDArray[np.uint64],
                 out: Array) -> None:  # pragma: no cover (numba)
    """``out = a nb + b η`` with η standard normals (the kernels' ziggurat,
    :func:`auv_gym._rng.normal_pp`) of one xoshiro256++ stream per particle, ``st`` (4, N)
    advanced; ``nb`` and ``out`` (S, N, 6, 2)."""
    for s in range(nb.shape[0]):
        for i in range(nb.shape[1]):
            s0, s1, s2, s3 = st[0, i], st[1, i], st[2, i], st[3, i]
            for j in range(nb.shape[2]):
                for k in range(nb.shape[3]):
                    z, s0, s1, s2, s3 = normal_pp(s0, s1, s2, s3)
                    out[s, i, j, k] = a * nb[s, i, j, k] + b * z
            st[0, i], st[1, i], st[2, i], st[3, i] = s0, s1, s2, s3


@njit(cache=True)
def accept_into(nb: Array, prop: Array, acc: npt.NDArray[np.bool_]
                ) -> None:  # pragma: no cover (numba)
    """``nb[:, i] = prop[:, i]`` for the particles i with ``acc[i]``."""
    for s in range(nb.shape[0]):
        for i in range(nb.shape[1]):
            if acc[i]:
                for j in range(nb.shape[2]):
                    for k in range(nb.shape[3]):
                        nb[s, i, j, k] = prop[s, i, j, k]


def _ess_after(logw: Array, lam: Array, d: float) -> float:
    return ess(normalized(logw + d * lam))


def next_temperature(logw: Array, lam: Array, phi: float, target: float) -> float:
    """The largest φ' in (φ, 1] with ESS(logw + (φ' - φ) λ) >= target (bisection)."""
    if _ess_after(logw, lam, 1.0 - phi) >= target:
        return 1.0
    lo, hi = 0.0, 1.0 - phi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _ess_after(logw, lam, mid) >= target:
            lo = mid
        else:
            hi = mid
    return min(1.0, phi + max(lo, 1e-12 * (1.0 - phi)))


class PathSMC(Estimator):
    """Resample-move SMC with tempering and exact MCMC moves on the noise path (module
    docstring).

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        n_particles: N, >= 10.
        dt: largest SDE substep, s (Rößler SRA1, the truth's scheme).
        moves: MCMC rounds after each resample (each: one z₀ move and one path move).
        ess_resample: the effective sample size kept at each tempering stage, share of N.
        lag: the moved part of the path, s (older noise is frozen); > 0.
        seed: the estimator's generator.
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 n_particles: int = 1000, dt: float = 0.01, moves: int = 5,
                 ess_resample: float = 0.5, lag: float = 20.0, seed: int | None = 0,
                 name: str = "smc") -> None:
        super().__init__(params, noise, tau)
        check_particle_options(n_particles, dt, ess_resample, 0.0, 0.0)
        if isinstance(moves, bool) or not isinstance(moves, int | np.integer) or moves < 1:
            raise ValueError(f"moves must be an integer >= 1, got {moves!r}")
        if not (math.isfinite(lag) and lag > 0):
            raise ValueError(f"lag must be finite and > 0, got {lag!r}")
        if ess_resample == 0:
            raise ValueError("ess_resample must be in (0, 1), got 0")
        self.n = int(n_particles)
        self.sde_dt = float(dt)
        self.moves = int(moves)
        self.ess_resample = float(ess_resample)
        self.lag = float(lag)
        self.rng = np.random.default_rng(seed)
        self.name = name
        self.g = noise.diag(self.tau, params)
        self._f = self.tau * params.input_scale
        self._c = np.asarray(params.inertia_terms, dtype=np.float64)
        #: Tempering stages and MCMC acceptance rates since the last reset (diagnostics).
        self.stages = 0
        self.accept: dict[str, list[float]] = {"z0": [], "path": []}
        self.x = np.zeros(STATE_DIM)
        self.P = np.eye(STATE_DIM)

    # -- path ----------------------------------------------------------------------------
    def _start(self, x0: Array, P0: Array) -> None:
        """A fresh path: origin N(x0, P0), no noise blocks, no readings."""
        self.m0 = x0.copy()
        self.L0 = _chol_psd(P0)
        self.Z0: Array | None = self.rng.standard_normal((self.n, STATE_DIM))
        self.X0: Array | None = None  # the frozen origin states, once the lag cut one
        self.blocks: list[tuple[float, Array]] = []  # (h, normals (S, N, 6, 2))
        self.events: list[tuple[Any, ...]] = []  # ("p", block) | ("r", sensor, z, cols)
        self.X = self._origin(self.Z0)
        self.logw = np.zeros(self.n)
        self.loglik = np.zeros(self.n)  # Σ log p(y_j | path) over the moved part's readings

    def _origin(self, Z0: Array | None) -> Array:
        if self.X0 is not None:
            return self.X0.copy()
        assert Z0 is not None
        return self.m0 + Z0 @ self.L0.T

    def _replay(self, Z0: Array | None, blocks: list[Array],
                events: list[tuple[Any, ...]] | None = None) -> tuple[Array, Array]:
        """States and the readings' log-likelihood of the paths (Z0, blocks) after
        ``events`` (default all of them: the states now)."""
        X = np.ascontiguousarray(self._origin(Z0))
        ll = np.zeros(self.n)
        for ev in self.events if events is None else events:
            if ev[0] == "p":
                sra1_substeps(X, self.blocks[ev[1]][0], blocks[ev[1]], self.g, self._f,
                              self._c)
            else:
                _, sensor, z, cols = ev
                ll += sensor.log_likelihood(z - X[:, cols])
        return X, ll

    def _normals(self) -> list[Array]:
        return [b for _, b in self.blocks]

    def _resample(self, idx: npt.NDArray[np.int64], lam: Array) -> Array:
        self.X = self.X[idx]
        self.loglik = self.loglik[idx]
        if self.Z0 is not None:
            self.Z0 = self.Z0[idx]
        if self.X0 is not None:
            self.X0 = self.X0[idx]
        self.blocks = [(h, np.ascontiguousarray(b[:, idx])) for h, b in self.blocks]
        self.logw = np.zeros(self.n)
        return lam[idx]

    def _trim(self) -> None:
        """Freeze the path older than ``lag`` (module docstring): its end states become
        the origin, its readings' (now constant) log-likelihood leaves the target."""
        total = sum(self._dur(i) for i in range(len(self.blocks)))
        cut = 0
        while cut < len(self.blocks) and total - self._dur(cut) >= self.lag:
            total -= self._dur(cut)
            cut += 1
        if cut == 0:
            return
        pos = next(i for i, ev in enumerate(self.events) if ev[0] == "p" and ev[1] == cut) \
            if cut < len(self.blocks) else len(self.events)
        X, ll = self._replay(self.Z0, self._normals(), self.events[:pos])
        self.loglik = self.loglik - ll
        self.X0, self.Z0 = X, None
        self.blocks = self.blocks[cut:]
        self.events = [ev if ev[0] == "r" else ("p", ev[1] - cut) for ev in self.events[pos:]]

    def _dur(self, i: int) -> float:
        h, b = self.blocks[i]
        return h * b.shape[0]

    # -- MCMC ----------------------------------------------------------------------------
    def _move(self, reading: tuple[Sensor, Array, list[int]], lam: Array, phi: float
              ) -> Array:
        """``moves`` rounds of the z₀ random walk and the pCN path move at temperature φ
        of the new reading; returns the particles' new λ."""
        sensor, z, cols = reading
        for _ in range(self.moves):
            if self.Z0 is not None:
                C = np.cov(self.Z0, rowvar=False) + 1e-12 * np.eye(STATE_DIM)
                L = np.linalg.cholesky(C)
                Zp = self.Z0 + self._s * self.rng.standard_normal((self.n, STATE_DIM)) @ L.T
                Xp, llp = self._replay(Zp, self._normals())
                lamp = sensor.log_likelihood(z - Xp[:, cols])
                log_a = (-0.5 * (np.sum(Zp * Zp, axis=1) - np.sum(self.Z0 * self.Z0, axis=1))
                         + llp - self.loglik + phi * (lamp - lam))
                acc = np.log(self.rng.random(self.n)) < log_a
                self.Z0[acc], self.X[acc] = Zp[acc], Xp[acc]
                self.loglik[acc], lam[acc] = llp[acc], lamp[acc]
                self._s = self._adapt(self._s, float(acc.mean()), 2.0 * 2.38 / math.sqrt(6))
                self.accept["z0"].append(float(acc.mean()))
            if self.blocks:
                b = self._beta
                a = math.sqrt(1.0 - b * b)
                st = self.rng.integers(1, 2**63, size=(4, self.n), dtype=np.uint64)
                prop = []
                for nb in self._normals():
                    pb = np.empty_like(nb)
                    pcn_proposal(nb, a, b, st, pb)
                    prop.append(pb)
                Xp, llp = self._replay(self.Z0, prop)
                lamp = sensor.log_likelihood(z - Xp[:, cols])
                log_a = llp - self.loglik + phi * (lamp - lam)
                acc = np.log(self.rng.random(self.n)) < log_a
                for nb, pb in zip(self._normals(), prop, strict=True):
                    accept_into(nb, pb, acc)
                self.X[acc], self.loglik[acc], lam[acc] = Xp[acc], llp[acc], lamp[acc]
                self._beta = self._adapt(self._beta, float(acc.mean()), 1.0)
                self.accept["path"].append(float(acc.mean()))
        return lam

    @staticmethod
    def _adapt(step: float, rate: float, cap: float) -> float:
        if rate < 0.2:
            return step * 0.6
        if rate > 0.4:
            return min(step * 1.5, cap)
        return step

    # -- Estimator hooks -----------------------------------------------------------------
    def _moments(self) -> None:
        self.x, self.P = weighted_moments(self.X, normalized(self.logw))

    def _reset(self, x0: Array, P0: Array) -> None:
        self._start(x0, P0)
        self._s = 2.38 / math.sqrt(STATE_DIM)
        self._beta = 0.1
        self.stages = 0
        self.accept = {"z0": [], "path": []}
        self._moments()

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        super()._set_belief(x, P, changed)
        if changed:  # repaired or rolled back: a new path from the belief it was set to
            self._start(x, P)

    def _predict(self, dt: float) -> None:
        n = max(1, math.ceil(dt / self.sde_dt - 1e-12))
        normals = self.rng.standard_normal((n, self.n, STATE_DIM, 2))
        self.blocks.append((dt / n, normals))
        self.events.append(("p", len(self.blocks) - 1))
        self.X = np.ascontiguousarray(self.X)
        sra1_substeps(self.X, dt / n, normals, self.g, self._f, self._c)
        self._moments()

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        cols = list(sensor.indices)
        y, S = predictive_innovation(self.X[:, cols], normalized(self.logw), z, sensor.R)
        lam = sensor.log_likelihood(z - self.X[:, cols])
        target = self.ess_resample * self.n
        phi = 0.0
        for _ in range(MAX_STAGES):
            nxt = next_temperature(self.logw, lam, phi, target)
            self.logw = self.logw + (nxt - phi) * lam
            phi = nxt
            if phi >= 1.0 and ess(normalized(self.logw)) >= target:
                break
            self.stages += 1
            lam = self._resample(systematic_resample(normalized(self.logw), self.rng), lam)
            lam = self._move((sensor, z, cols), lam, phi)
            if phi >= 1.0:
                break
        else:  # the guard: the rest of the reading in one reweighting
            self.logw = self.logw + (1.0 - phi) * lam
        self.loglik = self.loglik + lam
        self.events.append(("r", sensor, z, cols))
        self.logw = self.logw - np.max(self.logw)
        self._trim()
        self._moments()
        return y, S
