"""Classical controllers for ``AUVStabilize-v0``: zero action, LQR, feedback linearization.

Every controller maps an observation to a *normalized* action in ``[-1, 1]^6`` (the env
scales it by ``tau_max``) through ``select_action(obs, info=None)``, and clips its output
there, so all of them respect the actuator limits. They see observations only: in the
env's sensor mode (12-D observation) they act on the held readings ``obs[:6]``; in state
mode on the state itself. Build them from an env with ``Controller.from_env(env)``, which
reads the env's configuration (vehicle, ``tau_max``, control step, reward weights).

Design (SPEC §1, §7). With ``u = a ⊙ tau_max`` the dynamics are
``ẋ = f(x) + B a + noise``, ``f(x) = a(x, 0)`` the Coriolis / gyroscopic terms of eq. 2 and
``B = diag(1/m, 1/m, 1/m, 1/Ix, 1/Iy, 1/Iz) · diag(tau_max)``.

- **LQR.** The linearization at the set point ``x = 0`` has ``J = ∂a/∂x (0) = 0`` (every
  term of eq. 2 is bilinear), so ``A = 0``. The zero-order-hold discretization at the
  control step Δ is ``A_d = I``, ``B_d = B Δ``. The gain is
  ``K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d`` with ``P`` from ``scipy.linalg.solve_discrete_are``,
  ``Q = diag(w)`` (the reward's state weights) and ``R = λ I`` (its action weight; a small
  floor keeps R positive definite if λ = 0). The law is ``a = clip(-K x, -1, 1)``.
- **Feedback linearization.** ``a = clip(-B⁻¹ f(x) - K x, -1, 1)``: cancel the Coriolis
  and gyroscopic terms, then apply the same LQR law to the resulting decoupled integrator
  chain. Where the clip is active the cancellation is only partial.
- **Zero.** ``a = 0``: the uncontrolled vehicle (the paper's simulations).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from auv_gym.dynamics import STATE_DIM, Array, VehicleParams, drift

#: Floor on R's diagonal when the reward has no action penalty (λ = 0).
R_FLOOR = 1e-6


def _config(env: Any) -> Any:
    """The StabilizeConfig of an env (wrapped or not, single or vector)."""
    cfg = getattr(getattr(env, "unwrapped", env), "config", None)
    if cfg is None:
        raise ValueError("env has no AUVStabilize configuration (.unwrapped.config)")
    return cfg


def _state_from_obs(obs: npt.ArrayLike) -> Array:
    """The 6-D state estimate of an observation: the state, or the held sensor readings."""
    o = np.asarray(obs, dtype=np.float64)
    if o.shape[-1] == 2 * STATE_DIM:
        return o[..., :STATE_DIM]
    if o.shape[-1] != STATE_DIM:
        raise ValueError(f"obs must have last axis 6 (state) or 12 (sensors), got {o.shape}")
    return o


def discrete_lqr_gain(
    params: VehicleParams, tau_max: npt.ArrayLike, control_dt: float,
    state_weights: npt.ArrayLike, action_weight: float,
) -> tuple[Array, Array]:
    """(K, P) of the discrete LQR at x = 0 for normalized actions (module docstring).

    Returns:
        K (6, 6) with ``a = -K x``, and P (6, 6), the DARE solution.
    """
    b = params.input_scale * np.asarray(tau_max, dtype=np.float64)
    A = np.eye(STATE_DIM)
    B = np.diag(b * control_dt)
    Q = np.diag(np.asarray(state_weights, dtype=np.float64))
    R = max(float(action_weight), R_FLOOR) * np.eye(STATE_DIM)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


class Controller:
    """Base class: ``select_action(obs, info=None) -> normalized action (6,) float32``."""

    name = "controller"

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        raise NotImplementedError

    def __call__(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        return self.select_action(obs, info)


class ZeroController(Controller):
    """Always the zero action (no forces): the uncontrolled, noise-driven vehicle."""

    name = "zero"

    @classmethod
    def from_env(cls, env: Any) -> ZeroController:
        _config(env)
        return cls()

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        x = _state_from_obs(obs)
        return np.zeros(x.shape, dtype=np.float32)


@dataclass
class LQRController(Controller):
    """Discrete LQR on the linearization at rest, ``a = clip(-K x, -1, 1)``.

    Attributes:
        K: (6, 6) gain on the state for the normalized action.
    """

    K: Array
    name = "lqr"

    @classmethod
    def from_config(cls, params: VehicleParams, tau_max: npt.ArrayLike, control_dt: float,
                    state_weights: npt.ArrayLike, action_weight: float) -> LQRController:
        K, _ = discrete_lqr_gain(params, tau_max, control_dt, state_weights, action_weight)
        return cls(K)

    @classmethod
    def from_env(cls, env: Any) -> LQRController:
        """From the env's vehicle, tau_max, control step and reward weights."""
        c = _config(env)
        return cls.from_config(c.vehicle, c.tau_max, c.control_dt, c.state_weights,
                               c.action_weight)

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        x = _state_from_obs(obs)
        return np.clip(-(x @ self.K.T), -1.0, 1.0).astype(np.float32)


@dataclass
class FeedbackLinearizingController(Controller):
    """Cancel the Coriolis/gyroscopic drift, then the LQR law on the integrators.

    ``a = clip(-f(x) / b - K x, -1, 1)`` with ``f(x) = a(x, 0)`` (eq. 2), ``b`` the
    acceleration per unit normalized action, K the LQR gain.

    Attributes:
        params: the vehicle.
        tau_max: actuator limits (6,).
        K: (6, 6) LQR gain.
    """

    params: VehicleParams
    tau_max: Array
    K: Array
    name = "fl"

    @classmethod
    def from_env(cls, env: Any) -> FeedbackLinearizingController:
        c = _config(env)
        K, _ = discrete_lqr_gain(c.vehicle, c.tau_max, c.control_dt, c.state_weights,
                                 c.action_weight)
        return cls(c.vehicle, np.asarray(c.tau_max, dtype=np.float64), K)

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> Array:
        x = _state_from_obs(obs)
        b = self.params.input_scale * self.tau_max
        f = drift(x, np.zeros(STATE_DIM), self.params)
        a = -f / b - x @ self.K.T
        return np.clip(a, -1.0, 1.0).astype(np.float32)


#: The classical controllers by name (the ``--policy`` values of ``auv-gym evaluate``).
CONTROLLERS: dict[str, type[Controller]] = {
    "zero": ZeroController,
    "lqr": LQRController,
    "fl": FeedbackLinearizingController,
}


def make_controller(name: str, env: Any) -> Controller:
    """Build the named classical controller for env; ValueError for an unknown name."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
    return cls.from_env(env)  # type: ignore[attr-defined]
