"""Unscented Kalman filter with a batched process model, and the sigma-point moment ODE.

:class:`BatchedUKF` is a filterpy ``UnscentedKalmanFilter`` on the paper's model:

* **Sigma points.** Merwe's scaled points (filterpy's ``MerweScaledSigmaPoints``, generated
  as one array expression) with α = 1, β = 2, κ = 0 by default: 2n + 1 = 13 points, the
  mean and ±√n times the columns of a Cholesky factor of P; weights
  Wm = (0, 1/12, …), Wc = (2, 1/12, …), all non-negative, so the predicted covariance is
  positive semi-definite by construction; the usual α = 1e-3 gives W0 ≈ -10⁶ and loses
  positive definiteness to round-off.
* **Process model, batched.** filterpy's ``compute_process_sigmas`` calls ``fx(x, dt)`` once
  per sigma point in a Python loop. Here it is overridden: all sigma points go through
  one vectorised RK4 integration of the deterministic drift ``dx/dt = a(x, tau)`` (eq. 2),
  :func:`drift_rk4` on the (13, 6) array; the unscented transform of the predict and the
  update (a reading of state components) are whole-array products instead of filterpy's
  per-point loops, equal to filterpy's to round-off. ``batched=False`` keeps filterpy's
  stock ``predict`` and ``update`` (the per-point ``fx`` loop, the same RK4 per point),
  for the benchmark ``scripts/bench_ukf.py``.
* **Process noise, integrated.** Over an interval Δ the noise enters as
  ``Q = ∫₀^Δ e^{J s} b bᵀ e^{Jᵀ s} ds`` with J = ∂a/∂x at the prior mean (the local
  linearization of the SDE eq. 3), computed exactly for that J by Van Loan's matrix
  exponential (:func:`van_loan`, summed as a series); b bᵀ from
  :func:`auv_gym.noise.diffusion_cov` (additive or force-proportional: it depends on tau
  only). This is the discretization consistent with the SDE to first order in the
  linearization (Q = b bᵀ Δ + O(Δ²)), added to the sigma-point spread of the
  deterministic flow.

**Cubature variant** (``ckf``, :func:`cubature_points`): the same filter with α = 1, β = 0,
κ = 0, so λ = 0 and both centre weights vanish: the 2n points x ± √n L_k (L a Cholesky
factor of P) with weights 1/(2n) are the third-degree spherical-radial cubature rule of
Arasaratnam & Haykin 2009 ("Cubature Kalman filters", IEEE TAC 54(6), eq. 34-35); the
zero-weight centre point changes nothing. It differs from the default UKF only by the
β-term of the covariance, Wc₀ (χ₀ - x̄)(χ₀ - x̄)ᵀ with Wc₀ = 2: the nonlinear flow's shift
of the mean (a test checks that identity).

The update is filterpy's (``P - K S Kᵀ``); the base class symmetrizes and repairs it, and
the sigma points are regenerated from the posterior after every update, so two sensors
that fire at the same instant are fused sequentially and correctly.

The module also has the *continuous* sigma-point moment equations
(:func:`sigma_point_moment_rhs`): dm/dt = Σ Wᵢ a(χᵢ), dP/dt = Σ Wᵢ [(χᵢ - m) a(χᵢ)ᵀ + a(χᵢ)
(χᵢ - m)ᵀ] + b bᵀ. For a symmetric rule exact to degree 3 and the quadratic drift of
eq. 2 they coincide with eq. 5a/5b (E a(x) needs moments up to 2; E (x - m) a(x)ᵀ needs
moments up to 3, whose odd central ones vanish): a cross-check of the moment predictor.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numba import njit

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, drift, jacobian
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.safety import potrf
from auv_gym.noise import NoiseModel, diffusion_cov
from auv_gym.sensors import Sensor


def drift_rk4(x: npt.ArrayLike, tau: npt.ArrayLike, params: VehicleParams, duration: float,
              max_step: float = 0.02) -> Array:
    """Integrate the noise-free flow dx/dt = a(x, tau) (eq. 2) over ``duration`` by RK4.

    ``ceil(duration / max_step)`` equal classical RK4 steps; vectorised over any leading
    axes of ``x`` (shape (..., 6)), so a whole set of sigma points is one call.
    """
    x = np.asarray(x, dtype=np.float64)
    if duration <= 0.0:
        return x.copy()
    n = max(1, math.ceil(duration / max_step - 1e-12))
    h = duration / n
    for _ in range(n):
        k1 = drift(x, tau, params)
        k2 = drift(x + 0.5 * h * k1, tau, params)
        k3 = drift(x + 0.5 * h * k2, tau, params)
        k4 = drift(x + h * k3, tau, params)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def van_loan(J: npt.ArrayLike, Qc: npt.ArrayLike, dt: float) -> tuple[Array, Array]:
    """Discretize dx = J x dt + b dB over ``dt``: Φ = e^{J dt} and
    Q = ∫₀^dt e^{J s} Qc e^{Jᵀ s} ds, Qc = b bᵀ (Van Loan 1978, "Computing integrals
    involving the matrix exponential").

    Van Loan's block formula exp([[-J, Qc], [0, Jᵀ]] dt) = [[·, G12], [0, G22]], Φ = G22ᵀ,
    Q = Φ G12 is evaluated here through its Taylor series, which needs only 6×6 products:
    with F(s) = e^{J s} Qc e^{Jᵀ s}, F' = J F + F Jᵀ, so

        Q(h) = Σ_{k≥0} h^{k+1}/(k+1)! L^k(Qc),   L(X) = J X + X Jᵀ,   Φ(h) = Σ (J h)^k/k!,

    summed to round-off for h with ‖J‖₁ h ≤ 1/4, then doubled exactly s times,
    Q(2h) = Φ(h) Q(h) Φ(h)ᵀ + Q(h), Φ(2h) = Φ(h)². (scipy's ``expm`` of the 12×12 block
    gives the same numbers, see the tests, but costs more and is slowed badly by BLAS
    threads on a loaded machine.)
    """
    Phi, Q = _van_loan(J, Qc, dt, with_phi=True)
    assert Phi is not None
    return Phi, Q


def process_noise(J: npt.ArrayLike, Qc: npt.ArrayLike, dt: float) -> Array:
    """Q of :func:`van_loan` alone (Φ is then only formed if doubling needs it)."""
    return _van_loan(J, Qc, dt, with_phi=False)[1]


@njit(cache=True)
def _van_loan_kernel(J: Array, Qc: Array, dt: float,
                     with_phi: bool) -> tuple[Array, Array]:  # pragma: no cover (numba)
    """Van Loan's Φ and Q by the series and doubling of :func:`van_loan`, compiled (one
    call: this is most of the shared cost of a UKF predict).

    ‖J‖₁ dt picks the doubling count s (‖J‖₁ h ≤ 1/4 for h = dt/2ˢ); the terms of the
    series shrink like (‖J‖₁ h)^k / k! relative to the first (≈ the sum), so it stops once
    they fall below the unit round-off 2⁻⁵³, where adding them no longer changes the sum.
    Φ is only formed if asked for or if doubling needs it (else the identity is returned).
    """
    n = J.shape[0]
    norm = 0.0
    for j in range(n):
        col = 0.0
        for i in range(n):
            col += abs(J[i, j])
        norm = max(norm, col)
    norm *= dt
    if not math.isfinite(norm):  # a non-finite J: NaN out, the estimator rolls back
        nan = np.full((n, n), np.nan)
        return nan, nan.copy()
    s = 0
    if norm > 0.25:
        s = max(0, int(math.ceil(math.log2(norm / 0.25))))  # noqa: RUF046 (numba types)
    h = dt / 2.0**s
    Jh = J * h
    a = norm / 2.0**s
    n_terms, size = 1, 1.0
    while size > 2.0**-53 and n_terms < 30:
        n_terms += 1
        size *= a / n_terms
    # Q(h) = Σ_{k≥0} h^{k+1}/(k+1)! L^k(Qc), L(X) = J X + X Jᵀ (X_k = h L(X_{k-1})/(k+1)).
    X = Qc * h
    Q = X.copy()
    for k in range(1, n_terms + 1):
        JX = Jh @ X
        X = (JX + JX.T) * (1.0 / (k + 1))
        Q = Q + X
    Phi = np.eye(n)
    if with_phi or s > 0:  # Φ(h) = Σ (J h)^k / k!
        term = np.eye(n)
        for k in range(1, n_terms + 1):
            term = (term @ Jh) * (1.0 / k)
            Phi = Phi + term
    for _ in range(s):  # Q(2h) = Φ(h) Q(h) Φ(h)ᵀ + Q(h), Φ(2h) = Φ(h)²
        Q = Phi @ Q @ np.ascontiguousarray(Phi.T) + Q
        Phi = Phi @ Phi
    return Phi, 0.5 * (Q + Q.T)


def _van_loan(J: npt.ArrayLike, Qc: npt.ArrayLike, dt: float,
              with_phi: bool) -> tuple[Array | None, Array]:
    J = np.ascontiguousarray(J, dtype=np.float64)
    Qc = np.ascontiguousarray(Qc, dtype=np.float64)
    dt = float(dt)
    if not (math.isfinite(dt) and dt >= 0):
        raise ValueError(f"dt must be finite and >= 0, got {dt}")
    Phi, Q = _van_loan_kernel(J, Qc, dt, with_phi)
    return (Phi if with_phi else None), Q


class VectorMerwePoints(MerweScaledSigmaPoints):
    """filterpy's Merwe scaled sigma points, generated without the per-dimension loop.

    Same points and weights as ``MerweScaledSigmaPoints.sigma_points`` (rows of the upper
    Cholesky factor U of (λ + n) P, χ = x, x + U_k, x - U_k), as one array expression.
    """

    def sigma_points(self, x, P):  # type: ignore[no-untyped-def]
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.size != self.n:
            raise ValueError(f"expected size(x) {self.n}, but size is {x.size}")
        n = self.n
        lam = self.alpha**2 * (n + self.kappa) - n
        # LAPACK's Cholesky (the routine numpy.linalg.cholesky calls) without numpy's
        # per-call wrapping: the lower factor L, U = Lᵀ.
        L, info = potrf()((lam + n) * np.atleast_2d(P), lower=1, clean=1)
        if info != 0:
            raise np.linalg.LinAlgError("sigma points: P is not positive definite")
        U = L.T
        out = np.empty((2 * n + 1, n))
        out[0] = x
        np.add(x, U, out=out[1:n + 1])
        np.subtract(x, U, out=out[n + 1:])
        return out


def merwe_points(alpha: float = 1.0, beta: float = 2.0,
                 kappa: float = 0.0) -> VectorMerwePoints:
    """Merwe scaled sigma points for the 6-D state (defaults: see module)."""
    return VectorMerwePoints(STATE_DIM, alpha=alpha, beta=beta, kappa=kappa)


def cubature_points() -> VectorMerwePoints:
    """The third-degree cubature rule of the CKF (module docstring) as filterpy sigma
    points: Merwe's with α = 1, β = 0, κ = 0 (centre weight 0, the others 1/(2n))."""
    return merwe_points(alpha=1.0, beta=0.0, kappa=0.0)


def sigma_point_moment_rhs(mean: npt.ArrayLike, P: npt.ArrayLike, tau: npt.ArrayLike,
                           params: VehicleParams, noise: NoiseModel,
                           points: MerweScaledSigmaPoints | None = None
                           ) -> tuple[Array, Array]:
    """Moment equations with expectations taken by a sigma-point rule.

    dm/dt = Σᵢ Wmᵢ a(χᵢ),   dP/dt = Σᵢ Wmᵢ [(χᵢ - m) a(χᵢ)ᵀ + a(χᵢ) (χᵢ - m)ᵀ] + b bᵀ,

    χᵢ the points of ``points`` (default :func:`merwe_points`) for N(m, P). (The centre
    point has χ₀ - m = 0, so Wc's β-correction would not change dP/dt.) For a rule exact
    to degree 3 these equal eq. 5a/5b for the quadratic drift.
    """
    pts = merwe_points() if points is None else points
    mean = np.asarray(mean, dtype=np.float64)
    chi = pts.sigma_points(mean, np.asarray(P, dtype=np.float64))
    a = drift(chi, tau, params)
    W = np.asarray(pts.Wm)
    dm = W @ a
    d = chi - mean
    C = (d * W[:, None]).T @ a
    return dm, C + C.T + diffusion_cov(noise, tau, params)


def propagate_sigma_moments(mean: npt.ArrayLike, P: npt.ArrayLike, tau: npt.ArrayLike,
                            duration: float, params: VehicleParams, noise: NoiseModel,
                            points: MerweScaledSigmaPoints | None = None,
                            n_steps: int = 100) -> tuple[Array, Array]:
    """Integrate :func:`sigma_point_moment_rhs` over ``duration`` by ``n_steps`` RK4 steps."""
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    m = np.asarray(mean, dtype=np.float64).copy()
    S = np.asarray(P, dtype=np.float64).copy()
    h = float(duration) / n_steps

    def f(m_: Array, S_: Array) -> tuple[Array, Array]:
        return sigma_point_moment_rhs(m_, 0.5 * (S_ + S_.T), tau, params, noise, points)

    for _ in range(n_steps):
        k1 = f(m, S)
        k2 = f(m + 0.5 * h * k1[0], S + 0.5 * h * k1[1])
        k3 = f(m + 0.5 * h * k2[0], S + 0.5 * h * k2[1])
        k4 = f(m + h * k3[0], S + h * k3[1])
        m = m + (h / 6.0) * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        S = S + (h / 6.0) * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return m, 0.5 * (S + S.T)


class BatchedUKF(Estimator, UnscentedKalmanFilter):
    """filterpy ``UnscentedKalmanFilter`` with all sigma points propagated in one call.

    Args:
        params: the vehicle.
        noise: the diffusion model.
        tau: constant forces and moments, shape (6,).
        alpha, beta, kappa: Merwe scaled sigma-point parameters.
        max_step: largest RK4 step of the sigma-point flow, s.
        batched: True: one vectorised RK4 call for all sigma points, the unscented
            transforms as array products; False: filterpy's stock ``predict`` (its
            per-sigma-point ``fx`` loop, same RK4, same Q) and ``update``, for benchmarking.
        name: report label.
    """

    def __init__(self, params: VehicleParams, noise: NoiseModel, tau: npt.ArrayLike,
                 alpha: float = 1.0, beta: float = 2.0, kappa: float = 0.0,
                 max_step: float = 0.02, batched: bool = True, name: str = "ukf") -> None:
        Estimator.__init__(self, params, noise, tau)
        if not (math.isfinite(max_step) and max_step > 0):
            raise ValueError(f"max_step must be finite and > 0, got {max_step}")
        self.max_step = float(max_step)
        self.batched = bool(batched)
        tau_c = self.tau

        def fx(x: Array, dt: float) -> Array:
            return drift_rk4(x, tau_c, params, dt, self.max_step)

        def hx(x: Array) -> Array:  # replaced per update by the sensor's own
            return x[:3]

        UnscentedKalmanFilter.__init__(self, dim_x=STATE_DIM, dim_z=3, dt=0.02, hx=hx,
                                       fx=fx, points=merwe_points(alpha, beta, kappa))
        self.name = name
        #: Wc as a column: the batched unscented transform's weighting of the residuals.
        self._Wc_col = np.asarray(self.Wc, dtype=np.float64)[:, None]
        self._stale_sigmas = True

    def compute_process_sigmas(self, dt, fx=None, **fx_args):  # type: ignore[no-untyped-def]
        """Sigma points of N(x, P) through the flow over ``dt``: one batched RK4 call."""
        #: (prior points or None, their images under the flow) of the last predict: the
        #: augmented filter's statistical linear regression (auv_gym.estimators.augmented).
        if not self.batched:
            UnscentedKalmanFilter.compute_process_sigmas(self, dt, fx, **fx_args)
            self.flow_points = (None, self.sigmas_f)
            return None
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f = drift_rk4(sigmas, self.tau, self.params, dt, self.max_step)
        self.flow_points = (sigmas, self.sigmas_f)
        return None

    def predict(self, dt=None, UT=None, fx=None, **fx_args):  # type: ignore[no-untyped-def]
        """filterpy's ``predict``; batched, as a few array operations (same numbers).

        The stock path (``batched=False``) and any call with its own ``UT`` or ``fx`` run
        filterpy's ``UnscentedKalmanFilter.predict`` unchanged. The batched path computes
        the same unscented transform (x = Σ Wmᵢ χᵢ, P = Σ Wcᵢ (χᵢ - x)(χᵢ - x)ᵀ + Q, the
        products in filterpy's order, so the prior is bitwise filterpy's) and skips
        filterpy's regeneration of the sigma points from the prior: they are drawn from
        the current belief when an update needs them (:meth:`_update`), so consecutive
        predicts (the 50 Hz gyro schedule between DVL readings) factor P once each.
        """
        if not self.batched or UT is not None or fx is not None or fx_args:
            UnscentedKalmanFilter.predict(self, dt, UT, fx, **fx_args)
            self._stale_sigmas = False
            return
        self.compute_process_sigmas(self._dt if dt is None else dt)
        sf = self.sigmas_f
        x = np.dot(self.Wm, sf)
        d = sf - x
        P = np.dot(d.T, self._Wc_col * d)
        P += self.Q
        self.x, self.P = x, P
        self.x_prior, self.P_prior = x.copy(), P.copy()
        self._stale_sigmas = True

    def _reset(self, x0: Array, P0: Array) -> None:
        self.x, self.P = x0, P0
        self.x_prior, self.P_prior = x0.copy(), P0.copy()
        self.x_post, self.P_post = x0.copy(), P0.copy()
        self._stale_sigmas = True

    def _predict(self, dt: float) -> None:
        """Q by Van Loan at the prior mean, then filterpy's predict (batched sigma flow)."""
        self.Q = process_noise(jacobian(self.x, self.params), self.Qc, dt)
        self.predict(dt=dt)

    def _update(self, sensor: Sensor, z: Array) -> tuple[Array, Array]:
        idx = list(sensor.indices)
        self._dim_z = sensor.dim
        if self._stale_sigmas:  # the points of the current belief (see predict)
            self.sigmas_f = self.points_fn.sigma_points(self.x, self.P)
        if self.batched:
            self._linear_update(z, idx, sensor.R)
        else:
            UnscentedKalmanFilter.update(self, z, R=sensor.R, hx=lambda s: s[idx])
        self._stale_sigmas = True
        return np.asarray(self.y, dtype=np.float64), np.asarray(self.S, dtype=np.float64)

    def _linear_update(self, z: Array, idx: list[int], R: Array) -> None:
        """filterpy's ``update`` for a reading of the state components ``idx``, batched.

        The same equations as ``UnscentedKalmanFilter.update`` (its unscented transform of
        the points' images, zp = Σ Wmᵢ hᵢ, S = Σ Wcᵢ (hᵢ - zp)(hᵢ - zp)ᵀ + R, the cross
        covariance Pxz = Σ Wcᵢ (χᵢ - x)(hᵢ - zp)ᵀ, K = Pxz S⁻¹, x + K (z - zp),
        P - K S Kᵀ) as whole-array products instead of its per-point loops of ``hx`` and
        outer products: equal to round-off (a test), and filterpy's attributes (``y``,
        ``S``, ``SI``, ``K``, ``sigmas_h``, ``x_post``, ``P_post``) are set as it sets them.
        """
        sf = self.sigmas_f
        sh = sf[:, idx]
        zp = np.dot(self.Wm, sh)
        dz = sh - zp
        wdz = self._Wc_col * dz
        S = np.dot(dz.T, wdz)
        S += R
        SI = np.linalg.inv(S)
        Pxz = np.dot((sf - self.x).T, wdz)
        K = np.dot(Pxz, SI)
        y = z - zp
        self.sigmas_h, self.S, self.SI, self.K, self.y = sh, S, SI, K, y
        self.x = self.x + np.dot(K, y)
        self.P = self.P - np.dot(K, np.dot(S, K.T))
        self.z = z.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()
        self._log_likelihood = self._likelihood = self._mahalanobis = None

    def _set_belief(self, x: Array, P: Array, changed: bool) -> None:
        super()._set_belief(x, P, changed)
        # After an update (or a repair) the sigma points must be those of the current
        # belief, for a second update at the same instant: :meth:`_update` draws them
        # again when they are stale (filterpy's stock predict has already regenerated
        # them from its prior).
        if changed:
            self._stale_sigmas = True
