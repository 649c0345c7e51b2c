"""``auv-gym evaluate``: run a policy on ``AUVStabilize-v0`` and report its metrics.

    auv-gym evaluate --policy zero|lqr|fl|FILE.zip --episodes N --seed S [--noise NOISE]
                     [--obs MODE] [--json]

Episode k (k = 0 … N-1) is reset with seed S + k. The metrics (also in ``--help``):

- ``mean_return``: mean over episodes of the undiscounted return Σ_t r_t.
- ``std_return``: sample standard deviation (ddof = 1) of the returns.
- ``ci95``: ``[lo, hi]``, the two-sided 95 % Student-t interval of the mean return,
  ``mean ± t_{0.975, N-1} · std / √N`` (hence N ≥ 2).
- ``failure_rate``: fraction of episodes that ended by lost control (terminated).
- ``rms_error``: RMS of the weighted state error over all steps of all episodes,
  ``sqrt(mean_t Σ_i w_i x_i(t)²)`` with the env's reward weights w and the true state
  after each step (so it is comparable across observation modes).
- ``control_energy``: mean over episodes of ``Σ_t |tau_t|² Δt`` (tau the commanded
  forces and moments in N and N·m, Δt the control step), in N²·s (mixed with (N·m)²·s).

``--noise``: ``paper-low``, ``paper-high`` (default), ``rough-sea``, ``none`` (additive
presets, SPEC §1); ``force-proportional`` (relative coefficients 0.05 /√Hz on every axis,
:data:`auv_gym.envs.config.DEFAULT_NOISE_REL`); ``correlated`` (the ``paper-high`` white
noise plus an Ornstein–Uhlenbeck disturbance with stationary std 10 % of ``tau_max``, i.e.
2 N and 0.1 N·m, and correlation time 2 s: :data:`CORRELATED_DISTURBANCE`).

Policies are looked up by :func:`load_policy`: the classical controllers by name, saved
stable-baselines3 models (``--policy path/to/model.zip``) through :mod:`auv_gym.rl.policy`.

``--rerun FILE.rrd`` also writes the first ``--rerun-episodes`` K episodes (default 1) to
one Rerun recording, episode k under the entity prefix ``episode-<k>/`` (the project's
episode tree: ``episode-<k>/world/auv``, ``episode-<k>/state/v/vx``, …,
``episode-<k>/action/X`` (the action as applied, clipped to [-1, 1]),
``episode-<k>/tau/…``, ``episode-<k>/obs/…``, ``episode-<k>/reward``), with one tab per
episode in its blueprint (:func:`episodes_blueprint`). One file, because the viewer then
scrubs every episode on the same ``sim_time`` cursor and one ``auv-gym view FILE.rrd``
opens them all. The metrics are unchanged: the recording only watches the episodes.
"""

from __future__ import annotations

import argparse
import math
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from auv_gym.cli import UsageError, positive_int, print_json

ENV_ID = "AUVStabilize-v0"
NOISE_CHOICES = ("paper-low", "paper-high", "rough-sea", "none", "force-proportional",
                 "correlated")
#: The OU disturbance of ``--noise correlated``: std 10 % of tau_max, correlation time 2 s.
CORRELATED_DISTURBANCE = {"std": (2.0, 2.0, 2.0, 0.1, 0.1, 0.1), "correlation_time": 2.0}
RESULT_KEYS = ("policy", "episodes", "mean_return", "std_return", "ci95", "failure_rate",
               "rms_error", "control_energy")


class Policy(Protocol):
    """Anything with ``select_action(obs, info=None) -> normalized action``."""

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None
                      ) -> npt.NDArray[Any]: ...


def load_policy(name: str, env: Any) -> Policy:
    """The policy called ``name`` for ``env``.

    The classical controllers of :mod:`auv_gym.control` (``zero``, ``lqr``, ``fl``), built
    from the env's configuration, or the path of a saved stable-baselines3 model (a
    ``.zip``, SAC or PPO, with the VecNormalize statistics its metadata names), loaded by
    :func:`auv_gym.rl.policy.load_sb3_policy` (deterministic actions; needs the ``rl`` extra).

    Raises:
        ValueError: unknown policy name, or a model file that cannot be loaded.
    """
    from auv_gym.control import CONTROLLERS, make_controller

    if name in CONTROLLERS:
        return make_controller(name, env)
    if name.endswith(".zip") or "/" in name:
        try:
            from auv_gym.rl.policy import load_sb3_policy
        except ImportError as e:
            raise ValueError(f"loading a saved model needs the 'rl' extra ({e})") from None
        policy = load_sb3_policy(name)
        obs_dim = env.observation_space.shape[-1]
        if policy.obs_dim != obs_dim:
            raise ValueError(f"{name} was trained on {policy.obs_dim}-D observations, the "
                             f"env gives {obs_dim}-D ones (see --obs)")
        return policy
    raise ValueError(f"unknown policy {name!r}; known: {', '.join(CONTROLLERS)} or the "
                     "path of a saved stable-baselines3 model (.zip)")


def env_kwargs_for_noise(noise: str) -> dict[str, Any]:
    """The ``gymnasium.make`` kwargs of a ``--noise`` value (see the module docstring)."""
    if noise == "correlated":
        return {"noise": "paper-high", "disturbance": dict(CORRELATED_DISTURBANCE)}
    if noise in NOISE_CHOICES:
        return {"noise": noise}
    raise ValueError(f"unknown noise {noise!r}; known: {', '.join(NOISE_CHOICES)}")


def evaluate_policy(env: Any, policy: Policy, episodes: int, seed: int,
                    policy_name: str = "") -> dict[str, Any]:
    """Run ``episodes`` episodes (seeds seed, seed+1, …) and compute the metrics.

    Args:
        env: a ``gymnasium.make("AUVStabilize-v0", ...)`` env (with its TimeLimit).
        policy: has ``select_action(obs, info)``.
        episodes: N >= 2.
        seed: seed of the first episode.
        policy_name: reported as ``"policy"``.

    Returns:
        A dict with :data:`RESULT_KEYS` (JSON-ready Python floats).
    """
    from scipy import stats

    if episodes < 2:
        raise ValueError(f"episodes must be >= 2 (ci95 needs two), got {episodes}")
    cfg = env.unwrapped.config
    w = np.asarray(cfg.state_weights)
    dt = cfg.control_dt
    returns, energies = [], []
    failures = 0
    sq_err_sum, n_steps = 0.0, 0
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        ret, energy = 0.0, 0.0
        terminated = truncated = False
        while not (terminated or truncated):
            action = policy.select_action(obs, info)
            obs, reward, terminated, truncated, info = env.step(action)
            ret += float(reward)
            x = info["state"]
            sq_err_sum += float(w @ (x * x))
            n_steps += 1
            tau = info["tau"]
            energy += float(tau @ tau) * dt
        failures += bool(terminated)
        returns.append(ret)
        energies.append(energy)
    r = np.asarray(returns)
    mean = float(r.mean())
    std = float(r.std(ddof=1))
    half = float(stats.t.ppf(0.975, episodes - 1)) * std / math.sqrt(episodes)
    return {
        "policy": policy_name,
        "episodes": episodes,
        "mean_return": mean,
        "std_return": std,
        "ci95": [mean - half, mean + half],
        "failure_rate": failures / episodes,
        "rms_error": math.sqrt(sq_err_sum / n_steps),
        "control_energy": float(np.mean(energies)),
    }


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="run a policy on AUVStabilize-v0 and report return, failures, error, energy",
        description="Run --episodes episodes of AUVStabilize-v0 (episode k reset with seed "
                    "S+k) under a policy and print its metrics.",
        epilog=(
            "metrics: mean_return = mean of the undiscounted episode returns; "
            "std_return = their sample standard deviation (ddof=1); "
            "ci95 = [lo, hi], the 95% Student-t interval of the mean return "
            "(mean ± t(0.975, N-1)·std/√N); "
            "failure_rate = fraction of episodes ended by lost control (|v| > 5 m/s or "
            "|ω| > 5 rad/s); "
            "rms_error = sqrt(mean over all steps of Σ w_i x_i²), the RMS weighted state "
            "error (reward weights w, true state after each step); "
            "control_energy = mean over episodes of Σ |tau|² Δt (commanded forces N and "
            "moments N·m, control step Δt). "
            "--noise correlated = paper-high plus an Ornstein-Uhlenbeck disturbance "
            "(std 2 N / 0.1 N·m, correlation time 2 s); force-proportional uses relative "
            "coefficients 0.05 on every axis."
        ),
    )
    p.add_argument("--policy", required=True, metavar="zero|lqr|fl|FILE.zip",
                   help="the policy: a classical controller (zero action, LQR, feedback "
                        "linearizing) or a saved stable-baselines3 model, e.g. "
                        "auv_gym/rl/models/sac_auvstabilize.zip. Loading a model runs "
                        "none of its pickled code (fields and VecNormalize statistics "
                        "through an allowlist of numpy, Gymnasium and stable-baselines3 "
                        "classes, tensors with torch's weights_only loader); it uses the "
                        "statistics its metadata names (<stem>.json or metadata.json, "
                        "sha256-checked; rl-zoo3's config.yml), never a pickle merely "
                        "lying beside it. Still trusted: the installed packages")
    p.add_argument("--episodes", default="10", metavar="N",
                   help="number of episodes, >= 2 (default 10)")
    p.add_argument("--seed", default="0", metavar="S",
                   help="seed of the first episode; episode k uses S+k (default 0)")
    p.add_argument("--noise", default="paper-high", metavar="|".join(NOISE_CHOICES),
                   help="process noise (default paper-high, eq. 10)")
    p.add_argument("--obs", default="state", metavar="state|sensors",
                   help="observation mode of the env (default state)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    from auv_gym.commands._rerun import add_rerun_option

    add_rerun_option(p, "the first --rerun-episodes episodes (one tab each)")
    p.add_argument("--rerun-episodes", default="1", metavar="K",
                   help="episodes in the --rerun recording, 1 <= K <= N (default 1)")
    p.set_defaults(run=run)


def _int(option: str, text: str) -> int:
    try:
        return int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{option}: expected an integer, got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import auv_gym  # noqa: F401  (registers the env)

    episodes = positive_int("--episodes", args.episodes, minimum=2)
    seed = _int("--seed", args.seed)
    if seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {seed}")
    if args.noise not in NOISE_CHOICES:
        raise UsageError(f"--noise: expected one of {', '.join(NOISE_CHOICES)}, "
                         f"got {args.noise!r}")
    if args.obs not in ("state", "sensors"):
        raise UsageError(f"--obs: expected state or sensors, got {args.obs!r}")
    rerun, rerun_k = _rerun_args(args, episodes)
    env = gym.make(ENV_ID, obs_mode=args.obs, **env_kwargs_for_noise(args.noise))
    try:
        policy = load_policy(args.policy, env)
    except ValueError as e:
        raise UsageError(f"--policy: {e}") from None
    if rerun is not None:
        env = keep_episodes(env, rerun_k)
    res = evaluate_policy(env, policy, episodes, seed, policy_name=args.policy)
    env.close()
    if rerun is not None:
        from auv_gym.envs.stabilize import obs_names

        write_recording(rerun, env.buffers, seed,
                        f"auv-gym evaluate: {args.policy}, noise {args.noise}, obs {args.obs}",
                        obs_names(env.unwrapped.config))
    if args.json:
        print_json(res)
        return 0
    lo, hi = res["ci95"]
    print(f"AUVStabilize-v0, policy {args.policy}, noise {args.noise}, obs {args.obs}, "
          f"{episodes} episodes from seed {seed}")
    rows = [
        ("mean_return", f"{res['mean_return']:.4f}"),
        ("std_return", f"{res['std_return']:.4f}"),
        ("ci95", f"[{lo:.4f}, {hi:.4f}]"),
        ("failure_rate", f"{res['failure_rate']:.3f}"),
        ("rms_error", f"{res['rms_error']:.5f}"),
        ("control_energy", f"{res['control_energy']:.4f}"),
    ]
    for key, val in rows:
        print(f"  {key:<15} {val}")
    return 0


# ----- --rerun ------------------------------------------------------------------------------
def _rerun_args(args: argparse.Namespace, episodes: int) -> tuple[Any, int]:
    from auv_gym.commands._rerun import rerun_path

    path = rerun_path("--rerun", args.rerun)
    k = positive_int("--rerun-episodes", args.rerun_episodes, minimum=1)
    if k > episodes:
        raise UsageError(f"--rerun-episodes: must be <= --episodes ({episodes}), got {k}")
    return path, k


def keep_episodes(env: Any, k: int) -> Any:
    """``env`` wrapped to keep its first ``k`` episodes in EpisodeBuffers (``.buffers``).

    A plain forwarding ``gymnasium.Wrapper``: it draws no random numbers and changes no
    return value, so the metrics are those of the bare env.
    """
    import gymnasium as gym

    from auv_gym.rerun_log import EpisodeBuffer

    def points(obs: Any, info: dict[str, Any]) -> dict[str, Any]:
        return {"time": info["time"], "state": info["state"],
                "obs": np.asarray(obs, dtype=np.float64),
                "position_ned": info["position_ned"], "quaternion": info["quaternion"]}

    class KeepEpisodes(gym.Wrapper):
        def __init__(self) -> None:
            super().__init__(env)
            self.buffers: list[EpisodeBuffer] = []
            self._recording = False

        def reset(self, **kwargs: Any) -> Any:
            obs, info = self.env.reset(**kwargs)
            self._recording = len(self.buffers) < k
            if self._recording:
                self.buffers.append(EpisodeBuffer(capacity=512))
                self.buffers[-1].start(**points(obs, info))
            return obs, info

        def step(self, action: Any) -> Any:
            obs, reward, terminated, truncated, info = self.env.step(action)
            if self._recording:
                a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
                self.buffers[-1].step(action=a, reward=float(reward), tau=info["tau"],
                                      **points(obs, info))
            return obs, reward, terminated, truncated, info

    return KeepEpisodes()


def episodes_blueprint(prefixes: list[str], names: list[str]) -> Any:
    """One tab per episode, each the project's "episode" layout under its prefix."""
    import rerun.blueprint as rrb

    from auv_gym.rerun_log import TIMELINE_TIME, default_blueprint

    tabs = []
    for prefix, name in zip(prefixes, names, strict=True):
        root = default_blueprint("episode", prefix=prefix).root_container
        root.name = name
        tabs.append(root)
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=TIMELINE_TIME))


def write_recording(path: Any, buffers: list[Any], seed: int, name: str,
                    obs_names: list[str] | None = None) -> Any:
    """Episode k of ``buffers`` (reset with seed ``seed + k``) under ``episode-<k>/``.

    Raises:
        UsageError: the file cannot be written (names ``--rerun``).
    """
    from auv_gym import rerun_log as rl
    from auv_gym.commands._rerun import write_failed

    prefixes = [f"episode-{k}" for k in range(len(buffers))]
    names = [f"episode {k} (seed {seed + k})" for k in range(len(buffers))]
    try:
        with rl.Recording(path, blueprint=episodes_blueprint(prefixes, names),
                          recording_name=name) as rec:
            for prefix, buf in zip(prefixes, buffers, strict=True):
                buf.log(rec, prefix=prefix, obs_names=obs_names)
    except OSError as e:
        raise write_failed("--rerun", path, e) from None
    return path
