"""The evaluation table: classical controllers and trained agents, same seeds, four scenarios.

Every (scenario, policy) cell runs :func:`auv_gym.commands.evaluate.evaluate_policy` (the
metrics of ``auv-gym evaluate``: mean return with its 95 % Student-t interval, RMS weighted
state error, control energy, failure rate) on the *same* episodes: episode k of every cell
is reset with seed ``seed + k``, and every policy consumes the env's random stream in the
same way (initial state at reset, a fixed count of normals per step), so the initial states
and the noise increments are identical across policies and the comparison is paired.
On top of the metrics each RL cell reports the paired difference of its returns from the
best classical controller of that scenario, with its 95 % t-interval (episode-wise
differences; far tighter than comparing two independent intervals).

Scenarios (``--noise`` values of ``auv-gym evaluate``):

==================  ==========================================================
``default``         ``paper-high`` additive noise (eq. 10), the task's default
``rough-sea``       ``rough-sea``: 10 × ``paper-high``
``force-prop``      ``force-proportional``: noise ∝ the commanded forces (0.05)
``correlated``      ``paper-high`` + the Ornstein–Uhlenbeck force disturbance
==================  ==========================================================

Outputs (:func:`run_table`): ``table.json`` (every cell's metrics and per-episode returns,
the command, the versions; floats to 10 significant digits and no wall times, so a rerun
rewrites no committed byte; the models act with one torch thread), ``table.md`` (the
markdown table), ``table.png`` (the plot) and ``episodes.rrd`` (one episode per policy of
the default scenario, side by side, each under the entity prefix ``policy/<name>``).
"""

from __future__ import annotations

import io
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from auv_gym.evaluation import ENV_ID, env_kwargs_for_noise, evaluate_policy, load_policy
from auv_gym.outputs import atomic_write

#: Scenario name → ``--noise`` value.
SCENARIOS: dict[str, str] = {
    "default": "paper-high",
    "rough-sea": "rough-sea",
    "force-prop": "force-proportional",
    "correlated": "correlated",
}
CLASSICAL = ("zero", "lqr", "fl")
MODELS_DIR = Path(__file__).resolve().parent / "models"
#: The shipped agents (name → model file).
DEFAULT_AGENTS: dict[str, Path] = {
    "sac": MODELS_DIR / "sac_auvstabilize.zip",
    "ppo": MODELS_DIR / "ppo_auvstabilize.zip",
    # the SAC configuration trained under force-proportional noise instead
    "sac-fp": MODELS_DIR / "sac_auvstabilize_forceprop.zip",
}
#: Points per trail strip in the recorded episodes (keeps the file small).
TRAIL_POINTS = 16


def _make_env(noise: str, episodes: int) -> Any:
    import gymnasium as gym
    from gymnasium.wrappers import RecordEpisodeStatistics

    import auv_gym  # noqa: F401  (registers the env)

    return RecordEpisodeStatistics(gym.make(ENV_ID, **env_kwargs_for_noise(noise)),
                                   buffer_length=episodes)


#: Significant digits of the floats in table.json: a rerun on the same code and packages
#: rewrites no committed byte (wall times, which always differ, are printed, not stored).
JSON_DIGITS = 10


def committed(obj: Any) -> Any:
    """``obj`` as table.json stores it: floats to :data:`JSON_DIGITS` significant digits,
    no ``wall_time_s`` entries."""
    if isinstance(obj, float):
        return float(f"{obj:.{JSON_DIGITS}g}")
    if isinstance(obj, dict):
        return {k: committed(v) for k, v in obj.items() if k != "wall_time_s"}
    if isinstance(obj, list | tuple):
        return [committed(v) for v in obj]
    return obj


def write_json_and_markdown(folder: Path, stem: str, table: dict[str, Any], md: str,
                            command: str | None) -> None:
    """Write ``<stem>.json`` (:func:`committed` floats) and ``<stem>.md`` (headed by the
    command that made it, if any) into ``folder``, each atomically."""
    atomic_write(folder / f"{stem}.json",
                 json.dumps(committed(table), indent=1, allow_nan=False) + "\n")
    atomic_write(folder / f"{stem}.md", (f"Command: `{command}`\n\n" if command else "") + md)


def portable(spec: str | os.PathLike[str]) -> str:
    """A policy spec as table.json records it: a path inside the repository (or the
    installed package's folder) relative to it, so the file does not depend on where the
    checkout lies."""
    p = Path(spec)
    if p.is_absolute():
        try:
            return str(p.relative_to(Path(__file__).resolve().parents[2]))
        except ValueError:
            pass
    return str(spec)


def paired_difference(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """Mean of ``a - b`` (episode-wise) with its two-sided 95 % Student-t interval.

    Also the relative gap ``mean(a - b) / |mean(b)|`` (with its interval), the quantity
    of the "within 5 % of the best classical controller" target.
    """
    from scipy import stats

    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    n = d.size
    if n < 2:
        raise ValueError(f"paired_difference needs >= 2 episodes, got {n}")
    mean = float(d.mean())
    half = float(stats.t.ppf(0.975, n - 1)) * float(d.std(ddof=1)) / math.sqrt(n)
    ref = abs(float(np.mean(b)))
    rel = mean / ref if ref > 0 else math.nan
    return {"mean": mean, "ci95": [mean - half, mean + half],
            "relative": rel, "relative_ci95": [(mean - half) / ref, (mean + half) / ref]
            if ref > 0 else [math.nan, math.nan]}


def evaluate_cell(policy_name: str, spec: str, noise: str, episodes: int, seed: int
                  ) -> dict[str, Any]:
    """One cell: ``evaluate_policy`` plus the per-episode returns and the wall time."""
    env = _make_env(noise, episodes)
    try:
        policy = load_policy(spec, env)
        t0 = time.perf_counter()
        res = evaluate_policy(env, policy, episodes, seed, policy_name=policy_name)
        res["wall_time_s"] = round(time.perf_counter() - t0, 2)
        res["returns"] = [float(r) for r in env.return_queue]
    finally:
        env.close()
    if len(res["returns"]) != episodes or not math.isclose(
            float(np.mean(res["returns"])), res["mean_return"], rel_tol=1e-5, abs_tol=1e-6):
        raise RuntimeError("per-episode returns disagree with evaluate_policy's mean")
    res["noise"] = noise
    return res


def run_episode(spec: str, noise: str, seed: int) -> Any:
    """One episode of ``spec`` under ``noise`` from ``seed``, in an :class:`EpisodeBuffer`."""
    import gymnasium as gym

    import auv_gym  # noqa: F401
    from auv_gym.rerun_log import EpisodeBuffer

    env = gym.make(ENV_ID, **env_kwargs_for_noise(noise))
    try:
        policy = load_policy(spec, env)
        buf = EpisodeBuffer(capacity=512)
        obs, info = env.reset(seed=seed)
        buf.start(time=info["time"], state=info["state"], position_ned=info["position_ned"],
                  quaternion=info["quaternion"])
        done = False
        while not done:
            a = policy.select_action(obs, info)
            obs, r, terminated, truncated, info = env.step(a)
            buf.step(action=a, reward=r, tau=info["tau"], time=info["time"],
                     state=info["state"], position_ned=info["position_ned"],
                     quaternion=info["quaternion"])
            done = terminated or truncated
    finally:
        env.close()
    return buf


def side_by_side_blueprint(names: Sequence[str]) -> Any:
    """One column per policy (prefix ``policy/<name>``): vehicle, v, ω, forces, reward."""
    import rerun.blueprint as rrb

    cols = []
    for n in names:
        p = f"policy/{n}"
        cols.append(rrb.Vertical(
            rrb.Spatial3DView(origin=f"{p}/world", name=f"{n}: vehicle"),
            rrb.TimeSeriesView(origin=f"{p}/state/v", name=f"{n}: v [m/s]"),
            rrb.TimeSeriesView(origin=f"{p}/state/omega", name=f"{n}: ω [rad/s]"),
            rrb.Tabs(rrb.TimeSeriesView(origin=f"{p}/tau/force", name=f"{n}: force [N]"),
                     rrb.TimeSeriesView(origin=f"{p}/tau/moment", name=f"{n}: moment [N·m]"),
                     rrb.TimeSeriesView(origin=f"{p}/action", name=f"{n}: action")),
            rrb.TimeSeriesView(origin=f"{p}/reward", name=f"{n}: reward"),
            name=n, row_shares=[2, 1, 1, 1, 1]))
    return rrb.Blueprint(rrb.Horizontal(*cols), rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline="sim_time"))


def write_episodes(path: str | os.PathLike[str], policies: Mapping[str, str], noise: str,
                   seed: int) -> Path:
    """One episode per policy (same seed), side by side in one Rerun file."""
    from auv_gym.rerun_log import Recording

    names = list(policies)
    with Recording(path, blueprint=side_by_side_blueprint(names),
                   recording_name=f"AUVStabilize-v0 {noise}, seed {seed}: "
                                  + ", ".join(names)) as rec:
        for n in names:
            run_episode(policies[n], noise, seed).log(rec, prefix=f"policy/{n}",
                                                      trail_max_points=TRAIL_POINTS)
    return Path(path)


def _cell_task(settings: tuple[int, int], item: tuple[str, str, str]) -> dict[str, Any]:
    """One cell as an executor task (module-level: executors pickle it)."""
    return evaluate_cell(*item, *settings)


def compute_table(policies: Mapping[str, str], scenarios: Mapping[str, str] | None = None,
                  episodes: int = 100, seed: int = 0, progress: bool = True,
                  executor: object = "local") -> dict[str, Any]:
    """Evaluate every policy on every scenario; add paired gaps to the best classical one.

    Args:
        policies: name → ``--policy`` spec (classical name or model path).
        scenarios: name → ``--noise`` value (default :data:`SCENARIOS`).
        episodes: episodes per cell (seeds ``seed … seed + episodes - 1``).
        seed: first seed.
        progress: print one line per cell to stderr.
        executor: where the cells run (:mod:`auv_gym.executors`: local, a
            concurrent.futures pool, Ray); each cell is seeded on its own, so every number
            but the wall times is the local run's. A model path must exist on the workers.

    Returns:
        ``{"episodes", "seed", "scenarios": {scenario: {"noise", "best_classical",
        "policies": {name: cell}}}}``.
    """
    import sys

    from auv_gym.executors import ordered_map

    scen = dict(SCENARIOS if scenarios is None else scenarios)
    out: dict[str, Any] = {"env_id": ENV_ID, "episodes": episodes, "seed": seed,
                           "scenarios": {}}
    items = [(sname, pname, spec, noise) for sname, noise in scen.items()
             for pname, spec in policies.items()]
    by_scenario: dict[str, dict[str, Any]] = {sname: {} for sname in scen}
    for (sname, pname, _, _), c in zip(items, ordered_map(
            executor, _cell_task, [i[1:] for i in items], (episodes, seed)), strict=True):
        by_scenario[sname][pname] = c
        if progress:
            print(f"{sname:>11} {pname:>6}: mean return {c['mean_return']:10.3f} "
                  f"({c['wall_time_s']:.1f} s)", file=sys.stderr, flush=True)
    for sname, noise in scen.items():
        cells = by_scenario[sname]
        classical = [p for p in policies if p in CLASSICAL and p != "zero"]
        best = max(classical, key=lambda p: cells[p]["mean_return"]) if classical else None
        if best is not None:
            for pname, c in cells.items():
                if pname != best:
                    c["vs_best_classical"] = paired_difference(c["returns"],
                                                               cells[best]["returns"])
        out["scenarios"][sname] = {"noise": noise, "best_classical": best, "policies": cells}
    return out


def markdown(table: Mapping[str, Any]) -> str:
    """The table as markdown: one row per (scenario, policy)."""
    lines = [
        f"{table['episodes']} episodes per cell, seeds {table['seed']}…"
        f"{table['seed'] + table['episodes'] - 1} (the same episodes for every policy).",
        "",
        "| scenario | policy | mean return [95% CI] | vs best classical (paired) | "
        "RMS error | control energy [N²·s] | failure rate |",
        "|---|---|---|---|---|---|---|",
    ]
    for sname, s in table["scenarios"].items():
        for pname, c in s["policies"].items():
            lo, hi = c["ci95"]
            vs = c.get("vs_best_classical")
            if pname == s["best_classical"]:
                gap = "(best classical)"
            elif vs is None:
                gap = ""
            else:
                r = vs["relative"] * 100
                rlo, rhi = (v * 100 for v in vs["relative_ci95"])
                gap = f"{r:+.1f}% [{rlo:+.1f}, {rhi:+.1f}]"
            lines.append(
                f"| {sname} | {pname} | {c['mean_return']:.2f} [{lo:.2f}, {hi:.2f}] | {gap} | "
                f"{c['rms_error']:.4f} | {c['control_energy']:.1f} | {c['failure_rate']:.2f} |")
    lines += ["", "Return: undiscounted sum of rewards over the 300-step episode (higher is "
              "better, 0 is perfect). 'vs best classical': mean of the episode-wise return "
              "differences from the best of LQR and feedback linearization, relative to the "
              "latter's |mean return| (negative = worse), with its paired 95 % t-interval. "
              "RMS error: sqrt(mean Σ w_i x_i²) over all steps; control energy: Σ |tau|² Δt "
              "per episode."]
    return "\n".join(lines) + "\n"


def plot(table: Mapping[str, Any], path: str | os.PathLike[str]) -> Path:
    """Two rows per scenario: the cost (-mean return, log scale) of every policy with its
    95 % CI, and the paired gap to the best classical controller (%, 95 % CI) of the
    policies that stabilize (the zero action's gap, thousands of %, is left out there)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = table["scenarios"]
    fig, axes = plt.subplots(2, len(scen), figsize=(3.3 * len(scen), 6.2), sharey="row",
                             squeeze=False)
    for j, (sname, s) in enumerate(scen.items()):
        ax = axes[0][j]
        names = list(s["policies"])
        cost = np.array([-s["policies"][n]["mean_return"] for n in names])
        ci = np.array([s["policies"][n]["ci95"] for n in names])
        err = np.abs(np.stack([cost - (-ci[:, 1]), (-ci[:, 0]) - cost]))
        colors = ["#999999" if n in CLASSICAL else "#1f77b4" for n in names]
        ax.bar(names, cost, yerr=err, color=colors, capsize=3)
        ax.set_yscale("log")
        ax.set_title(sname)
        ax.grid(axis="y", which="both", alpha=0.3)
        for i, n in enumerate(names):
            fr = s["policies"][n]["failure_rate"]
            if fr > 0:
                ax.annotate(f"fail {fr:.0%}", (i, cost[i]), ha="center", va="bottom",
                            fontsize=7)
        ax = axes[1][j]
        gap_names = [n for n in names if n != "zero" and n != s["best_classical"]
                     and "vs_best_classical" in s["policies"][n]]
        gaps = np.array([100 * s["policies"][n]["vs_best_classical"]["relative"]
                         for n in gap_names])
        gci = np.array([[100 * v for v in s["policies"][n]["vs_best_classical"]
                         ["relative_ci95"]] for n in gap_names]).reshape(-1, 2)
        gerr = np.abs(np.stack([gaps - gci[:, 0], gci[:, 1] - gaps])) if gap_names else None
        ax.bar(gap_names, gaps, yerr=gerr, capsize=3,
               color=["#999999" if n in CLASSICAL else "#1f77b4" for n in gap_names])
        ax.axhline(-5.0, color="#d62728", lw=0.8, ls="--")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(axis="y", alpha=0.3)
        ax.set_xlabel(f"vs {s['best_classical']}")
    axes[0][0].set_ylabel("cost = -mean return (log)")
    axes[1][0].set_ylabel("paired return gap to best classical [%]\n(dashed: -5 %)")
    fig.suptitle(f"AUVStabilize-v0: {table['episodes']} episodes per bar (same seeds), "
                 "95 % CI", fontsize=10)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(p, buf.getvalue())
    return p


def run_table(out: str | os.PathLike[str], policies: Mapping[str, str] | None = None,
              scenarios: Mapping[str, str] | None = None, episodes: int = 100, seed: int = 0,
              episode_seed: int | None = None, command: str | None = None,
              progress: bool = True, executor: object = "local") -> dict[str, Any]:
    """Compute the table and write table.json, table.md, table.png and episodes.rrd to out.

    Args:
        out: output directory.
        policies: name → spec (default: zero, lqr, fl and the shipped agents that exist).
        scenarios: name → noise (default :data:`SCENARIOS`).
        episodes: per cell (>= 2).
        seed: first seed.
        episode_seed: seed of the recorded episodes (default ``seed``).
        command: recorded in table.json.
        progress: one line per cell on stderr.
        executor: where the cells run (:func:`compute_table`).
    """
    from auv_gym.rl.train import package_versions

    if policies is None:
        policies = {p: p for p in CLASSICAL}
        policies.update({n: str(p) for n, p in DEFAULT_AGENTS.items() if p.is_file()})
    o = Path(out)
    o.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    table = compute_table(policies, scenarios, episodes, seed, progress, executor)
    table["policies"] = {n: portable(s) for n, s in policies.items()}
    table["command"] = command
    table["versions"] = package_versions()
    table["wall_time_s"] = round(time.perf_counter() - t0, 1)
    write_json_and_markdown(o, "table", table, markdown(table), command)
    plot(table, o / "table.png")
    first = next(iter((scenarios or SCENARIOS).values()))
    write_episodes(o / "episodes.rrd", policies, first,
                   seed if episode_seed is None else episode_seed)
    return table
