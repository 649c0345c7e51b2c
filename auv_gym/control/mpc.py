"""Model-predictive control over the SPEC model with actuator limits (the ``mpc`` extra).

:class:`MPCController` is a nonlinear MPC solved by real-time iterations (Gauss–Newton SQP,
one QP per control step, as in Diehl et al. 2005 and acados' ``SQP_RTI``), batched over
the rows of a vector env:

1. **Prediction model.** The physical state ``z`` is the body velocity ``x = (v, ω)``
   (AUVStabilize) or ``(x, p, q)`` (pose tasks: NED position, attitude quaternion),
   reconstructed from the observation by the task
   (:meth:`~auv_gym.envs.tasks.base.Task.physical_from_obs`). One interval of length
   ``Δ = stride · control_dt`` holds the action (``tau = M a``, M the actuation matrix)
   and integrates the drift of eq. 2 (SPEC §1) with the kinematics ``ṗ = R(q) v``,
   ``q̇ = ½ q ⊗ ω`` by ``substeps`` classical Runge–Kutta steps (no noise, no
   disturbance: the controller does not know them).
2. **Cost.** The task's own reward over the horizon of ``horizon`` intervals: at each
   predicted state the task's error state ``s = task.lqr_state(task.observe(z, t))``
   weighted by its reward weights (times ``stride``), plus ``λ |a|²`` (the reward's action
   weight), and a terminal ``s_Nᵀ P s_N`` with P the discrete Riccati solution of the
   task's linearization at Δ where that linearization is controllable (so on a linear
   model without saturation the MPC is the LQR); the torpedo gets no terminal term.
3. **Real-time iteration.** The previous solution shifted by one step is the nominal
   input sequence ``Ū`` (warm start); along its rollout the dynamics and the error state
   are linearized by forward differences (one batched evaluation for all rows, stages and
   directions), the Gauss–Newton QP in the input increments (states condensed out)

       min ½ δUᵀ H δU + gᵀ δU   s.t.   -1 - Ū ≤ δU ≤ 1 - Ū,
       H = 2 (JᵀJ + λ' I),  g = 2 (Jᵀ r + λ' Ū)

   is solved per row, and ``Ū + δU`` gives the action (its first element). Rows whose
   unconstrained minimizer (one batched Cholesky solve) lies inside the box need no QP
   solver; the others go to OSQP (one solver per row, set up once for a batch of rows
   and updated in place each step: the "compiled once per episode batch" part).

The box ``[-1, 1]^m`` is exactly the actuators' saturation (per thruster with
``thrusters``), so the MPC plans with the limits LQR only clips to. ``solve_times``
records the wall time of each call (per batch).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.control import (
    Controller,
    _check_obs,
    _config,
    _dlqr,
    linear_model,
    uncontrollable_states,
)
from auv_gym.dynamics import STATE_DIM, Array, drift
from auv_gym.envs.kinematics import quat_multiply, rotate

#: Forward-difference step of the linearization (states and actions are O(1)).
FD_EPS = 1e-6


def _require_osqp() -> Any:
    try:
        import osqp
    except ImportError as e:
        raise ValueError("mpc needs the 'mpc' extra: pip install 'auv_gym[mpc]' "
                         f"(osqp; {e})") from None
    return osqp


def _quat_rate(q: Array, w: Array) -> Array:
    """q̇ = ½ q ⊗ (0, ω)."""
    return 0.5 * quat_multiply(q, np.concatenate([np.zeros_like(w[..., :1]), w], axis=-1))


class MPCController(Controller):
    """Nonlinear MPC by real-time iterations (module docstring), batched over rows.

    Args:
        cfg: the env configuration.
        horizon: number of intervals N of the prediction (default: 10, or 20 where there
            is no terminal cost).
        stride: control steps per interval, Δ = stride · control_dt (default: 1, or 3
            where there is no terminal cost). Without the Riccati tail the prediction
            itself must see the manoeuvre through: the torpedo turns its velocity into
            surge over seconds, so its default horizon covers 6 s (measured on
            AUVStabilize/torpedo over 20 episodes: 1 s horizon −191, 4.5 s −98, 6 s −79,
            the torpedo law −67; longer horizons cost more time per step than a 100-episode
            table affords on two cores).
        substeps: RK4 steps per interval.
        iterations: Gauss–Newton iterations per control step (1: real-time iteration).
        osqp_settings: passed to ``osqp.OSQP.setup``.
    """

    name = "mpc"

    def __init__(self, cfg: Any, horizon: int | None = None, stride: int | None = None,
                 substeps: int = 1, iterations: int = 1,
                 osqp_settings: dict[str, Any] | None = None) -> None:
        self._osqp = _require_osqp()
        for nm, v in (("horizon", horizon), ("stride", stride), ("substeps", substeps),
                      ("iterations", iterations)):
            if v is None and nm in ("horizon", "stride"):
                continue
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"mpc {nm} must be an integer >= 1, got {v!r}")
        self.cfg = cfg
        self.task = cfg.task
        A, B = linear_model(cfg)
        has_tail = not uncontrollable_states(A, B, self.task.state_names)
        if stride is None:
            stride = 1 if has_tail else 3
        if horizon is None:
            horizon = 10 if has_tail else 20
        self.horizon, self.stride, self.substeps = horizon, stride, substeps
        self.iterations = iterations
        self.interval = stride * cfg.control_dt
        act = cfg.actuation
        self.M = np.asarray(act.matrix, dtype=np.float64)  # (6, m)
        self.m = act.dim
        self.params = cfg.vehicle
        self.pose = bool(self.task.uses_pose)
        self.nz = 13 if self.pose else STATE_DIM
        n = len(self.task.state_names)
        self.ns = n
        self.sqrt_w = np.sqrt(np.asarray(self.task.state_weights_vector(), dtype=np.float64)
                              * stride)
        self.lam = max(float(cfg.action_weight), 1e-6) * stride
        self.terminal = self._terminal_factor() if has_tail else None
        self.settings = {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6,
                         "polishing": True, "max_iter": 4000, "warm_starting": True}
        if osqp_settings:
            self.settings.update(osqp_settings)
        self._solvers: list[Any] = []
        self._U: Array | None = None
        self.solve_times: list[float] = []
        self.qp_rows = 0
        self.rows_seen = 0

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> MPCController:
        cfg = _config(env)
        return cls(cfg, **kwargs)

    # ----- design ---------------------------------------------------------------------------
    def _terminal_factor(self) -> Array:
        """Lᵀ with P = L Lᵀ the DARE solution at Δ (the linearization is controllable)."""
        A, B = linear_model(self.cfg)
        n, m = B.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = A, B
        import scipy.linalg  # lazy: the registry imports this module for --help

        ex = scipy.linalg.expm(big * self.interval)
        _, P = _dlqr(ex[:n, :n], ex[:n, n:], self.sqrt_w**2, self.lam)
        return np.linalg.cholesky(0.5 * (P + P.T)).T

    # ----- model ----------------------------------------------------------------------------
    def _rates(self, z: Array, tau: Array) -> Array:
        x = z[..., :STATE_DIM]
        dx = drift(x, tau, self.params)
        if not self.pose:
            return dx
        q = z[..., 9:13]
        return np.concatenate([dx, rotate(q, x[..., :3]), _quat_rate(q, x[..., 3:])],
                              axis=-1)

    def step_model(self, z: Array, a: Array) -> Array:
        """z after one interval holding the (unclipped) normalized action a (..., m)."""
        tau = a @ self.M.T
        h = self.interval / self.substeps
        for _ in range(self.substeps):
            k1 = self._rates(z, tau)
            k2 = self._rates(z + 0.5 * h * k1, tau)
            k3 = self._rates(z + 0.5 * h * k2, tau)
            k4 = self._rates(z + h * k3, tau)
            z = z + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            if self.pose:
                q = z[..., 9:13]
                z = np.concatenate([z[..., :9], q / np.linalg.norm(q, axis=-1,
                                                                   keepdims=True)], axis=-1)
        return z

    def error_state(self, z: Array, t: Array) -> Array:
        """The task's error state s (..., n) of physical states z (..., nz) at times t."""
        lead = z.shape[:-1]
        zf = z.reshape(-1, self.nz)
        if self.pose:
            pose = zf[:, 6:13]
        else:
            pose = np.zeros((zf.shape[0], 7))
            pose[:, 3] = 1.0
        tf = np.broadcast_to(t, lead).reshape(-1)
        obs = self.task.observe(zf[:, :STATE_DIM], pose, tf if self.task.uses_time else None)
        return self.task.lqr_state(obs).reshape(*lead, self.ns)

    def _residual(self, z: Array, t: Array, terminal: bool = False) -> Array:
        s = self.error_state(z, t)
        if terminal and self.terminal is not None:
            return s @ self.terminal.T
        return s * self.sqrt_w

    # ----- the controller -------------------------------------------------------------------
    def reset(self) -> None:
        self._U = None

    def _initial(self, obs: Array, info: dict[str, Any] | None) -> tuple[Array, Array]:
        t = None
        if info is not None and "time" in info:
            t = np.atleast_1d(np.asarray(info["time"], dtype=np.float64))
        if self.task.uses_time and t is None:
            raise ValueError(f"mpc on {self.cfg.env_id} needs info['time'] "
                             "(pass the env's info to select_action)")
        x, pose = self.task.physical_from_obs(obs, t)
        z = np.concatenate([x, pose], axis=1) if self.pose else x
        t0 = np.zeros(obs.shape[0]) if t is None else np.broadcast_to(t, (obs.shape[0],))
        return z, t0

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        o = _check_obs(self.cfg, obs)
        single = o.ndim == 1
        o2 = np.atleast_2d(o)[:, :self.cfg.task_obs_dim]
        start = time.perf_counter()
        z0, t0 = self._initial(o2, info)
        rows = z0.shape[0]
        N, m = self.horizon, self.m
        if self._U is None or self._U.shape[0] != rows:
            self._U = np.zeros((rows, N, m))
        else:  # shift the previous plan by one control step (warm start)
            self._U = np.concatenate([self._U[:, 1:], self._U[:, -1:]], axis=1)
        for _ in range(self.iterations):
            self._U = self._gauss_newton(z0, t0, self._U)
        a = np.clip(self._U[:, 0], -1.0, 1.0)
        self.solve_times.append(time.perf_counter() - start)
        self.rows_seen += rows
        out = a.astype(np.float32)
        return out[0] if single else out

    def _gauss_newton(self, z0: Array, t0: Array, U: Array) -> Array:
        """One real-time iteration: the new plan (R, N, m) from the nominal plan U."""
        R, N, m = z0.shape[0], self.horizon, self.m
        u, H, g = self.build_qp(z0, t0, U)
        # unconstrained minimizers (batched Cholesky); the box only where they leave it
        cho = np.linalg.cholesky(H)
        y = np.linalg.solve(cho, -g[..., None])
        du = np.linalg.solve(np.swapaxes(cho, -1, -2), y)[..., 0]
        lo, hi = -1.0 - u, 1.0 - u
        out = np.clip(u + du, -1.0, 1.0)
        bad = np.flatnonzero(np.any((du < lo - 1e-9) | (du > hi + 1e-9), axis=1))
        if bad.size:
            self._ensure_solvers(R, N * m)
            self.qp_rows += bad.size
            il = np.tril_indices(N * m)  # = the upper triangle in CSC order (H symmetric)
            for i in bad:
                s = self._solvers[i]
                s.update(Px=H[i][il], q=g[i], l=lo[i], u=hi[i])
                s.warm_start(x=np.clip(du[i], lo[i], hi[i]))
                res = s.solve(raise_error=False)
                x_sol = np.asarray(res.x) if res.x is not None else None
                if x_sol is None or not np.all(np.isfinite(x_sol)):
                    continue  # keep the clipped unconstrained step
                out[i] = np.clip(u[i] + x_sol, -1.0, 1.0)
        return out.reshape(R, N, m)

    def build_qp(self, z0: Array, t0: Array, U: Array) -> tuple[Array, Array, Array]:
        """The Gauss–Newton QP of the nominal plan U (R, N, m) from states z0 at times t0.

        Returns:
            (u (R, N m), H (R, N m, N m), g (R, N m)): the QP is ``min ½ δUᵀ (2H) δU +
            (2g)ᵀ δU`` over ``-1 - u ≤ δU ≤ 1 - u`` (the factor 2 dropped).
        """
        R, N, m, nz = z0.shape[0], self.horizon, self.m, self.nz
        # rollout of the nominal plan: Z (R, N+1, nz)
        Z = np.empty((R, N + 1, nz))
        Z[:, 0] = z0
        for k in range(N):
            Z[:, k + 1] = self.step_model(Z[:, k], U[:, k])
        times = t0[:, None] + self.interval * np.arange(N + 1)[None, :]
        # dynamics Jacobians by forward differences, all rows/stages/directions at once
        d = nz + m
        zp = np.broadcast_to(Z[:, :N, None, :], (R, N, d, nz)).copy()
        up = np.broadcast_to(U[:, :, None, :], (R, N, d, m)).copy()
        idx = np.arange(d)
        zp[:, :, idx[:nz], idx[:nz]] += FD_EPS
        up[:, :, idx[nz:], idx[nz:] - nz] += FD_EPS
        Fp = self.step_model(zp, up)                                # (R, N, d, nz)
        jac = (Fp - Z[:, 1:, None, :]) / FD_EPS                     # rows: directions
        A = np.swapaxes(jac[:, :, :nz], -1, -2)                     # (R, N, nz, nz)
        B = np.swapaxes(jac[:, :, nz:], -1, -2)                     # (R, N, nz, m)
        # residuals and their Jacobians at the predicted states 1..N
        nr = self.ns
        r = np.empty((R, N, nr))
        r[:, :N - 1] = self._residual(Z[:, 1:N], times[:, 1:N])
        r[:, N - 1] = self._residual(Z[:, N], times[:, N], terminal=True)
        zr = np.broadcast_to(Z[:, 1:, None, :], (R, N, nz, nz)).copy()
        zr[:, :, np.arange(nz), np.arange(nz)] += FD_EPS
        tr = np.broadcast_to(times[:, 1:, None], (R, N, nz))
        rp = np.empty((R, N, nz, nr))
        rp[:, :N - 1] = self._residual(zr[:, :N - 1], tr[:, :N - 1])
        rp[:, N - 1] = self._residual(zr[:, N - 1], tr[:, N - 1], terminal=True)
        C = np.swapaxes((rp - r[:, :, None, :]) / FD_EPS, -1, -2)   # (R, N, nr, nz)
        # condense: G_k = dz_{k+1}/dU (R, nz, N m), J_k = C_k G_k
        J = np.zeros((R, N, nr, N * m))
        G = np.zeros((R, nz, N * m))
        for k in range(N):
            G = A[:, k] @ G
            G[:, :, k * m:(k + 1) * m] += B[:, k]
            J[:, k] = C[:, k] @ G
        J = J.reshape(R, N * nr, N * m)
        u = U.reshape(R, N * m)
        H = np.swapaxes(J, 1, 2) @ J
        H[:, np.arange(N * m), np.arange(N * m)] += self.lam
        g = (r.reshape(R, 1, N * nr) @ J)[:, 0] + self.lam * u
        return u, H, g

    def _ensure_solvers(self, rows: int, nv: int) -> None:
        if len(self._solvers) == rows:
            return
        import scipy.sparse as sp

        osqp = self._osqp
        P = sp.triu(sp.csc_matrix(np.ones((nv, nv))), format="csc")
        Aeq = sp.identity(nv, format="csc")
        self._solvers = []
        for _ in range(rows):
            s = osqp.OSQP()
            s.setup(P=P, q=np.zeros(nv), A=Aeq, l=-np.ones(nv), u=np.ones(nv),
                    **self.settings)
            self._solvers.append(s)

    # ----- report ---------------------------------------------------------------------------
    def timing(self) -> dict[str, float]:
        """Solve-time summary: per call (a batch of rows) and per row, in ms."""
        t = np.asarray(self.solve_times)
        if t.size == 0:
            return {"calls": 0}
        return {"calls": int(t.size), "ms_per_call_mean": float(1e3 * t.mean()),
                "ms_per_call_p95": float(1e3 * np.percentile(t, 95)),
                "ms_per_row_step": float(1e3 * t.sum() / max(self.rows_seen, 1)),
                "qp_fraction": float(self.qp_rows / max(self.rows_seen * self.iterations,
                                                        1))}
