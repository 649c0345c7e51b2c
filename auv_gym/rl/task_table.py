"""Multi-seed tables of the other agents: partial observation and torpedo, paired.

One *setting* (:data:`SETTINGS`: task, actuation, the agents' observation, noise) and its
classical reference (LQG on the readings for the belief agents, the torpedo law for the
torpedo agents). Every policy runs the same ``episodes`` episodes through
:func:`auv_gym.evaluation.evaluate_policy` (episode k reset with seed ``seed + k``; the
env's random stream does not depend on the policy, so initial states and noise increments
are identical across policies: the comparison is paired even when the reference observes
another way, as LQG on the sensor readings against an agent on their belief, the env
underneath being the same sensors env).

Per training run: mean return, failures, the paired difference from the reference with
its 95 % t-interval (absolute and relative: the "within 5 %" quantity) and the score
(reference mean cost / run mean cost; :func:`auv_gym.rl.stats.normalized_score`). Per
method: the rliable summary over its runs (:func:`auv_gym.rl.stats.summarize`: IQM,
median, mean, optimality gap with stratified-bootstrap 95 % intervals, performance
profile). ``scripts/rl_task_table.py`` writes ``<setting>.json`` / ``<setting>.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from auv_gym.rl.evaluate_table import paired_difference, portable

#: Setting name -> task, actuation, the agents' obs, noise, and the references
#: (name -> (policy spec, the obs it acts on)); the first reference is the one the agents
#: are paired against.
SETTINGS: dict[str, dict[str, Any]] = {
    "belief": {"task": "AUVStabilize-v0", "actuation": "wrench", "obs": "belief",
               "noise": "paper-high",
               "references": {"lqg": ("lqg", "sensors"), "lqr-on-readings":
                              ("lqr", "sensors")}},
    "torpedo": {"task": "AUVStabilize-v0", "actuation": "torpedo", "obs": "state",
                "noise": "paper-high",
                "references": {"torpedo": ("torpedo", "state"), "mpc": ("mpc", "state")},
                # the MPC costs about 7 min per 100 episodes: on request only
                "default_references": ["torpedo"]},
}


def episode_returns(spec: str, setting: Mapping[str, Any], obs: str, episodes: int,
                    seed: int) -> dict[str, Any]:
    """``evaluate_policy``'s metrics and per-episode returns of one policy."""
    from auv_gym.evaluation import evaluate_policy, load_policy, make_env

    env = make_env(setting["task"], setting["actuation"], obs, setting["noise"])
    try:
        policy = load_policy(spec, env)
        res = evaluate_policy(env, policy, episodes, seed, policy_name=portable(spec),
                              episode_returns=True)
    finally:
        env.close()
    res["failures"] = round(res["failure_rate"] * episodes)
    return res


def _key(spec: str, obs: str) -> str:
    """A policy's identity in a table: its spec, obs and (for a file) sha256."""
    from pathlib import Path

    from auv_gym.rl.policy import sha256

    p = Path(spec)
    return f"{portable(spec)}|{obs}|{sha256(p) if p.is_file() else ''}"


def reusable_runs(table: Mapping[str, Any] | None, setting_name: str, episodes: int,
                  seed: int) -> dict[str, dict[str, Any]]:
    """The evaluations of an earlier table of the same setting, episodes and seed, by
    :func:`_key` (an evaluation is a pure function of them, so it need not be re-run)."""
    if not table or (table.get("setting"), table.get("episodes"), table.get("seed")) != (
            setting_name, episodes, seed):
        return {}
    runs = [*table.get("references", {}).values(),
            *(r for m in table.get("methods", {}).values() for r in m["runs"])]
    return {r["key"]: r for r in runs if "key" in r}


def compute_task_table(setting_name: str, methods: Mapping[str, Sequence[str]],
                       episodes: int = 100, seed: int = 0, reps: int = 2000,
                       references: Sequence[str] | None = None,
                       progress: bool = True,
                       reuse: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Evaluate the references and every run of every method on the setting; summarize.

    Args:
        setting_name: a key of :data:`SETTINGS`.
        methods: method name -> model files (one per training seed).
        episodes, seed: the paired episodes (seeds ``seed … seed + episodes - 1``).
        reps: bootstrap resamples.
        references: which of the setting's references to run (default: its
            ``default_references``, else all; the first is the pairing reference).
        progress: one line per policy on stderr.
        reuse: an earlier table (its JSON): evaluations of the same policy files
            (sha256), obs, setting, episodes and seed are taken from it.
    """
    import sys

    from auv_gym.rl.stats import normalized_score, summarize

    if setting_name not in SETTINGS:
        raise ValueError(f"unknown setting {setting_name!r}; known: {', '.join(SETTINGS)}")
    setting = SETTINGS[setting_name]
    refs = (list(setting.get("default_references", setting["references"]))
            if references is None else list(references))
    for r in refs:
        if r not in setting["references"]:
            raise ValueError(f"unknown reference {r!r} of {setting_name}; known: "
                             f"{', '.join(setting['references'])}")
    if not refs:
        raise ValueError("at least one reference is needed")
    out: dict[str, Any] = {"setting": setting_name,
                           **{k: setting[k] for k in ("task", "actuation", "obs", "noise")},
                           "episodes": episodes, "seed": seed, "reference": refs[0],
                           "references": {}, "methods": {}}
    done = reusable_runs(reuse, setting_name, episodes, seed)

    def evaluated(spec: str, obs: str) -> dict[str, Any]:
        key = _key(spec, obs)
        if key in done:
            return {k: v for k, v in done[key].items() if k not in ("vs_reference", "score")}
        res = episode_returns(spec, setting, obs, episodes, seed)
        res["key"] = key
        return res

    ref_returns: np.ndarray | None = None
    for r in refs:
        spec, obs = setting["references"][r]
        res = evaluated(spec, obs)
        res["obs"] = obs
        if ref_returns is None:
            ref_returns = np.asarray(res["returns"])
        else:
            res["vs_reference"] = paired_difference(res["returns"], ref_returns)
        out["references"][r] = res
        if progress:
            print(f"{setting_name}: {r}: mean return {res['mean_return']:.3f}",
                  file=sys.stderr, flush=True)
    assert ref_returns is not None
    scores: dict[str, dict[str, Any]] = {}
    for m, runs in methods.items():
        rows = []
        for path in runs:
            res = evaluated(str(path), setting["obs"])
            res["model"] = portable(path)
            res["vs_reference"] = paired_difference(res["returns"], ref_returns)
            res["score"] = float(normalized_score([res["mean_return"]], ref_returns)[0])
            rows.append(res)
            if progress:
                g = res["vs_reference"]
                print(f"{setting_name}: {m}: {portable(path)}: mean return "
                      f"{res['mean_return']:.3f}, paired {100 * g['relative']:+.1f} % "
                      f"[{100 * g['relative_ci95'][0]:+.1f}, {100 * g['relative_ci95'][1]:+.1f}]",
                      file=sys.stderr, flush=True)
        gaps = [r["vs_reference"]["relative"] for r in rows]
        out["methods"][m] = {"runs": rows, "mean_gap": float(np.mean(gaps)),
                             "within_5_percent": int(sum(g >= -0.05 for g in gaps)),
                             "beats_reference": int(sum(r["vs_reference"]["ci95"][0] > 0
                                                        for r in rows))}
        scores[m] = {setting_name: np.array([r["score"] for r in rows])}
    if scores:
        out["summary"] = summarize(scores, reps=reps, seed=seed)
    return out


def _ci(d: Mapping[str, float]) -> str:
    return f"{d['value']:.3f} [{d['lo']:.3f}, {d['hi']:.3f}]"


def markdown(table: Mapping[str, Any]) -> str:
    """The references' means, each run's paired gap, each method's IQM score."""
    ref = table["reference"]
    lines = [f"{table['setting']}: {table['task']}, actuation {table['actuation']}, agents "
             f"observe {table['obs']}, noise {table['noise']}; {table['episodes']} paired "
             f"episodes (seeds {table['seed']}…{table['seed'] + table['episodes'] - 1}). "
             f"Gap = paired mean return difference to {ref} (95 % t-interval), relative to "
             f"|{ref}'s mean|; score = {ref}'s mean cost / the run's (1 = as good).", "",
             "| policy | obs | mean return | failures | paired gap to " + ref + " |",
             "|---|---|---|---|---|"]
    for r, res in table["references"].items():
        gap = res.get("vs_reference")
        g = ("–" if gap is None else f"{100 * gap['relative']:+.1f} % "
             f"[{100 * gap['relative_ci95'][0]:+.1f}, {100 * gap['relative_ci95'][1]:+.1f}]")
        lines.append(f"| {r} | {res['obs']} | {res['mean_return']:.3f} | {res['failures']} "
                     f"| {g} |")
    for m, mc in table["methods"].items():
        for res in mc["runs"]:
            gap = res["vs_reference"]
            lines.append(f"| {m}: {res['model']} | {table['obs']} | {res['mean_return']:.3f} "
                         f"| {res['failures']} | {100 * gap['relative']:+.1f} % "
                         f"[{100 * gap['relative_ci95'][0]:+.1f}, "
                         f"{100 * gap['relative_ci95'][1]:+.1f}] |")
    if "summary" in table:
        lines += ["", "| method | runs | IQM score [95% CI] | mean score | mean gap | "
                  "runs within 5 % | runs better (CI > 0) |", "|---|---|---|---|---|---|---|"]
        for m, e in table["summary"]["methods"].items():
            mc = table["methods"][m]
            n = len(mc["runs"])
            lines.append(f"| {m} | {n} | {_ci(e['iqm'])} | {_ci(e['mean'])} | "
                         f"{100 * mc['mean_gap']:+.1f} % | {mc['within_5_percent']}/{n} | "
                         f"{mc['beats_reference']}/{n} |")
    return "\n".join(lines) + "\n"
