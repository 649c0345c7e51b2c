"""Evaluation as library code: noise scenarios, policy loading, :func:`evaluate_policy`.

What ``auv-gym evaluate``, ``scripts/suite_table.py`` and ``auv_gym/rl/evaluate_table.py``
share. Nothing here imports the CLI, and :mod:`auv_gym.rl` only lazily; saved models are
loaded behind one function, :func:`load_file_policy`.

Metrics of :func:`evaluate_policy` (episode k reset with seed ``seed + k``):

- ``mean_return``: mean over episodes of the undiscounted return Σ_t r_t.
- ``std_return``: sample standard deviation (ddof = 1) of the returns.
- ``ci95``: ``[lo, hi]``, the two-sided 95 % Student-t interval of the mean return,
  ``mean ± t_{0.975, N-1} · std / √N`` (hence N ≥ 2).
- ``failure_rate``: fraction of episodes that ended by termination (lost control, or the
  task's own failure such as leaving the station or the path).
- ``rms_error``: RMS of the task's weighted error over all steps of all episodes,
  ``sqrt(mean_t c(x_t))`` with ``c`` the reward's state term (AUVStabilize: Σ_i w_i x_i²),
  of the true state after each step (so it is comparable across observation modes).
- ``control_energy``: mean over episodes of ``Σ_t |tau_t|² Δt`` (tau the body forces and
  moments the actuators produce, N and N·m, Δt the control step), in N²·s.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

#: The default task.
ENV_ID = "AUVStabilize-v0"

#: The OU disturbance of the ``correlated`` scenario: std 10 % of tau_max, correlation 2 s.
CORRELATED_DISTURBANCE = {"std": (2.0, 2.0, 2.0, 0.1, 0.1, 0.1), "correlation_time": 2.0}

#: Noise scenarios (``--noise``): name -> (make keywords, one-line description).
SCENARIOS: dict[str, tuple[dict[str, Any], str]] = {
    "paper-low": ({"noise": "paper-low"}, "the paper's first additive noise set, eq. 9"),
    "paper-high": ({"noise": "paper-high"}, "the paper's second additive set, eq. 10 "
                                            "(default)"),
    "rough-sea": ({"noise": "rough-sea"}, "10 × eq. 10 (additive)"),
    "none": ({"noise": "none"}, "no process noise"),
    "force-proportional": ({"noise": "force-proportional"},
                           "actuator noise, relative coefficients 0.05/√Hz on every axis"),
    "correlated": ({"noise": "paper-high", "disturbance": CORRELATED_DISTURBANCE},
                   "paper-high plus an Ornstein-Uhlenbeck disturbance (std 2 N / 0.1 N·m, "
                   "correlation time 2 s)"),
}
NOISE_CHOICES = tuple(SCENARIOS)
RESULT_KEYS = ("policy", "episodes", "mean_return", "std_return", "ci95", "failure_rate",
               "rms_error", "control_energy")


class Policy(Protocol):
    """Anything with ``select_action(obs, info=None) -> normalized action``."""

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None
                      ) -> npt.NDArray[Any]: ...


def env_kwargs_for_noise(noise: str) -> dict[str, Any]:
    """The ``gymnasium.make`` keywords of a noise scenario (see :data:`SCENARIOS`)."""
    try:
        kwargs, _ = SCENARIOS[noise]
    except (KeyError, TypeError):
        raise ValueError(f"unknown noise {noise!r}; known: {', '.join(SCENARIOS)}") from None
    out = dict(kwargs)
    if "disturbance" in out:
        out["disturbance"] = dict(out["disturbance"])
    return out


def load_file_policy(path: str) -> Any:
    """A saved stable-baselines3 model as a policy (the one place that loads model files).

    Imports the loader lazily (needs the ``rl`` extra). Raises ValueError when it cannot.
    """
    try:
        from auv_gym.rl.policy import load_sb3_policy
    except ImportError as e:
        raise ValueError(f"loading a saved model needs the 'rl' extra ({e})") from None
    return load_sb3_policy(path)


def load_policy(name: str, env: Any) -> Policy:
    """The policy called ``name`` for ``env``.

    The classical controllers of :mod:`auv_gym.control` (:data:`~auv_gym.control.CONTROLLERS`),
    built from the env's configuration, or the path of a saved stable-baselines3 model
    (a ``.zip``), loaded by :func:`load_file_policy` (deterministic actions).

    Raises:
        ValueError: unknown policy name, a controller that cannot serve this env (it says
            why), or a model file that cannot be loaded or does not fit the env.
    """
    from auv_gym.control import CONTROLLERS, make_controller

    if name in CONTROLLERS:
        return make_controller(name, env)
    if name.endswith(".zip") or "/" in name:
        policy = load_file_policy(name)
        obs_dim = env.observation_space.shape[-1]
        if policy.obs_dim != obs_dim:
            raise ValueError(f"{name} was trained on {policy.obs_dim}-D observations, the "
                             f"env gives {obs_dim}-D ones (see --obs, --task)")
        act_dim = env.action_space.shape[-1]
        model_act = getattr(policy, "action_dim", act_dim)
        if model_act != act_dim:
            raise ValueError(f"{name} acts with {model_act}-D actions, the env takes "
                             f"{act_dim}-D ones (see --actuation)")
        return policy
    raise ValueError(f"unknown policy {name!r}; known: {', '.join(CONTROLLERS)} or the "
                     "path of a saved stable-baselines3 model (.zip)")


def make_env(task: str = ENV_ID, actuation: str = "wrench", obs: str = "state",
             noise: str = "paper-high", **kwargs: Any) -> Any:
    """``gymnasium.make(task, actuation=…, obs_mode=…, **scenario keywords, **kwargs)``;
    ``obs="belief"``: the sensors env in :class:`auv_gym.rl.belief.BeliefObservation`."""
    import gymnasium as gym

    import auv_gym  # noqa: F401  (registers the ids)

    if obs == "belief":
        from auv_gym.rl.belief import BeliefObservation

        return BeliefObservation(gym.make(task, actuation=actuation, obs_mode="sensors",
                                          **env_kwargs_for_noise(noise), **kwargs))
    return gym.make(task, actuation=actuation, obs_mode=obs, **env_kwargs_for_noise(noise),
                    **kwargs)


def build_env_policy(task: str, actuation: str, obs: str, noise: str,
                     policy: str) -> tuple[Any, Policy]:
    """(:func:`make_env`, :func:`load_policy`): the ``build`` of :func:`evaluate_policy`
    for an executor's workers (use with ``functools.partial``)."""
    env = make_env(task, actuation, obs, noise)
    return env, load_policy(policy, env)


def run_episode(env: Any, policy: Policy, seed: int) -> tuple[float, float, bool, list[float]]:
    """One episode from ``env.reset(seed=seed)``: (return, control energy, terminated,
    the task's weighted error after each step) — a pure function of (env, policy, seed)."""
    cfg = env.unwrapped.config
    task = cfg.task
    dt = cfg.control_dt
    reset = getattr(policy, "reset", None)
    errors: list[float] = []
    obs, info = env.reset(seed=seed)
    if reset is not None:
        reset()
    ret, energy = 0.0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.select_action(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        pose = np.concatenate([info["position_ned"], info["quaternion"]])[None]
        errors.append(float(task.cost(info["state"][None], pose,
                                      np.array([info["time"]]))[0]))
        tau = info["tau"]
        energy += float(tau @ tau) * dt
    return ret, energy, bool(terminated), errors


def _episodes(shared: tuple[bytes | None, Any], seeds: list[int]) -> list[Any]:
    """Episodes ``seeds`` on a copy of the env and policy of their own (an executor's
    task; threads must not share one env): ``build()``, or the pickled pair."""
    import pickle

    pair, build = shared
    env, policy = build() if build is not None else pickle.loads(pair)  # type: ignore[arg-type]
    try:
        return [run_episode(env, policy, k) for k in seeds]
    finally:
        env.close()


def evaluate_policy(env: Any, policy: Policy, episodes: int, seed: int,
                    policy_name: str = "", episode_returns: bool = False,
                    executor: object = "local", build: Any = None) -> dict[str, Any]:
    """Run ``episodes`` episodes (seeds seed, seed+1, …) and compute the metrics.

    Args:
        env: a ``gymnasium.make(ID, ...)`` env of the suite (with its TimeLimit).
        policy: has ``select_action(obs, info)`` (and optionally ``reset()``, called
            before each episode).
        episodes: N >= 2.
        seed: seed of the first episode.
        policy_name: reported as ``"policy"``.
        episode_returns: also return ``"returns"``, the list of the episodes' returns in
            seed order (for paired comparisons of policies on the same seeds).
        executor: where the episodes run (:mod:`auv_gym.executors`): groups of episodes
            as tasks, each on its own copy of env and policy (or ``build()``'s); the
            metrics are bitwise the local run's (episode k depends on its seed only).
        build: a picklable ``() -> (env, policy)`` the workers call instead of receiving
            copies (for policies that cannot be pickled, e.g. a saved SB3 model):
            ``functools.partial(build_env_policy, task, actuation, obs, noise, policy)``.

    Returns:
        A dict with :data:`RESULT_KEYS` (JSON-ready Python floats).
    """
    from scipy import stats

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 2:
        raise ValueError(f"episodes must be an integer >= 2 (ci95 needs two), got {episodes}")
    from auv_gym import executors

    seeds = list(range(seed, seed + episodes))
    runner = executors.resolve(executor)
    if runner is executors.LOCAL:
        results = [run_episode(env, policy, k) for k in seeds]
    else:
        size = max(1, -(-episodes // (4 * runner.workers)))
        groups = [seeds[i:i + size] for i in range(0, episodes, size)]
        import pickle

        # pickled once here (deepcopy cannot copy numba's dispatchers, and pickling them
        # from several threads at once races in numba)
        pair = None if build is not None else pickle.dumps((env, policy))
        results = [r for group in executors.ordered_map(
            runner, _episodes, groups, shared=(pair, build)) for r in group]
    returns, energies = [], []
    failures = 0
    sq_err_sum, n_steps = 0.0, 0
    for ret, energy, terminated, errors in results:  # in episode order
        for e in errors:
            sq_err_sum += e
        n_steps += len(errors)
        failures += terminated
        returns.append(ret)
        energies.append(energy)
    r = np.asarray(returns)
    mean = float(r.mean())
    std = float(r.std(ddof=1))
    half = float(stats.t.ppf(0.975, episodes - 1)) * std / math.sqrt(episodes)
    out = {
        "policy": policy_name,
        "episodes": episodes,
        "mean_return": mean,
        "std_return": std,
        "ci95": [mean - half, mean + half],
        "failure_rate": failures / episodes,
        "rms_error": math.sqrt(sq_err_sum / n_steps),
        "control_energy": float(np.mean(energies)),
    }
    if episode_returns:
        out["returns"] = [float(v) for v in returns]
    return out


def _saturation_moments(mu: Any, s: Any) -> tuple[Any, Any, Any]:
    """(E sat(y), E sat'(y), E sat(y)²) of sat = clip(·, -1, 1), y ~ N(mu, s²) (closed form)."""
    from scipy.stats import norm

    s = np.maximum(s, 1e-300)
    al, be = (-1.0 - mu) / s, (1.0 - mu) / s
    Pa, Pb, pa, pb = norm.cdf(al), norm.cdf(be), norm.pdf(al), norm.pdf(be)
    inside = Pb - Pa
    mean = -Pa + (1.0 - Pb) + mu * inside + s * (pa - pb)
    second = Pa + (1.0 - Pb) + mu**2 * inside + 2 * mu * s * (pa - pb) \
        + s**2 * (inside + al * pa - be * pb)
    return mean, inside, second


def predicted_lqr_return(env: Any, horizon: int | None = None) -> float:
    """LQR's expected return on AUVStabilize from the moment equations of the closed loop.

    The paper's Gaussian closure (eq. 5a/5b) applied to the *controlled* vehicle, on the
    env's own grid: over a control step the action ``a = sat(-K x_k)`` (clipped to
    [-1, 1]) is held, and each substep of length h is ``x ← x + h (a(x, 0) + B_u a) +
    g √h ξ`` (the drift of eq. 2, ``B_u = diag(tau_max / (m, m, m, Ix, Iy, Iz))``,
    additive noise g). The closure is on the joint Gaussian of ``(x, x_k)`` (12-D, because
    the held action depends on the state at the step's start); the saturation enters
    through its exact Gaussian moments (statistical linearization: ``E a_j`` and the gain
    ``D_j = P(|y_j| < 1)``, ``y = -K x_k``, Stein's lemma for the covariances):

        E[x'] = E[x] + h (a(E[x], 0) + ½ Σ_pq P_pq ∂²a/∂x_p∂x_q + B_u E[a])    (eq. 5a)
        P'    = F P Fᵀ + diag(h g², 0),  F = [[I + h J(E[x]), -h B_u D K], [0, I]]  (5b)

    and at each step's end ``x_k ← x``. The expected reward of a step is
    ``-(tr(W Σ) + λ Σ_j E[a_j²])`` with ``Σ = P + m mᵀ`` (W the reward weights), the
    chance of lost control neglected (none in practice). The initial law is the uniform
    start box, entering through its mean 0 and covariance ``high²/3`` (the closure's
    Gaussian assumption is then an approximation from the first step).

    Returns:
        the predicted mean of the undiscounted return over ``horizon`` steps (default the
        env's ``max_episode_steps``).
    """
    from auv_gym.control import lqr_design
    from auv_gym.dynamics import drift, hessian, jacobian
    from auv_gym.noise import AdditiveNoise

    cfg = env.unwrapped.config
    if cfg.task.name != "stabilize" or not cfg.actuation.is_diagonal_wrench:
        raise ValueError("the closed-loop moment prediction is for AUVStabilize with wrench")
    if not isinstance(cfg.noise, AdditiveNoise) or cfg.disturbance is not None:
        raise ValueError("the closed-loop moment prediction needs additive noise, no "
                         "disturbance")
    steps = horizon or env.spec.max_episode_steps
    K, _ = lqr_design(cfg)
    p = cfg.vehicle
    Bu = np.diag(p.input_scale * np.asarray(cfg.tau_max))
    H = hessian(p)
    g2 = np.asarray(cfg.noise.gamma) ** 2
    W = np.diag(cfg.task.weights)
    h, n_sub = cfg.h, cfg.substeps
    m = np.zeros(12)
    high = np.asarray(cfg.task.init_high)
    P = np.zeros((12, 12))
    P[:6, :6] = P[6:, 6:] = P[:6, 6:] = P[6:, :6] = np.diag(high**2 / 3.0)
    eye = np.eye(6)
    Qn = np.zeros((12, 12))
    Qn[:6, :6] = np.diag(h * g2)
    total = 0.0
    for _ in range(steps):
        mu_y = -K @ m[6:]
        s_y = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", K, P[6:, 6:], K), 0.0))
        mean_a, gain, second_a = _saturation_moments(mu_y, s_y)
        BDK = Bu @ (gain[:, None] * K)
        Bmean = Bu @ mean_a
        for _ in range(n_sub):
            mx = m[:6]
            mean_drift = drift(mx, np.zeros(6), p) + 0.5 * np.einsum("ipq,pq->i", H, P[:6, :6])
            F = np.eye(12)
            F[:6, :6] = eye + h * jacobian(mx, p)
            F[:6, 6:] = -h * BDK
            m = np.concatenate([mx + h * (mean_drift + Bmean), m[6:]])
            P = F @ P @ F.T + Qn
        Sx = P[:6, :6] + np.outer(m[:6], m[:6])
        total -= float(np.trace(W @ Sx) + cfg.action_weight * np.sum(second_a))
        # the next step's action is held from here: x_k <- x
        m[6:] = m[:6]
        P[6:, :] = P[:6, :]
        P[:, 6:] = P[:, :6]
    return total
