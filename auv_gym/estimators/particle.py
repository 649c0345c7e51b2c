"""Particle filter on the 6-D state, and the weighting machinery the RBPF shares.

:class:`ParticleFilter` carries N weighted particles, each a sample path of the SDE
eq. 3 (propagated by :func:`auv_gym.integrators.propagate`, Rößler SRA1 at dt ≤ 0.01 s,
the truth's own scheme), and weights them by each reading's exact likelihood
(:meth:`auv_gym.sensors.Sensor.log_likelihood`, heavy-tailed when the sensor has outliers).
Its belief (``x``, ``P``) is the weighted mean and covariance of the particles.

A plain bootstrap filter collapses at the first precise reading: the prior N(m0, P0) is
20 times wider than the gyro's σ in each of 3 axes, so about one particle in 10⁴ lands
where the likelihood is. Here, whenever weighting by a reading would leave an effective
sample size below ``ess_rescue · N``, the step is replaced by a **regularized, fully
adapted step** (the auxiliary particle filter of Pitt & Shephard 1999 on the kernel-smoothed
prior of Musso, Oudjane & Le Gland 2001):

* the prior particles are smoothed into the Gaussian mixture Σ_j W_j N(c_j, B) with
  Liu–West shrinkage, c_j = a x_j + (1 - a) x̄, B = h² Σ, a² = 1 - h², which keeps the
  prior mean x̄ and covariance Σ exactly; h = (4 / (N (d + 2)))^{1/(d + 4)} (Silverman),
  which goes to 0 as N grows, so the step is exact in the limit;
* for the linear reading z = H x + v, each mixture component has a closed-form posterior:
  parents are drawn with probability ∝ W_j p(z | c_j) (the predictive N(z; H c_j,
  H B Hᵀ + R_c), per noise component c when the sensor has outliers) and each child is
  drawn from its parent's Gaussian posterior; the children carry equal weights.

Otherwise the reading reweights the particles, and when the effective sample size falls
below ``ess_resample · N`` they are resampled (systematic) and jittered with the same
Liu–West kernel at a small ``jitter`` (mean and covariance kept).

The default ``ess_rescue = 0.5`` (= ``ess_resample``: every reading that would need a
resample takes the rescue step) is measured: in ``tumble`` (no gyro, ω prior σ 0.3 rad/s,
10 runs of 10 s) the PF with 1000 particles and the RBPF with 300 had ANEES ≈ 10³ at the
former 0.1 (a plain resample with a small jitter leaves ω, nearly a static parameter
there, to a few distinct values) and 6.4 and 6.0 (inside the 95% bounds) at 0.5. In
``dvl-outliers`` (50 runs, RBPF 300) 0.1 and 0.5 are both consistent (ANEES 6.31, 6.10);
at N = 100 one run of that scenario fails for both particle filters (README).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.base import Estimator
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


def normalized(logw: Array) -> Array:
    """Weights from log-weights (normalized to sum 1)."""
    w = np.exp(logw - np.max(logw))
    return w / w.sum()


def ess(w: Array) -> float:
    """Effective sample size 1 / Σ w² of normalized weights."""
    return float(1.0 / np.sum(w * w))


def systematic_resample(w: Array, rng: np.random.Generator, n: int | None = None
                        ) -> npt.NDArray[np.int64]:
    """Indices of a systematic resample of normalized weights ``w`` (``n`` draws)."""
    n = w.size if n is None else n
    u = (rng.random() + np.arange(n)) / n
    c = np.cumsum(w)
    c[-1] = 1.0
    return np.searchsorted(c, u).astype(np.int64)


def weighted_moments(X: Array, w: Array) -> tuple[Array, Array]:
    """Weighted mean and covariance of rows of ``X`` (weights normalized)."""
    m = w @ X
    d = X - m
    return m, (d * w[:, None]).T @ d


def silverman_h(n: int, d: int) -> float:
    """Gaussian-kernel bandwidth factor (4 / (n (d + 2)))^{1/(d + 4)}."""
    return float((4.0 / (n * (d + 2))) ** (1.0 / (d + 4)))


def _chol_psd(S: Array) -> Array:
    """A square root L (L Lᵀ = S) of a symmetric PSD matrix, batched (..., d, d)."""
    S = 0.5 * (S + np.swapaxes(S, -1, -2))
    lam, V = np.linalg.eigh(S)
    return V * np.sqrt(np.clip(lam, 0.0, None))[..., None, :]


def noise_components(sensor: Sensor) -> list[tuple[float, Array]]:
    """(probability, covariance) of the sensor noise's Gaussian components."""
    comps = [(1.0 - sensor.outlier_prob, sensor.R_inlier)]
    if sensor.outlier_prob > 0:
        comps.append((sensor.outlier_prob, sensor.R_inlier * sensor.outlier_scale**2))
    return comps


def gaussian_logpdf(y: Array, S: Array) -> Array:
    """log N(y; 0, S), batched over leading axes of y (..., d) and S (..., d, d)."""
    d = y.shape[-1]
    S = np.asarray(S)
    if S.ndim == 2:  # one covariance for all: factor it once
        L = np.linalg.cholesky(S)
        u = np.linalg.solve(L, y.reshape(-1, d).T).T.reshape(y.shape)
        logdet = 2.0 * float(np.sum(np.log(np.diag(L))))
    else:
        L = np.linalg.cholesky(np.broadcast_to(S, (*y.shape, d)))
        u = np.linalg.solve(L, y[..., None])[..., 0]
        logdet = 2.0 * np.sum(np.log(np.diagonal(L, axis1=-2, axis2=-1)), axis=-1)
    return -0.5 * (np.sum(u * u, axis=-1) + logdet + d * math.log(2.0 * math.pi))


def regularized_adapted_step(X: Array, w: Array, sensor: Sensor, z: Array,
                             cols: list[int], rng: np.random.Generator
                             ) -> tuple[npt.NDArray[np.int64], Array]:
    """The rescue step (module docstring) on particles ``X`` (N, d) whose columns ``cols``
    the sensor measures. Returns (parent index per child, children (N, d)); the children
    carry equal weights."""
    n, d = X.shape
    h = silverman_h(n, d)
    a = math.sqrt(1.0 - h * h)
    m, Sig = weighted_moments(X, w)
    cen = a * X + (1.0 - a) * m
    B = h * h * Sig
    B_hh = B[np.ix_(cols, cols)]
    y = z - cen[:, cols]
    comps = noise_components(sensor)
    logp = np.stack([math.log(p) + gaussian_logpdf(y, B_hh + Rc) for p, Rc in comps])  # (C, N)
    total = np.logaddexp.reduce(logp, axis=0) if len(comps) > 1 else logp[0]
    parents = systematic_resample(normalized(np.log(np.maximum(w, 1e-300)) + total), rng)
    comp = np.zeros(n, dtype=np.int64)
    if len(comps) > 1:
        pc = np.exp(logp[:, parents] - total[parents])  # (C, N)
        comp = (rng.random(n)[None, :] > np.cumsum(pc, axis=0)).sum(axis=0)
        comp = np.minimum(comp, len(comps) - 1)
    out = np.empty_like(X)
    for c, (_, Rc) in enumerate(comps):
        sel = comp == c
        if not np.any(sel):
            continue
        S = B_hh + Rc
        K = np.linalg.solve(S, B[cols, :]).T  # (d, dim)
        Bpost = B - K @ B[cols, :]
        L = _chol_psd(Bpost)
        par = parents[sel]
        out[sel] = (cen[par] + y[par] @ K.T
                    + rng.standard_normal((int(sel.sum()), d)) @ L.T)
    return parents, out


def liu_west_jitter(X: Array, w_before: Array, idx: npt.NDArray[np.int64], h: float,
                    rng: np.random.Generator) -> Array:
    """Resampled particles X[idx] moved by the Liu–West kernel of bandwidth factor ``h``
    (shrink towards the prior mean by a = √(1 - h²), add N(0, h² Σ)): the mean and
    covariance of the weighted cloud before resampling are kept."""
    if h <= 0:
        return X[idx].copy()
    m, Sig = weighted_moments(X, w_before)
    a = math.sqrt(1.0 - h * h)
    L = _chol_psd(h * h * Sig)
    return a * X[idx] + (1.0 - a) * m + rng.standard_normal((idx.size, X.shape[1])) @ L.T


def predictive_innovation(Hx: Array, w: Array, z: Array, R: Array) -> tuple[Array, Array]:
    """Moment-matched prior innovation of a reading: y = z - E[H x], S = Cov(H x) + R."""
    m, C = weighted_moments(Hx, w)
    return z - m, C + R


@njit(cache=True)
def _drift_into(x: Array, a: Array, f: Array, c: Array) -> None:  # pragma: no cover
    """a = a(x, tau) of eq. 1-2 for one state; f = tau·input_scale, c = inertia terms."""
    a[0] = f[0] + x[1] * x[5] - x[2] * x[4]
    a[1] = f[1] + x[2] * x[3] - x[0] * x[5]
    a[2] = f[2] + x[0] * x[4] - x[1] * x[3]
    a[3] = f[3] + c[0] * x[4] * x[5]
    a[4] = f[4] + c[1] * x[3] * x[5]
    a[5] = f[5] + c[2] * x[3] * x[4]


@njit(cache=True)
def sra1_substeps(X: Array, h: float, normals: Array, g: Array, f: Array,
                  c: Array) -> None:  # pragma: no cover (numba)
    """Rößler SRA1 steps of size ``h`` in place on particles X (N, 6), one step per leading
    index of ``normals`` (S, N, 6, 2): the same scheme and increments as
    :func:`auv_gym.integrators.sra1_step` (ΔW = √h ξ, I10 = ½ h^{3/2} (ξ + ζ/√3)),
    compiled, so a long gap costs microseconds per particle."""
    n_sub, n = normals.shape[0], normals.shape[1]
    sq = math.sqrt(h)
    i10 = 0.5 * h * sq
    r3 = 1.0 / math.sqrt(3.0)
    a1 = np.empty(6)
    a2 = np.empty(6)
    h2 = np.empty(6)
    for s in range(n_sub):
        for i in range(n):
            x = X[i]
            _drift_into(x, a1, f, c)
            for j in range(6):
                xi = normals[s, i, j, 0]
                dI = i10 * (xi + normals[s, i, j, 1] * r3)
                h2[j] = x[j] + 0.75 * h * a1[j] + 1.5 * g[j] * dI / h
            _drift_into(h2, a2, f, c)
            for j in range(6):
                x[j] = x[j] + h * (a1[j] / 3.0 + 2.0 * a2[j] / 3.0) \
                    + g[j] * sq * normals[s, i, j, 0]


def check_particle_options(n_particles: Any, dt: Any, ess_resample: Any, ess_rescue: Any,
                           jitter: Any) -> None:
    """The options the particle filters share (ValueError naming the option)."""
    if isinstance(n_particles, bool) or not isinstance(n_particles, int | np.integer) \
            or n_particles < 10:
        raise ValueError(f"n_particles must be an integer >= 10, got {n_particles!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt}")
    for nm, v in (("ess_resample", ess_resample), ("ess_rescue", ess_rescue),
                  ("jitter", jitter)):
        if not (math.isfinite(v) and 0 <= v < 1):
            raise ValueError(f"{nm} must be in [0, 1), got {v}")


def reweight_or_resample(X: Array, new_logw: Array, ess_resample: float, jitter: float,
                         rng: np.random.Generator
                         ) -> tuple[Array, Array, npt.NDArray[np.int64] | None]:
    """After a reading that did not need the rescue step: keep the new log-weights, or,
    when the effective sample size falls below ``ess_resample · N``, resample
    (systematic) and jitter with the Liu–West kernel (mean and covariance kept).

    Returns (particles, log-weights, the resampled indices or None); the caller moves any
    per-particle data of its own (the RBPF's Kalman filters) by the indices."""
    wn = normalized(new_logw)
    if ess(wn) < ess_resample * X.shape[0]:
        idx = systematic_resample(wn, rng)
        return liu_west_jitter(X, wn, idx, jitter, rng), np.zeros(X.shape[0]), idx
    return X, new_logw - np.max(new_logw), None


class WeightedParticles(Estimator):
    """What the PF and the RBPF share: options, generator, rescue count, reset and the
    redraw after a repaired belief. Subclasses define ``_draw(x0, P0)`` (particles and
    zero log-weights ``logw`` from N(x0, P0)) and ``_moments()`` (``x``, ``P``)."""

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 n_particles: int, dt: float, ess_resample: float, ess_rescue: float,
                 jitter: float, seed: int | None, name: str) -> None:
        super().__init__(params, noise, tau)
        check_particle_options(n_particles, dt, ess_resample, ess_rescue, jitter)
        self.n = int(n_particles)
        self.ess_resample = float(ess_resample)
        self.ess_rescue = float(ess_rescue)
        self.jitter = float(jitter)
        self.rng = np.random.default_rng(seed)
        self.name = name
        self.rescues = 0
        self.logw = np.zeros(self.n)
        self.x = np.zeros(STATE_DIM)
        self.P = np.eye(STATE_DIM)

    def _draw(self, x0: Array, P0: Array) -> None:  # pragma: no cover (abstract)
        raise NotImplementedError

    def _moments(self) -> None:  # pragma: no cover (abstract)
        raise NotImplementedError

    def _needs_rescue(self, new_logw: Array) -> bool:
        return ess(normalized(new_logw)) < self.ess_rescue * self.n

    def _reset(self, x0: Array, P0: Array) -> None:
        self._draw(x0, P0)
        self.rescues = 0
        self._moments()

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        super()._set_belief(x, P, changed)
        if changed:  # repaired or rolled back: the particles must match the belief again
            self._draw(x, P)


class ParticleFilter(WeightedParticles):
    """Particle filter with SDE-propagated particles (module docstring).

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        n_particles: N, >= 10.
        dt: largest SDE step, s (Rößler SRA1, the truth's scheme, compiled).
        ess_resample: resample when the effective sample size falls below this share.
        ess_rescue: use the regularized fully-adapted step when plain weighting would
            leave less than this share.
        jitter: Liu–West bandwidth factor after a plain resample (0: none).
        seed: the estimator's generator (runs of one object continue the stream; the
            benchmark seeds each truth run apart, ``bench.run_seed``).
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 n_particles: int = 2000, dt: float = 0.01,
                 ess_resample: float = 0.5, ess_rescue: float = 0.5, jitter: float = 0.1,
                 seed: int | None = 0, name: str = "pf") -> None:
        super().__init__(params, noise, tau, n_particles, dt, ess_resample, ess_rescue,
                         jitter, seed, name)
        self.sde_dt = float(dt)
        self.g = noise.diag(self.tau, params)
        self._f = self.tau * params.input_scale
        self._c = np.asarray(params.inertia_terms, dtype=np.float64)

    def _moments(self) -> None:
        self.x, self.P = weighted_moments(self.X, normalized(self.logw))

    def _draw(self, x0: Array, P0: Array) -> None:
        L = _chol_psd(P0)
        self.X = x0 + self.rng.standard_normal((self.n, STATE_DIM)) @ L.T
        self.logw = np.zeros(self.n)

    def _predict(self, dt: float) -> None:
        n = max(1, math.ceil(dt / self.sde_dt - 1e-12))
        normals = self.rng.standard_normal((n, self.n, STATE_DIM, 2))
        self.X = np.ascontiguousarray(self.X)
        sra1_substeps(self.X, dt / n, normals, self.g, self._f, self._c)
        self._moments()

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        cols = list(sensor.indices)
        w = normalized(self.logw)
        y, S = predictive_innovation(self.X[:, cols], w, z, sensor.R)
        new = self.logw + sensor.log_likelihood(z - self.X[:, cols])
        if self._needs_rescue(new):
            _, self.X = regularized_adapted_step(self.X, w, sensor, z, cols, self.rng)
            self.logw = np.zeros(self.n)
            self.rescues += 1
        else:
            self.X, self.logw, _ = reweight_or_resample(self.X, new, self.ess_resample,
                                                        self.jitter, self.rng)
        self._moments()
        return y, S
