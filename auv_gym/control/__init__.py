"""Classical controllers for every task and actuation of the suite: zero, LQR, FL, torpedo,
LQG, MPC.

Every controller maps an observation to a *normalized* action in ``[-1, 1]^m`` (m the
actuation's channels; the env scales it, :mod:`auv_gym.envs.actuation`) through
``select_action(obs, info=None)``, and clips its output there, so all of them respect the
actuator (and per-thruster) limits. They see observations only (a controller with memory,
LQG, is told of a new episode by ``reset()``). Build them from an env with
``Controller.from_env(env)`` or :func:`make_controller`, which read the env's
configuration (vehicle, actuation, control step, the task's reward weights); a controller
that cannot serve a task/actuation raises ``ValueError`` saying why.

Design (SPEC §1, §7). Every task's observation starts with its error state ``s``
(:meth:`auv_gym.envs.tasks.base.Task.lqr_state`); its linearization at the set point is
``ṡ = A s + E u`` with ``u`` the body accelerations ``diag(1/m, 1/m, 1/m, 1/Ix, 1/Iy,
1/Iz) tau`` and ``tau = M a`` (M the actuation matrix), so ``B = E diag(1/m, …) M``.
For AUVStabilize ``s = x`` and ``A = 0`` (every term of eq. 2 is bilinear, so the Jacobian
vanishes at rest); for the pose tasks ``s = (e, θ, v, ω)`` and A holds the kinematics
``ė = v``, ``θ̇ = ω``.

- **LQR.** Zero-order-hold discretization at the control step Δ (``A_d = I, B_d = B Δ``
  when A = 0, else the matrix exponential of ``[[A, B], [0, 0]] Δ``); the gain
  ``K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d`` with P from ``scipy.linalg.solve_discrete_are``,
  ``Q = diag(w)`` (the reward's state weights) and ``R = λ I`` (its action weight; a small
  floor keeps R positive definite if λ = 0). The law is ``a = clip(-K s + a_ff, -1, 1)``
  with ``a_ff`` the reference's feedforward acceleration (AUVTrack; zero elsewhere)
  allocated to the actuators. If ``(A, B)`` is not controllable (``torpedo``: no sway or
  heave force) the design raises ``ValueError`` naming the uncontrollable states.
- **Feedback linearization.** ``a = clip(M⁺ diag(m, …)(u_ff - f(x)) - K s, -1, 1)``: cancel
  the Coriolis and gyroscopic terms ``f(x) = a(x, 0)`` of eq. 2, then the LQR law on the
  resulting integrator chains (needs M of rank 6: ``wrench`` or ``thrusters``).
- **Torpedo.** The underactuated vehicle's nonlinear law (:class:`TorpedoController`):
  steer the body x-axis onto the velocity to remove (v × ω rotates sway/heave velocity
  into surge), brake with the surge thrust as the two align; for pose tasks the same law
  on the velocity error toward a line-of-sight desired velocity.
- **LQG.** ``obs_mode="sensors"``: a filter of the whole state the LQR feeds back, and
  the LQR gain on its estimate. AUVStabilize (s = the body velocities): the project's
  continuous-discrete EKF (:class:`auv_gym.estimators.ContinuousDiscreteEKF`, eq. 5a/5b
  predict, DVL/gyro updates). Pose tasks: the multiplicative EKF of
  :mod:`auv_gym.control.pose_filter` (position, attitude, velocities and the OU current;
  ``ṗ = R(q) v``, ``q̇ = ½ q ⊗ ω``; DVL, gyro, position fix, depth and AHRS updates, each
  at its own rate), the error state ``s`` computed from its estimate by the task.
  ``LQGController.from_env(env, pose_filter=False)`` keeps the earlier velocity-only
  filter (raw pose readings) for comparison.
- **MPC.** :class:`auv_gym.control.mpc.MPCController` (the ``mpc`` extra, OSQP): nonlinear
  model-predictive control over eq. 2 and the pose kinematics with the actuator box as
  constraints, by real-time Gauss–Newton iterations, batched over rows; with a Riccati
  terminal cost wherever the LQR exists (then it is the LQR near the set point), and it
  also serves the ``torpedo``.
- **Zero.** ``a = 0``: the uncontrolled vehicle (the paper's simulations).

This package holds the registry (:data:`CONTROLLERS`, :data:`CONTROLLER_HELP`,
:func:`make_controller`) and the linear-design controllers; the MPC is its own module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, drift

#: Floor on R's diagonal when the reward has no action penalty (λ = 0).
R_FLOOR = 1e-6


def _config(env: Any) -> Any:
    """The EnvConfig of an env (wrapped or not, single or vector)."""
    cfg = getattr(getattr(env, "unwrapped", env), "config", None)
    if cfg is None or not hasattr(cfg, "task"):
        raise ValueError("env has no auv_gym configuration (.unwrapped.config)")
    return cfg



def discrete_lqr_gain(
    params: VehicleParams, tau_max: npt.ArrayLike, control_dt: float,
    state_weights: npt.ArrayLike, action_weight: float,
) -> tuple[Array, Array]:
    """(K, P) of AUVStabilize's discrete LQR at x = 0 with the ``wrench`` actuation.

    Returns:
        K (6, 6) with ``a = -K x``, and P (6, 6), the DARE solution.
    """
    b = params.input_scale * np.asarray(tau_max, dtype=np.float64)
    return _dlqr(np.eye(STATE_DIM), np.diag(b * control_dt), state_weights, action_weight)


def _dlqr(A_d: Array, B_d: Array, state_weights: npt.ArrayLike,
          action_weight: float) -> tuple[Array, Array]:
    Q = np.diag(np.asarray(state_weights, dtype=np.float64))
    R = max(float(action_weight), R_FLOOR) * np.eye(B_d.shape[1])
    import scipy.linalg  # lazy: `auv-gym --help` imports this module for its choices

    P = scipy.linalg.solve_discrete_are(A_d, B_d, Q, R)
    K = np.linalg.solve(R + B_d.T @ P @ B_d, B_d.T @ P @ A_d)
    return K, P


def linear_model(cfg: Any) -> tuple[Array, Array]:
    """(A (n, n), B (n, m)): the task's linearization for the normalized action (module doc)."""
    A, E = cfg.task.linearization()
    B = E @ np.diag(cfg.vehicle.input_scale) @ cfg.actuation.matrix
    return A, B


def uncontrollable_states(A: Array, B: Array, names: Sequence[str],
                          tol: float = 1e-9) -> list[str]:
    """Names of the states with a component outside the controllable subspace of (A, B)."""
    n = A.shape[0]
    blocks, Ak = [], B
    for _ in range(n):
        blocks.append(Ak)
        Ak = A @ Ak
    C = np.hstack(blocks)
    u, sv, _ = np.linalg.svd(C)
    rank = int(np.sum(sv > tol * max(1.0, sv.max(initial=0.0))))
    left_null = u[:, rank:]  # orthogonal complement of range(C)
    weight = np.linalg.norm(left_null, axis=1)
    return [nm for nm, w in zip(names, weight, strict=True) if w > 1e-6]


def lqr_design(cfg: Any) -> tuple[Array, Array]:
    """(K, P) of the discrete LQR of an env configuration (any task and actuation).

    Raises:
        ValueError: the linearization is not controllable (it names the states).
    """
    A, B = linear_model(cfg)
    task = cfg.task
    bad = uncontrollable_states(A, B, task.state_names)
    if bad:
        raise ValueError(
            f"LQR cannot be built for {cfg.env_id} with actuation {cfg.actuation.name!r}: "
            f"the linearization at the set point is not controllable; uncontrollable "
            f"states: {', '.join(bad)} (no actuator moves them to first order). Use a "
            f"nonlinear controller (e.g. 'torpedo')")
    dt = cfg.control_dt
    if not np.any(A):
        A_d, B_d = np.eye(A.shape[0]), B * dt
    else:
        n, m = B.shape
        big = np.zeros((n + m, n + m))
        big[:n, :n], big[:n, n:] = A, B
        import scipy.linalg

        ex = scipy.linalg.expm(big * dt)
        A_d, B_d = ex[:n, :n], ex[:n, n:]
    return _dlqr(A_d, B_d, task.state_weights_vector(), cfg.action_weight)


def _feedforward(cfg: Any, obs: Array) -> Array | None:
    """Normalized actions of the reference's feedforward accelerations (AUVTrack), or None."""
    ff = getattr(cfg.task, "reference_acceleration", None)
    if ff is None:
        return None
    mass = 1.0 / cfg.vehicle.input_scale
    return cfg.actuation.allocate(ff(obs) * mass)


def _check_obs(cfg: Any, obs: npt.ArrayLike) -> Array:
    o = np.asarray(obs, dtype=np.float64)
    if o.shape[-1] not in (cfg.task_obs_dim, cfg.obs_dim) or o.shape[-1] == 0:
        raise ValueError(f"obs must have last axis {cfg.task_obs_dim} (state) or "
                         f"{cfg.obs_dim} (sensors), got {o.shape}")
    return o


class Controller:
    """Base class: ``select_action(obs, info=None) -> normalized action (m,) float32``."""

    name = "controller"

    def reset(self) -> None:
        """A new episode starts (controllers with memory forget it; others do nothing)."""

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        raise NotImplementedError

    def __call__(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        return self.select_action(obs, info)


class ZeroController(Controller):
    """Always the zero action (no forces): the uncontrolled, noise-driven vehicle."""

    name = "zero"

    def __init__(self, cfg: Any = None) -> None:
        self.cfg = cfg

    @classmethod
    def from_env(cls, env: Any) -> ZeroController:
        return cls(_config(env))

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        if self.cfg is None:
            o = np.asarray(obs, dtype=np.float64)
            if o.shape[-1] not in (STATE_DIM, 2 * STATE_DIM):
                raise ValueError(f"obs must have last axis 6 (state) or 12 (sensors), "
                                 f"got {o.shape}")
            return np.zeros((*o.shape[:-1], STATE_DIM), dtype=np.float32)
        o = _check_obs(self.cfg, obs)
        return np.zeros((*o.shape[:-1], self.cfg.actuation.dim), dtype=np.float32)


@dataclass
class LQRController(Controller):
    """Discrete LQR on the task's linearization, ``a = clip(-K s + a_ff, -1, 1)``.

    Attributes:
        K: (m, n) gain on the error state s = obs[..., :n] for the normalized action.
        cfg: the env configuration (None: AUVStabilize with ``wrench``, no feedforward).
    """

    K: Array
    cfg: Any = None
    name = "lqr"

    @classmethod
    def from_config(cls, params: VehicleParams, tau_max: npt.ArrayLike, control_dt: float,
                    state_weights: npt.ArrayLike, action_weight: float) -> LQRController:
        """AUVStabilize's LQR with the ``wrench`` actuation from its parameters."""
        K, _ = discrete_lqr_gain(params, tau_max, control_dt, state_weights, action_weight)
        return cls(K)

    @classmethod
    def from_env(cls, env: Any) -> LQRController:
        """From the env's vehicle, actuation, control step and the task's reward weights."""
        cfg = _config(env)
        K, _ = lqr_design(cfg)
        return cls(K, cfg)

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        o = np.asarray(obs, dtype=np.float64)
        n = self.K.shape[1]
        if self.cfg is not None:
            _check_obs(self.cfg, o)
        elif o.shape[-1] not in (n, 2 * n):
            raise ValueError(f"obs must have last axis {n} or {2 * n}, got {o.shape}")
        a = -(o[..., :n] @ self.K.T)
        if self.cfg is not None:
            ff = _feedforward(self.cfg, o)
            if ff is not None:
                a = a + ff
        return np.clip(a, -1.0, 1.0).astype(np.float32)


@dataclass
class FeedbackLinearizingController(Controller):
    """Cancel the Coriolis/gyroscopic drift, then the LQR law on the integrators.

    ``a = clip(M⁺ diag(m, …) (u_ff - f(x)) - K s, -1, 1)`` with ``f(x) = a(x, 0)`` (eq. 2),
    x the body velocities of the observation; for ``wrench`` ``M⁺ diag(m, …) u`` is
    ``u / b``, b the acceleration per unit normalized action.

    Attributes:
        params: the vehicle.
        tau_max: actuator limits (6,).
        K: (m, n) LQR gain.
        cfg: the env configuration (None: AUVStabilize with ``wrench``).
    """

    params: VehicleParams
    tau_max: Array
    K: Array
    cfg: Any = None
    name = "fl"

    @classmethod
    def from_env(cls, env: Any) -> FeedbackLinearizingController:
        cfg = _config(env)
        if np.linalg.matrix_rank(cfg.actuation.matrix) < STATE_DIM:
            raise ValueError(
                f"fl cannot serve actuation {cfg.actuation.name!r}: cancelling the "
                "Coriolis terms needs a force on every axis (the actuation matrix has rank "
                f"{np.linalg.matrix_rank(cfg.actuation.matrix)} < 6); use 'torpedo'")
        K, _ = lqr_design(cfg)
        return cls(cfg.vehicle, np.asarray(cfg.tau_max, dtype=np.float64), K, cfg)

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        cfg = self.cfg
        if cfg is None:
            o = np.asarray(obs, dtype=np.float64)
            if o.shape[-1] not in (STATE_DIM, 2 * STATE_DIM):
                raise ValueError(f"obs must have last axis 6 or 12, got {o.shape}")
            x = o[..., :STATE_DIM]
            b = self.params.input_scale * self.tau_max
            f = drift(x, np.zeros(STATE_DIM), self.params)
            return np.clip(-f / b - x @ self.K.T, -1.0, 1.0).astype(np.float32)
        o = _check_obs(cfg, obs)
        x = cfg.task.velocity_from_obs(o)
        f = drift(x, np.zeros(STATE_DIM), self.params)
        ff_fn = getattr(cfg.task, "reference_acceleration", None)
        u = -f if ff_fn is None else ff_fn(o) - f
        n = self.K.shape[1]
        lin = -(o[..., :n] @ self.K.T)
        if cfg.actuation.is_diagonal_wrench:
            a = u / (self.params.input_scale * self.tau_max) + lin
        else:
            a = (u / self.params.input_scale) @ np.linalg.pinv(cfg.actuation.matrix).T + lin
        return np.clip(a, -1.0, 1.0).astype(np.float32)


class TorpedoController(Controller):
    """Nonlinear law of the underactuated ``torpedo`` (surge thrust X, fin moments K, M, N).

    With no sway/heave force, the sway and heave velocities can only be removed through
    the coupling ``v̇ = v × ω + …`` of eq. 2: turning the body with ``ω_d = k_turn ς
    (0, -w_z, w_y)`` (``w`` the velocity *error* in the body frame, ``ς = sign(w_x)``)
    gives ``ẇ_y = -k_turn |w_x| w_y``, ``ẇ_z = -k_turn |w_x| w_z`` and rotates them into
    surge, which the thrust brakes in proportion to the alignment ``w_x² / |w|²``. The
    rates follow ``ω_d`` through the moments ``I k_rate (ω_d - ω)`` plus the cancelled
    gyroscopic terms; roll is held level. For the pose tasks the velocity error is taken
    toward a line-of-sight desired velocity ``v_d = v_ff - k_pos e`` (the position
    correction capped at ``v_max``), and ``ω_d`` also turns the attitude error out,
    ``- k_att θ`` (plus the reference rate on AUVTrack).
    """

    name = "torpedo"

    def __init__(self, cfg: Any, k_turn: float = 1.5, k_rate: float = 2.0,
                 k_brake: float = 1.0, k_pos: float = 0.15, v_max: float = 0.6,
                 k_att: float = 2.0) -> None:
        self.cfg = cfg
        self.k_turn, self.k_rate, self.k_brake = k_turn, k_rate, k_brake
        self.k_pos, self.v_max, self.k_att = k_pos, v_max, k_att

    @classmethod
    def from_env(cls, env: Any) -> TorpedoController:
        cfg = _config(env)
        if cfg.actuation.name != "torpedo":
            raise ValueError(f"torpedo serves only actuation 'torpedo', not "
                             f"{cfg.actuation.name!r} (use lqr or fl there)")
        return cls(cfg)

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        cfg = self.cfg
        o = _check_obs(cfg, obs)
        p = cfg.vehicle
        x = cfg.task.velocity_from_obs(o)
        v, w = x[..., :3], x[..., 3:]
        att = np.zeros_like(v)
        if cfg.task.uses_pose:
            e, att = o[..., 0:3], o[..., 3:6]
            v_ff = o[..., 12:15] if cfg.task.name == "track" else np.zeros_like(v)
            corr = -self.k_pos * e
            cn = np.linalg.norm(corr, axis=-1, keepdims=True)
            v_d = v_ff + corr * np.minimum(1.0, self.v_max / np.maximum(cn, 1e-12))
        else:
            v_d = np.zeros_like(v)
        err = v - v_d
        sgn = np.where(err[..., :1] >= 0, 1.0, -1.0)
        wy, wz = err[..., 1], err[..., 2]
        omega_d = np.stack([np.zeros_like(wy), -wz, wy], axis=-1) * (self.k_turn * sgn)
        if cfg.task.uses_pose:
            # turn the attitude error out (and follow the reference's rate, AUVTrack)
            omega_d = omega_d - self.k_att * att
            if cfg.task.name == "track":
                omega_d = omega_d + o[..., 15:18]
        n2 = np.sum(err * err, axis=-1, keepdims=True)
        align = err[..., :1] ** 2 / np.maximum(n2, 1e-12)
        surge_acc = -self.k_brake * err[..., :1] * align
        if cfg.task.name == "track":
            surge_acc = surge_acc + o[..., 18:19]
        f = drift(x, np.zeros(STATE_DIM), p)  # Coriolis/gyroscopic accelerations
        ang_acc = self.k_rate * (omega_d - w) - f[..., 3:]
        lim = np.asarray(cfg.actuation.limits)
        a = np.concatenate([surge_acc * p.mass / lim[0],
                            ang_acc * p.inertia / lim[1:]], axis=-1)
        return np.clip(a, -1.0, 1.0).astype(np.float32)


class LQGController(Controller):
    """LQR on a filter's estimate (``obs_mode="sensors"``): see the module docstring.

    AUVStabilize (state = the body velocities): the project's EKF
    (:class:`auv_gym.estimators.ContinuousDiscreteEKF`, second order) starts at the first
    held readings with the sensors' variances, predicts each control step under the
    wrench the controller commanded, and updates with every fresh DVL and gyro reading
    (taken at the end of the step with the default rates); its mean replaces the readings.

    Pose tasks (AUVStationKeep, AUVTrack; the LQR feeds back position, attitude and
    velocities): by default (``pose_filter=True``) the multiplicative EKF of
    :class:`auv_gym.control.pose_filter.PoseFilter` estimates the pose, the velocities and
    the OU current from every sensor (DVL, gyro, position fix, depth, AHRS, each as its
    reading arrives), and the task's own error state (:meth:`Task.observe`) of the
    estimate feeds the LQR. ``pose_filter=False`` keeps the velocity-only EKF above with
    the raw pose readings (the previous, half LQG; for comparison).

    Attributes (pose filter): ``filter``, the :class:`PoseFilter` of the current episode.
    """

    name = "lqg"

    def __init__(self, cfg: Any, lqr: LQRController, pose_filter: bool = True) -> None:
        self.cfg = cfg
        self.lqr = lqr
        self.sensors = cfg.sensors.sensors
        self.pose_filter = bool(pose_filter) and cfg.task.uses_pose
        self._step = 0
        self._tau = np.zeros(STATE_DIM)
        if self.pose_filter:
            from auv_gym.control.pose_filter import PoseFilter

            self.filter = PoseFilter(cfg)
        else:
            from auv_gym.estimators import ContinuousDiscreteEKF

            self.ekf = ContinuousDiscreteEKF(cfg.vehicle, cfg.noise, np.zeros(STATE_DIM))

    @classmethod
    def from_env(cls, env: Any, pose_filter: bool = True) -> LQGController:
        cfg = _config(env)
        if cfg.obs_mode != "sensors":
            raise ValueError("lqg needs obs_mode='sensors' (with the true state there is "
                             "nothing to estimate: use lqr)")
        return cls(cfg, LQRController.from_env(env), pose_filter=pose_filter)

    def reset(self) -> None:
        self._step = 0

    def _check(self, obs: npt.ArrayLike) -> Array:
        cfg = self.cfg
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 1 or o.shape[0] != cfg.obs_dim:
            raise ValueError(f"lqg acts on one sensor observation of shape ({cfg.obs_dim},), "
                             f"got {o.shape}")
        return o

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        o = self._check(obs)
        a = self._pose_action(o, info) if self.pose_filter else self._velocity_action(o, info)
        self._tau = self.cfg.actuation.wrench(a.astype(np.float64))
        self._step += 1
        return a

    def _pose_action(self, o: Array, info: dict[str, Any] | None) -> Array:
        cfg, task, f = self.cfg, self.cfg.task, self.filter
        nt = cfg.task_obs_dim
        t = np.array([self._step * cfg.control_dt])
        # the held readings, read back from the observation (its inverse, Task doc)
        x_read, pose_read = task.physical_from_obs(o[:nt], t if task.uses_time else None)
        x_read, pose_read = x_read[0], pose_read[0]
        fresh_x = o[nt:nt + STATE_DIM] > 0.5
        fresh_pose = o[nt + STATE_DIM:nt + STATE_DIM + 3] > 0.5
        if self._step == 0:
            f.reset(x_read, pose_read[:3], pose_read[3:])
        else:
            f.predict(self._tau)
            f.update(x_read, fresh_x, pose_read[:3], pose_read[3:], fresh_pose)
        s = task.observe(f.x[None], f.pose()[None], t if task.uses_time else None)[0]
        return self.lqr.select_action(s, info)

    def _velocity_action(self, o: Array, info: dict[str, Any] | None) -> Array:
        from auv_gym.noise import diffusion_cov

        cfg = self.cfg
        readings = cfg.task.velocity_from_obs(o[:cfg.task_obs_dim])
        fresh = o[cfg.task_obs_dim:cfg.task_obs_dim + STATE_DIM] > 0.5
        ekf = self.ekf
        t = self._step * cfg.control_dt
        if self._step == 0:
            var = np.ones(STATE_DIM)
            for s in self.sensors:
                var[list(s.indices)] = np.asarray(s.sigma) ** 2
            ekf.reset(readings, np.diag(var), t0=0.0)
        else:
            ekf.tau = self._tau
            ekf.Qc = diffusion_cov(cfg.noise, self._tau, cfg.vehicle)
            ekf.predict_to(t)
            for s in self.sensors:
                idx = list(s.indices)
                if fresh[idx].all():
                    ekf.update(s, readings[idx])
        s_obs = o.copy()
        corr = np.asarray(ekf.x) - readings
        n = self.lqr.K.shape[1]
        if cfg.task.uses_pose:
            s_obs[6:12] += corr
        else:
            s_obs[:STATE_DIM] += corr
        return self.lqr.select_action(s_obs[:max(n, cfg.task_obs_dim)], info)


from auv_gym.control.mpc import MPCController  # noqa: E402  (needs the classes above)

#: The classical controllers by name (the ``--policy`` values of ``auv-gym evaluate``).
CONTROLLERS: dict[str, type[Controller]] = {
    "zero": ZeroController,
    "lqr": LQRController,
    "fl": FeedbackLinearizingController,
    "torpedo": TorpedoController,
    "lqg": LQGController,
    "mpc": MPCController,
}

#: One line per controller (CLI help).
CONTROLLER_HELP: dict[str, str] = {
    "zero": "zero action (the uncontrolled vehicle)",
    "lqr": "discrete LQR on the task's linearization (fails, naming the states, where it "
           "is not controllable)",
    "fl": "feedback linearization + LQR (needs a force on every axis)",
    "torpedo": "nonlinear align-and-brake / line-of-sight law (actuation torpedo only)",
    "lqg": "EKF + LQR (obs sensors only; pose tasks: a multiplicative EKF of pose, "
           "velocities and current from every sensor)",
    "mpc": "nonlinear MPC with the actuator limits (real-time iterations, OSQP; the "
           "'mpc' extra)",
}


def make_controller(name: str, env: Any) -> Controller:
    """Build the named classical controller for env.

    Raises:
        ValueError: an unknown name, or a controller that cannot serve this env (why).
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
    return cls.from_env(env)  # type: ignore[attr-defined]
