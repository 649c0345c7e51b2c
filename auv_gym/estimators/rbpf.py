"""Rao-Blackwellised particle filter: particles on ω, one Kalman filter per particle for v.

The structure of SPEC §8: the angular velocity is a closed 3-D SDE,
``dω = c(ω) dt + g_ω dB_ω`` (free rigid body plus noise, eq. 1-3), and given the ω path
the linear velocity is linear-Gaussian, ``dv = (F/m - ω × v) dt + g_v dB_v`` with B_v
independent of B_ω. So the posterior is a mixture over ω paths of Gaussians in v: each
particle carries an ω and the exact Kalman filter of v given its path (mean and 3×3
covariance). Readings of ω (gyro) weight the particles by their likelihood; readings of v
(DVL) update every particle's Kalman filter and weight it by the filter's marginal
likelihood N(z; H m_v, H P_v Hᵀ + R). With outliers (a two-component noise), the
component of each reading is sampled per particle from its posterior probability, so each
particle's v stays Gaussian (the indicator joins the particle). The filter is exact as
the particles grow, up to the time discretization: with enough particles it is the
benchmark's reference posterior.

Between readings, per substep h ≤ ``dt``: ω by the stochastic Heun scheme (strong order
1 for additive noise), v's Kalman filter by the exact flow of the frozen-rate rotation at
the midpoint ω̄: Φ = exp(-[ω̄]× h) (Rodrigues), m_v ← Φ m_v + Φ_{h/2} (F/m) h,
P_v ← Φ P_v Φᵀ + Φ_{h/2} diag(g_v²) Φ_{h/2}ᵀ h.

Weighting, resampling and jitter are those of :mod:`auv_gym.estimators.particle` (on ω; a
resampled or jittered particle keeps its parent's Kalman filter for v). The belief (``x``,
``P``) is the mixture's mean and covariance.

Two rescue steps keep a precise reading from collapsing the weights (whenever plain
weighting would leave an effective sample size below ``ess_rescue · N``); both are the
regularized, fully adapted step of :func:`~auv_gym.estimators.particle.
regularized_adapted_step` (Pitt & Shephard 1999 on the kernel-smoothed prior of Musso,
Oudjane & Le Gland 2001), exact as N grows:

* a gyro reading: on the ω particles (a rescued particle keeps its parent's v filter);
* a DVL reading (:meth:`RaoBlackwellizedPF._rescue_velocity`): on the **joint** (m_v, ω)
  cloud, each particle's Kalman mean of v and its ω. With Liu–West shrinkage the prior is
  the mixture Σ_j W_j N((m_v, ω); c_j, B) × N(v; m_v, P_v,j), B = h² Σ (Σ the particles'
  weighted covariance of (m_v, ω), c_j = a (m_v,j, ω_j) + (1 - a) mean, a² = 1 - h²),
  which keeps the mixture's mean and covariance. For z = H v + r every component is
  linear-Gaussian: parents are drawn ∝ W_j N(z; H c_v,j, H (B_vv + P_v,j) Hᵀ + R_c), the
  kernel offset u = (u_v, u_ω) from its Gaussian posterior given z, then the child's
  Kalman filter of v from N(c_v,j + u_v, P_v,j) updated by z. So a DVL reading moves ω
  as well, through the particles' own (m_v, ω) covariance: the rotation of v by an
  uncertain ω, where the weights of a long gap or a wide ω prior degenerate.

Without a rescue for v readings (before this step) the RBPF collapsed in ``tumble`` and
``dvl-gaps`` (README: ANEES 10⁴ and 10¹⁰); it is a valid reference posterior only where its
own NEES is consistent, which the benchmark reports.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.estimators.particle import (
    WeightedParticles,
    _chol_psd,
    gaussian_logpdf,
    noise_components,
    normalized,
    predictive_innovation,
    regularized_adapted_step,
    reweight_or_resample,
    silverman_h,
    systematic_resample,
    weighted_moments,
)
from auv_gym.noise import NoiseModel
from auv_gym.sensors import Sensor


def rotation(a: Array) -> Array:
    """exp([a]×) for rotation vectors a (..., 3) (Rodrigues), shape (..., 3, 3)."""
    th2 = np.sum(a * a, axis=-1)
    th = np.sqrt(th2)
    small = th2 < 1e-12
    safe = np.where(small, 1.0, th)
    s = np.where(small, 1.0 - th2 / 6.0, np.sin(safe) / safe)
    c = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(safe)) / np.where(small, 1.0, th2))
    K = np.zeros((*a.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -a[..., 2], a[..., 1]
    K[..., 1, 0], K[..., 1, 2] = a[..., 2], -a[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -a[..., 1], a[..., 0]
    return np.eye(3) + s[..., None, None] * K + c[..., None, None] * (K @ K)


@njit(cache=True)
def _rot(ax: float, ay: float, az: float, R: Array) -> None:  # pragma: no cover (numba)
    """R = exp([a]×) (Rodrigues) for one rotation vector, written into R (3, 3)."""
    th2 = ax * ax + ay * ay + az * az
    if th2 < 1e-12:
        s = 1.0 - th2 / 6.0
        c = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        s = math.sin(th) / th
        c = (1.0 - math.cos(th)) / th2
    # K = [a]×, K² = a aᵀ - |a|² I
    R[0, 0] = 1.0 + c * (ax * ax - th2)
    R[1, 1] = 1.0 + c * (ay * ay - th2)
    R[2, 2] = 1.0 + c * (az * az - th2)
    R[0, 1] = -s * az + c * ax * ay
    R[1, 0] = s * az + c * ax * ay
    R[0, 2] = s * ay + c * ax * az
    R[2, 0] = -s * ay + c * ax * az
    R[1, 2] = -s * ax + c * ay * az
    R[2, 1] = s * ax + c * ay * az


@njit(cache=True)
def _substeps(w: Array, mv: Array, Pv: Array, h: float, normals: Array, gw: Array,
              qv: Array, fm: Array, cw: Array, k: Array) -> None:  # pragma: no cover (numba)
    """The predict of :class:`RaoBlackwellizedPF` in place: ``normals`` (S, N, 3) standard
    normals for S substeps of ``h`` (module docstring: stochastic Heun for ω, the
    frozen-rate rotation at the midpoint for each particle's Kalman filter of v)."""
    n_sub, n = normals.shape[0], normals.shape[1]
    sq = math.sqrt(h)
    Phi = np.empty((3, 3))
    Phi2 = np.empty((3, 3))
    T = np.empty((3, 3))
    c0 = np.empty(3)
    wp = np.empty(3)
    wn = np.empty(3)
    m_old = np.empty(3)
    for s in range(n_sub):
        for i in range(n):
            dW0 = normals[s, i, 0] * gw[0] * sq
            dW1 = normals[s, i, 1] * gw[1] * sq
            dW2 = normals[s, i, 2] * gw[2] * sq
            w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
            c0[0] = cw[0] + k[0] * w1 * w2
            c0[1] = cw[1] + k[1] * w0 * w2
            c0[2] = cw[2] + k[2] * w0 * w1
            wp[0] = w0 + c0[0] * h + dW0
            wp[1] = w1 + c0[1] * h + dW1
            wp[2] = w2 + c0[2] * h + dW2
            wn[0] = w0 + 0.5 * (c0[0] + cw[0] + k[0] * wp[1] * wp[2]) * h + dW0
            wn[1] = w1 + 0.5 * (c0[1] + cw[1] + k[1] * wp[0] * wp[2]) * h + dW1
            wn[2] = w2 + 0.5 * (c0[2] + cw[2] + k[2] * wp[0] * wp[1]) * h + dW2
            mx = 0.5 * (w0 + wn[0])
            my = 0.5 * (w1 + wn[1])
            mz = 0.5 * (w2 + wn[2])
            _rot(-mx * h, -my * h, -mz * h, Phi)
            _rot(-0.5 * mx * h, -0.5 * my * h, -0.5 * mz * h, Phi2)
            for a in range(3):
                m_old[a] = mv[i, a]
            for a in range(3):
                acc = 0.0
                f = 0.0
                for b in range(3):
                    acc += Phi[a, b] * m_old[b]
                    f += Phi2[a, b] * fm[b]
                mv[i, a] = acc + f * h
            # T = Phi Pv
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for c in range(3):
                        acc += Phi[a, c] * Pv[i, c, b]
                    T[a, b] = acc
            for a in range(3):
                for b in range(a, 3):
                    acc = 0.0
                    q = 0.0
                    for c in range(3):
                        acc += T[a, c] * Phi[b, c]
                        q += Phi2[a, c] * qv[c] * Phi2[b, c]
                    Pv[i, a, b] = acc + q * h
                    Pv[i, b, a] = acc + q * h
            w[i, 0], w[i, 1], w[i, 2] = wn[0], wn[1], wn[2]


class RaoBlackwellizedPF(WeightedParticles):
    """RBPF on the paper's model (module docstring).

    Args:
        params: the vehicle.
        noise: the diffusion model (constant b under constant tau).
        tau: constant forces and moments, shape (6,).
        n_particles: N, >= 10.
        dt: largest substep, s.
        ess_resample, ess_rescue, jitter: as in
            :class:`~auv_gym.estimators.particle.ParticleFilter` (the rescue covers gyro
            and DVL readings).
        seed: the estimator's generator (runs of one object continue the stream; the
            benchmark seeds each truth run apart, ``bench.run_seed``).
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 n_particles: int = 1000, dt: float = 0.01, ess_resample: float = 0.5,
                 ess_rescue: float = 0.5, jitter: float = 0.1, seed: int | None = 0,
                 name: str = "rbpf") -> None:
        super().__init__(params, noise, tau, n_particles, dt, ess_resample, ess_rescue,
                         jitter, seed, name)
        self.sub_dt = float(dt)
        g = noise.diag(self.tau, params)
        self.qv = np.square(g[:3])
        self.gw = g[3:].copy()
        p = params
        self.fm = self.tau[:3] / p.mass
        self.cw = self.tau[3:] / np.array([p.Ix, p.Iy, p.Iz])
        self.k = np.array([(p.Iy - p.Iz) / p.Ix, (p.Iz - p.Ix) / p.Iy, (p.Ix - p.Iy) / p.Iz])

    # -- model -------------------------------------------------------------------------
    def _c(self, w: Array) -> Array:
        """Rotational drift c(ω) of eq. 1 (SPEC §8), batched (N, 3)."""
        out = np.empty_like(w)
        out[:, 0] = self.cw[0] + self.k[0] * w[:, 1] * w[:, 2]
        out[:, 1] = self.cw[1] + self.k[1] * w[:, 0] * w[:, 2]
        out[:, 2] = self.cw[2] + self.k[2] * w[:, 0] * w[:, 1]
        return out

    # -- belief ------------------------------------------------------------------------
    def _moments(self) -> None:
        w = normalized(self.logw)
        mw = w @ self.w
        mv = w @ self.mv
        dw = self.w - mw
        dv = self.mv - mv
        P = np.empty((STATE_DIM, STATE_DIM))
        P[3:, 3:] = (dw * w[:, None]).T @ dw
        P[:3, :3] = np.einsum("n,nij->ij", w, self.Pv) + (dv * w[:, None]).T @ dv
        P[:3, 3:] = (dv * w[:, None]).T @ dw
        P[3:, :3] = P[:3, 3:].T
        self.x = np.concatenate([mv, mw])
        self.P = 0.5 * (P + P.T)

    def _draw(self, x0: Array, P0: Array) -> None:
        """ω ~ N(m_ω, P_ωω); v | ω Gaussian (SPEC §8's initial fields)."""
        Pww, Pvw, Pvv = P0[3:, 3:], P0[:3, 3:], P0[:3, :3]
        self.w = x0[3:] + self.rng.standard_normal((self.n, 3)) @ _chol_psd(Pww).T
        G = np.linalg.lstsq(Pww, Pvw.T, rcond=None)[0].T  # P_vω P_ωω⁻¹
        self.mv = x0[:3] + (self.w - x0[3:]) @ G.T
        Pc = Pvv - G @ Pvw.T
        Pc = 0.5 * (Pc + Pc.T) + 1e-18 * np.eye(3)
        self.Pv = np.broadcast_to(Pc, (self.n, 3, 3)).copy()
        self.logw = np.zeros(self.n)

    def _predict(self, dt: float) -> None:
        n = max(1, math.ceil(dt / self.sub_dt - 1e-12))
        normals = self.rng.standard_normal((n, self.n, 3))
        self.w = np.ascontiguousarray(self.w)
        self.mv = np.ascontiguousarray(self.mv)
        self.Pv = np.ascontiguousarray(self.Pv)
        _substeps(self.w, self.mv, self.Pv, dt / n, normals, self.gw, self.qv, self.fm,
                  self.cw, self.k)
        self._moments()

    # -- updates -----------------------------------------------------------------------
    def _reweight(self, new_logw: Array) -> None:
        self.w, self.logw, idx = reweight_or_resample(self.w, new_logw, self.ess_resample,
                                                      self.jitter, self.rng)
        if idx is not None:
            self.mv, self.Pv = self.mv[idx], self.Pv[idx]

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        idx = list(sensor.indices)
        if all(i >= 3 for i in idx):
            return self._update_rate(sensor, z, [i - 3 for i in idx])
        if all(i < 3 for i in idx):
            return self._update_velocity(sensor, z, idx)
        raise ValueError(f"rbpf: sensor {sensor.name!r} mixes linear and angular "
                         "velocities; a reading must see only v or only ω")

    def _update_rate(self, sensor: Sensor, z: Array, cols: list[int]) -> tuple[Array, Array]:
        w = normalized(self.logw)
        y, S = predictive_innovation(self.w[:, cols], w, z, sensor.R)
        new = self.logw + sensor.log_likelihood(z - self.w[:, cols])
        if self._needs_rescue(new):
            parents, self.w = regularized_adapted_step(self.w, w, sensor, z, cols, self.rng)
            self.mv, self.Pv = self.mv[parents], self.Pv[parents]
            self.logw = np.zeros(self.n)
            self.rescues += 1
        else:
            self._reweight(new)
        self._moments()
        return y, S

    def _kalman(self, mv: Array, Pv: Array, z: Array, cols: list[int], R: Array
                ) -> tuple[Array, Array]:
        """Each particle's Kalman update of v (N, 3), (N, 3, 3) by reading z = v[cols] + r,
        r ~ N(0, R[n]) (Joseph form)."""
        S = Pv[:, cols][:, :, cols] + R
        PHt = Pv[:, :, cols]  # (N, 3, d)
        K = np.swapaxes(np.linalg.solve(S, np.swapaxes(PHt, 1, 2)), 1, 2)  # (N, 3, d)
        mv = mv + np.einsum("nij,nj->ni", K, z - mv[:, cols])
        IKH = np.broadcast_to(np.eye(3), (mv.shape[0], 3, 3)).copy()
        IKH[:, :, cols] -= K
        Pv = IKH @ Pv @ np.swapaxes(IKH, 1, 2) + K @ R @ np.swapaxes(K, 1, 2)
        return mv, 0.5 * (Pv + np.swapaxes(Pv, 1, 2))

    def _components(self, logp: Array, total: Array, rows: npt.NDArray[np.int64]
                    ) -> npt.NDArray[np.int64]:
        """The noise component of each reading per particle ``rows``, drawn from its
        posterior probability exp(logp - total) (all 0 for a one-component noise)."""
        if logp.shape[0] == 1:
            return np.zeros(rows.size, dtype=np.int64)
        pc = np.exp(logp[:, rows] - total[rows])
        return np.minimum((self.rng.random(rows.size)[None, :] > np.cumsum(pc, axis=0))
                          .sum(axis=0), logp.shape[0] - 1)

    def _update_velocity(self, sensor: Sensor, z: Array, cols: list[int]
                         ) -> tuple[Array, Array]:
        w = normalized(self.logw)
        hx = self.mv[:, cols]
        Phh = self.Pv[:, cols][:, :, cols]
        mz = w @ hx
        dz = hx - mz
        S_pred = np.einsum("n,nij->ij", w, Phh) + (dz * w[:, None]).T @ dz + sensor.R
        y_pred = z - mz
        comps = noise_components(sensor)
        logp = np.stack([math.log(p) + gaussian_logpdf(z - hx, Phh + Rc) for p, Rc in comps])
        total = np.logaddexp.reduce(logp, axis=0) if len(comps) > 1 else logp[0]
        new = self.logw + total
        if self._needs_rescue(new):
            self._rescue_velocity(sensor, z, cols, w)
            self.rescues += 1
        else:
            comp = self._components(logp, total, np.arange(self.n))
            Rsel = np.stack([Rc for _, Rc in comps])[comp]  # (N, d, d)
            self.mv, self.Pv = self._kalman(self.mv, self.Pv, z, cols, Rsel)
            self._reweight(new)
        self._moments()
        return y_pred, S_pred

    def _rescue_velocity(self, sensor: Sensor, z: Array, cols: list[int], w: Array) -> None:
        """The joint (m_v, ω) rescue step of a DVL reading (module docstring)."""
        n, d = self.n, len(cols)
        h = silverman_h(n, STATE_DIM)
        a = math.sqrt(1.0 - h * h)
        Y = np.concatenate([self.mv, self.w], axis=1)  # (N, 6): v's Kalman means, ω
        m, Sig = weighted_moments(Y, w)
        cen = a * Y + (1.0 - a) * m
        B = h * h * Sig
        Bhh, Bh = B[np.ix_(cols, cols)], B[cols, :]  # (d, d), (d, 6)
        Phh = self.Pv[:, cols][:, :, cols]
        y = z - cen[:, cols]
        comps = noise_components(sensor)
        logp = np.stack([math.log(p) + gaussian_logpdf(y, Bhh + Phh + Rc)
                         for p, Rc in comps])
        total = np.logaddexp.reduce(logp, axis=0) if len(comps) > 1 else logp[0]
        par = systematic_resample(normalized(np.log(np.maximum(w, 1e-300)) + total),
                                  self.rng)
        comp = self._components(logp, total, par)
        Rsel = np.stack([Rc for _, Rc in comps])[comp]  # (N, d, d)
        # Kernel offset u | z, per child: gain B_{:,h} S⁻¹ with S = B_hh + P_v,hh + R.
        S = Bhh + Phh[par] + Rsel
        Ku = np.swapaxes(np.linalg.solve(S, np.broadcast_to(Bh, (n, d, STATE_DIM))), 1, 2)
        u_mean = np.einsum("nij,nj->ni", Ku, y[par])
        u_cov = B - Ku @ Bh
        u = u_mean + np.einsum("nij,nj->ni", _chol_psd(u_cov),
                               self.rng.standard_normal((n, STATE_DIM)))
        c = cen[par] + u
        self.w = np.ascontiguousarray(c[:, 3:])
        self.mv, self.Pv = self._kalman(np.ascontiguousarray(c[:, :3]), self.Pv[par], z,
                                        cols, Rsel)
        self.logw = np.zeros(n)
