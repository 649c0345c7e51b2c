"""Multi-seed RL statistics beside the classical controllers (the rliable method).

For each method (a set of training runs, one per seed) and each evaluation scenario, every
run's model plays the *same* 100 episodes as the classical controllers (LQR, feedback
linearization): one native vector env of ``episodes`` rows, reset once with ``seed``, so
row k's initial state and noise increments are the same for every policy (each policy
consumes the batch's random stream identically; a row that fails is not reset, it only
stops counting, so the other rows stay paired). A run's score per scenario is
:func:`auv_gym.rl.stats.normalized_score` of its mean return against the best classical
controller's returns on those episodes (1 = as good as it, higher is better; one score
per run and scenario, a ratio of means, see :func:`_score`), aggregated over runs and
scenarios by :func:`auv_gym.rl.stats.summarize` (IQM, median, mean, optimality gap with
stratified bootstrap 95 % intervals; performance profiles).

Scenarios are the evaluation table's (:data:`auv_gym.rl.evaluate_table.SCENARIOS`) plus
``unseen-vehicle``: paper-high noise on a vehicle outside the domain randomization's
±20 % box (:data:`UNSEEN_VEHICLE`); the classical controllers are built from the env's
configuration, so they know that vehicle, the agents do not.

:func:`run_seeds_table` writes ``seeds.json`` (every return, score and interval; floats to
10 digits, no wall times), ``seeds.md`` and ``seeds.png`` (IQM with its interval per
method and scenario, and the performance profiles).
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auv_gym.dynamics import PAPER_VEHICLE
from auv_gym.evaluation import ENV_ID, env_kwargs_for_noise, load_policy
from auv_gym.outputs import atomic_write
from auv_gym.rl.evaluate_table import (
    SCENARIOS,
    paired_difference,
    portable,
    write_json_and_markdown,
)

#: The vehicle none of the agents was trained on: mass +30 %, Ix -25 %, Iy +25 %, Iz +30 %
#: (outside the ±20 % box of :mod:`auv_gym.envs.randomize`; a rigid body: each inertia
#: below the sum of the other two).
UNSEEN_VEHICLE = {"mass": 1.3 * PAPER_VEHICLE.mass, "Ix": 0.75 * PAPER_VEHICLE.Ix,
                  "Iy": 1.25 * PAPER_VEHICLE.Iy, "Iz": 1.3 * PAPER_VEHICLE.Iz}
#: Scenario name -> make keywords.
SEED_SCENARIOS: dict[str, dict[str, Any]] = {
    **{name: env_kwargs_for_noise(noise) for name, noise in SCENARIOS.items()},
    "unseen-vehicle": {"noise": "paper-high", "vehicle": UNSEEN_VEHICLE},
}
CLASSICAL = ("lqr", "fl")


def batch_returns(spec: str, env_kwargs: Mapping[str, Any], episodes: int = 100,
                  seed: int = 0, env_id: str = ENV_ID) -> dict[str, Any]:
    """Returns of ``episodes`` paired episodes of the policy ``spec`` (module docstring).

    Returns:
        ``{"returns": [...], "failures": int}`` (a failed episode's return is its sum up
        to the failure).
    """
    import gymnasium as gym

    import auv_gym  # noqa: F401  (registers the ids)
    from auv_gym.envs.tasks import TASKS, _load

    vector_cls = _load(TASKS[env_id][2])
    horizon = TASKS[env_id][3]
    venv = vector_cls(num_envs=episodes, max_episode_steps=horizon, **env_kwargs)
    single = gym.make(env_id, **env_kwargs)
    try:
        policy = load_policy(spec, single)
        obs, _ = venv.reset(seed=seed)
        ret = np.zeros(episodes)
        alive = np.ones(episodes, dtype=bool)
        failed = np.zeros(episodes, dtype=bool)
        for _ in range(horizon):
            reward, term, trunc = venv.advance(np.asarray(policy.select_action(obs)))
            ret += np.where(alive, reward, 0.0)
            failed |= alive & term
            alive &= ~(term | trunc)
            if not alive.any():
                break
            obs = venv.observations()
    finally:
        venv.close()
        single.close()
    return {"returns": ret.tolist(), "failures": int(failed.sum())}


def _score(returns: Sequence[float], ref: Any) -> float:
    """A run's score: the best classical mean cost over the run's mean cost (a ratio of
    means, so the reference scores exactly 1; the mean of per-episode ratios would not,
    by Jensen's inequality: about 1.3 for LQR against itself at paper-high noise)."""
    from auv_gym.rl.stats import normalized_score

    return float(normalized_score([float(np.mean(returns))], ref)[0])


def compute_seeds_table(methods: Mapping[str, Sequence[str]],
                        scenarios: Mapping[str, Mapping[str, Any]] | None = None,
                        episodes: int = 100, seed: int = 0, reps: int = 2000,
                        progress: bool = True) -> dict[str, Any]:
    """Evaluate every run of every method and the classical controllers; summarize.

    Args:
        methods: method name -> model files (one per training seed).
        scenarios: name -> make keywords (default :data:`SEED_SCENARIOS`).
        episodes: paired episodes per cell (seeds of the batch: ``seed``).
        seed: the batch's seed.
        reps: bootstrap resamples.
        progress: one line per cell on stderr.
    """
    import sys

    from auv_gym.rl.stats import summarize

    scen = dict(SEED_SCENARIOS if scenarios is None else scenarios)
    out: dict[str, Any] = {"env_id": ENV_ID, "episodes": episodes, "seed": seed,
                           "scenarios": {}, "methods": {m: [portable(p) for p in runs]
                                                        for m, runs in methods.items()}}
    scores: dict[str, dict[str, Any]] = {m: {} for m in [*methods, *CLASSICAL]}
    for sname, kwargs in scen.items():
        cell: dict[str, Any] = {"env_kwargs": kwargs, "classical": {}, "methods": {}}
        for c in CLASSICAL:
            cell["classical"][c] = batch_returns(c, kwargs, episodes, seed)
        best = max(CLASSICAL, key=lambda c: np.mean(cell["classical"][c]["returns"]))
        ref = np.asarray(cell["classical"][best]["returns"])
        cell["best_classical"] = best
        for c in CLASSICAL:
            r = cell["classical"][c]
            r["mean_return"] = float(np.mean(r["returns"]))
            r["score"] = _score(r["returns"], ref)
            scores[c][sname] = np.array([r["score"]])
        for m, runs in methods.items():
            rows = []
            for path in runs:
                r = batch_returns(str(path), kwargs, episodes, seed)
                r["mean_return"] = float(np.mean(r["returns"]))
                r["score"] = _score(r["returns"], ref)
                r["vs_best_classical"] = paired_difference(r["returns"], ref)
                rows.append(r)
                if progress:
                    print(f"{sname:>14} {m:>10} {portable(path)}: mean return "
                          f"{r['mean_return']:9.3f} (best classical {ref.mean():.3f})",
                          file=sys.stderr, flush=True)
            gaps = [r["vs_best_classical"]["relative"] for r in rows]
            cell["methods"][m] = {"runs": rows, "mean_gap": float(np.mean(gaps)),
                                  "within_5_percent": int(sum(g >= -0.05 for g in gaps))}
            scores[m][sname] = np.array([r["score"] for r in rows])
        out["scenarios"][sname] = cell
    out["summary"] = summarize(scores, reps=reps, seed=seed)
    out["summary_by_scenario"] = {
        sname: summarize({m: {sname: scores[m][sname]} for m in methods}, reps=reps,
                         seed=seed, taus=[1.0])["methods"]
        for sname in scen}
    return out


def _ci(d: Mapping[str, float]) -> str:
    return f"{d['value']:.3f} [{d['lo']:.3f}, {d['hi']:.3f}]"


def markdown(table: Mapping[str, Any]) -> str:
    """Per scenario: classical means and each method's IQM (CI), mean gap, runs within 5 %;
    then the aggregate over scenarios."""
    n, s0 = table["episodes"], table["seed"]
    lines = [f"{n} paired episodes per cell (one vector env of {n} rows, seed {s0}); "
             "score = best classical mean cost / agent's cost (1 = as good, higher is "
             "better); IQM over runs with its stratified bootstrap 95 % interval.", "",
             "| scenario | LQR mean return | FL mean return | method | runs | IQM score "
             "[95% CI] | mean paired gap to best classical | runs within 5 % |",
             "|---|---|---|---|---|---|---|---|"]
    for sname, cell in table["scenarios"].items():
        cl = cell["classical"]
        for m, mc in cell["methods"].items():
            iqm = table["summary_by_scenario"][sname][m]["iqm"]
            lines.append(
                f"| {sname} | {cl['lqr']['mean_return']:.2f} | {cl['fl']['mean_return']:.2f} "
                f"| {m} | {len(mc['runs'])} | {_ci(iqm)} | {100 * mc['mean_gap']:+.1f} % | "
                f"{mc['within_5_percent']}/{len(mc['runs'])} |")
    lines += ["", "Aggregate over the scenarios (rliable: runs × scenarios pooled):", "",
              "| method | runs per scenario | IQM | median | mean | optimality gap |",
              "|---|---|---|---|---|---|"]
    for m, e in table["summary"]["methods"].items():
        runs = sorted(set(e["runs"].values()))
        lines.append(f"| {m} | {'/'.join(map(str, runs))} | {_ci(e['iqm'])} | "
                     f"{_ci(e['median'])} | {_ci(e['mean'])} | {_ci(e['optimality_gap'])} |")
    return "\n".join(lines) + "\n"


def plot(table: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Left: IQM score with its 95 % interval per scenario and method; right: the
    performance profiles over the scenarios (fraction of runs with score > τ)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = list(table["scenarios"])
    methods = list(next(iter(table["scenarios"].values()))["methods"])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    width = 0.8 / max(1, len(methods))
    for j, m in enumerate(methods):
        v = np.array([table["summary_by_scenario"][s][m]["iqm"]["value"] for s in scen])
        lo = np.array([table["summary_by_scenario"][s][m]["iqm"]["lo"] for s in scen])
        hi = np.array([table["summary_by_scenario"][s][m]["iqm"]["hi"] for s in scen])
        x = np.arange(len(scen)) + (j - (len(methods) - 1) / 2) * width
        ax.bar(x, v, width, yerr=np.stack([v - lo, hi - v]), capsize=3, label=m)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axhline(1 / 1.05, color="#d62728", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(scen)), scen, rotation=20, fontsize=8)
    ax.set_ylim(0.5, 1.1)
    ax.set_ylabel("IQM score (1 = best classical; dashed: 5 % more cost)")
    ax.legend(fontsize=8)
    s = table["summary"]
    tau = np.asarray(s["taus"])
    for m, e in s["methods"].items():
        p = e["profile"]
        (line,) = bx.plot(tau, p["fraction"], label=m)
        bx.fill_between(tau, p["lo"], p["hi"], color=line.get_color(), alpha=0.2)
    bx.axvline(1.0, color="k", lw=0.6)
    bx.set_xlabel("normalized score τ")
    bx.set_ylabel("fraction of runs with score > τ")
    bx.legend(fontsize=8)
    bx.grid(alpha=0.3)
    fig.suptitle(f"AUVStabilize-v0, {table['episodes']} paired episodes per run and "
                 "scenario, stratified bootstrap 95 % intervals", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    p = Path(path)
    atomic_write(p, buf.getvalue())
    return p


def run_seeds_table(out: str | os.PathLike[str], methods: Mapping[str, Sequence[str]],
                    episodes: int = 100, seed: int = 0, reps: int = 2000,
                    command: str | None = None, progress: bool = True,
                    scenarios: Mapping[str, Mapping[str, Any]] | None = None
                    ) -> dict[str, Any]:
    """Compute the table and write seeds.json, seeds.md and seeds.png into ``out``."""
    from auv_gym.rl.train import package_versions

    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    table = compute_seeds_table(methods, scenarios, episodes=episodes, seed=seed, reps=reps,
                                progress=progress)
    table["command"] = command
    table["versions"] = package_versions()
    write_json_and_markdown(o, "seeds", table, markdown(table), command)
    plot(table, o / "seeds.png")
    return table
