"""The estimator registry of the benchmark, and user plug-ins.

:data:`ESTIMATORS` maps a name to an :class:`EstimatorSpec`: a factory
``factory(scenario, **options) -> Estimator``, a one-line help text (the CLI's choices and
help are generated from this dict), whether the estimator is *open-loop* (its belief
ignores the readings, so it runs once per scenario: the predictors) and whether it draws
random numbers (then the benchmark passes it a ``seed`` from its own seed stream).

A new built-in estimator is one module plus one line here. An open-loop predictor (e.g. the
exact Fokker–Planck moments of SPEC §8) is one entry with ``open_loop=True``.

User estimators come in three ways, all resolved by :func:`resolve`:

* an :class:`~auv_gym.estimators.base.Estimator` instance or a factory (a callable taking
  the :class:`~auv_gym.estimators.truth.Scenario`, or an Estimator subclass, which is
  called as ``cls(sc.params, sc.noise, sc.tau_array)``), passed to
  :func:`~auv_gym.estimators.bench.benchmark`;
* ``"package.module:Attribute"`` (what ``--estimators`` accepts), imported;
* an installed package's entry point in the group :data:`ENTRY_POINT_GROUP`
  (``[project.entry-points."auv_gym.estimators"] myfilter = "mypkg.mod:MyFilter"``),
  then usable by its name.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from auv_gym.estimators.base import Estimator
from auv_gym.estimators.truth import Scenario

#: Entry-point group of installed estimator plug-ins.
ENTRY_POINT_GROUP = "auv_gym.estimators"

Factory = Callable[..., Estimator]


@dataclass(frozen=True)
class EstimatorSpec:
    """How to build one estimator of the benchmark.

    Attributes:
        factory: ``factory(scenario, **options)`` -> a fresh Estimator.
        help: one line for ``--help`` and the README.
        open_loop: its belief ignores the readings (run once per scenario).
        stochastic: it takes a ``seed`` option (given from its own seed stream).
        in_all: part of ``all`` (False for estimators that need an optional extra).
        smoother: if set, the row is this post-processing of the factory's filter track
            (``smoother(runs, scenario) -> runs``: an RTS smoother, scored the same way).
    """

    factory: Factory
    help: str
    open_loop: bool = False
    stochastic: bool = False
    in_all: bool = True
    smoother: Callable[..., Any] | None = None


def _args(sc: Scenario) -> tuple[Any, ...]:
    return (sc.params, sc.noise, sc.tau_array)


def _predictor(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.predictor import MomentPredictor

    return MomentPredictor(*_args(sc), **kw)


def _exact(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.exact import ExactPredictor

    kw.setdefault("horizon", sc.t_end)
    return ExactPredictor(*_args(sc), **kw)


def _ekf(second_order: bool) -> Factory:
    def make(sc: Scenario, **kw: Any) -> Estimator:
        from auv_gym.estimators.ekf import ContinuousDiscreteEKF

        return ContinuousDiscreteEKF(*_args(sc), second_order=second_order, **kw)
    return make


def _ukf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.ukf import BatchedUKF

    return BatchedUKF(*_args(sc), **kw)


def _ckf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.ukf import BatchedUKF

    return BatchedUKF(*_args(sc), alpha=1.0, beta=0.0, kappa=0.0, name="ckf", **kw)


def _enkf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.ensemble import SDEEnsembleKF

    return SDEEnsembleKF(*_args(sc), **kw)


def _pf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.particle import ParticleFilter

    return ParticleFilter(*_args(sc), **kw)


def _rbpf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.rbpf import RaoBlackwellizedPF

    return RaoBlackwellizedPF(*_args(sc), **kw)


def _smc(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.smc import PathSMC

    return PathSMC(*_args(sc), **kw)


def _rts(kind: str) -> Callable[..., Any]:
    def smooth(runs: Any, sc: Scenario) -> Any:
        from auv_gym.estimators import smoother

        return smoother.rts_ekf(runs, sc) if kind == "ekf" else smoother.rts_ukf(runs, sc)
    return smooth


def _stonesoup_ukf(sc: Scenario, **kw: Any) -> Estimator:
    from auv_gym.estimators.stone_soup import StoneSoupFilter

    return StoneSoupFilter(*_args(sc), **kw)


#: name -> spec, in report order. CLI choices and help are generated from it.
ESTIMATORS: dict[str, EstimatorSpec] = {
    "predictor": EstimatorSpec(_predictor, "Gaussian-closure moment predictor, eq. 5, no "
                               "updates", open_loop=True),
    "fokker-planck": EstimatorSpec(_exact, "exact moments from the Fokker-Planck equation "
                                   "(SPEC §8, no closure), no updates; refused where its "
                                   "error estimate passes 1%", open_loop=True, in_all=False),
    "ekf2": EstimatorSpec(_ekf(True), "continuous-discrete EKF, predict = eq. 5a/5b"),
    "ekf1": EstimatorSpec(_ekf(False), "the same EKF without the second-order mean term"),
    "ukf": EstimatorSpec(_ukf, "filterpy UKF, batched sigma-point flow, Van Loan Q"),
    "ckf": EstimatorSpec(_ckf, "cubature Kalman filter (Arasaratnam-Haykin third-degree "
                         "rule: the ukf with alpha 1, beta 0, kappa 0)"),
    "enkf": EstimatorSpec(_enkf, "filterpy EnKF, members are SDE paths, multiplicative "
                          "inflation", stochastic=True),
    "pf": EstimatorSpec(_pf, "particle filter on the 6-D state, SDE-propagated particles, "
                        "regularized fully-adapted rescue step", stochastic=True),
    "rbpf": EstimatorSpec(_rbpf, "Rao-Blackwellised PF: particles on ω, one Kalman filter "
                          "per particle for v (SPEC §8 structure)", stochastic=True),
    "smc": EstimatorSpec(_smc, "resample-move SMC: tempered readings, exact MCMC moves on "
                         "the noise path (no kernel); cost grows with the horizon",
                         stochastic=True, in_all=False),
    "ekf2-rts": EstimatorSpec(_ekf(True), "extended RTS smoother over the ekf2 track (uses "
                              "all of a run's readings)", smoother=_rts("ekf")),
    "ukf-rts": EstimatorSpec(_ukf, "unscented RTS smoother over the ukf track (uses all of "
                             "a run's readings)", smoother=_rts("ukf")),
    "stonesoup-ukf": EstimatorSpec(_stonesoup_ukf, "Stone Soup 1.9.1's UKF through the "
                                   "adapter (optional extra stonesoup)", in_all=False),
}


def default_names() -> list[str]:
    """The names ``all`` stands for: the built-ins that need no optional extra."""
    return [k for k, v in ESTIMATORS.items() if v.in_all]


def register(name: str, spec: EstimatorSpec) -> None:
    """Add an estimator to :data:`ESTIMATORS` (a new name only)."""
    if not isinstance(spec, EstimatorSpec):
        raise ValueError(f"spec must be an EstimatorSpec, got {type(spec).__name__}")
    if name in ESTIMATORS:
        raise ValueError(f"estimator {name!r} is already registered")
    ESTIMATORS[name] = spec


def _as_factory(obj: Any, where: str) -> Factory:
    """A factory ``f(scenario, **options)`` from a class, a callable or an instance."""
    if isinstance(obj, Estimator):
        inst = obj

        def reuse(sc: Scenario, **kw: Any) -> Estimator:
            return inst
        return reuse
    if inspect.isclass(obj):
        if not issubclass(obj, Estimator):
            raise ValueError(f"{where}: {obj.__name__} is not an auv_gym Estimator subclass")
        cls = obj

        def build(sc: Scenario, **kw: Any) -> Estimator:
            return cls(*_args(sc), **kw)
        return build
    if callable(obj):
        fn = obj

        def call(sc: Scenario, **kw: Any) -> Estimator:
            est = fn(sc, **kw)
            if not isinstance(est, Estimator):
                raise ValueError(f"{where}: the factory returned a {type(est).__name__}, "
                                 "not an auv_gym Estimator")
            return est
        return call
    raise ValueError(f"{where}: expected an Estimator, an Estimator subclass or a factory, "
                     f"got {type(obj).__name__}")


def load_object(text: str) -> Any:
    """Import ``"package.module:Attribute"`` (dots allowed in the attribute)."""
    mod_name, sep, attr = text.partition(":")
    if not sep or not mod_name or not attr:
        raise ValueError(f"{text!r}: expected package.module:Attribute")
    try:
        obj: Any = importlib.import_module(mod_name)
    except ImportError as err:
        raise ValueError(f"{text!r}: cannot import {mod_name!r} ({err})") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"{text!r}: {mod_name!r} has no attribute {attr!r}") from None
    return obj


def entry_point_estimators() -> dict[str, Any]:
    """Installed plug-ins: name -> entry point (not yet loaded), in group
    :data:`ENTRY_POINT_GROUP`."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def known_names() -> list[str]:
    """Built-in names, then installed plug-ins' names."""
    return [*ESTIMATORS, *(n for n in entry_point_estimators() if n not in ESTIMATORS)]


@dataclass(frozen=True)
class Resolved:
    """An estimator request resolved to a label and a spec."""

    name: str
    spec: EstimatorSpec


def resolve(item: Any) -> Resolved:
    """Resolve a registry name, an entry-point name, ``"module:Attr"``, an Estimator
    instance or class, or a factory, into (label, spec). Raises ValueError naming it."""
    if isinstance(item, str):
        if item in ESTIMATORS:
            return Resolved(item, ESTIMATORS[item])
        eps = entry_point_estimators()
        if item in eps:
            try:
                obj = eps[item].load()
            except Exception as err:  # a broken plug-in: say which
                raise ValueError(f"estimator plug-in {item!r} failed to load: {err}") from None
            if isinstance(obj, EstimatorSpec):
                return Resolved(item, obj)
            return Resolved(item, EstimatorSpec(_as_factory(obj, item), f"plug-in {item}"))
        if ":" in item:
            obj = load_object(item)
            if isinstance(obj, EstimatorSpec):
                return Resolved(item.rpartition(":")[2], obj)
            label = getattr(obj, "name", None)
            if not isinstance(label, str) or label == "estimator":
                label = item.rpartition(":")[2]
            return Resolved(label, EstimatorSpec(_as_factory(obj, item), f"user {item}"))
        raise ValueError(f"unknown estimator {item!r}; known: {', '.join(known_names())} "
                         "or package.module:Attribute")
    if isinstance(item, Estimator):
        return Resolved(item.name, EstimatorSpec(_as_factory(item, item.name), "user instance"))
    if inspect.isclass(item) and issubclass(item, Estimator):
        label = item.name if item.name != "estimator" else item.__name__
        return Resolved(label, EstimatorSpec(_as_factory(item, item.__name__), "user class"))
    if callable(item):
        label = getattr(item, "__name__", "user")
        return Resolved(label, EstimatorSpec(_as_factory(item, label), "user factory"))
    raise ValueError(f"cannot use {item!r} as an estimator")


def resolve_all(items: Any) -> list[Resolved]:
    """:func:`resolve` each item; labels must be distinct."""
    out = [resolve(i) for i in items]
    if not out:
        raise ValueError("estimators must name at least one estimator")
    names = [r.name for r in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"estimator labels must be distinct, got {dup} more than once")
    return out
