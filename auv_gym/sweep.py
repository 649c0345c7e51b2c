"""RL sweeps: training seeds × tasks × algorithms as independent trials on an executor
(``auv-gym sweep``; Ray tasks with ``--ray``), resumable, with the statistics of
:mod:`auv_gym.rl.stats` on the finished trials.

Layout of ``out``::

    <task>/<algo>-<seed>/      what ``auv-gym train`` writes (auv_gym.rl.train.train),
                               staged: the folder exists only once its run has finished
    <task>/<algo>-<seed>.json  the trial's score: its last model's returns on
                               ``eval_episodes`` evaluation episodes (atomic file)
    <task>/reference.json      the classical controllers' returns on the same episodes
    summary.json               per algorithm: IQM, median, mean, optimality gap (95%
                               stratified-bootstrap CIs) and the performance profile

Each trial is a pure function of (algorithm, task, seed, settings): ``train`` seeds
everything from the seed and uses one torch thread, so a trial computed on any worker,
or again after a worker died, writes the same files. **Resuming**: a trial whose score
file exists is done and is not run again; an interrupted trial (Ctrl-C, a killed worker,
a lost node) left no folder under its final name (:func:`auv_gym.outputs.staged_dir`) nor
a score, and runs again from its seed. ``summary.json`` is written last, atomically, from
the score files alone, so it always describes finished trials.

Scores (:func:`auv_gym.rl.stats.normalized_score`, per seed and evaluation episode, the
statistics stratified by task): the agent's returns against those of the best classical
controller on the same task and episodes (best mean return among
:data:`auv_gym.control.CONTROLLERS` that can serve the task): 1 = as good as it, higher
is better.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Seed of the first evaluation episode of every trial and reference (episode k: +k);
#: apart from the training seeds' streams.
EVAL_SEED = 10_000


@dataclass(frozen=True)
class SweepSettings:
    """What every trial shares (part of each trial's identity)."""

    timesteps: int | None = None
    noise: str = "paper-high"
    eval_episodes: int = 10
    hyperparams: dict[str, dict[str, Any]] = field(default_factory=dict)
    overrides: dict[str, Any] = field(default_factory=dict)


def trial_name(algo: str, seed: int) -> str:
    return f"{algo}-{seed}"


def plan(algos: Sequence[str], tasks: Sequence[str], seeds: Sequence[int],
         ) -> list[tuple[str, str, int]]:
    """The trials (algo, task, seed), in the fixed order of the summary."""
    return [(a, t, int(s)) for t, a, s in itertools.product(tasks, algos, seeds)]


def check_tasks(tasks: Sequence[str]) -> None:
    """Refuse (ValueError naming the task) a task that training cannot use."""
    from auv_gym.envs.tasks import TASKS

    for t in tasks:
        if t not in TASKS:
            raise ValueError(f"tasks: unknown task {t!r}; known: {', '.join(TASKS)}")


def _returns(task: str, policy: Any, env: Any, episodes: int) -> list[float]:
    from auv_gym.evaluation import run_episode

    return [run_episode(env, policy, EVAL_SEED + k)[0] for k in range(episodes)]


def _env(task: str, noise: str) -> Any:
    from auv_gym.evaluation import make_env

    return make_env(task, "wrench", "state", noise)


def run_trial(shared: tuple[str, SweepSettings], trial: tuple[str, str, int],
              ) -> dict[str, Any]:
    """Train one trial into ``out/<task>/<algo>-<seed>`` and score its last model; writes
    the score file last (atomically) and returns its content. An executor's task."""
    from auv_gym.outputs import atomic_write
    from auv_gym.rl.policy import load_sb3_policy
    from auv_gym.rl.train import train

    out, st = shared
    algo, task, seed = trial
    folder = Path(out) / task / trial_name(algo, seed)
    hp = st.hyperparams.get(algo)
    res = train(algo, timesteps=st.timesteps, seed=seed, noise=st.noise, out=folder,
                hyperparams=hp, overrides=st.overrides or None, progress=False,
                command=f"auv-gym sweep (trial {task} {algo} seed {seed})", task=task)
    env = _env(task, st.noise)
    try:
        policy = load_sb3_policy(res.last_model)
        returns = _returns(task, policy, env, st.eval_episodes)
    finally:
        env.close()
    score = {"algo": algo, "task": task, "seed": seed, "model": str(res.last_model),
             "eval_seed": EVAL_SEED, "returns": returns,
             "timesteps": res.metadata.get("timesteps"),
             "wall_time_s": res.metadata.get("wall_time_s")}
    atomic_write(folder.with_suffix(".json"), json.dumps(score, indent=1) + "\n")
    return score


def run_reference(shared: tuple[str, SweepSettings], task: str) -> dict[str, Any]:
    """The classical controllers' returns on the trials' evaluation episodes of ``task``
    (those that cannot serve it are skipped, with their reason); writes
    ``out/<task>/reference.json``."""
    from auv_gym.control import CONTROLLERS, make_controller
    from auv_gym.outputs import atomic_write

    out, st = shared
    env = _env(task, st.noise)
    ref: dict[str, Any] = {"task": task, "eval_seed": EVAL_SEED, "returns": {},
                           "skipped": {}}
    try:
        for name in CONTROLLERS:
            try:
                ctl = make_controller(name, env)
            except ValueError as e:
                ref["skipped"][name] = str(e)
                continue
            ref["returns"][name] = _returns(task, ctl, env, st.eval_episodes)
    finally:
        env.close()
    path = Path(out) / task / "reference.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, json.dumps(ref, indent=1) + "\n")
    return ref


def _done(path: Path, episodes: int) -> dict[str, Any] | None:
    """A finished trial's (or reference's) file with ``episodes`` evaluation episodes."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    rets = data.get("returns")
    n = len(rets) if isinstance(rets, list) else len(next(iter(rets.values()), []))
    return data if n == episodes else None


def run_sweep(algos: Sequence[str], tasks: Sequence[str], seeds: Sequence[int],
              out: str | Path, settings: SweepSettings | None = None,
              executor: object = "local", log: Any = None) -> dict[str, Any]:
    """Run the trials not yet finished under ``out``, then write ``summary.json``.

    Args:
        algos: ``"sac"``, ``"ppo"``; tasks: registered task ids; seeds: training seeds.
        out: the sweep folder (created; finished trials in it are kept and reused).
        settings: shared trial settings.
        executor: where trials and references run (:mod:`auv_gym.executors`).
        log: called with one line per finished trial (e.g. ``print``).

    Returns:
        The summary (also in ``out/summary.json``): ``trials`` (run now / reused),
        ``scores`` (per algo, task: per seed, the normalized score of each evaluation
        episode) and ``statistics``
        (:func:`auv_gym.rl.stats.summarize`).
    """
    from auv_gym import executors
    from auv_gym.outputs import atomic_write
    from auv_gym.rl.stats import normalized_score, summarize

    st = settings or SweepSettings()
    check_tasks(tasks)
    for a in algos:
        if a not in ("sac", "ppo"):
            raise ValueError(f"algos: expected sac or ppo, got {a!r}")
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    shared = (str(root), st)
    trials = plan(algos, tasks, seeds)
    scores: dict[tuple[str, str, int], dict[str, Any]] = {}
    refs: dict[str, dict[str, Any]] = {}
    for t in trials:
        got = _done(root / t[1] / f"{trial_name(t[0], t[2])}.json", st.eval_episodes)
        if got is not None:
            scores[t] = got
    for task in tasks:
        got = _done(root / task / "reference.json", st.eval_episodes)
        if got is not None:
            refs[task] = got
    todo = [t for t in trials if t not in scores]
    reused = len(trials) - len(todo)
    runner = executors.resolve(executor)
    todo_refs = [t for t in tasks if t not in refs]
    # The workers write their files; the driver writes the scores again (same content,
    # atomically), so that resuming works from here even where the workers' disks are
    # not this machine's.
    for task, ref in zip(todo_refs, executors.ordered_map(runner, run_reference, todo_refs,
                                                          shared=shared), strict=True):
        refs[task] = ref
        (root / task).mkdir(parents=True, exist_ok=True)
        atomic_write(root / task / "reference.json", json.dumps(ref, indent=1) + "\n")
    for t, score in zip(todo, executors.ordered_map(runner, run_trial, todo, shared=shared),
                        strict=True):
        scores[t] = score
        atomic_write(root / t[1] / f"{trial_name(t[0], t[2])}.json",
                     json.dumps(score, indent=1) + "\n")
        if log is not None:
            log(f"trial {t[1]} {t[0]} seed {t[2]}: mean return "
                f"{np.mean(score['returns']):.3f}")
    table: dict[str, dict[str, list[list[float]]]] = {a: {t: [] for t in tasks}
                                                       for a in algos}
    best: dict[str, str] = {}
    for task in tasks:
        means = {k: float(np.mean(v)) for k, v in refs[task]["returns"].items()}
        best[task] = max(means, key=means.__getitem__)
    for algo, task, seed in trials:
        rets = np.asarray(scores[(algo, task, seed)]["returns"])
        ref = np.asarray(refs[task]["returns"][best[task]])
        table[algo][task].append(normalized_score(rets, ref).tolist())
    stats = summarize({a: {t: np.asarray(v) for t, v in by.items()}
                       for a, by in table.items()})
    summary = {"algos": list(algos), "tasks": list(tasks), "seeds": [int(s) for s in seeds],
               "settings": asdict(st), "eval_seed": EVAL_SEED,
               "trials": {"total": len(trials), "run": len(todo), "reused": reused},
               "reference": {t: best[t] for t in tasks},
               "scores": table, "statistics": stats}
    atomic_write(root / "summary.json", json.dumps(summary, indent=1, default=float) + "\n")
    return summary
