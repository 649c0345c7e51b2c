"""``auv-gym bench estimators``: the estimation benchmark (SPEC §6).

    auv-gym bench estimators [--runs N] [--seed S] [--scenario NAME[,NAME..]]...
                             [--scenario-file FILE.yml]... [--estimators NAME|mod:Attr,..]
                             [--t-end T] [--t-min T|auto] [--pf-particles P]
                             [--rbpf-particles P] [--smc-particles P] [--ref-particles P]
                             [--enkf-members E]
                             [--enkf-inflation F] [--mc-paths M] [--mc-dt DT]
                             [--closure-times T1,..|none] [--ukf-steps K] [--ukf-repeats R]
                             [--json] [--out DIR] [--progress]

Per scenario, N truth runs of the SDE (eq. 3, SRA1 at dt = 0.01 s) with the sensors sampled
from them, and every estimator on the same runs (:mod:`auv_gym.estimators.report`). Metrics
per scenario and estimator, scored from ``--t-min`` (default: after the first full set of
readings): RMSE per state, of v (m/s) and of ω (rad/s) apart, ANEES with its two-sided 95%
χ²(6N)/N bounds and the share of time steps inside them, ANIS likewise per sensor, total
log-likelihood, median wall time per predict and per update; with ``--ref-particles`` the
distance of every estimator from the reference posterior (an RBPF). The moment predictor
against Monte Carlo from each scenario's prior, and over the paper's 100 s horizon from its
known x0 (P0 = 0) where the Gaussian closure departs at high noise; the batched UKF predict
against filterpy's stock per-sigma-point loop, measured in the same run.

Scenarios and estimators come from the registries
:data:`auv_gym.estimators.scenarios.BENCH_SCENARIOS` and
:data:`auv_gym.estimators.registry.ESTIMATORS` (``--help`` lists them); ``--scenario`` may
be repeated or comma-separated; ``--estimators`` also takes installed plug-ins and
``package.module:Attribute``.

Output: a Markdown report on stdout, or with ``--json`` one JSON object
``{"rows": [...], "predictor_check": [...], "closure_check": [...], "ukf_speedup": {...},
"settings": {...}}``; with ``--out DIR`` also ``DIR/table.md``, ``DIR/results.json``,
``DIR/<scenario>-rmse.png``, ``DIR/<scenario>-anees.png`` and ``DIR/<scenario>.rrd`` (one
Rerun recording per scenario: run 0's truth, each estimate ± 3σ, NEES and NIS over time;
replay with ``auv-gym view FILE``), written through a staging folder that replaces DIR whole
on success. A progress bar goes to stderr when it is a terminal (or with ``--progress``),
never to stdout.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from typing import Any

from auv_gym.cli import UsageError, float_list, positive_int, print_json, times_list
from auv_gym.outputs import OutputError, check_replaceable

DEFAULT_RUNS = 10
DEFAULT_MC_PATHS = 4000


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "bench", help="benchmarks (estimators: the estimation benchmark of SPEC §6)",
        description="Benchmarks. 'auv-gym bench estimators --help' for the estimation one.")
    sub = p.add_subparsers(dest="bench", required=True, parser_class=type(p), metavar="WHAT")
    e = sub.add_parser(
        "estimators",
        help="predictor, EKF (2nd/1st order), UKF, EnKF, PF, RBPF and plug-ins on the same "
             "truth runs: RMSE, ANEES/ANIS with χ² bounds, distance from the reference "
             "posterior, timing; predictor vs Monte Carlo; UKF speed-up",
        description="Per scenario, N truth runs of the SDE (eq. 3) with the sensors sampled "
                    "from them, and every estimator on the same runs; the moment predictor "
                    "against Monte Carlo; the batched UKF predict against filterpy's stock "
                    "loop, measured in the same run. Prints a Markdown report (or --json).",
        epilog="rows: scenario, estimator, rmse (per state), rmse_linear (m/s), "
               "rmse_angular (rad/s), t_min, anees (time "
               "average of the run-averaged NEES), anees_bounds (two-sided 95% "
               "chi2.ppf([.025,.975], 6N)/N), frac_in_bounds (share of time steps inside), "
               "anis/anis_bounds/anis_frac_in_bounds (per sensor, dim 3), log_likelihood "
               "(total per run), us_per_predict/us_per_update (median µs), repairs, "
               "failures, vs_reference (mean_sigma, cov_ratio, ...; with --ref-particles). "
               "Use --runs 100 for a publication-sized run.")
    e.add_argument("--runs", default=str(DEFAULT_RUNS), metavar="N",
                   help=f"truth runs per scenario, >= 2 (default {DEFAULT_RUNS})")
    e.add_argument("--seed", default="0", metavar="S",
                   help="seed of the truth runs and Monte Carlo checks, >= 0 (default 0)")
    e.add_argument("--scenario", action="append", default=None, metavar="NAME[,NAME..]",
                   help=f"{', '.join(_scenario_help())}; all (default); repeatable")
    e.add_argument("--scenario-file", action="append", default=None, metavar="FILE.yml",
                   help="a custom scenario from a YAML file (keys: name, horizon, noise, "
                        "tau, prior {mean, std}, sensors {dvl, gyro: off or {rate_hz, "
                        "sigma, gaps, outlier_prob, outlier_scale}}); repeatable; without "
                        "--scenario only the files' scenarios run")
    e.add_argument("--estimators", default="all", metavar="NAME,..",
                   help=f"{', '.join(_estimator_help())}; all (default: the built-ins); an "
                        "installed plug-in's name (entry-point group auv_gym.estimators) or "
                        "package.module:Attribute (an Estimator subclass or a factory "
                        "f(scenario) -> Estimator)")
    e.add_argument("--t-end", default=None, metavar="T",
                   help="horizon of every scenario, s (default each scenario's own)")
    e.add_argument("--t-min", default="auto", metavar="T|auto",
                   help="score RMSE and NEES from this time on, s (default auto: after the "
                        "first full set of readings, so the prior draw at t = 0 does not "
                        "dominate)")
    e.add_argument("--pf-particles", default="2000", metavar="P",
                   help="particles of the pf, >= 10 (default 2000)")
    e.add_argument("--rbpf-particles", default="1000", metavar="P",
                   help="particles of the rbpf, >= 10 (default 1000)")
    e.add_argument("--smc-particles", default="1000", metavar="P",
                   help="particles of the smc (resample-move SMC, not in all), >= 10 "
                        "(default 1000)")
    e.add_argument("--ref-particles", default="0", metavar="P",
                   help="particles of the reference posterior (an RBPF on its own seed "
                        "stream) every estimator is also scored against: mean distance in "
                        "σ and covariance ratio; 0 (default) skips it")
    e.add_argument("--enkf-inflation", default="1.0", metavar="F",
                   help="multiplicative inflation of the EnKF's forecast anomalies, >= 1 "
                        "(default 1: none)")
    e.add_argument("--mc-paths", default=str(DEFAULT_MC_PATHS), metavar="M",
                   help="Monte Carlo paths of the predictor checks, >= 2, or 0 to skip them "
                        f"(default {DEFAULT_MC_PATHS})")
    e.add_argument("--mc-dt", default="0.01", metavar="DT",
                   help="SDE step of the Monte Carlo checks, s (default 0.01)")
    e.add_argument("--closure-times", default="25,50,75,100", metavar="T1,..|none",
                   help="times of the long-horizon closure check from the paper's x0 with "
                        "P0 = 0, on paper-low/paper-high/rough-sea (default 25,50,75,100; "
                        "none to skip)")
    e.add_argument("--ukf-steps", default="200", metavar="K",
                   help="predicts per repeat of the UKF speed measurement, or 0 to skip it "
                        "(default 200)")
    e.add_argument("--ukf-repeats", default="5", metavar="R",
                   help="repeats of the UKF speed measurement (median; default 5)")
    e.add_argument("--clock", default="cpu", metavar="cpu|wall",
                   help="clock of the UKF speed measurement: cpu (process time, steady on "
                        "a shared machine; default) or wall")
    e.add_argument("--enkf-members", default="200", metavar="E",
                   help="EnKF ensemble size, >= 10 (default 200)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--out", default=None, metavar="DIR",
                   help="also write table.md, results.json, PNG plots and one .rrd per "
                        "scenario to DIR (staged: DIR is replaced whole on success, never "
                        "left half-written)")
    from auv_gym.commands._executor import add_ray_option

    add_ray_option(e, "each truth run of each estimator's row")
    e.add_argument("--progress", action="store_true",
                   help="progress bar on stderr even when it is not a terminal")
    e.set_defaults(run=run)


def _scenario_help() -> list[str]:
    from auv_gym.estimators.scenarios import BENCH_SCENARIOS

    # (argparse %-formats help texts: a literal % is written %%.)
    return [f"{k}: {v.help}".replace("%", "%%") for k, v in BENCH_SCENARIOS.items()]


def _estimator_help() -> list[str]:
    from auv_gym.estimators.registry import ESTIMATORS

    return [f"{k} ({v.help})".replace("%", "%%") for k, v in ESTIMATORS.items()]


def _one_number(option: str, text: str) -> float:
    vals = float_list(option, text)
    if len(vals) != 1:
        raise UsageError(f"{option}: expected one number, got {text!r}")
    return vals[0]


def _estimator_names(option: str, text: str) -> list[str]:
    """Registry names, 'all', installed plug-ins or module:Attr entries."""
    from auv_gym.estimators.registry import ESTIMATORS, default_names, resolve

    out: list[str] = []
    for part in str(text).split(","):
        name = part.strip()
        if not name:
            raise UsageError(f"{option}: empty entry in {text!r}")
        new = default_names() if name == "all" else [name]
        for n in new:
            if n not in ESTIMATORS:
                try:
                    resolve(n)
                except ValueError as err:
                    raise UsageError(f"{option}: {err}") from None
            if n not in out:
                out.append(n)
    return out


def _int(option: str, text: str, minimum: int) -> int:
    try:
        v = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{option}: expected an integer, got {text!r}") from None
    if v < minimum:
        raise UsageError(f"{option}: must be >= {minimum}, got {v}")
    return v


def _names(option: str, values: list[str], known: tuple[str, ...],
           renamed: dict[str, str]) -> list[str]:
    out: list[str] = []
    for text in values:
        for part in str(text).split(","):
            name = part.strip()
            if not name:
                raise UsageError(f"{option}: empty entry in {text!r}")
            if name == "all":
                new = list(known)
            elif name in known:
                new = [name]
            else:
                hint = f" (renamed {renamed[name]!r})" if name in renamed else ""
                raise UsageError(f"{option}: unknown {name!r}{hint}; known: "
                                 f"{', '.join((*known, 'all'))}")
            out += [n for n in new if n not in out]
    return out


def _command(args: argparse.Namespace) -> str:
    """The command line that reproduces this run (options that differ from the defaults)."""
    parts = ["auv-gym", "bench", "estimators"]
    defaults = {"runs": str(DEFAULT_RUNS), "seed": "0", "estimators": "all", "t_end": None,
                "mc_paths": str(DEFAULT_MC_PATHS), "mc_dt": "0.01",
                "closure_times": "25,50,75,100", "ukf_steps": "200", "ukf_repeats": "5",
                "clock": "cpu", "enkf_members": "200", "t_min": "auto",
                "pf_particles": "2000", "rbpf_particles": "1000", "smc_particles": "1000",
                "ref_particles": "0",
                "enkf_inflation": "1.0"}
    for key, default in defaults.items():
        value = getattr(args, key)
        if key == "runs" or value != default:
            parts += [f"--{key.replace('_', '-')}", str(value)]
    for sc in args.scenario or []:
        parts += ["--scenario", sc]
    for f in args.scenario_file or []:
        parts += ["--scenario-file", f]
    if args.json:
        parts.append("--json")
    if args.out is not None:
        parts += ["--out", args.out]
    return " ".join(shlex.quote(p) for p in parts)


class _Progress:
    """A tqdm bar on stderr, or nothing."""

    def __init__(self, enabled: bool, total: int) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=sys.stderr, unit="run", dynamic_ncols=True)

    def describe(self, text: str) -> None:
        if self.bar is not None:
            self.bar.set_description(text)

    def __call__(self, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


#: Bytes per run, time and state the benchmark keeps: the truth and every estimator's
#: mean and covariance (6 + 6 + 36 float64), with a factor 2 for the readings and scores.
_BYTES_PER_RUN_STEP = (6 + 6 + 36) * 8 * 2


def _preflight(scenarios: list[Any], est_names: list[str], n_runs: int,
               open_loop: Any) -> None:
    """Refuse, before any work, a benchmark whose arrays cannot fit in the memory available
    now (exit 2 with the estimate): truth runs and each estimator's beliefs at every time."""
    from auv_gym.integrators import available_memory

    need = 0
    for sc in scenarios:
        steps = round(sc.t_end / 0.02) + 1  # the finest reading schedule (50 Hz gyro)
        runs = sum(1 if open_loop(e) else n_runs for e in est_names) + n_runs
        need = max(need, runs * steps * _BYTES_PER_RUN_STEP)
    avail = available_memory()
    if need > avail:
        raise UsageError(f"--runs: {n_runs} runs would need about {need / 2**30:.3g} GiB of "
                         f"memory for the truth and the beliefs, more than the "
                         f"{avail / 2**30:.3g} GiB available; use fewer runs, fewer "
                         "estimators or a shorter --t-end")


def run(args: argparse.Namespace) -> int:
    if args.bench != "estimators":  # pragma: no cover (argparse only offers estimators)
        raise UsageError(f"bench: unknown benchmark {args.bench!r}")
    from auv_gym.estimators import report as rp
    from auv_gym.estimators.registry import ESTIMATORS, resolve
    from auv_gym.estimators.timing import CLOCKS, ukf_speedup

    n_runs = _int("--runs", args.runs, 2)
    seed = _int("--seed", args.seed, 0)
    from auv_gym.estimators.scenarios import ScenarioFileError, load_scenario_file

    file_sc = []
    for path in args.scenario_file or []:
        try:
            file_sc.append(load_scenario_file(path))
        except ScenarioFileError as err:
            raise UsageError(f"--scenario-file {path}: {err}") from None
    default = [] if file_sc else ["all"]
    scen_names = _names("--scenario", args.scenario or default, tuple(rp.BENCH_SCENARIOS),
                        rp.RENAMED_SCENARIOS)
    est_names = _estimator_names("--estimators", args.estimators)
    t_end = None
    if args.t_end is not None:
        t_end = _one_number("--t-end", args.t_end)
        if t_end <= 0:
            raise UsageError(f"--t-end: must be > 0, got {args.t_end!r}")
    t_min: float | None = None
    if args.t_min.strip().lower() != "auto":
        t_min = _one_number("--t-min", args.t_min)
        if t_min < 0:
            raise UsageError(f"--t-min: must be >= 0 or auto, got {args.t_min!r}")
    pf_particles = _int("--pf-particles", args.pf_particles, 10)
    rbpf_particles = _int("--rbpf-particles", args.rbpf_particles, 10)
    smc_particles = _int("--smc-particles", args.smc_particles, 10)
    ref_particles = _int("--ref-particles", args.ref_particles, 0)
    if 0 < ref_particles < 10:
        raise UsageError(f"--ref-particles: must be 0 (skip) or >= 10, got {ref_particles}")
    inflation = _one_number("--enkf-inflation", args.enkf_inflation)
    if inflation < 1:
        raise UsageError(f"--enkf-inflation: must be >= 1, got {args.enkf_inflation!r}")
    mc_paths = _int("--mc-paths", args.mc_paths, 0)
    if mc_paths == 1:
        raise UsageError("--mc-paths: must be 0 (skip) or >= 2, got 1")
    mc_dt = _one_number("--mc-dt", args.mc_dt)
    if not 0 < mc_dt <= 0.1:
        raise UsageError(f"--mc-dt: must be in (0, 0.1] s, got {mc_dt}")
    closure_times: list[float] = []
    if args.closure_times.strip().lower() != "none":
        closure_times = times_list("--closure-times", args.closure_times)
        if any(t <= 0 for t in closure_times):
            raise UsageError("--closure-times: times must be > 0 (P0 = 0 at t = 0), got "
                             f"{args.closure_times!r}")
    ukf_steps = _int("--ukf-steps", args.ukf_steps, 0)
    ukf_repeats = positive_int("--ukf-repeats", args.ukf_repeats)
    if args.clock not in CLOCKS:
        raise UsageError(f"--clock: expected wall or cpu, got {args.clock!r}")
    members = _int("--enkf-members", args.enkf_members, 10)
    out_dir = None
    if args.out is not None:
        try:
            out_dir = check_replaceable(args.out)
        except OutputError as err:
            raise UsageError(f"--out: {err}") from None

    scenarios = []
    for sc in [rp.bench_scenario(name) for name in scen_names] + file_sc:
        if sc.name in [s.name for s in scenarios]:
            raise UsageError(f"--scenario-file: scenario name {sc.name!r} is used twice")
        scenarios.append(sc if t_end is None else sc.replace(t_end=t_end))
    for sc in scenarios:
        if t_min is not None and t_min >= sc.t_end:
            raise UsageError(f"--t-min: {t_min:g} s leaves nothing to score in "
                             f"{sc.name!r} (horizon {sc.t_end:g} s)")
    closure_sc = [sc for sc in scenarios if sc.name in rp.CLOSURE_SCENARIOS] \
        if mc_paths and closure_times else []
    options = {"enkf": {"n_members": members, "inflation": inflation},
               "pf": {"n_particles": pf_particles}, "rbpf": {"n_particles": rbpf_particles},
               "smc": {"n_particles": smc_particles}}

    def open_loop(name: str) -> bool:
        return name in ESTIMATORS and ESTIMATORS[name].open_loop

    for name in est_names:  # plug-ins are imported (and checked) before any work
        resolve(name)
    _preflight(scenarios, est_names, n_runs, open_loop)
    from auv_gym.estimators.bench import check_bias_support

    for sc in scenarios:  # a biased sensor needs estimators that carry the bias
        try:
            check_bias_support(est_names, sc)
        except ValueError as err:
            raise UsageError(f"--estimators: {err}") from None
    from auv_gym.commands._executor import executor_from_args

    executor = executor_from_args(args)
    per_sc = sum(1 if open_loop(e) else n_runs for e in est_names)
    total = len(scenarios) * per_sc
    progress = _Progress(bool(args.progress or sys.stderr.isatty()), total)
    t_start = time.perf_counter()
    reports = []
    checked: set[str] = set()
    try:
        for sc in scenarios:
            progress.describe(sc.name)
            check_times = None
            key = repr((sc.params, sc.noise, sc.tau, sc.x0_mean, sc.P0_std, sc.t_end))
            if mc_paths and key not in checked:
                check_times = rp.check_times_for(sc.t_end)
            rep = rp.run_scenario(sc, est_names, n_runs=n_runs, seed=seed, options=options,
                                  check_times=check_times, mc_paths=max(mc_paths, 2),
                                  mc_dt=mc_dt, on_run=progress, t_min=t_min,
                                  reference_particles=ref_particles, executor=executor)
            checked.add(key)
            reports.append(rep)
        progress.describe("closure check")
        closures = [rp.run_closure(sc, closure_times, n_paths=mc_paths, dt=mc_dt, seed=seed)
                    for sc in closure_sc]
        speed = None
        if ukf_steps:
            progress.describe("UKF speed")
            speed = ukf_speedup(rp.bench_scenario("paper-high"), steps=ukf_steps,
                                repeats=ukf_repeats, clock=args.clock)
    finally:
        progress.close()
    elapsed = time.perf_counter() - t_start

    settings = {
        "command": _command(args),
        "runs": n_runs, "seed": seed, "scenarios": [sc.name for sc in scenarios],
        "estimators": est_names,
        "t_end": {sc.name: sc.t_end for sc in scenarios},
        "truth": {"scheme": "sra", "dt": 0.01},
        "mc_paths": mc_paths, "mc_dt": mc_dt, "closure_times": closure_times,
        "enkf_members": members, "enkf_inflation": inflation,
        "pf_particles": pf_particles, "rbpf_particles": rbpf_particles,
        "smc_particles": smc_particles,
        "ref_particles": ref_particles, "t_min": {r.scenario.name: r.result.t_min
                                                  for r in reports},
        "ukf_steps": ukf_steps, "ukf_repeats": ukf_repeats,
        "clock": args.clock, "elapsed_s": elapsed,
    }
    doc = rp.results_document(reports, closures, speed, settings)
    md = rp.markdown_report(reports, closures, speed, settings)
    if out_dir is not None:
        try:
            rp.write_report(out_dir, reports, closures, speed, settings)
        except OutputError as err:
            raise UsageError(f"--out: {err}") from None
        except OSError as err:
            raise UsageError(f"--out: cannot write to {str(out_dir)!r}: "
                             f"{err.strerror or err}") from None
    if args.json:
        print_json(doc)
    else:
        sys.stdout.write(md)
        if out_dir is not None:
            print(f"\nwritten to {out_dir}/ (table.md, results.json, PNGs, .rrd) in "
                  f"{elapsed:.0f} s")
    return 0
