"""The exact-moment predictor :func:`predict` and its result (SPEC §8; see the package)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams
from auv_gym.fokker_planck.galerkin import solve_pde
from auv_gym.integrators import check_times
from auv_gym.moments import MomentSolution, _check_cov, _check_state
from auv_gym.moments import predict as closure_predict
from auv_gym.noise import NoiseModel

__all__ = ["DEFAULT_DEGREE", "DEFAULT_T0", "FokkerPlanckSolution", "predict"]

#: Total degree of the Hermite basis (the default resolution).
DEFAULT_DEGREE = 10
#: Points per axis of the output grid (density, E[v|ω]), over ξ in [-4.5, 4.5].
DEFAULT_GRID_POINTS = 25
#: Start time of the point start, s.
DEFAULT_T0 = 1.0


@dataclass(frozen=True)
class FokkerPlanckSolution(MomentSolution):
    """Exact (no closure) mean and covariance, with the ω-density and E[v|ω] (SPEC §8).

    The inherited ``times``, ``mean`` (T, 6) and ``cov`` (T, 6, 6) are those of
    :class:`~auv_gym.moments.MomentSolution`. The grid of output k is
    ``ω = frame_mean[k] + frame_chol[k] @ ξ`` for ξ on ``xi × xi × xi``.

    Attributes:
        error_mean: estimated absolute error of ``mean``, (T, 6).
        error_cov: estimated absolute error of ``cov``, (T, 6, 6).
        mass: ∫ f at each output (1 to rounding), (T,).
        xi: the output grid's axis in frame coordinates (``grid_points`` values in
            [-4.5, 4.5]), (n,).
        frame_mean: m(t), the grid's centre in ω (rad/s), (T, 3).
        frame_chol: L(t), the grid's axes (rad/s), (T, 3, 3), lower triangular.
        density: f(ω) on the grid, in (rad/s)⁻³, (T, n, n, n).
        cond_mean: E[v | ω] on the grid (m/s), (T, 3, n, n, n); 0 where
            ``support`` is False.
        support: where density > 1e-9 of its maximum, (T, n, n, n).
        t0: start time of the PDE solve (0 for a Gaussian prior).
        degree, degree_coarse: total degree of the Hermite basis of the solution and of
            the error run (degree_coarse 0: no resolution estimate).
        start_error: relative error estimate of the point start (0 for a prior).
        from_pde: per output, whether it came from the PDE (False: the closure, before
            t0 or with a deterministic ω).
        tail: norm of the density's coefficients of the top degree (a resolution
            indicator), (T,).
        n_modes: basis functions per field.
        failure: why the solve stopped early (only with ``partial=True``), else "".
    """

    error_mean: Array = field(default_factory=lambda: np.zeros((0, 6)))
    error_cov: Array = field(default_factory=lambda: np.zeros((0, 6, 6)))
    mass: Array = field(default_factory=lambda: np.zeros(0))
    xi: Array = field(default_factory=lambda: np.zeros(0))
    frame_mean: Array = field(default_factory=lambda: np.zeros((0, 3)))
    frame_chol: Array = field(default_factory=lambda: np.zeros((0, 3, 3)))
    density: Array = field(default_factory=lambda: np.zeros((0, 0, 0, 0)))
    cond_mean: Array = field(default_factory=lambda: np.zeros((0, 3, 0, 0, 0)))
    support: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0, 0, 0),
                                                                           dtype=bool))
    t0: float = 0.0
    degree: int = 0
    degree_coarse: int = 0
    start_error: float = 0.0
    from_pde: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    tail: Array = field(default_factory=lambda: np.zeros(0))
    n_modes: int = 0
    failure: str = ""

    def omega_points(self, k: int) -> Array:
        """The grid's ω points at output k, shape (n, n, n, 3)."""
        g = np.stack(np.meshgrid(self.xi, self.xi, self.xi, indexing="ij"), axis=-1)
        return self.frame_mean[k] + g @ self.frame_chol[k].T

    def relative_error_cov(self) -> Array:
        """error_cov / |cov| entrywise (diagonal scale for off-diagonals), (T, 6, 6)."""
        d = np.sqrt(np.abs(np.diagonal(self.cov, axis1=-2, axis2=-1)))
        scale = d[:, :, None] * d[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(scale > 0, self.error_cov / np.where(scale > 0, scale, 1), 0.0)



def predict(
    params: VehicleParams,
    noise: NoiseModel,
    x0: npt.ArrayLike,
    tau: npt.ArrayLike,
    times: npt.ArrayLike,
    P0: npt.ArrayLike | None = None,
    *,
    degree: int = DEFAULT_DEGREE,
    degree_coarse: int | None = None,
    t0: float = DEFAULT_T0,
    rtol: float = 1e-10,
    error_estimate: bool = True,
    grid_points: int = DEFAULT_GRID_POINTS,
    max_nfev: int = 200_000,
    partial: bool = False,
) -> FokkerPlanckSolution:
    """Exact mean and covariance of the SDE (eq. 3) from the Fokker–Planck equation (SPEC §8).

    Same arguments and result fields as :func:`auv_gym.moments.predict` (the Gaussian
    closure), but no closure: the ten PDEs of SPEC §8 on ω-space, solved as the package
    docstring explains.

    Args:
        params: the vehicle.
        noise: the diffusion model (additive or force-proportional; constant b).
        x0: initial mean, (6,).
        tau: constant forces and moments, (6,).
        times: output times in s (>= 0, non-decreasing).
        P0: initial covariance (6, 6); None or zero: the paper's point start (from t0).
            Otherwise its ω-block must be positive definite (a Gaussian prior).
        degree: total degree of the Hermite basis (>= 4).
        degree_coarse: degree of the error run (default ``max(3, degree - 4)``; the frame
            needs the third moments).
        t0: start time of the point start, s (> 0).
        rtol: relative tolerance of the time integrator.
        error_estimate: run the coarse basis too and report the difference.
        grid_points: points per axis of the output grid of the density and E[v|ω]
            (0: none).
        max_nfev: give up (RuntimeError) after this many right-hand-side evaluations.
        partial: instead of raising when the solve fails (gives up, or the expansion
            breaks down), return the times reached before the failure (``failure``
            says why; ``times`` is then shorter than asked).

    Returns:
        A :class:`FokkerPlanckSolution`.

    Raises:
        ValueError: bad input, naming the parameter.
        RuntimeError: the time integrator failed or produced non-finite values.
    """
    x0 = _check_state(x0, "x0")
    tau = _check_state(tau, "tau")
    t = check_times(times)
    point = P0 is None or not np.any(np.asarray(P0, dtype=np.float64))
    P0a = np.zeros((STATE_DIM, STATE_DIM)) if P0 is None else _check_cov(P0, "P0")
    degree = _int_at_least("degree", degree, 4)
    if degree_coarse is None:
        degree_coarse = max(3, degree - 4)
    degree_coarse = _int_at_least("degree_coarse", degree_coarse, 3)
    if degree_coarse >= degree:
        raise ValueError(f"degree_coarse must be < degree = {degree}, got {degree_coarse}")
    grid_points = _int_at_least("grid_points", grid_points, 0)
    max_nfev = _int_at_least("max_nfev", max_nfev, 1)
    if not (isinstance(t0, (int, float)) and math.isfinite(t0) and t0 > 0):
        raise ValueError(f"t0 must be a finite number > 0, got {t0!r}")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 < rtol < 1e-3):
        raise ValueError(f"rtol must be a number in (0, 1e-3), got {rtol!r}")
    g = noise.diag(tau, params)
    T = t.size

    def closure(times_: Array) -> MomentSolution:
        return closure_predict(params, noise, x0, tau, times_, P0=None, rtol=1e-12,
                               atol=1e-16)

    if point and not np.any(g[3:]):
        # ω deterministic: v solves a linear SDE with known coefficients, exactly Gaussian.
        return _closure_solution(closure(t), degree)
    if point:
        t_start = float(t0)
        st = closure(np.array([t_start, 2.0 * t_start]))
        m_s, P_s = st.mean[0], st.cov[0]
    else:
        t_start = 0.0
        m_s, P_s = x0, P0a
    Pw = P_s[3:, 3:]
    lam = np.linalg.eigvalsh(Pw)
    if not lam[0] > 1e-14 * max(lam[-1], 0.0) or lam[0] <= 0:
        what = ("P0's angular-velocity block P0[3:, 3:] must be positive definite (a "
                "Gaussian prior)" if not point else
                f"the angular-velocity covariance at t0 = {t_start:g} s is singular "
                "(some but not all of g4..g6 are zero, with a point start)")
        raise ValueError(f"{what}: the Fokker-Planck solver needs a non-degenerate "
                         "ω-density")
    pde = t >= t_start if point else np.ones(T, dtype=bool)
    t_pde = t[pde]
    t_run = np.unique(np.concatenate([t_pde, [2.0 * t_start]])) if point else t_pde
    half = 4.5
    grid = (np.linspace(-half, half, grid_points) if grid_points else None)
    fine = solve_pde(params, g, tau, t_start, m_s, P_s, t_run, degree, rtol, grid, max_nfev,
                      partial)
    failure = fine["failure"]
    if failure:  # partial: keep the times reached
        reached = t_run[fine["n_done"] - 1] if fine["n_done"] else -1.0
        keep = t <= reached
        if not np.any(keep):
            raise RuntimeError(failure)
        t, pde = t[keep], pde[keep]
        t_pde = t[pde]
        T = t.size
    idx = np.searchsorted(t_run, t_pde)
    start_err = 0.0
    if point:
        k2 = int(np.searchsorted(t_run, 2.0 * t_start))
        if k2 < fine["n_done"]:
            d = np.sqrt(np.abs(np.diagonal(st.cov[1])))
            sc = np.outer(d, d)
            start_err = float(np.max(np.abs(fine["cov"][k2] - st.cov[1])
                                     / np.where(sc > 0, sc, 1.0)))
        else:
            start_err = math.inf
    err_m = np.zeros((T, 6))
    err_c = np.zeros((T, 6, 6))
    mean = np.empty((T, 6))
    cov = np.empty((T, 6, 6))
    mean[pde] = fine["mean"][idx]
    cov[pde] = fine["cov"][idx]
    if not np.all(pde):
        cl = closure(t[~pde])
        mean[~pde], cov[~pde] = cl.mean, cl.cov
    if error_estimate and t_pde.size:
        coarse = solve_pde(params, g, tau, t_start, m_s, P_s, t_pde, degree_coarse, rtol,
                            None, max_nfev, partial)
        nc = coarse["n_done"]
        rows = np.nonzero(pde)[0]
        err_m[rows[:nc]] += np.abs(coarse["mean"] - mean[rows[:nc]])
        err_c[rows[:nc]] += np.abs(coarse["cov"] - cov[rows[:nc]])
        err_m[rows[nc:]] = math.inf  # the coarse run failed first: no estimate there
        err_c[rows[nc:]] = math.inf
    else:
        degree_coarse = 0
    sd = np.sqrt(np.abs(np.diagonal(cov, axis1=-2, axis2=-1)))
    err_c += start_err * sd[:, :, None] * sd[:, None, :] + 10 * rtol * np.abs(cov)
    err_m += start_err * sd + 10 * rtol * np.abs(mean)
    ng = grid_points
    dens = np.zeros((T, ng, ng, ng))
    cm = np.zeros((T, 3, ng, ng, ng))
    sp = np.zeros((T, ng, ng, ng), dtype=bool)
    if ng:
        dens[pde], cm[pde], sp[pde] = (fine["density"][idx], fine["cond_mean"][idx],
                                       fine["support"][idx])
    fm = np.zeros((T, 3))
    fL = np.zeros((T, 3, 3))
    fm[pde], fL[pde] = fine["frame_mean"][idx], fine["frame_chol"][idx]
    fm[~pde] = mean[~pde, 3:]
    ms = np.ones(T)
    ms[pde] = fine["mass"][idx]
    tail = np.zeros(T)
    tail[pde] = fine["tail"][idx]
    return FokkerPlanckSolution(
        times=t, mean=mean, cov=cov, second_order=True, rtol=rtol, atol=0.0,
        nfev=int(fine["nfev"]), error_mean=err_m, error_cov=err_c, mass=ms,
        xi=grid if grid is not None else np.zeros(0), frame_mean=fm, frame_chol=fL,
        density=dens, cond_mean=cm, support=sp, t0=t_start, degree=degree,
        degree_coarse=degree_coarse, start_error=start_err, from_pde=pde, tail=tail,
        n_modes=int(fine["size"]))


def _int_at_least(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _closure_solution(cl: MomentSolution, degree: int) -> FokkerPlanckSolution:
    """The exact answer when ω is deterministic (point start, g_ω = 0): the closure."""
    T = cl.times.size
    return FokkerPlanckSolution(
        times=cl.times, mean=cl.mean, cov=cl.cov, second_order=True, rtol=cl.rtol,
        atol=cl.atol, nfev=cl.nfev, error_mean=np.zeros((T, 6)),
        error_cov=np.zeros((T, 6, 6)), mass=np.ones(T), frame_mean=cl.mean[:, 3:].copy(),
        frame_chol=np.zeros((T, 3, 3)), t0=0.0, degree=degree, degree_coarse=0,
        start_error=0.0, from_pde=np.zeros(T, dtype=bool), tail=np.zeros(T))

