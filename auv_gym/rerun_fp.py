"""Rerun logging of the exact Fokker–Planck solution (SPEC §8), beside the predictor's.

Entities (``fp`` root, next to ``predict`` and ``state`` of :mod:`auv_gym.rerun_log`):

* ``fp/<v|omega>/<s>/{mean,lower,upper}``: the exact mean ± 3σ per state
  (:func:`auv_gym.rerun_log.log_moments`), in the same panels as the predictor's bands;
* ``fp/density/omega``: the ω-density as 3-D points at the grid's ω (rad/s) where it
  exceeds 1e-3 of its maximum, coloured by density (viridis, dark = low), one frame per
  output time;
* ``fp/density/v_given_omega``: ``E[v | ω]`` (m/s) at the same grid points, same colours:
  the cloud of conditional means whose spread the closure misses.

Uses only rerun_log's public helpers and constants; the layout adds an "ω-density" tab
(two 3-D views) to the project's simulation blueprint panels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym import rerun_log as rl
from auv_gym.dynamics import STATE_NAMES, STATE_UNITS

#: Root entity of the exact solution.
FP = "fp"
DENSITY_OMEGA = "fp/density/omega"
DENSITY_V = "fp/density/v_given_omega"
#: Points below this fraction of the maximum density are not drawn.
DRAW_FRACTION = 1e-3


def blueprint() -> Any:
    """State panels (noise-free, predictor, exact) and a tab with the two 3-D clouds."""
    import rerun.blueprint as rrb

    views = []
    for i, (name, unit) in enumerate(zip(STATE_NAMES, STATE_UNITS)):
        sub = rl.state_entity(i, "")[1:]
        contents = [rl.state_entity(i), f"{rl.PREDICT}/{sub}/**", f"{FP}/{sub}/**"]
        views.append(rrb.TimeSeriesView(origin="/", contents=contents, name=f"{name} [{unit}]"))
    states = rrb.Grid(*views, grid_columns=3, name="Moments")
    clouds = rrb.Horizontal(
        rrb.Spatial3DView(origin=DENSITY_OMEGA, name="ω-density [rad/s]"),
        rrb.Spatial3DView(origin=DENSITY_V, name="E[v | ω] [m/s]"),
        name="ω-density")
    return rrb.Blueprint(rrb.Tabs(states, clouds, active_tab=0),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=rl.TIMELINE_TIME))


def _colours(values: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
    from matplotlib import colormaps

    x = values / max(float(values.max()), 1e-300)
    x = np.clip(np.log10(np.maximum(x, DRAW_FRACTION)) / -np.log10(DRAW_FRACTION) + 1.0, 0, 1)
    return (colormaps["viridis"](x)[:, :3] * 255).astype(np.uint8)


def log_density(rec: rl.Recording | Any, sol: Any) -> int:
    """Log the ω-density and E[v|ω] clouds of a FokkerPlanckSolution; returns frames logged."""
    import rerun as rr

    stream = rec.stream if isinstance(rec, rl.Recording) else rec
    frames = 0
    for k, t in enumerate(sol.times):
        if not sol.from_pde[k] or sol.density.shape[1] == 0:
            continue
        d = sol.density[k].reshape(-1)
        keep = d > DRAW_FRACTION * float(d.max())
        pts = sol.omega_points(k).reshape(-1, 3)[keep]
        cm = np.moveaxis(sol.cond_mean[k], 0, -1).reshape(-1, 3)[keep]
        col = _colours(d[keep])
        rr.set_time(rl.TIMELINE_TIME, duration=float(t), recording=stream)
        radius = 0.25 * float(np.min(np.abs(np.diag(sol.frame_chol[k]))))
        stream.log(DENSITY_OMEGA, rr.Points3D(pts, colors=col, radii=radius))
        spread = float(np.max(np.std(cm, axis=0))) if cm.shape[0] > 1 else 1.0
        stream.log(DENSITY_V, rr.Points3D(cm, colors=col, radii=0.05 * max(spread, 1e-9)))
        frames += 1
    return frames


def write_recording(path: Path, model: dict[str, Any], times: list[float],
                    display: npt.ArrayLike, frames: int = 40) -> Path:
    """The ``predict --method fokker-planck --rerun`` recording.

    Noise-free trajectory, the predictor's bands, the exact bands on the ``display``
    grid, and the density clouds at ``frames`` times spread over it (plus ``times``).
    """
    from auv_gym import fokker_planck as fp
    from auv_gym.moments import predict
    from auv_gym.noise import NOISE_FREE

    params, noise, x0, tau = model["params"], model["noise"], model["x0"], model["tau"]
    grid = np.asarray(display, dtype=np.float64)
    t_end = float(grid[-1])
    exact = fp.predict(params, noise, x0, tau, grid, error_estimate=False, grid_points=0)
    cloud_t = np.unique(np.concatenate([np.linspace(0.0, t_end, frames), times]))
    clouds = fp.predict(params, noise, x0, tau, cloud_t, error_estimate=False,
                        grid_points=17)
    pred = predict(params, noise, x0, tau, grid)
    noise_free = predict(params, NOISE_FREE, x0, tau, grid).mean
    gamma = ",".join(f"{g:g}" for g in np.asarray(noise.diag(tau, params)))
    with rl.Recording(path, blueprint=blueprint(),
                      recording_name=f"auv-gym predict --method fokker-planck, b = {gamma}"
                      ) as rec:
        rl.log_states(rec, grid, noise_free, label="noise-free ")
        rl.log_moments(rec, grid, pred.mean, pred.cov, root=rl.PREDICT,
                       label="predictor (closure)")
        rl.log_moments(rec, grid, exact.mean, exact.cov, root=FP,
                       label="exact (Fokker-Planck)")
        log_density(rec, clouds)
    return path
