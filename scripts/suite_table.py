"""The task suite's table: every task × actuation × classical controller, side by side.

For each cell (task, actuation, controller, observation mode) it runs ``--episodes``
episodes (default 100) on fixed seeds and reports the metrics of
:mod:`auv_gym.evaluation`: mean return with its 95 % Student-t interval, failure rate,
RMS weighted error (the task's reward state term) and control energy. Cells that a
controller cannot serve (LQR / FL on the underactuated torpedo, the torpedo law on full
actuation) are listed with the controller's reason.

Comparisons are paired: every controller of a (task, actuation, obs) group runs on the
same episodes (same initial states and noise: the same seeds), so the table gives, per
cell, the mean difference of its returns from the group's best controller's, episode by
episode, with the 95 % Student-t interval of that mean difference ("Δ vs best"); an
interval that contains 0 is a tie at this number of episodes. MPC cells also report the
controller's solve time (ms per control step for the whole batch of rows, and per row).

Episodes: state-mode cells run as the rows of the native vector env (``gymnasium.make_vec
(..., vectorization_mode="vector_entry_point")``, reset once with ``--seed``; a row's
episode ends at its first termination or at 300 steps), because the controllers act on a
batch of observations; the LQG cells (``obs_mode="sensors"``, an EKF per episode) run as
single-env episodes with seeds ``seed, seed + 1, …`` through
:func:`auv_gym.evaluation.evaluate_policy`, beside LQR fed the same raw sensor
observations on the same seeds (its pair). Both modes draw the same process, not the same
episodes (see the README on native and sync vector modes), so state and sensor cells are
compared only within their own mode.

Writes, into ``--out`` (default ``results/suite``, staged and switched in whole):
``suite.md`` (the table), ``suite.json`` (every cell, with its episodes' returns),
``suite.png`` (cost per cell with its CI, log scale) and ``recordings/<task>.rrd`` (one
Rerun recording per task: one episode of LQR with the wrench, of the torpedo law and,
with the ``mpc`` extra, of the MPC on the torpedo). ``--merge`` joins the cells of
separate runs (e.g. the slow MPC cells run in a second process) into one table.
``--ray [ADDRESS]`` runs the cells as Ray tasks (:mod:`auv_gym.executors`; every cell is
seeded on its own, so the rows are the local run's).

Usage:
    .venv/bin/python scripts/suite_table.py [--episodes 100] [--seed 0] [--out DIR]
        [--lqg-episodes 100] [--lqg-actuations wrench[,thrusters]] [--no-recordings]
        [--max-steps N]
        [--tasks ID,..] [--controllers NAME,..] [--actuations NAME,..] [--obs all|state|sensors]
        [--ray [ADDRESS]]
    .venv/bin/python scripts/suite_table.py --merge A/suite.json B/suite.json [--out DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy import stats

import auv_gym  # noqa: F401  (registers the ids)
from auv_gym.control import CONTROLLERS, make_controller
from auv_gym.envs.actuation import ACTUATIONS
from auv_gym.envs.tasks import TASKS
from auv_gym.evaluation import evaluate_policy
from auv_gym.outputs import OutputError, staged_dir

STATE_CONTROLLERS = [c for c in CONTROLLERS if c != "lqg"]
#: The controllers of a sensor-mode group: LQG and its pair, LQR on the raw readings.
SENSOR_CONTROLLERS = ("lqr", "lqg")


def t_interval(x: np.ndarray) -> tuple[float, float, float]:
    """(mean, lo, hi): the mean of x and its two-sided 95 % Student-t interval."""
    n = x.size
    mean = float(x.mean())
    half = float(stats.t.ppf(0.975, n - 1)) * float(x.std(ddof=1)) / math.sqrt(n)
    return mean, mean - half, mean + half


def summarize(returns: np.ndarray, failed: np.ndarray, sq_err: float, steps: int,
              energy: np.ndarray) -> dict[str, Any]:
    n = returns.size
    mean, lo, hi = t_interval(returns)
    return {"episodes": int(n), "mean_return": mean, "std_return": float(returns.std(ddof=1)),
            "ci95": [lo, hi], "failure_rate": float(failed.mean()),
            "rms_error": math.sqrt(sq_err / steps), "control_energy": float(energy.mean()),
            "returns": [float(v) for v in returns]}


def paired_comparisons(rows: list[dict[str, Any]]) -> None:
    """Per (task, actuation, obs) group: each cell's paired difference from the best cell.

    Adds ``best`` (bool) and ``delta_vs_best`` = [mean, lo, hi] of ``return - best
    return`` over the shared episodes (95 % Student-t interval of the paired differences)
    to every served cell, and ``tie_with_best`` when that interval contains 0. Cells
    merged in without their episodes' returns cannot be paired: the others are then
    compared with the best cell that has them (``paired_reference``).
    """
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if "error" not in r:
            groups.setdefault((r["task"], r["actuation"], r["obs"]), []).append(r)
    for members in groups.values():
        best = max(members, key=lambda r: r["mean_return"])
        paired = [r for r in members if "returns" in r]
        ref = max(paired, key=lambda r: r["mean_return"]) if paired else None
        for r in members:
            r["best"] = r is best
            r["paired_reference"] = r is ref and r is not best
            if r is ref or "returns" not in r:
                continue  # a cell without its episodes' returns cannot be paired
            d = np.asarray(r["returns"]) - np.asarray(ref["returns"])
            mean, lo, hi = t_interval(d)
            r["delta_vs_best"] = [mean, lo, hi]
            r["tie_with_best"] = bool(lo <= 0.0 <= hi)


def _steps_kw(max_steps: int | None) -> dict[str, int]:
    return {} if max_steps is None else {"max_episode_steps": max_steps}


def run_vector(env_id: str, actuation: str, name: str, episodes: int,
               seed: int, max_steps: int | None = None) -> dict[str, Any]:
    """One cell on the native vector env's rows (episode = a row until its first end;
    ``max_steps`` shortens the episodes, default the task's 300)."""
    venv = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point",
                        actuation=actuation, **_steps_kw(max_steps))
    try:
        ctrl = make_controller(name, venv)
    except ValueError:
        venv.close()
        raise
    u = venv.unwrapped
    task, dt = u.config.task, u.config.control_dt
    obs, info = venv.reset(seed=seed)
    alive = np.ones(episodes, dtype=bool)
    ret = np.zeros(episodes)
    energy = np.zeros(episodes)
    failed = np.zeros(episodes, dtype=bool)
    sq_err, steps = 0.0, 0
    for _ in range(u.max_episode_steps):
        obs, rew, term, trunc, info = venv.step(ctrl.select_action(obs, info))
        pose = np.concatenate([info["position_ned"], info["quaternion"]], axis=1)
        cost = task.cost(info["state"], pose, info["time"])
        ret[alive] += rew[alive]
        energy[alive] += np.einsum("ij,ij->i", info["tau"], info["tau"])[alive] * dt
        sq_err += float(cost[alive].sum())
        steps += int(alive.sum())
        failed |= alive & term
        alive &= ~(term | trunc)
        if not alive.any():
            break
    venv.close()
    out = summarize(ret, failed, sq_err, steps, energy)
    timing = getattr(ctrl, "timing", None)
    if timing is not None:
        out["solve_time"] = {**timing(), "rows": episodes}
    return out


def run_single(env_id: str, actuation: str, name: str, episodes: int, seed: int,
               obs_mode: str, max_steps: int | None = None) -> dict[str, Any]:
    env = gym.make(env_id, actuation=actuation, obs_mode=obs_mode, **_steps_kw(max_steps))
    res = evaluate_policy(env, make_controller(name, env), episodes, seed, policy_name=name,
                          episode_returns=True)
    env.close()
    return {k: res[k] for k in ("episodes", "mean_return", "std_return", "ci95",
                                "failure_rate", "rms_error", "control_energy", "returns")}


def cells(lqg_episodes: int, lqg_actuations: tuple[str, ...] = ("wrench",),
          tasks: tuple[str, ...] | None = None,
          controllers: tuple[str, ...] | None = None,
          actuations: tuple[str, ...] | None = None,
          obs: str = "all") -> list[tuple[str, str, str, str]]:
    """(task, actuation, controller, obs) of every cell, in table order."""
    out = []
    chosen = STATE_CONTROLLERS if controllers is None else [
        c for c in STATE_CONTROLLERS if c in controllers]
    for env_id in tasks or tuple(TASKS):
        for act in actuations or tuple(ACTUATIONS):
            # the torpedo law is for the torpedo; LQR/FL on it show why they cannot serve
            if obs in ("all", "state"):
                out += [(env_id, act, c, "state") for c in chosen
                        if c != "torpedo" or act == "torpedo"]
            if lqg_episodes and act in lqg_actuations and obs in ("all", "sensors"):
                out += [(env_id, act, c, "sensors") for c in SENSOR_CONTROLLERS
                        if controllers is None or c in controllers]
    return out


def run_cell(settings: tuple[int, int, int, int | None], cell: tuple[str, str, str, str]
             ) -> dict[str, Any]:
    """One cell's row: a pure function of (episodes, lqg_episodes, seed, max_steps) and the
    cell, so cells can run on any executor (module-level: executors pickle it)."""
    episodes, lqg_episodes, seed, max_steps = settings
    env_id, act, ctl, obs = cell
    row: dict[str, Any] = {"task": env_id, "actuation": act, "controller": ctl, "obs": obs}
    try:
        if obs == "state":
            row.update(run_vector(env_id, act, ctl, episodes, seed, max_steps))
        else:
            row.update(run_single(env_id, act, ctl, lqg_episodes, seed, obs, max_steps))
    except ValueError as e:
        row["error"] = str(e)
    return row


def run_cells(cell_list: list[tuple[str, str, str, str]], episodes: int, lqg_episodes: int,
              seed: int, executor: object = "local", max_steps: int | None = None) -> Any:
    """The rows of ``cell_list``, in its order, each cell a task of ``executor``
    (:mod:`auv_gym.executors`: local, a concurrent.futures pool, Ray): the same rows."""
    from auv_gym.executors import ordered_map

    return ordered_map(executor, run_cell, cell_list,
                       (episodes, lqg_episodes, seed, max_steps))


def short_reason(msg: str) -> str:
    """The controller's reason, shortened for a table cell."""
    if "uncontrollable states:" in msg:
        states = msg.split("uncontrollable states:")[1].split("(")[0].strip()
        return f"linearization not controllable ({states} uncontrollable)"
    return msg.split(":")[0] if ":" in msg else msg


def markdown(rows: list[dict[str, Any]], header: str) -> str:
    lines = [header, "",
             "| task | actuation | controller | obs | mean return [95% CI] | "
             "Δ vs best [paired 95% CI] | failure | RMS error | control energy (N²·s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        head = f"| {r['task']} | {r['actuation']} | {r['controller']} | {r['obs']} |"
        if "error" in r:
            lines.append(f"{head} cannot serve: {short_reason(r['error'])} | | | | |")
            continue
        lo, hi = r["ci95"]
        if r.get("best"):
            delta = "**best**" if "returns" in r else "best mean (not paired)"
        elif r.get("paired_reference"):
            delta = "best of the paired cells"
        elif "delta_vs_best" in r:  # (blank: a cell without per-episode returns)
            d, dlo, dhi = r["delta_vs_best"]
            delta = f"{d:.2f} [{dlo:.2f}, {dhi:.2f}]" + (" tie" if r["tie_with_best"] else "")
        else:
            delta = ""
        lines.append(f"{head} {r['mean_return']:.1f} [{lo:.1f}, {hi:.1f}] | {delta} | "
                     f"{r['failure_rate']:.2f} | {r['rms_error']:.3f} | "
                     f"{r['control_energy']:.0f} |")
    timed = [r for r in rows if "solve_time" in r and r["solve_time"].get("calls")]
    if timed:
        lines += ["", "MPC solve time (wall, on the machine and load of the header): "
                  "ms per control step for the whole batch of rows (mean, 95th percentile), "
                  "ms per row and step, fraction of row-steps that needed the QP solver:", ""]
        for r in timed:
            t = r["solve_time"]
            lines.append(f"- {r['task']} / {r['actuation']}: {t['ms_per_call_mean']:.0f} ms "
                         f"(p95 {t['ms_per_call_p95']:.0f} ms) per step of {t['rows']} rows, "
                         f"{t['ms_per_row_step']:.2f} ms per row-step, QP on "
                         f"{100 * t['qp_fraction']:.0f} % of row-steps")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if "error" not in r]
    task_ids = [t for t in TASKS if any(r["task"] == t for r in ok)]
    if not task_ids:  # e.g. only cells whose controller cannot serve: nothing to draw
        fig, ax = plt.subplots(figsize=(6, 1.5))
        ax.axis("off")
        ax.text(0.5, 0.5, "no cell with a return (every controller here cannot serve)",
                ha="center", va="center")
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return
    fig, axes = plt.subplots(1, len(task_ids), figsize=(5.5 * len(task_ids), 5.2),
                             sharey=True, squeeze=False)
    colours = {"zero": "0.6", "lqr": "tab:blue", "fl": "tab:green", "torpedo": "tab:red",
               "lqg": "tab:purple", "mpc": "tab:orange"}
    for ax, env_id in zip(axes[0], task_ids, strict=True):
        mine = [r for r in ok if r["task"] == env_id]
        x = np.arange(len(mine))
        means = np.array([-r["mean_return"] for r in mine])
        lo = means - np.array([-r["ci95"][1] for r in mine])
        hi = np.array([-r["ci95"][0] for r in mine]) - means
        ax.bar(x, means, yerr=[lo, hi], capsize=3,
               color=[colours.get(r["controller"], "k") for r in mine])
        ax.set_xticks(x, [f"{r['actuation']}\n{r['controller']}"
                          + ("\n(sensors)" if r["obs"] == "sensors" else "") for r in mine],
                      rotation=90, fontsize=8)
        ax.set_yscale("log")
        ax.set_title(env_id)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylabel("cost = −mean return (log), 95% CI")
    fig.suptitle("Classical baselines on the task suite (lower is better)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def record(env_id: str, out: Path, seed: int) -> Path:
    """One Rerun recording per task: an episode of LQR (wrench), of the torpedo law and
    (with the ``mpc`` extra) of the MPC on the torpedo."""
    from auv_gym.commands.evaluate import keep_episodes, write_recording
    from auv_gym.envs.single import obs_names

    buffers, names = [], []
    runs = [("wrench", "lqr"), ("torpedo", "torpedo")]
    if importlib.util.find_spec("osqp") is not None:
        runs.append(("torpedo", "mpc"))
    for act, ctl in runs:
        env = keep_episodes(gym.make(env_id, actuation=act), 1)
        evaluate_policy(env, make_controller(ctl, env), 2, seed)
        buffers += env.buffers
        names.append(f"{act}/{ctl}")
    path = out / f"{env_id}.rrd"
    cfg = gym.make(env_id).unwrapped.config
    write_recording(path, buffers, seed, f"suite: {env_id} ({', '.join(names)})",
                    obs_names(cfg))
    return path


def table_order(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows sorted as :func:`cells` lists them (task, actuation, obs, controller)."""
    t, a, c = list(TASKS), list(ACTUATIONS), list(CONTROLLERS)
    return sorted(rows, key=lambda r: (t.index(r["task"]), a.index(r["actuation"]),
                                       r["obs"] != "state", c.index(r["controller"])))


def write_outputs(out: str | Path, rows: list[dict[str, Any]], header: str,
                  prediction: dict[str, Any] | None, record_tasks: tuple[str, ...],
                  seed: int) -> None:
    """suite.json, suite.md, suite.png (and the recordings) into ``out``, staged."""
    with staged_dir(out) as stage:
        (stage / "suite.json").write_text(json.dumps(
            {"header": header, "cells": rows, "lqr_moment_prediction": prediction},
            indent=1) + "\n")
        pred_line = ""
        if prediction is not None:
            lo, hi = prediction["measured_ci95"]
            pred_line = (f"\nLQR on AUVStabilize-v0 (wrench): return predicted by the moment "
                         f"equations of the closed loop "
                         f"(auv_gym.evaluation.predicted_lqr_return) "
                         f"{prediction['predicted_mean_return']:.2f}; measured "
                         f"{prediction['measured_mean_return']:.2f} [{lo:.2f}, {hi:.2f}].\n")
        (stage / "suite.md").write_text(markdown(rows, header) + pred_line)
        plot(rows, stage / "suite.png")
        if record_tasks:
            (stage / "recordings").mkdir()
            for env_id in record_tasks:
                record(env_id, stage / "recordings", seed)


def merge(paths: list[str], out: Path, recordings: bool, seed: int) -> int:
    """Merge earlier runs' cells (see ``--merge``) and write the outputs."""
    rows: list[dict[str, Any]] = []
    headers, prediction = [], None
    seen: set[tuple[str, str, str, str]] = set()
    for p in paths:
        try:
            data = json.loads(Path(p).read_text())
        except (OSError, ValueError) as e:
            print(f"error: --merge: cannot read {p}: {e}", file=sys.stderr)
            return 2
        headers.append(data["header"])
        prediction = prediction or data.get("lqr_moment_prediction")
        for r in data["cells"]:
            key = (r["task"], r["actuation"], r["controller"], r["obs"])
            if key in seen:
                print(f"error: --merge: cell {key} is in two files", file=sys.stderr)
                return 2
            seen.add(key)
            rows.append({k: v for k, v in r.items() if k not in
                         ("best", "delta_vs_best", "tie_with_best", "paired_reference")})
    rows = table_order(rows)
    paired_comparisons(rows)
    header = "Merged from " + str(len(paths)) + " runs: " + " | ".join(headers)
    tasks = tuple(t for t in TASKS if any(r["task"] == t for r in rows))
    write_outputs(out, rows, header, prediction, tasks if recordings else (), seed)
    print(markdown(rows, header))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--lqg-episodes", type=int, default=100)
    ap.add_argument("--lqg-actuations", default="wrench",
                    help="comma-separated actuations with an LQG cell (default wrench; "
                         "an EKF step costs ~3 ms, so LQG cells are the slow ones)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=None,
                    help="shorter episodes (default: the tasks' 300 steps); for smoke runs, "
                         "not the table")
    ap.add_argument("--out", default="results/suite")
    ap.add_argument("--no-recordings", action="store_true")
    ap.add_argument("--tasks", default="", help="comma-separated task ids (default: all)")
    ap.add_argument("--controllers", default="",
                    help="comma-separated controllers (default: all)")
    ap.add_argument("--actuations", default="",
                    help="comma-separated actuations (default: all)")
    ap.add_argument("--obs", choices=("all", "state", "sensors"), default="all",
                    help="which cells: state-mode, sensor-mode (LQG and its LQR pair), all")
    ap.add_argument("--merge", nargs="+", metavar="SUITE_JSON", default=None,
                    help="run nothing: merge the cells of earlier runs' suite.json files "
                         "(same seeds, disjoint cells; e.g. the MPC cells run apart) into "
                         "one table, with the paired comparisons recomputed")
    from auv_gym.executors import add_ray_option

    add_ray_option(ap, "the cells")
    args = ap.parse_args(argv)
    try:
        return run(args)
    except OutputError as e:  # e.g. --out names a folder auv-gym did not write
        print(f"error: --out: {e}", file=sys.stderr)
        return 2


def run(args: argparse.Namespace) -> int:
    """The table (or the merge) of parsed arguments."""
    if args.merge:
        return merge(args.merge, Path(args.out), not args.no_recordings, args.seed)
    tasks = tuple(t for t in args.tasks.split(",") if t) or None
    controllers = tuple(c for c in args.controllers.split(",") if c) or None
    actuations = tuple(a for a in args.actuations.split(",") if a) or None
    bad_names = [t for t in tasks or () if t not in TASKS] + [
        c for c in controllers or () if c not in CONTROLLERS] + [
        a for a in actuations or () if a not in ACTUATIONS]
    if bad_names:
        print(f"error: --tasks/--controllers/--actuations: unknown {bad_names}; tasks: "
              f"{list(TASKS)}, controllers: {list(CONTROLLERS)}, actuations: "
              f"{list(ACTUATIONS)}", file=sys.stderr)
        return 2
    if args.max_steps is not None and args.max_steps < 1:
        print("error: --max-steps must be >= 1", file=sys.stderr)
        return 2
    if args.episodes < 2 or (args.lqg_episodes and args.lqg_episodes < 2):
        print("error: --episodes / --lqg-episodes must be >= 2 (or 0 for no LQG)",
              file=sys.stderr)
        return 2
    rows = []
    t0 = time.perf_counter()
    lqg_acts = tuple(a for a in args.lqg_actuations.split(",") if a)
    bad = [a for a in lqg_acts if a not in ACTUATIONS or a == "torpedo"]
    if bad:
        print(f"error: --lqg-actuations: LQG serves wrench and thrusters, got {bad}",
              file=sys.stderr)
        return 2
    from auv_gym.executors import ExecutorError, ray_executor_from_option

    try:
        executor = ray_executor_from_option(args.ray)
        try:
            for row in run_cells(cells(args.lqg_episodes, lqg_acts, tasks, controllers,
                                       actuations, args.obs), args.episodes,
                                 args.lqg_episodes, args.seed, executor, args.max_steps):
                rows.append(row)
                print(json.dumps({k: v for k, v in row.items() if k != "returns"}),
                      flush=True)
        finally:
            executor.close()
    except ExecutorError as e:  # Ray missing, or an address that cannot be reached
        print(f"error: {e}", file=sys.stderr)
        return 2
    from auv_gym.evaluation import predicted_lqr_return

    paired_comparisons(rows)
    measured = next((r for r in rows if r["task"] == "AUVStabilize-v0" and
                     r["actuation"] == "wrench" and r["controller"] == "lqr" and
                     r["obs"] == "state"), None)
    prediction = None if measured is None else {
        "predicted_mean_return": predicted_lqr_return(gym.make("AUVStabilize-v0")),
        "measured_mean_return": measured["mean_return"], "measured_ci95": measured["ci95"]}
    load = os.getloadavg()[0]
    header = (f"Suite table: {args.episodes} episodes per state cell (native vector env rows "
              f"from seed {args.seed}), {args.lqg_episodes} per sensor cell (LQG and LQR on the "
              f"raw readings; single envs, seeds {args.seed}…), default noise paper-high; "
              f"{time.perf_counter() - t0:.0f} s, "
              f"load average {load:.1f}. Command: `.venv/bin/python scripts/suite_table.py "
              f"--episodes {args.episodes} --lqg-episodes {args.lqg_episodes} --seed "
              f"{args.seed} --lqg-actuations {args.lqg_actuations}"
              + (f" --max-steps {args.max_steps}" if args.max_steps else "")
              + (f" --tasks {args.tasks}" if args.tasks else "")
              + (f" --controllers {args.controllers}" if args.controllers else "")
              + (f" --actuations {args.actuations}" if args.actuations else "")
              + (f" --obs {args.obs}" if args.obs != "all" else "") + "`.")
    write_outputs(args.out, rows, header, prediction,
                  () if args.no_recordings else tasks or tuple(TASKS), args.seed)
    print(markdown(rows, header))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
