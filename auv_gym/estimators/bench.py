"""One call per scenario for the estimation benchmark (the ``auv-gym bench estimators``
command is meant to be a thin layer over :func:`benchmark` and :func:`predictor_check`).

:func:`benchmark` draws the truth runs of a scenario once and runs every requested
estimator on the same runs; :func:`predictor_check` compares the moment predictor with
Monte Carlo samples of the SDE. Both return objects with ``as_dict()`` (JSON-ready) and
:func:`metrics_table` renders a Markdown table.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.dynamics import STATE_DIM, STATE_NAMES
from auv_gym.estimators.augmented import bias_refusal, for_sensors, supports_bias
from auv_gym.estimators.base import Estimator
from auv_gym.estimators.metrics import (
    EstimatorMetrics,
    PredictorCheck,
    ReferenceScore,
    evaluate,
    predictor_vs_mc,
    versus_reference,
)
from auv_gym.estimators.registry import (
    ESTIMATORS,
    Resolved,
    default_names,
    resolve,
    resolve_all,
)
from auv_gym.estimators.runner import EstimatorRuns, run_estimator, run_open_loop
from auv_gym.estimators.truth import (
    Scenario,
    TruthSet,
    default_t_min,
    int_seed,
    seed_stream,
    simulate_truth,
)
from auv_gym.integrators import sample_paths
from auv_gym.moments import predict
from auv_gym.sensors import SensorSuite

#: Particles of the reference posterior (the RBPF) unless told otherwise.
REFERENCE_PARTICLES = 2000


def make_estimator(name: str, sc: Scenario, **options: Any) -> Estimator:
    """Build the estimator ``name`` (a key of :data:`ESTIMATORS`, an installed plug-in or
    ``module:Attr``) for scenario ``sc``.

    The estimator is told the scenario's true model (vehicle, noise, tau); ``options``
    go to its constructor (e.g. ``n_members``, ``seed`` for ``enkf``). Where a sensor is
    biased the filter estimates the bias in an augmented state
    (:func:`~auv_gym.estimators.augmented.for_sensors`).
    """
    spec = resolve(name).spec
    return for_sensors(spec.factory(sc, **options), sc.sensors, open_loop=spec.open_loop)


def estimator_seed(seed: int | None, name: str) -> int | None:
    """The seed a stochastic estimator ``name`` gets from benchmark seed ``seed``: its own
    stream (:func:`~auv_gym.estimators.truth.seed_stream`), never the truth's."""
    return None if seed is None else int_seed(seed_stream(seed, f"estimator:{name}"))


def run_seed(seed: int | None, run: int) -> int | None:
    """The seed of a stochastic estimator on truth run ``run``, from the estimator's seed:
    its own stream per run (:func:`~auv_gym.estimators.truth.seed_stream`), so a run's
    numbers depend on (seed, run index) only and runs can be computed apart."""
    return None if seed is None else int_seed(seed_stream(seed, f"run:{run}"))


def _per_run(res: Resolved) -> bool:
    """A row whose runs are independent tasks: a registered estimator (built fresh by its
    factory; a stochastic one seeded per run by :func:`run_seed`). An estimator *instance*
    or an unregistered plug-in keeps its state across runs: its row is one task."""
    return not res.spec.open_loop and any(res.spec is s for s in ESTIMATORS.values())


def _finish_row(res: Resolved, runs: EstimatorRuns, sc: Scenario) -> EstimatorRuns:
    if res.spec.smoother is not None:
        runs = res.spec.smoother(runs, sc)
    if runs.name != res.name:
        runs = dataclasses.replace(runs, name=res.name)
    return runs


def _options(res: Resolved, options: dict[str, Any], seed: int | None) -> dict[str, Any]:
    opts = dict(options)
    if res.spec.stochastic and "seed" not in opts:
        opts["seed"] = estimator_seed(seed, res.name)
    return opts


def run_one(res: Resolved, sc: Scenario, truth_run: TruthSet, opts: dict[str, Any],
            run: int, sensors: SensorSuite | None = None, est: Estimator | None = None
            ) -> EstimatorRuns:
    """A per-run row (:func:`_per_run`) on one truth run (``truth_run``: the one-run
    subset of run index ``run``): a pure function of its arguments (a stochastic
    estimator is built with :func:`run_seed` of its seed; another one is built, or ``est``
    reused: reset per run, it keeps nothing across runs)."""
    if res.spec.stochastic:
        est = res.spec.factory(sc, **{**opts, "seed": run_seed(opts.get("seed"), run)})
    elif est is None:
        est = res.spec.factory(sc, **opts)
    est = _with_biases(res, est, sc, sensors)
    return _finish_row(res, run_estimator(est, truth_run, sensors=sensors), sc)


def _with_biases(res: Resolved, est: Estimator, sc: Scenario,
                 sensors: SensorSuite | None) -> Estimator:
    """``est`` as it runs on the scenario's sensors: in a bias-augmented state where a
    sensor is biased (:func:`~auv_gym.estimators.augmented.for_sensors`); a smoother,
    which carries no bias, refused there."""
    suite = sc.sensors if sensors is None else sensors
    if res.spec.smoother is not None and any(s.biased for s in suite.sensors):
        raise ValueError(f"{res.name}: the RTS smoothers do not carry sensor biases; "
                         f"scenario {sc.name!r} has a biased sensor")
    return for_sensors(est, suite, open_loop=res.spec.open_loop)


def concat_runs(pieces: Sequence[EstimatorRuns]) -> EstimatorRuns:
    """The runs of several :class:`EstimatorRuns` of one estimator, in the given order (the
    arrays :func:`~auv_gym.estimators.runner.run_estimator` would have stacked)."""
    first = pieces[0]
    if len(pieces) == 1:
        return first

    def cat(get: Callable[[EstimatorRuns], Any]) -> Any:
        return np.concatenate([get(p) for p in pieces])

    return dataclasses.replace(
        first, x=cat(lambda p: p.x), P=cat(lambda p: p.P),
        nis={k: cat(lambda p, k=k: p.nis[k]) for k in first.nis},
        log_likelihood={k: cat(lambda p, k=k: p.log_likelihood[k])
                        for k in first.log_likelihood},
        predict_wall=cat(lambda p: p.predict_wall), update_wall=cat(lambda p: p.update_wall),
        repairs=cat(lambda p: p.repairs), failures=cat(lambda p: p.failures))


def run_resolved(res: Resolved, sc: Scenario, truth: TruthSet, options: dict[str, Any],
                 seed: int | None, sensors: SensorSuite | None = None,
                 on_run: Callable[[], object] | None = None) -> EstimatorRuns:
    """Build one resolved estimator and run it on every truth run (open-loop ones once).

    A registered estimator's runs are independent (:func:`run_one`, :func:`concat_runs`:
    a stochastic one gets a stream per run, :func:`run_seed`), which is what lets
    :func:`run_rows` send each run to a worker with the same numbers."""
    opts = _options(res, options, seed)
    if _per_run(res):
        est = None if res.spec.stochastic else res.spec.factory(sc, **opts)
        pieces = []
        for i in range(truth.n_runs):
            pieces.append(run_one(res, sc, truth.subset(slice(i, i + 1)), opts, i, sensors,
                                  est))
            if on_run is not None:
                on_run()
        return concat_runs(pieces)
    est = _with_biases(res, res.spec.factory(sc, **opts), sc, sensors)
    if res.spec.open_loop:
        runs = run_open_loop(est, truth, sensors=sensors)
        if on_run is not None:
            on_run()
    else:
        runs = run_estimator(est, truth, sensors=sensors, on_run=on_run)
    return _finish_row(res, runs, sc)


def run_rows(resolved: Sequence[Resolved], sc: Scenario, truth: TruthSet,
             options: dict[str, dict[str, Any]], seed: int | None,
             sensors: SensorSuite | None = None,
             on_run: Callable[[], object] | None = None, executor: object = "local",
             ) -> Iterator[EstimatorRuns]:
    """:func:`run_resolved` for each estimator (a row of the table), in order, on
    ``executor`` (:mod:`auv_gym.executors`): one task per truth run of a registered
    estimator (an open-loop one, an instance or a plug-in: one task per row), each a pure
    function of (scenario, truth run, options, seed), so two workers balance, a killed
    worker costs one run, and every number but the measured step times is bitwise the
    local run's. Off this process, ``on_run`` is called as each run's task returns."""
    from auv_gym import executors

    if executors.resolve(executor) is executors.LOCAL:
        for res in resolved:
            yield run_resolved(res, sc, truth, dict(options.get(res.name, {})), seed,
                               sensors=sensors, on_run=on_run)
        return
    # tasks: (row, run) for a per-run row, (row, None) for a whole row
    rows = [(res, _options(res, options.get(res.name, {}), seed)) for res in resolved]
    tasks = [(r, i) for r, (res, _) in enumerate(rows)
             for i in (range(truth.n_runs) if _per_run(res) else [None])]
    items = [(rows[r][0], rows[r][1], i) for r, i in tasks]
    done: list[list[EstimatorRuns]] = [[] for _ in rows]
    ntasks = [sum(1 for t in tasks if t[0] == r) for r in range(len(rows))]
    nxt = 0
    for (r, i), runs in zip(tasks, executors.ordered_map(
            executor, _task, items, shared=(sc, truth, sensors)), strict=True):
        done[r].append(runs)
        if on_run is not None:
            for _ in range(truth.n_runs if i is None and not rows[r][0].spec.open_loop
                           else 1):
                on_run()
        while nxt < len(rows) and len(done[nxt]) == ntasks[nxt]:
            yield concat_runs(done[nxt])
            done[nxt] = []
            nxt += 1


def _task(shared: tuple[Any, ...], item: tuple[Resolved, dict[str, Any], int | None]
          ) -> EstimatorRuns:
    """One task of :func:`run_rows`: truth run ``item[2]`` of a per-run row, or a whole
    row (``None``: its options already carry the estimator's seed)."""
    import pickle

    res, opts, run = item
    sc, truth, sensors = shared
    if run is not None:  # the run alone, before copying
        truth = truth.subset(slice(run, run + 1))
    # a private copy: Ray hands arrays over read-only, and threads share the caller's
    sc, truth, sensors = pickle.loads(pickle.dumps((sc, truth, sensors)))
    if run is None:
        return run_resolved(res, sc, truth, opts, None, sensors=sensors)
    return run_one(res, sc, truth, opts, run, sensors)


def reference_runs(sc: Scenario, truth: TruthSet, n_particles: int, seed: int | None,
                   sensors: SensorSuite | None = None) -> EstimatorRuns:
    """The reference posterior: the RBPF with ``n_particles`` (exact as they grow), on its
    own seed stream (not the table's rbpf row's)."""
    res = Resolved("reference", ESTIMATORS["rbpf"])
    s = None if seed is None else int_seed(seed_stream(seed, "reference"))
    return run_resolved(res, sc, truth, {"n_particles": int(n_particles), "seed": s}, seed,
                        sensors=sensors)


@dataclass(frozen=True)
class BenchmarkResult:
    """Every estimator's metrics on one scenario's truth runs.

    Attributes:
        scenario: the scenario.
        n_runs: N.
        seed: the truth seed.
        metrics: per estimator name, its :class:`EstimatorMetrics`, in run order.
        reference: per estimator name, its score against the reference posterior (the
            RBPF with many particles); empty if no reference was run.
        t_min: start of the scoring window, s.
    """

    scenario: Scenario
    n_runs: int
    seed: int | None
    metrics: dict[str, EstimatorMetrics]
    reference: dict[str, ReferenceScore] = dataclasses.field(default_factory=dict)
    t_min: float = 0.0

    def as_dict(self, full: bool = False) -> dict[str, Any]:
        return {
            "scenario": self.scenario.name,
            "n_runs": self.n_runs,
            "seed": self.seed,
            "t_end": self.scenario.t_end,
            "sensors": list(self.scenario.sensors.names),
            "t_min": self.t_min,
            "estimators": {k: v.as_dict(full) for k, v in self.metrics.items()},
            "reference": {k: v.as_dict() for k, v in self.reference.items()},
        }


def check_bias_support(estimators: Sequence[Any], sc: Scenario,
                       sensors: SensorSuite | None = None) -> None:
    """Before any work: where a sensor of ``sc`` (or ``sensors``) is biased, every
    closed-loop estimator must estimate the bias (the augmentable EKFs, UKF and CKF, or an
    estimator that says ``estimates_bias``); the smoothers never do.

    Raises:
        ValueError: naming the estimator and the biased sensor.
    """
    suite = sc.sensors if sensors is None else sensors
    if not any(s.biased for s in suite.sensors):
        return
    for res in resolve_all(estimators):
        if res.spec.smoother is not None:
            raise ValueError(f"{res.name}: the RTS smoothers do not carry sensor biases; "
                             f"scenario {sc.name!r} has a biased sensor")
        if not res.spec.open_loop:
            est = res.spec.factory(sc)
            if not (getattr(est, "estimates_bias", False) or supports_bias(est)):
                raise ValueError(bias_refusal(res.name, suite))


def prepare_truth(sc: Scenario, estimators: Sequence[Any], n_runs: int, seed: int | None,
                  truth: TruthSet | None) -> TruthSet:
    """Check the estimators (:func:`~auv_gym.estimators.registry.resolve_all`) and return
    the truth runs to score them on: ``truth`` if given (it must belong to ``sc``), else
    ``n_runs`` fresh runs drawn with ``seed``; :func:`check_bias_support` first."""
    check_bias_support(estimators, sc)
    if truth is None:
        return simulate_truth(sc, n_runs, seed=seed)
    if truth.scenario != sc:
        raise ValueError("truth was drawn for another scenario")
    return truth


def benchmark(sc: Scenario, estimators: Sequence[Any] | None = None, n_runs: int = 20,
              seed: int | None = 0, options: dict[str, dict[str, Any]] | None = None,
              sensors: SensorSuite | None = None, truth: TruthSet | None = None,
              t_min: float | None = None, reference_particles: int = 0,
              executor: object = "local") -> BenchmarkResult:
    """Run the estimators on the same ``n_runs`` truth runs of ``sc``.

    Args:
        sc: the scenario.
        estimators: each a name of :data:`ESTIMATORS` (or an installed plug-in, or
            ``"module:Attr"``), an :class:`Estimator` instance, an Estimator subclass or a
            factory ``f(scenario, **options) -> Estimator``; default the built-ins
            (:func:`~auv_gym.estimators.registry.default_names`).
        n_runs: truth runs N (ignored if ``truth`` is given).
        seed: truth seed; stochastic estimators get their own streams derived from it.
        options: per estimator label, constructor options.
        sensors: a sub-suite of the scenario's sensors to use (e.g. one switched off);
            default all.
        truth: reuse already drawn truth runs of ``sc``.
        t_min: score RMSE/NEES from this time on; default after the first full set of
            readings (:func:`~auv_gym.estimators.truth.default_t_min`).
        reference_particles: if > 0, also run the reference posterior (the RBPF with
            this many particles) and score every estimator against it.
        executor: where the estimators' rows run (:func:`run_rows`); same numbers.
    """
    if estimators is None:
        estimators = default_names()
    resolved = resolve_all(estimators)
    truth = prepare_truth(sc, estimators, n_runs, seed, truth)
    if t_min is None:
        t_min = default_t_min(sensors if sensors is not None else sc.sensors)
    opts = options or {}
    out: dict[str, EstimatorMetrics] = {}
    all_runs: dict[str, EstimatorRuns] = {}
    for res, runs in zip(resolved, run_rows(resolved, sc, truth, opts, seed, sensors,
                                            executor=executor), strict=True):
        all_runs[res.name] = runs
        out[res.name] = evaluate(runs, truth, t_min=t_min)
    ref: dict[str, ReferenceScore] = {}
    if reference_particles > 0:
        r = reference_runs(sc, truth, reference_particles, seed, sensors=sensors)
        ref = {k: versus_reference(v, r, t_min=t_min) for k, v in all_runs.items()}
    return BenchmarkResult(scenario=sc, n_runs=truth.n_runs, seed=truth.seed, metrics=out,
                           reference=ref, t_min=float(t_min))


def metrics_table(result: BenchmarkResult) -> str:
    """Markdown table: RMSE per state, of v (m/s) and of ω (rad/s), ANEES (mean, share
    inside), ANIS per sensor, log-likelihood, median µs per predict / update, repairs."""
    sensors = list(result.scenario.sensors.names)
    head = (["estimator"] + [f"RMSE {n}" for n in STATE_NAMES] + ["RMSE v", "RMSE ω", "ANEES",
            "in 95%"] + [f"ANIS {s}" for s in sensors]
            + ["log-lik", "µs/predict", "µs/update", "repairs"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def us(v: float | None) -> str:
        return "–" if v is None else f"{v * 1e6:.0f}"

    for name, m in result.metrics.items():
        anis = [f"{m.nis[s].mean:.2f}" if s in m.nis and math.isfinite(m.nis[s].mean)
                else "–" for s in sensors]
        row = ([name] + [f"{v:.2e}" for v in m.rmse]
               + [f"{m.rmse_linear:.2e}", f"{m.rmse_angular:.2e}",
               f"{m.nees.mean:.2f}", f"{100 * m.nees.fraction_inside:.0f}%"] + anis
               + [f"{m.log_likelihood:.1f}", us(m.predict_wall_median),
                  us(m.update_wall_median), str(m.repairs)])
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def predictor_check(sc: Scenario, times: npt.ArrayLike, n_paths: int = 4000,
                    seed: int | None = 0, dt: float = 0.01, scheme: str = "sra",
                    second_order: bool = True, P0: npt.ArrayLike | None = None,
                    backend: str = "numpy", purpose: str = "predictor-check"
                    ) -> PredictorCheck:
    """The moment predictor (eq. 5, from N(m0, P0)) against Monte Carlo of the SDE.

    Initial states x0 ~ N(m0, P0) per path, from the seed stream ``purpose``
    (:func:`~auv_gym.estimators.truth.seed_stream`: never the truth runs' x0 stream, and
    another stream for each check); paths by
    :func:`auv_gym.integrators.sample_paths`; metrics by
    :func:`~auv_gym.estimators.metrics.predictor_vs_mc` at ``times`` (all > 0 unless P0 is
    positive definite, which the scenarios' is).

    Args:
        P0: the initial covariance instead of the scenario's (positive semi-definite;
            0 is the paper's known initial state, section 4).
        backend: of :func:`~auv_gym.integrators.sample_paths` ("numpy" or "numba").
    """
    t = np.asarray(times, dtype=np.float64)
    P_init = sc.P0 if P0 is None else np.asarray(P0, dtype=np.float64)
    if P_init.shape != (STATE_DIM, STATE_DIM) or not np.all(np.isfinite(P_init)):
        raise ValueError(f"P0 must be a finite 6×6 matrix, got shape {P_init.shape}")
    try:
        root = np.linalg.cholesky(P_init)
    except np.linalg.LinAlgError:  # singular (e.g. 0): a symmetric square root
        lam, V = np.linalg.eigh(0.5 * (P_init + P_init.T))
        if lam.min() < -1e-12 * max(1.0, float(np.abs(lam).max())):
            raise ValueError("P0 must be positive semi-definite") from None
        root = V * np.sqrt(np.clip(lam, 0.0, None))
    s_x0, s_path = seed_stream(seed, purpose).spawn(2)
    rng = np.random.default_rng(s_x0)
    x0 = sc.m0 + rng.standard_normal((n_paths, STATE_DIM)) @ root.T
    path_seed = None if seed is None else int_seed(s_path)
    paths = sample_paths(sc.params, sc.noise, x0, sc.tau_array, t, n_paths=n_paths, dt=dt,
                         scheme=scheme, seed=path_seed, backend=backend)
    ref = predict(sc.params, sc.noise, sc.m0, sc.tau_array, t, P0=P_init,
                  second_order=second_order)
    return predictor_vs_mc(ref.mean, ref.cov, np.swapaxes(paths, 0, 1))
