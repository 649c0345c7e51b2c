"""Colours and series styles of the Rerun recordings, one rule per kind of line.

* **One colour per quantity**, the same in every panel: a state component and the input
  acting along it share one (``vx``/``X`` red, ``vy``/``Y`` green, ``vz``/``Z`` blue,
  ``p``/``K`` orange, ``q``/``M`` purple, ``r``/``N`` teal), in the velocity, action, force
  and observation panels alike (:func:`quantity_color`).
* **One colour per source** in the panels that compare sources of one quantity
  (estimation, simulation): each estimator (and the moment predictor and Monte Carlo) has its
  colour (:func:`estimator_color`) in every state panel and in NEES/NIS; the truth (or the
  noise-free reference) is black; sample paths are thin and grey; chi-square bounds grey.
  Known names have fixed colours; a new name gets a stable one from its CRC-32, so an
  estimator added later keeps its colour across runs and machines.

Pure Python (no Rerun import): colours are ``(r, g, b)`` or ``(r, g, b, a)`` tuples.
"""

from __future__ import annotations

import zlib

from auv_gym.dynamics import INPUT_NAMES, STATE_NAMES

Color = tuple[int, ...]

#: Colour of each state component (index 0..5), and of the input along it.
QUANTITY_COLORS: tuple[Color, ...] = ((220, 60, 50), (50, 160, 70), (50, 100, 225),
                                      (235, 140, 20), (145, 80, 200), (30, 170, 180))
#: The truth (estimation) and the noise-free reference (simulation): black.
TRUTH_COLOR: Color = (0, 0, 0)
#: Monte Carlo sample paths: thin grey lines.
PATH_COLOR: Color = (140, 140, 140, 150)
PATH_WIDTH = 0.5
#: Chi-square (or other) acceptance bounds in NEES/NIS: grey.
BOUNDS_COLOR: Color = (110, 110, 110)
#: Alpha of the ±kσ bound lines of a band (its mean is opaque).
BAND_ALPHA = 130

#: Fixed colours of the estimators the project ships, the predictor and Monte Carlo.
ESTIMATOR_COLORS: dict[str, Color] = {
    "mc": (31, 119, 180),          # Monte Carlo: blue
    "predictor": (148, 103, 189),  # moment predictor (eq. 5): purple
    "ekf1": (255, 127, 14),        # orange
    "ekf2": (214, 39, 40),         # red
    "ekf": (214, 39, 40),
    "ukf": (44, 160, 44),          # green
    "enkf": (140, 86, 75),         # brown
    "pf": (227, 119, 194),         # pink
    "iekf": (23, 190, 207),        # cyan
}
#: Colours of other names, picked by CRC-32 (none is in :data:`ESTIMATOR_COLORS`).
FALLBACK_COLORS: tuple[Color, ...] = ((188, 189, 34), (23, 120, 140), (255, 152, 150),
                                      (98, 60, 150), (230, 85, 13), (49, 163, 84),
                                      (107, 110, 207), (189, 158, 57), (173, 73, 74),
                                      (206, 109, 189))


def quantity_color(name_or_index: str | int) -> Color:
    """Colour of a state or input component, by index (0..5) or name (``vx``, ``X``, …)."""
    if isinstance(name_or_index, str):
        for names in (STATE_NAMES, INPUT_NAMES):
            if name_or_index in names:
                return QUANTITY_COLORS[names.index(name_or_index)]
        raise ValueError(f"name: not a state or input component name: {name_or_index!r}")
    i = int(name_or_index)
    if not 0 <= i < len(QUANTITY_COLORS):
        raise ValueError(f"index: must be in 0..5, got {name_or_index}")
    return QUANTITY_COLORS[i]


def estimator_color(name: str) -> Color:
    """The colour of estimator (or source) ``name`` in every panel: fixed for the known
    names (:data:`ESTIMATOR_COLORS`), else one of :data:`FALLBACK_COLORS` chosen by the
    CRC-32 of the name (stable across runs, processes and machines)."""
    if name in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[name]
    return FALLBACK_COLORS[zlib.crc32(name.encode("utf-8")) % len(FALLBACK_COLORS)]


def with_alpha(color: Color, alpha: int) -> Color:
    """``color`` with its alpha set to ``alpha`` (0..255)."""
    return (*color[:3], int(alpha))
