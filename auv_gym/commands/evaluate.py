"""``auv-gym evaluate``: run a policy on a task of the suite and report its metrics.

    auv-gym evaluate --policy NAME|FILE.zip [--task ID] [--actuation NAME] [--obs MODE]
                     [--episodes N] [--seed S] [--noise NOISE] [--json]

Episode k (k = 0 … N-1) is reset with seed S + k. The metrics, the noise scenarios and
policy loading are library code (:mod:`auv_gym.evaluation`, defined there and in
``--help``); this module is the command line around them and re-exports ``ENV_ID``,
``env_kwargs_for_noise``, ``evaluate_policy`` and ``load_policy`` for older callers.
``--task`` choices come from :data:`auv_gym.envs.tasks.TASKS`, ``--actuation`` from
:data:`auv_gym.envs.actuation.ACTUATIONS`, ``--policy`` names from
:data:`auv_gym.control.CONTROLLERS`; a controller that cannot serve the combination says
why (exit 2).

``--rerun FILE.rrd`` also writes the first ``--rerun-episodes`` K episodes (default 1) to
one Rerun recording, episode k under the entity prefix ``episode-<k>/`` (the project's
episode tree: ``episode-<k>/world/auv``, ``episode-<k>/state/v/vx``, …,
``episode-<k>/action/<channel>`` (the action as applied, clipped to [-1, 1]),
``episode-<k>/tau/…``, ``episode-<k>/obs/…``, ``episode-<k>/reward``), with one tab per
episode in its blueprint (:func:`episodes_blueprint`). One file, because the viewer then
scrubs every episode on the same ``sim_time`` cursor and one ``auv-gym view FILE.rrd``
opens them all. The metrics are unchanged: the recording only watches the episodes.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from auv_gym.cli import UsageError, positive_int, print_json
from auv_gym.evaluation import (  # noqa: F401  (re-exported)
    CORRELATED_DISTURBANCE,
    ENV_ID,
    NOISE_CHOICES,
    RESULT_KEYS,
    SCENARIOS,
    Policy,
    env_kwargs_for_noise,
    evaluate_policy,
    load_policy,
)


def _registries() -> tuple[tuple[str, ...], tuple[str, ...], dict[str, str]]:
    """The task ids, actuation names and controller help: the CLI's choices."""
    from auv_gym.control import CONTROLLER_HELP
    from auv_gym.envs.actuation import ACTUATIONS
    from auv_gym.envs.tasks import TASKS

    return tuple(TASKS), tuple(ACTUATIONS), CONTROLLER_HELP


def add_parser(subparsers: Any) -> None:
    tasks, actuations, controllers = _registries()
    scen = "; ".join(f"{k} = {v[1]}" for k, v in SCENARIOS.items())
    ctl = "; ".join(f"{k} = {v}" for k, v in controllers.items())
    p = subparsers.add_parser(
        "evaluate",
        help="run a policy on a task of the suite and report return, failures, error, energy",
        description="Run --episodes episodes of a task (episode k reset with seed S+k) "
                    "under a policy and print its metrics.",
        epilog=(
            "metrics: mean_return = mean of the undiscounted episode returns; "
            "std_return = their sample standard deviation (ddof=1); "
            "ci95 = [lo, hi], the 95% Student-t interval of the mean return "
            "(mean ± t(0.975, N-1)·std/√N); "
            "failure_rate = fraction of episodes ended by termination (lost control: "
            "|v| > 5 m/s or |ω| > 5 rad/s, or the task's failure, e.g. too far from the "
            "station or the path); "
            "rms_error = sqrt(mean over all steps of the task's weighted error, the "
            "reward's state term, e.g. Σ w_i x_i² on AUVStabilize), true state after each "
            "step; control_energy = mean over episodes of Σ |tau|² Δt (body forces N and "
            "moments N·m, control step Δt). "
            f"noise: {scen}. controllers: {ctl}. Ids also work as auv_gym:ID "
            "(e.g. gymnasium.make('auv_gym:AUVTrack-v0'))."
        ),
    )
    p.add_argument("--policy", required=True, metavar="|".join(controllers) + "|FILE.zip",
                   help="the policy: a classical controller or a saved stable-baselines3 "
                        "model, e.g. auv_gym/rl/models/sac_auvstabilize.zip. Loading a model "
                        "runs none of its pickled code (fields and VecNormalize statistics "
                        "through an allowlist of numpy, Gymnasium and stable-baselines3 "
                        "classes, tensors with torch's weights_only loader); it uses the "
                        "statistics its metadata names (<stem>.json or metadata.json, "
                        "sha256-checked; rl-zoo3's config.yml), never a pickle merely "
                        "lying beside it. Still trusted: the installed packages. Where "
                        "the metadata records the env a model was trained on (task, obs, "
                        "actuation), --task/--obs/--actuation must match it (exit 2 "
                        "otherwise, naming the value to pass)")
    p.add_argument("--task", default=ENV_ID, metavar="|".join(tasks),
                   help=f"the task (default {ENV_ID})")
    p.add_argument("--actuation", default="wrench", metavar="|".join(actuations),
                   help="wrench (6-D force/moment), thrusters (8-thruster vectored layout, "
                        "per-thruster saturation) or torpedo (surge + fin moments, "
                        "underactuated); default wrench")
    p.add_argument("--episodes", default="10", metavar="N",
                   help="number of episodes, >= 2 (default 10)")
    p.add_argument("--seed", default="0", metavar="S",
                   help="seed of the first episode; episode k uses S+k (default 0)")
    p.add_argument("--noise", default="paper-high", metavar="|".join(NOISE_CHOICES),
                   help="process noise scenario (default paper-high, eq. 10)")
    p.add_argument("--obs", default="state", metavar="state|sensors|belief",
                   help="observation mode of the env (default state); belief: the sensors "
                        "env seen through LQG's EKF, the policy observing its mean "
                        "(auv_gym.rl.belief; AUVStabilize-v0; lqr there is LQG)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    from auv_gym.commands._executor import add_ray_option

    add_ray_option(p, "groups of episodes (each worker builds the env and loads the policy "
                      "itself; not with --rerun)")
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
    from auv_gym.evaluation import make_env
    from auv_gym.executors import LOCAL

    tasks, actuations, _ = _registries()
    episodes = positive_int("--episodes", args.episodes, minimum=2)
    seed = _int("--seed", args.seed)
    if seed < 0:
        raise UsageError(f"--seed: must be >= 0, got {seed}")
    if args.noise not in NOISE_CHOICES:
        raise UsageError(f"--noise: expected one of {', '.join(NOISE_CHOICES)}, "
                         f"got {args.noise!r}")
    if args.obs not in ("state", "sensors", "belief"):
        raise UsageError(f"--obs: expected state, sensors or belief, got {args.obs!r}")
    task = args.task[len("auv_gym:"):] if args.task.startswith("auv_gym:") else args.task
    if task not in tasks:
        raise UsageError(f"--task: expected one of {', '.join(tasks)}, got {args.task!r}")
    if args.actuation not in actuations:
        raise UsageError(f"--actuation: expected one of {', '.join(actuations)}, "
                         f"got {args.actuation!r}")
    if args.obs == "belief" and (task != ENV_ID or args.policy == "lqg"):
        raise UsageError("--obs belief: only AUVStabilize-v0 and not with --policy lqg (the "
                         "belief is LQG's filter already: lqr on it is LQG)")
    _check_trained_env(args.policy, {"--task": task, "--obs": args.obs,
                                     "--actuation": args.actuation})
    rerun, rerun_k = _rerun_args(args, episodes)
    if rerun is not None and args.ray is not None:
        raise UsageError("--ray: cannot be combined with --rerun (the recording is made of "
                         "the episodes run in this process)")
    env = make_env(task, args.actuation, args.obs, args.noise)
    try:
        policy = load_policy(args.policy, env)
    except ValueError as e:
        raise UsageError(f"--policy: {e}") from None
    if rerun is not None:
        env = keep_episodes(env, rerun_k)
    from auv_gym.commands._executor import executor_from_args

    executor = executor_from_args(args)
    build = None
    if executor is not LOCAL:
        import functools

        from auv_gym.evaluation import build_env_policy

        build = functools.partial(build_env_policy, task, args.actuation, args.obs,
                                  args.noise, args.policy)
    res = evaluate_policy(env, policy, episodes, seed, policy_name=args.policy,
                          executor=executor, build=build)
    env.close()
    _print_result(args, res, task, episodes, seed)  # before the recording: never lost
    if rerun is not None:
        from auv_gym.envs.single import obs_names

        cfg = env.unwrapped.config
        write_recording(rerun, env.buffers, seed,
                        f"auv-gym evaluate: {task}, {args.actuation}, {args.policy}, "
                        f"noise {args.noise}, obs {args.obs}",
                        (obs_names(cfg) if args.obs != "belief"
                         else [f"{n}_belief" for n in cfg.task.obs_names()]),
                        list(cfg.actuation.channels))
        print(f"wrote {rerun}", file=sys.stderr)
    return 0


def _print_result(args: argparse.Namespace, res: dict[str, Any], task: str, episodes: int,
                  seed: int) -> None:
    if args.json:
        print_json(res)
        return
    lo, hi = res["ci95"]
    print(f"{task}, actuation {args.actuation}, policy {args.policy}, noise {args.noise}, "
          f"obs {args.obs}, {episodes} episodes from seed {seed}")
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


# ----- --rerun ------------------------------------------------------------------------------
def _rerun_args(args: argparse.Namespace, episodes: int) -> tuple[Any, int]:
    from auv_gym.commands._rerun import rerun_path

    path = rerun_path("--rerun", args.rerun)
    k = positive_int("--rerun-episodes", args.rerun_episodes, minimum=1)
    if k > episodes:
        raise UsageError(f"--rerun-episodes: must be <= --episodes ({episodes}), got {k}")
    return path, k


def _check_trained_env(policy: str, given: dict[str, str]) -> None:
    """A model file is scored on the env its metadata says it was trained on: a belief
    model (obs belief) fed the raw state would act on the wrong numbers (both are 6-D
    boxes), so a mismatch is refused, naming the option and the value to pass."""
    from auv_gym.rl.policy import is_model_path, trained_env

    if not is_model_path(policy):
        return
    try:
        found = trained_env(policy)
    except ValueError as e:
        raise UsageError(f"--policy: {e}") from None
    if found is None:
        return
    meta_path, rec = found
    for opt, key in (("--task", "env_id"), ("--obs", "obs"), ("--actuation", "actuation")):
        if key in rec and rec[key] != given[opt]:
            raise UsageError(f"{opt}: {policy} was trained with {key} {rec[key]} (its "
                             f"metadata {meta_path.name}), got {given[opt]}; pass {opt} "
                             f"{rec[key]}")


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
                "position_ned": info["position_ned"], "quaternion": info["quaternion"],
                "reference_position": info.get("reference_position")}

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


def episodes_blueprint(prefixes: list[str], names: list[str],
                       action_names: list[str] | None = None,
                       obs_names: list[str] | None = None) -> Any:
    """One tab per episode, each the project's "episode" layout under its prefix, with the
    panels of the env's own action and observation components (e.g. 8 thrusters)."""
    import rerun.blueprint as rrb

    from auv_gym.rerun_log import TIMELINE_TIME, default_blueprint

    tabs = []
    for prefix, name in zip(prefixes, names, strict=True):
        root = default_blueprint("episode", prefix=prefix, action_names=action_names,
                                 obs_names=obs_names).root_container
        root.name = name
        tabs.append(root)
    return rrb.Blueprint(rrb.Tabs(*tabs, active_tab=0), rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=TIMELINE_TIME))


def write_recording(path: Any, buffers: list[Any], seed: int, name: str,
                    obs_names: list[str] | None = None,
                    action_names: list[str] | None = None) -> Any:
    """Episode k of ``buffers`` (reset with seed ``seed + k``) under ``episode-<k>/``.

    Raises:
        UsageError: the file cannot be written (names ``--rerun``).
    """
    from auv_gym import rerun_log as rl
    from auv_gym.commands._rerun import write_failed

    prefixes = [f"episode-{k}" for k in range(len(buffers))]
    names = [f"episode {k} (seed {seed + k})" for k in range(len(buffers))]
    try:
        with rl.Recording(path, blueprint=episodes_blueprint(prefixes, names, action_names,
                                                             obs_names),
                          recording_name=name) as rec:
            for prefix, buf in zip(prefixes, buffers, strict=True):
                extra = {} if action_names in (None, ["X", "Y", "Z", "K", "M", "N"]) \
                    else {"action_names": action_names}
                buf.log(rec, prefix=prefix, obs_names=obs_names, **extra)
    except OSError as e:
        raise write_failed("--rerun", path, e) from None
    return path
