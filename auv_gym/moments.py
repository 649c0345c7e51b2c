"""Gaussian-closure moment predictor of the paper (eq. 5–8, SPEC §2).

For the Itô SDE ``dx = a(x, tau) dt + b dB`` (eq. 3) with the quadratic drift of eq. 2
and a diffusion ``b`` that does not depend on the state, the mean ``<x>`` and the
covariance ``P`` obey

    d<x>/dt = a(<x>) + ½ Σ_pq P_pq ∂²a/∂x_p∂x_q              (eq. 5a; written out: eq. 7)
    dP/dt   = J P + P Jᵀ + b bᵀ,   J = ∂a/∂x at <x>           (eq. 5b; diagonal: eq. 8)

Eq. 5a is *exact* for this drift (a is quadratic, so E[a(x)] needs only the first two
moments). Eq. 5b is exact up to the Gaussian closure: d/dt E[x_i x_j] involves third
moments, and the closure sets the third *central* moments to zero (see
:mod:`auv_gym.symbolic`, which derives both equations from the backward operator, eq. A.2,
and checks them against this module).

The paper's errata (SPEC §3) are corrected here:

* erratum 1 — eq. 7's A6 reads ``N/I_x``; it is ``N/I_z`` (the drift, eq. 2, is used
  directly, so A6 = N/Iz + (Ix-Iy)/Iz (<x4><x5> + P45));
* erratum 2 — with diagonal ``b``, ``b bᵀ = diag(g²)``: no mixed diffusion terms
  ``g_i g_j`` (eq. 4, A.3) enter 5b (:func:`auv_gym.noise.diffusion_cov`);
* erratum 3 — eq. 8 lists only the diagonal of 5b; the full symmetric 6×6 ``P``
  (21 unknowns) is propagated here, off-diagonal entries from 5b.

Against the SDE itself (Monte Carlo with 2·10⁴ paths, ``python tests/test_moments.py``),
for the paper's vehicle and x0 with tau = 0: at ``paper-low`` the predictor agrees within
the Monte Carlo standard error up to t = 100 s; at ``paper-high`` up to about 75 s, and at
100 s P22 is 10% low and P33 6% high; at 10× ``paper-high`` the linear-velocity means miss
by about 0.1 standard deviations from t = 50 s and the variances by up to 10% at 100 s.
The cause is the Gaussian closure: the spread of the angular rate integrates into a
random rotation of the velocity of order a radian, which no Gaussian describes.

Forces ``tau`` are held constant over each call. Two integrators:

* :func:`predict` — the reference: scipy's adaptive DOP853 on the 6 + 21 unknowns (mean and
  the upper triangle of P) with tight tolerances (rtol 1e-10, atol 1e-13 by default);
  output symmetric by construction and checked positive semi-definite.
* :func:`propagate_moments` — the cheap step for an EKF's predict between measurements:
  classical RK4 compiled with numba (a few microseconds per step), batch-capable, with
  the step size chosen from the state so that ``h·ρ ≤ 0.05`` (ρ bounds the rates of
  the system); its local relative error is then of order (0.05)⁵/120 ≈ 3e-9 per step
  (the tests check it against :func:`predict`).

The numba RK4 evaluates 5a/5b from term tables read off
:func:`auv_gym.dynamics.hessian` (the drift is quadratic without linear part; kernels in
:mod:`auv_gym._moment_kernels`, imported on first use), :func:`predict` from the Hessian
in numpy (so it never imports numba); the
reference :func:`moment_rhs` uses :func:`~auv_gym.dynamics.drift`,
:func:`~auv_gym.dynamics.jacobian` and :func:`~auv_gym.dynamics.hessian` directly, and
the tests check that the two agree to rounding.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from auv_gym import validation as V
from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, drift, hessian, jacobian
from auv_gym.integrators import check_times
from auv_gym.noise import NoiseModel, diffusion_cov

__all__ = [
    "MomentSolution",
    "moment_rhs",
    "pack",
    "predict",
    "propagate_moments",
    "psd_tolerance",
    "unpack",
]

_IU = np.triu_indices(STATE_DIM)
_DIAG = np.arange(STATE_DIM)
#: 6 mean entries + 21 upper-triangle covariance entries.
N_UNKNOWNS = STATE_DIM + len(_IU[0])


def moment_rhs(
    mean: npt.ArrayLike,
    P: npt.ArrayLike,
    tau: npt.ArrayLike,
    params: VehicleParams,
    noise: NoiseModel,
    second_order: bool = True,
) -> tuple[Array, Array]:
    """Right-hand side of the moment equations 5a/5b (written out: eq. 7 and eq. 8).

    ``dmean = a(mean, tau) + ½ Σ_pq P_pq H_·pq`` (eq. 5a; H the constant Hessian of the
    quadratic drift) and ``dP = J P + P Jᵀ + b bᵀ`` (eq. 5b, J = ∂a/∂x at the mean).
    Errata of SPEC §3 applied: A6 uses N/Iz (the drift of eq. 2 is evaluated, not eq. 7
    as printed); ``b bᵀ = diag(g²)`` without mixed terms; all 21 entries of P, not only
    eq. 8's diagonal. The ½ Σ P ∂²(bbᵀ) term of the paper's 5b vanishes: b does not
    depend on the state.

    Args:
        mean: means, shape (..., 6).
        P: covariances, shape (..., 6, 6), symmetric.
        tau: constant forces and moments, broadcastable to mean.
        params: the vehicle.
        noise: the diffusion model (additive or force-proportional).
        second_order: keep the mean correction ½ Σ P_pq ∂²a/∂x_p∂x_q (eq. 5a). ``False``
            drops it (the predict step of a first-order EKF).

    Returns:
        (dmean, dP), shapes (..., 6) and (..., 6, 6); dP is exactly symmetric.
    """
    mean = np.asarray(mean, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    dmean = drift(mean, tau, params)
    if second_order:
        dmean = dmean + 0.5 * np.einsum("ipq,...pq->...i", hessian(params), P)
    JP = jacobian(mean, params) @ P
    dP = JP + np.swapaxes(JP, -1, -2) + diffusion_cov(noise, tau, params)
    return dmean, dP


@lru_cache(maxsize=64)
def _term_tables(params: VehicleParams) -> tuple[Array, Array, Array]:
    """The quadratic drift's terms read off :func:`auv_gym.dynamics.hessian`.

    The drift has no linear part, a_i(x) = tau_i/s_i + Σ_k K[k,i] x_{Pk[k,i]} x_{Qk[k,i]}
    (one "slot" k per term, padded with zero coefficients), so a(x), J(x) and eq. 5a's
    correction ½ Σ H_ipq P_pq = Σ_k K[k,i] P_{Pk,Qk} follow from these tables alone: no
    second transcription of the drift. Returns (Pk, Qk, K), each of shape (slots, 6).
    """
    H = hessian(params)
    rows: list[list[tuple[int, int, float]]] = [[] for _ in range(STATE_DIM)]
    for i, p, q in zip(*np.nonzero(H)):
        if p < q:
            rows[i].append((int(p), int(q), float(H[i, p, q])))
        elif p == q:
            rows[i].append((int(p), int(p), 0.5 * float(H[i, p, p])))
    width = max(1, max(len(r) for r in rows))
    ps = np.zeros((width, STATE_DIM), dtype=np.int64)
    qs = np.zeros((width, STATE_DIM), dtype=np.int64)
    ks = np.zeros((width, STATE_DIM))
    for i, r in enumerate(rows):
        for k, (p, q, v) in enumerate(r):
            ps[k, i], qs[k, i], ks[k, i] = p, q, v
    # Guard the assumption "quadratic, no linear part" against the drift itself.
    x = np.array([[0.3, -0.7, 1.1, -0.2, 0.5, 0.9], [-1.3, 0.4, 0.8, 1.7, -0.6, 0.1]])
    quad = np.zeros_like(x)
    for k in range(width):
        quad += ks[k] * x[:, ps[k]] * x[:, qs[k]]
    want = drift(x, np.zeros(STATE_DIM), params)
    if not np.allclose(quad, want, rtol=1e-13, atol=1e-15):
        raise RuntimeError("the drift is not the quadratic form of its Hessian; the "
                           "moment kernels of auv_gym.moments need updating")
    for arr in (ps, qs, ks):
        arr.flags.writeable = False
    return ps, qs, ks


def _rhs_flat_np(H2: Array, HM: Array, acc: Array, Q: Array, second_order: bool):  # type: ignore[no-untyped-def]
    """The right-hand side of eq. 5a/5b on the 27 unknowns for solve_ivp, in numpy.

    The drift has no linear part, so a(m) = acc + ½ mᵀ H_i m, J = H·m and eq. 5a's
    correction is ½ Σ_pq H_ipq P_pq, with H the constant Hessian
    (:func:`auv_gym.dynamics.hessian`): ``H2`` is H as (6, 36), ``HM`` as (36, 6).
    numpy only, so :func:`predict` (and ``auv-gym predict``) never imports numba.
    """

    def rhs(_t: float, y: Array) -> Array:
        m = y[:STATE_DIM]
        P = np.empty((STATE_DIM, STATE_DIM))
        P[_IU] = y[STATE_DIM:]
        P.T[_IU] = y[STATE_DIM:]
        J = (HM @ m).reshape(STATE_DIM, STATE_DIM)
        dm = acc + 0.5 * (J @ m)
        if second_order:
            dm = dm + 0.5 * (H2 @ P.reshape(-1))
        JP = J @ P
        dP = JP + JP.T + Q
        return np.concatenate([dm, dP[_IU]])

    return rhs


_KERNELS = ("_eval_nb", "_rk4_nb", "_rhs_flat_nb")


def __getattr__(name: str) -> object:
    # The numba kernels live in auv_gym._moment_kernels, imported on first use only.
    if name in _KERNELS:
        from auv_gym import _moment_kernels

        return getattr(_moment_kernels, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def pack(mean: npt.ArrayLike, P: npt.ArrayLike) -> Array:
    """(mean (..., 6), P (..., 6, 6)) → flat (..., 27): mean, then P's upper triangle."""
    mean = np.asarray(mean, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    return np.concatenate([mean, P[..., _IU[0], _IU[1]]], axis=-1)


def unpack(y: npt.ArrayLike) -> tuple[Array, Array]:
    """Inverse of :func:`pack`: flat (..., 27) → (mean (..., 6), symmetric P (..., 6, 6))."""
    y = np.asarray(y, dtype=np.float64)
    mean = y[..., :STATE_DIM]
    P = np.zeros((*y.shape[:-1], STATE_DIM, STATE_DIM))
    P[..., _IU[0], _IU[1]] = y[..., STATE_DIM:]
    P[..., _IU[1], _IU[0]] = y[..., STATE_DIM:]
    return mean, P


def psd_tolerance(P: Array, rtol: float, atol: float) -> Array:
    """Tolerance on the smallest eigenvalue of a computed covariance.

    The ODE solver controls each entry to about ``atol + rtol·|P|``; an eigenvalue of a
    6×6 matrix perturbed entrywise by ε moves by at most 6ε. A safety factor 10 on top.
    """
    scale = np.max(np.abs(P), axis=(-1, -2))
    return 60.0 * (atol + rtol * scale)


@dataclass(frozen=True)
class MomentSolution:
    """Mean and covariance of the state at the requested times (eq. 5–8).

    Attributes:
        times: output times in s, shape (T,).
        mean: E[x](t), shape (T, 6).
        cov: covariance P(t), shape (T, 6, 6), symmetric.
        second_order: whether the mean carried eq. 5a's second-order correction.
        rtol, atol: the tolerances the ODE was solved with.
        nfev: right-hand-side evaluations the solver used.
    """

    times: Array
    mean: Array
    cov: Array
    second_order: bool = True
    rtol: float = 1e-10
    atol: float = 1e-13
    nfev: int = 0

    def min_eigenvalue(self) -> Array:
        """Smallest eigenvalue of P at each time, shape (T,) (≥ -psd_tolerance)."""
        return np.linalg.eigvalsh(self.cov)[:, 0]

    def psd_tolerance(self) -> Array:
        """The tolerance the PSD check allowed at each time, shape (T,)."""
        return psd_tolerance(self.cov, self.rtol, self.atol)

    @property
    def std(self) -> Array:
        """Standard deviations sqrt(diag P), shape (T, 6)."""
        return np.sqrt(np.clip(np.diagonal(self.cov, axis1=-2, axis2=-1), 0.0, None))

    def expected_invariants(self, params: VehicleParams) -> dict[str, Array]:
        """E of the quadratic invariants of SPEC §1 under this mean and covariance.

        ``speed_sq`` = E|v|² = |<v>|² + tr P_vv, ``angmom_sq`` = Σ I_i² (<ω_i>² + P_ωiωi),
        ``energy2`` = Σ I_i (<ω_i>² + P_ωiωi); each shape (T,).
        """
        second = self.mean**2 + np.diagonal(self.cov, axis1=-2, axis2=-1)
        inertia = params.inertia
        return {
            "speed_sq": second[:, :3].sum(axis=-1),
            "angmom_sq": (inertia**2 * second[:, 3:]).sum(axis=-1),
            "energy2": (inertia * second[:, 3:]).sum(axis=-1),
        }


class _TooManySteps(Exception):
    """Internal: the right-hand side was called more than ``max_nfev`` times."""


def _check_state(x: npt.ArrayLike, name: str) -> Array:
    return V.vec6(name, x)


def _check_cov(P: npt.ArrayLike, name: str, batch_shape: tuple[int, ...] = ()) -> Array:
    return V.psd(name, P, STATE_DIM, batch_shape)


def _check_tolerances(rtol: float, atol: float) -> None:
    V.positive("rtol", rtol)
    V.positive("atol", atol)


#: Where the Gaussian closure is known to fail: the angular-rate noise spreads the rotation
#: angle accumulated by time t like θ(t) = (2/3)·g_ω·t^(3/2) (g_ω the largest of g4..g6),
#: and the linear velocities, rotated by that random angle, stop being Gaussian. Measured
#: against Monte Carlo (README, "Where the Gaussian closure holds"): within the standard
#: error up to θ ≈ 0.4 rad (eq. 10 at 75 s), P22/P33 8% off at θ ≈ 0.7 rad (eq. 10 at
#: 100 s). :func:`predict` warns beyond this θ ("far into" that regime).
#: Plug-in point: once the Fokker–Planck closure-error map (issue 11) exists, replace
#: :func:`closure_angle`'s threshold test by the map's error estimate.
CLOSURE_ANGLE_LIMIT = 1.0


class ClosureWarning(UserWarning):
    """The predictor ran far into the regime where the Gaussian closure is known to fail."""


def closure_angle(noise: NoiseModel, tau: npt.ArrayLike, params: VehicleParams,
                  t: float) -> float:
    """θ(t) = (2/3)·max(g4, g5, g6)·t^(3/2), the spread (rad) of the rotation angle that
    the angular-rate noise accumulates by time t (see :data:`CLOSURE_ANGLE_LIMIT`)."""
    g = np.asarray(noise.diag(tau, params), dtype=np.float64)
    t = max(float(t), 0.0)
    return float(2.0 / 3.0 * float(np.max(g[..., 3:])) * t * math.sqrt(t))  # inf, not an
    # OverflowError, for absurd t


#: Right-hand-side evaluations DOP853 needs per revolution of the body at rtol 1e-10
#: (measured: 1529 for the paper's 5.6 revolutions in 100 s), for refusing horizons.
NFEV_PER_REVOLUTION = 300


def _check_horizon(params: VehicleParams, x0: Array, tau: Array, t_end: float,
                   max_nfev: int) -> None:
    """ValueError (naming ``times``) for a horizon that needs more than 100 × max_nfev
    evaluations: the rotation rate is at most (|I ω0| + |τ_rot| t)/min I (|Iω| is conserved
    without moments, SPEC §1), and the solver needs about :data:`NFEV_PER_REVOLUTION` per
    revolution; refused before running instead of giving up after minutes."""
    inertia = params.inertia
    omega = (float(np.linalg.norm(inertia * x0[3:])) + float(np.linalg.norm(tau[3:])) *
             t_end) / float(np.min(inertia))
    need = NFEV_PER_REVOLUTION * omega * t_end / (2.0 * math.pi)
    if need > 100.0 * max_nfev:
        raise ValueError(
            f"times up to {t_end:g} s: the body turns about {omega * t_end / (2 * math.pi):.3g}"
            f" times (|ω| up to {omega:.3g} rad/s), which would take the moment equations "
            f"about {need:.2g} evaluations, far more than max_nfev = {max_nfev}; use a "
            "shorter horizon")


def predict(
    params: VehicleParams,
    noise: NoiseModel,
    x0: npt.ArrayLike,
    tau: npt.ArrayLike,
    times: npt.ArrayLike,
    P0: npt.ArrayLike | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-13,
    second_order: bool = True,
    max_nfev: int = 300_000,
) -> MomentSolution:
    """Solve the moment equations 5a/5b (eq. 7–8, full 6×6 P) from t = 0 to the times.

    The mean starts at ``x0`` and the covariance at ``P0`` (default 0: a known initial
    state, as in the paper's section 4); ``tau`` is constant. The 6 + 21 unknowns (mean
    and P's upper triangle) are integrated with scipy's DOP853 (the system is not stiff:
    J's eigenvalues are of the order of the angular rates), output at ``times`` by its
    dense output. P is symmetric by construction; its positive semi-definiteness (which
    5b preserves exactly: P(t) = Φ P0 Φᵀ + ∫ Φ b bᵀ Φᵀ) is checked at every output time.

    Args:
        params: the vehicle.
        noise: the diffusion model.
        x0: initial mean, shape (6,), finite.
        tau: constant forces and moments, shape (6,).
        times: output times in s, 1-D, finite, >= 0, non-decreasing.
        P0: initial covariance, shape (6, 6), symmetric PSD; default zeros.
        rtol, atol: tolerances of the ODE solver.
        second_order: keep eq. 5a's mean correction (see :func:`moment_rhs`).
        max_nfev: give up (RuntimeError) after this many right-hand-side evaluations,
            rather than run for hours when the rates are huge for the horizon (the step
            count grows like |ω| t).

    Returns:
        The :class:`MomentSolution`.

    Raises:
        ValueError: bad input, naming the parameter.
        RuntimeError: the solver failed or gave up, produced non-finite values, or P lost
            positive semi-definiteness beyond the solver's tolerance.
    """
    x0 = _check_state(x0, "x0")
    tau = _check_state(tau, "tau")
    t = check_times(times)
    P0 = np.zeros((STATE_DIM, STATE_DIM)) if P0 is None else _check_cov(P0, "P0")
    _check_tolerances(rtol, atol)
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, int) or max_nfev < 1:
        raise ValueError(f"max_nfev must be an integer >= 1, got {max_nfev!r}")
    acc = tau * params.input_scale
    Q = diffusion_cov(noise, tau, params)
    H = hessian(params)
    flat = _rhs_flat_np(H.reshape(STATE_DIM, -1), H.reshape(-1, STATE_DIM), acc, Q,
                        bool(second_order))
    calls = [0]

    def rhs(t: float, y: Array) -> Array:
        calls[0] += 1
        if calls[0] > max_nfev:
            raise _TooManySteps
        return flat(t, y)

    y0 = pack(x0, P0)
    t_end = float(t[-1])
    _check_horizon(params, x0, tau, t_end, max_nfev)
    theta = closure_angle(noise, tau, params, t_end)
    if theta > CLOSURE_ANGLE_LIMIT:
        warnings.warn(
            f"the Gaussian closure is far outside where it holds at t = {t_end:g} s: the "
            f"angular noise spreads the rotation angle by {theta:.2g} rad (> "
            f"{CLOSURE_ANGLE_LIMIT:g}; the closure is within the Monte Carlo error below "
            "about 0.4 rad); expect errors of 10% or more in the linear-velocity moments "
            "(compare with simulate)", ClosureWarning, stacklevel=2)
    nfev = 0
    if t_end == 0.0:
        ys = np.repeat(y0[None, :], t.size, axis=0)
    else:
        uniq, inverse = np.unique(t, return_inverse=True)
        try:
            sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", t_eval=uniq,
                            rtol=rtol, atol=atol)
        except _TooManySteps:
            raise RuntimeError(
                f"moment equations: gave up after {max_nfev} evaluations before "
                f"t = {t_end:g} s (|x0| = {np.linalg.norm(x0):.3g}: the rates are too "
                "large for this horizon, or raise max_nfev)") from None
        if not sol.success:
            raise RuntimeError(f"moment equations: solver failed: {sol.message}")
        ys = sol.y.T[inverse]
        nfev = int(sol.nfev)
    if not np.all(np.isfinite(ys)):
        raise RuntimeError("moment equations produced non-finite values")
    mean, cov = unpack(ys)
    out = MomentSolution(times=t, mean=mean, cov=cov, second_order=second_order,
                         rtol=float(rtol), atol=float(atol), nfev=nfev)
    lam = out.min_eigenvalue()
    tol = out.psd_tolerance()
    bad = np.nonzero(lam < -tol)[0]
    if bad.size:
        k = int(bad[0])
        raise RuntimeError(
            f"covariance lost positive semi-definiteness at t = {t[k]:g} s: smallest "
            f"eigenvalue {lam[k]:.3g} < -{tol[k]:.3g} (tighten rtol/atol)"
        )
    return out


#: Largest h·ρ allowed per RK4 step in :func:`propagate_moments` (ρ ≥ spectral radius of J).
RK4_H_RHO = 0.05


def propagate_moments(
    mean: npt.ArrayLike,
    P: npt.ArrayLike,
    tau: npt.ArrayLike,
    duration: float,
    params: VehicleParams,
    noise: NoiseModel,
    second_order: bool = True,
    max_step: float = 0.1,
    method: str = "rk4",
    rtol: float = 1e-10,
    atol: float = 1e-13,
) -> tuple[Array, Array]:
    """Mean and covariance after ``duration`` s of eq. 5a/5b (an EKF predict step).

    ``method="rk4"`` (default): classical RK4 over ``n`` equal steps, compiled with numba,
    with h = duration/n the largest step with h·ρ ≤ 0.05 (:data:`RK4_H_RHO`) and
    h ≤ ``max_step``; ρ = ‖J(<x>)‖_∞ + sqrt(max_i P_ii)·max_i Σ_pq |∂²a_i/∂x_p∂x_q|
    bounds the rate of the linear part and of the P-driven mean correction, so the local
    error is of order (0.05)⁵/120 ≈ 3e-9 relative per step. Works on batches: mean
    (..., 6), P (..., 6, 6), tau broadcastable to mean; each row picks its own n.
    Measured against :func:`predict` (tests): relative error < 1e-9 over 500 steps of
    0.02 s (a 50 Hz filter), < 1e-7 for one 10 s call, at paper-high and 10× paper-high.
    ``method="dop853"``: scipy's adaptive DOP853 with ``rtol``/``atol`` (single state only).

    Args:
        mean: means, shape (..., 6).
        P: covariances, shape (..., 6, 6), symmetric.
        tau: constant forces and moments over the step.
        duration: the time step in s, >= 0.
        params: the vehicle.
        noise: the diffusion model.
        second_order: keep eq. 5a's mean correction (False: first-order EKF).
        max_step: the largest RK4 step in s.
        method: ``"rk4"`` or ``"dop853"``.
        rtol, atol: DOP853 tolerances (ignored by RK4).

    Returns:
        (mean, P) at the end of the step; P exactly symmetric.
    """
    mean = V.array("mean", mean, finite=False, copy=False)
    P = V.array("P", P, finite=False, copy=False)
    if mean.ndim == 0 or mean.shape[-1] != STATE_DIM:
        raise ValueError(f"mean must have last axis of length 6, got shape {mean.shape}")
    if P.shape != (*mean.shape, STATE_DIM):
        raise ValueError(f"P must have shape {(*mean.shape, STATE_DIM)}, got {P.shape}")
    tau = V.array("tau", tau, copy=False)
    duration = V.positive("duration", duration, strict=False)
    max_step = V.positive("max_step", max_step)
    if not (np.isfinite(mean).all() and np.isfinite(P).all()):
        raise ValueError("mean and P must be finite")
    if duration == 0.0:
        return mean.copy(), 0.5 * (P + np.swapaxes(P, -1, -2))
    if method == "dop853":
        if mean.shape != (STATE_DIM,):
            raise ValueError("method='dop853' takes a single state (mean of shape (6,))")
        sol = predict(params, noise, mean, np.broadcast_to(tau, (STATE_DIM,)),
                      [duration], P0=P, rtol=rtol, atol=atol, second_order=second_order)
        return sol.mean[-1], sol.cov[-1]
    if method != "rk4":
        raise ValueError(f"method must be 'rk4' or 'dop853', got {method!r}")

    ps, qs, ks = _term_tables(params)
    g = noise.diag(tau, params)
    if mean.shape == (STATE_DIM,) and tau.shape == (STATE_DIM,):  # the EKF's case
        shape = mean.shape
        m = mean.reshape(1, STATE_DIM).copy()
        S = (0.5 * (P + P.T)).reshape(1, STATE_DIM, STATE_DIM)
        acc = (tau * params.input_scale).reshape(1, STATE_DIM)
        Q = np.diag(g * g).reshape(1, STATE_DIM, STATE_DIM)
    else:
        # C order throughout: a broadcast copy is F-ordered by default (its stride-0 axis
        # sorts first), which made numba compile and cache _rk4_nb a second time
        shape = np.broadcast_shapes(mean.shape, tau.shape)
        m = np.array(np.broadcast_to(mean, shape), order="C").reshape(-1, STATE_DIM)
        S = np.array(np.broadcast_to(P, (*shape, STATE_DIM)), order="C").reshape(
            -1, STATE_DIM, STATE_DIM)
        S = np.ascontiguousarray(0.5 * (S + np.swapaxes(S, -1, -2)))
        acc = np.array(np.broadcast_to(tau * params.input_scale, shape), order="C").reshape(
            -1, STATE_DIM)
        gg = np.broadcast_to(g * g, shape).reshape(-1, STATE_DIM)
        Q = np.zeros((gg.shape[0], STATE_DIM, STATE_DIM))
        Q[:, _DIAG, _DIAG] = gg
    from auv_gym._moment_kernels import _rk4_nb

    _rk4_nb(m, S, acc, Q, ps, qs, ks, bool(second_order), duration, float(max_step),
            RK4_H_RHO)
    m = m.reshape(shape)
    S = S.reshape((*shape, STATE_DIM))
    if not (np.isfinite(m).all() and np.isfinite(S).all()):
        raise RuntimeError("propagate_moments produced non-finite values")
    return m, S
