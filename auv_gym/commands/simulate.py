"""``auv-gym simulate``: Monte Carlo mean and covariance of the SDE (eq. 3; SPEC §1, §5).

Integrates ``--paths`` sample paths of dx = a(x, tau) dt + b dB with Euler–Maruyama or
Rößler's SRA1 (strong order 1.5 for this additive noise) and prints the empirical mean
and unbiased covariance at the requested times (streamed: paths are never stored).
``--paths`` must be at least 2: the unbiased covariance of a single path is undefined
(0/0), and the SPEC's JSON keys leave no room for a null.

``--ray [ADDRESS]`` runs the chunks of paths as Ray tasks (:mod:`auv_gym.mc_distributed`):
the printed numbers are bitwise those of the local run.

Before any work (:func:`preflight`): step counts past 10¹⁵, arrays beyond the memory
available and runs estimated over 24 h are refused (exit 2, with the estimate), and so is
a step too large for the state's rates (a milder excess is a warning); Ctrl-C exits 130.

``--rerun FILE.rrd`` also writes a Rerun recording (blueprint "simulation", timelines
``sim_time`` and ``step`` = round(t / dt)); the printed output is unchanged:

* ``mc/<v|omega>/<s>/{mean,lower,upper}``: the Monte Carlo mean ± 3σ at ``--times`` (the
  printed numbers);
* ``mc/paths/<v|omega>/<s>/<i>``: the first ``--rerun-paths`` sample paths of the same run
  (same seed, dt, scheme, backend: :func:`auv_gym.integrators.sample_paths`), and
* ``predict/…``: the moment predictor's mean ± 3σ (eq. 5, for comparison), and
* ``state/…``: the noise-free trajectory,

the last three on a display grid: ``--times`` plus about 1000 multiples of ``--dt`` up to
the last time (:func:`auv_gym.commands._rerun.display_grid`).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from auv_gym import validation as V

if TYPE_CHECKING:
    from auv_gym.integrators import SimulationResult, WorkEstimate

#: Runs estimated to take longer than this (s) are refused: a mistake, not a job.
MAX_SECONDS = 24 * 3600.0
#: Runs estimated to take longer than this (s) print the estimate and a progress bar.
ANNOUNCE_S = 30.0


def _paths(name: str, text: str) -> int:
    try:
        n = V.parse_int(name, text)
    except ValueError as e:
        raise ValueError(f"{e} (need at least 2 paths for a covariance)") from None
    if n < 2:
        raise ValueError(f"{name}: must be >= 2: the unbiased covariance of one path is "
                         f"undefined, got {n}")
    return n


def _dt(name: str, text: str) -> float:
    return V.positive(name, V.parse_float(name, text))


def add_parser(sub: argparse._SubParsersAction) -> None:
    from auv_gym.cli import add_model_options, option

    p = sub.add_parser(
        "simulate",
        help="Monte Carlo mean and covariance of the SDE (Euler–Maruyama or SRA1)",
        description="Simulate N sample paths of the Itô SDE dx = a(x, tau) dt + b dB "
                    "(eq. 3) from a known initial state with constant forces, and print "
                    "the empirical mean and unbiased covariance over the paths at the "
                    "requested times. The fused numba kernel (both cores, random numbers "
                    "drawn in the kernel) is the default backend; a seed reproduces the "
                    "result exactly, whatever the number of threads. Output times need "
                    "not be multiples of --dt (a last shorter step lands on each).",
        epilog="example: auv-gym simulate --gamma paper-high --paths 10000 "
               "--times 0,25,50,75,100 --scheme sra --seed 1 --json",
    )
    add_model_options(p)
    g = p.add_argument_group("simulation")
    g.add_argument("--paths", required=True, metavar="N", type=option("--paths", _paths),
                   help="number of sample paths (>= 2: the covariance needs two)")
    g.add_argument("--times", required=True, metavar="T1,T2,..",
                   type=option("--times", V.parse_times),
                   help="output times in s (>= 0, non-decreasing)")
    g.add_argument("--dt", default="0.01", metavar="DT", type=option("--dt", _dt),
                   help="integration step in s (default 0.01)")
    g.add_argument("--scheme", default="em", choices=("em", "sra"),
                   help="em: Euler–Maruyama (strong order 1 here); sra: Rößler SRA1 "
                        "(strong order 1.5 for additive noise, weak bias O(dt²)) "
                        "(default em)")
    g.add_argument("--seed", default=None, metavar="S",
                   type=option("--seed", V.parse_int, 0),
                   help="integer >= 0 for a reproducible run (default: fresh entropy, "
                        "shown in the table's title)")
    g.add_argument("--backend", default="numba", choices=("numba", "numpy"),
                   help="numba: fused parallel kernel; numpy: reference steps, same "
                        "statistics, different random numbers (default numba)")
    g.add_argument("--progress", action="store_true",
                   help="progress bar on stderr (default: when stderr is a terminal or the "
                        "run is estimated to take over 30 s)")
    from auv_gym.commands._executor import add_ray_option

    add_ray_option(g, "the chunks of paths")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"times": [..], "mean": [[6]..], '
                        '"cov": [[[6]x6]..], "paths": N} instead of a table')
    from auv_gym.commands._rerun import add_rerun_option

    r = p.add_argument_group("recording")
    add_rerun_option(r, "the Monte Carlo mean ± 3σ, sample paths, the predictor's mean ± 3σ "
                        "and the noise-free trajectory")
    r.add_argument("--rerun-paths", default="5", metavar="K",
                   type=option("--rerun-paths", V.parse_int, 0),
                   help="sample paths in the recording, >= 0 (default 5)")
    p.set_defaults(run=run)


#: Most sample paths ``--rerun-paths`` draws (each is a line series of the recording).
MAX_RERUN_PATHS = 1000


def run(args: argparse.Namespace) -> int:
    from auv_gym.cli import UsageError, model_from_args, moments_table, print_json
    from auv_gym.commands._rerun import rerun_path
    from auv_gym.integrators import NumericalWarning, simulate

    rerun = rerun_path("--rerun", args.rerun)
    n_show = args.rerun_paths
    model = model_from_args(args)
    times, paths, dt, seed = args.times, args.paths, args.dt, args.seed
    est = preflight(model, args, rerun is not None)
    from auv_gym.commands._executor import executor_from_args

    executor = executor_from_args(args)
    progress = bool(args.progress or sys.stderr.isatty() or est.seconds > ANNOUNCE_S)
    try:
        with warnings.catch_warnings():  # preflight has said it already
            warnings.simplefilter("ignore", NumericalWarning)
            res = simulate(model["params"], model["noise"], model["x0"], model["tau"],
                           times, paths, dt=dt, scheme=args.scheme, seed=seed,
                           backend=args.backend, progress=progress, executor=executor)
    except FloatingPointError as e:
        raise UsageError(f"--dt: {e}") from None
    if rerun is not None:
        write_recording(rerun, model, res, n_show)
        print(f"wrote {rerun}", file=sys.stderr)
    if args.json:
        print_json({"times": res.times.tolist(), "mean": res.mean.tolist(),
                    "cov": res.cov.tolist(), "paths": res.paths})
    else:
        gamma = ",".join(f"{v:g}" for v in model["noise"].gamma)
        title = (f"Monte Carlo ({res.scheme}, dt = {res.dt:g} s, {res.paths} paths, "
                 f"seed = {res.seed}, {res.backend}), gamma = {gamma}")
        print(moments_table(res.times, res.mean, res.cov, title))
    return 0


def preflight(model: dict[str, Any], args: argparse.Namespace, recording: bool,
              ) -> WorkEstimate:
    """Refuse, before any work, what cannot run (exit 2 with the estimate), and say what
    a long run will cost.

    Refused: step counts past :data:`auv_gym.validation.MAX_STEPS` (``--dt``, ``--times``),
    runs estimated over :data:`MAX_SECONDS`, arrays larger than the memory available
    (``--paths``; ``--rerun-paths`` for the recorded sample paths), and steps so large for
    the state's rates that the scheme is unstable (``--dt``; a milder excess is a warning).
    A run estimated over :data:`ANNOUNCE_S` prints its estimate and shows a progress bar.
    """
    from auv_gym import integrators as I
    from auv_gym.cli import UsageError
    from auv_gym.commands._rerun import display_grid

    def work(times: Any, n: int, record: bool, option: str) -> WorkEstimate:
        try:
            est = I.estimate_work(times, args.dt, n, args.scheme, args.backend, record)
            I.check_fits(est, option)
        except ValueError as e:
            raise UsageError(str(e) if str(e).startswith("--") else f"--dt: {e}") from None
        if est.seconds > MAX_SECONDS:
            raise UsageError(f"{option}: {n} paths of {est.steps} steps would take "
                             f"{est.describe()}; more than the {MAX_SECONDS / 3600:g} h a "
                             "command-line run may take: use fewer paths, a larger --dt or "
                             "shorter --times")
        return est

    est = work(args.times, args.paths, False, "--paths")
    if recording and args.rerun_paths > 0:
        more = work(display_grid(args.times, args.dt), args.rerun_paths, True,
                    "--rerun-paths")
        est = I.WorkEstimate(est.steps, est.path_steps + more.path_steps,
                             max(est.memory_bytes, more.memory_bytes),
                             est.seconds + more.seconds)
    if recording and args.rerun_paths > MAX_RERUN_PATHS:
        raise UsageError(f"--rerun-paths: at most {MAX_RERUN_PATHS} sample paths are drawn "
                         f"in a recording (one line each), got {args.rerun_paths}")
    g = model["noise"].diag(model["tau"], model["params"])
    x0 = np.asarray(model["x0"]).reshape(1, 6)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", I.NumericalWarning)
            I.check_stable(model["params"], x0, model["tau"], g, np.asarray(args.times),
                           args.dt, args.scheme)
    except I.UnstableStepError as e:
        raise UsageError(f"--dt: {e}") from None
    for w in caught:
        print(f"warning: --dt: {w.message}", file=sys.stderr)
    if est.seconds > ANNOUNCE_S:
        print(f"simulate: {est.describe()} (estimated)", file=sys.stderr)
    return est


def write_recording(path: Path, model: dict[str, Any], res: SimulationResult,
                    n_paths: int) -> Path:
    """The ``--rerun`` recording of a ``simulate`` run (see the module docstring).

    Raises:
        UsageError: the file cannot be written (names ``--rerun``).
    """
    import numpy as np

    from auv_gym import rerun_log as rl
    from auv_gym.commands._rerun import display_grid, step_index, write_failed
    from auv_gym.integrators import sample_paths
    from auv_gym.moments import ClosureWarning, predict
    from auv_gym.noise import NOISE_FREE

    params, noise, x0, tau = model["params"], model["noise"], model["x0"], model["tau"]
    grid = display_grid(res.times, res.dt)
    steps = step_index(grid, res.dt)
    pred = noise_free = None
    try:
        with warnings.catch_warnings():  # the recording shows the predictor as it is
            warnings.simplefilter("ignore", ClosureWarning)
            pred = predict(params, noise, x0, tau, grid)
        noise_free = predict(params, NOISE_FREE, x0, tau, grid).mean
    except (RuntimeError, ValueError) as e:  # the predictor gave up or refused: say so
        print(f"warning: --rerun: the predictor failed ({e}); recording the Monte Carlo "
              "statistics without it", file=sys.stderr)
    shown = None
    if n_paths > 0:
        shown = sample_paths(params, noise, x0, tau, grid, n_paths, dt=res.dt,
                             scheme=res.scheme, seed=res.seed, backend=res.backend)
    try:
        with rl.Recording(path, blueprint="simulation",
                          recording_name=f"auv-gym simulate ({res.scheme}, dt = {res.dt:g} s, "
                                         f"{res.paths} paths, seed = {res.seed})") as rec:
            if noise_free is not None:
                rl.log_states(rec, grid, noise_free, steps=steps, label="noise-free ")
            if pred is not None:
                rl.log_moments(rec, grid, pred.mean, pred.cov, root=rl.PREDICT,
                               label="predictor", steps=steps)
            rl.log_moments(rec, res.times, res.mean, res.cov, root=rl.MC,
                           label=f"Monte Carlo ({res.paths} paths)",
                           steps=step_index(res.times, res.dt))
            if shown is not None:
                rl.log_sample_paths(rec, grid, np.swapaxes(shown, 0, 1), max_paths=n_paths,
                                    steps=steps)
    except OSError as e:
        raise write_failed("--rerun", path, e) from None
    return path
