"""Default blueprints: the layouts the viewer opens on."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_style as style_
from auv_gym.dynamics import INPUT_NAMES, STATE_NAMES, STATE_UNITS
from auv_gym.rerun_log._base import (
    ACTION,
    AUV,
    MC,
    MC_PATHS,
    NEES,
    NIS,
    OBS,
    PREDICT,
    REWARD,
    STATE,
    TAU,
    TIMELINE_STEP,
    TIMELINE_TIME,
    TRAIN,
    WORLD,
    _check_name,
    _join,
    _rr,
    _rrb,
    estimate_root,
    state_entity,
)

if TYPE_CHECKING:
    import rerun.blueprint as rrb

Array = npt.NDArray[np.float64]

# ---------------------------------------------------------------------------------------
# Blueprints
# ---------------------------------------------------------------------------------------
BlueprintKind = Literal["episode", "simulation", "estimation", "training"]

#: Where the legends sit (top right: the runs here start at their largest excursions on
#: the left more often than not); the state panels of a grid show one legend, in the first.
LEGEND_CORNER = "RightTop"
#: Camera of the 3-D view at the start, relative to the vehicle it tracks (NED, m): behind
#: (south-west of) and above it, far enough that the 1.6 m hull fills about a fifth of the view.
EYE_POSITION = (-6.0, -6.0, -4.0)


def whole_run_axis() -> Any:
    """``TimeAxis`` showing the whole run: both ends of the view range unbounded, not linked
    to other views (Rerun's default follows the time cursor with a window of ~30 s)."""
    rrb = _rrb()
    from rerun.encodings import TimeRange, TimeRangeBoundary

    return rrb.TimeAxis(view_range=TimeRange(start=TimeRangeBoundary.infinite(),
                                             end=TimeRangeBoundary.infinite()),
                        link="Independent")


def time_series_view(name: str, *, origin: str = "/", contents: Any = None,
                     legend: bool = True, overrides: Mapping[str, Any] | None = None) -> Any:
    """The project's ``TimeSeriesView``: the whole run on the x axis (:func:`whole_run_axis`),
    the legend in :data:`LEGEND_CORNER` (or hidden), optional per-entity style overrides."""
    rrb = _rrb()
    kw: dict[str, Any] = {"origin": origin, "name": name, "axis_x": whole_run_axis(),
                          "plot_legend": rrb.PlotLegend(corner=LEGEND_CORNER, visible=legend)}
    if contents is not None:
        kw["contents"] = contents
    if overrides:
        kw["overrides"] = dict(overrides)
    return rrb.TimeSeriesView(**kw)


def _obs_groups(names: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Observation names grouped by unit: ``(title, names)``, linear before angular."""
    groups: dict[str, list[str]] = {}
    for nm in names:
        base = nm.removesuffix("_reading")
        if nm.endswith("_fresh"):
            title = "Observation: sensor freshness [0/1]"
        elif base in STATE_NAMES:
            unit = STATE_UNITS[STATE_NAMES.index(base)]
            kind = "linear velocity" if unit == "m/s" else "angular velocity"
            title = f"Observation: {kind} [{unit}]"
        else:
            title = "Observation"
        groups.setdefault(title, []).append(nm)
    order = ["linear", "angular", "freshness"]
    return sorted(groups.items(), key=lambda kv: next(
        (k for k, w in enumerate(order) if w in kv[0]), len(order)))


def default_blueprint(
    kind: BlueprintKind = "episode",
    *,
    estimators: Sequence[str] = (),
    prefix: str = "",
    with_3d: bool | None = None,
    action_names: Sequence[str] | None = None,
    obs_names: Sequence[str] | None = None,
) -> rrb.Blueprint:
    """The layout shipped with every recording, so that it reads well from the first second.

    Every plot shows the whole run (:func:`whole_run_axis`), with its legend in a corner; in
    the state grids only the first panel has one (the others use the same colours). Colours
    follow :mod:`auv_gym.rerun_style`: one per quantity in the episode panels, one per source
    (estimator, predictor, Monte Carlo) in the comparison panels, the truth (``state/…``)
    black there.

    Args:
        kind: ``"episode"`` (the 3-D vehicle beside linear and angular velocity, actions and
            applied forces, observations grouped by unit, reward), ``"simulation"`` (one
            panel per state: predictor and Monte Carlo mean ± kσ, sample paths, the logged
            state), ``"estimation"`` (one panel per state: truth and each estimator's mean ±
            kσ; NEES and NIS with their bounds) or ``"training"`` (curves under ``train/``).
        estimators: Names logged with :func:`log_estimate`; with ``kind="episode"`` or
            ``"simulation"`` they add an "Estimation" tab.
        prefix: Entity prefix the data was logged under (see :func:`log_episode`).
        with_3d: Add the 3-D vehicle view (default: only for ``"episode"``).
        action_names: Names of the action components (default: the env's ``X … N``, shown
            as a force and a moment panel like the applied forces).
        obs_names: Names of the observation components (default: the env's state
            observation ``vx … r``), grouped into one panel per unit.

    Returns:
        A ``rerun.blueprint.Blueprint``.
    """
    rr = _rr()
    rrb = _rrb()
    kinds = ("episode", "simulation", "estimation", "training")
    if kind not in kinds:
        raise ValueError(f"kind: expected one of {kinds}, got {kind!r}")
    estimators = [_check_name("estimators", e) for e in estimators]
    actions = list(INPUT_NAMES if action_names is None else action_names)
    observations = list(STATE_NAMES if obs_names is None else obs_names)
    for nm in (*actions, *observations):
        _check_name("action_names/obs_names", nm)
    p = lambda path: _join(prefix, path)  # noqa: E731

    def vehicle() -> Any:
        return rrb.Spatial3DView(
            origin=p(WORLD), name="Vehicle (NED)",
            eye_controls=rrb.EyeControls3D(kind="Orbital", position=EYE_POSITION,
                                           look_target=(0.0, 0.0, 0.0), eye_up=(0.0, 0.0, -1.0),
                                           tracking_entity="/" + p(AUV)))

    def state_panels(extra: Sequence[str]) -> Any:
        views = []
        for i, (name, unit) in enumerate(zip(STATE_NAMES, STATE_UNITS)):
            sub = state_entity(i, "")[1:]
            truth = p(state_entity(i))
            contents = [truth] + [p(f"{root}/{sub}/**") for root in extra]
            black = rr.SeriesLines.from_fields(colors=[style_.TRUTH_COLOR], widths=[2.0])
            views.append(time_series_view(f"{name} [{unit}]", contents=contents,
                                          legend=i == 0, overrides={"/" + truth: black}))
        return rrb.Grid(*views, grid_columns=3)

    def estimation() -> Any:
        roots = [estimate_root(e) for e in estimators]
        return rrb.Vertical(
            state_panels(roots),
            rrb.Horizontal(time_series_view("NEES", origin=p(NEES)),
                           time_series_view("NIS", origin=p(NIS))),
            row_shares=[2, 1], name="Estimation")  # room for a legend per estimator

    def by_names(root: str, names: Sequence[str], title: str) -> Any:
        return time_series_view(title, origin=p(root),
                                contents=[f"$origin/{nm}" for nm in names])

    def action_panel() -> Any:
        if actions == list(INPUT_NAMES):  # forces and moments apart, like the applied ones
            return rrb.Vertical(by_names(ACTION, INPUT_NAMES[:3], "Action: force X Y Z [-1, 1]"),
                                by_names(ACTION, INPUT_NAMES[3:], "Action: moment K M N "
                                                                  "[-1, 1]"),
                                name="Action")
        return time_series_view("Action", origin=p(ACTION))

    def observation_panel() -> Any:
        views = [by_names(OBS, names, title) for title, names in _obs_groups(observations)]
        return views[0] if len(views) == 1 else rrb.Vertical(*views, name="Observation")

    if kind == "episode":
        series = rrb.Vertical(
            time_series_view("Linear velocity [m/s]", origin=p(f"{STATE}/v")),
            time_series_view("Angular velocity [rad/s]", origin=p(f"{STATE}/omega")),
            rrb.Tabs(action_panel(),
                     time_series_view("Force [N]", origin=p(f"{TAU}/force")),
                     time_series_view("Moment [N·m]", origin=p(f"{TAU}/moment")),
                     observation_panel(),
                     active_tab=0),
            time_series_view("Reward", origin=p(REWARD)),
            row_shares=[1, 1, 1.3, 0.8],
        )
        main: Any = (rrb.Horizontal(vehicle(), series, column_shares=[1, 1], name="Episode")
                     if with_3d is not False else series)
        timeline = TIMELINE_TIME
    elif kind == "simulation":
        main = state_panels([PREDICT, MC, MC_PATHS])
        if with_3d:
            main = rrb.Horizontal(vehicle(), main, column_shares=[1, 2], name="Simulation")
        timeline = TIMELINE_TIME
    elif kind == "estimation":
        main = estimation()
        if with_3d:
            main = rrb.Horizontal(vehicle(), main, column_shares=[1, 2])
        timeline = TIMELINE_TIME
    else:
        # returns and episode lengths have different units: two plots
        main = rrb.Vertical(
            time_series_view("Learning curves: return", origin=p(TRAIN),
                             contents=["+ $origin/**", "- $origin/episode_length"]),
            time_series_view("Episode length [steps]", origin=p(TRAIN),
                             contents=["+ $origin/episode_length"]),
            row_shares=[3, 1], name="Training")
        if with_3d:
            main = rrb.Horizontal(vehicle(), main)
        timeline = TIMELINE_STEP
    if estimators and kind in ("episode", "simulation"):
        main = rrb.Tabs(main, estimation(), active_tab=0)
    return rrb.Blueprint(
        main,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="expanded", timeline=timeline),
    )
