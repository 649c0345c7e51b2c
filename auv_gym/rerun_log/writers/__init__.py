"""Writers: whole episodes, moments, sample paths, estimates and curves as columns.

``columns`` holds the helpers every writer shares and :func:`log_scalars`; ``episode`` the
vehicle's geometry and whole episodes; ``moments`` the predictor / Monte Carlo bands, sample
paths and estimates. Every name is re-exported here (and from :mod:`auv_gym.rerun_log`).
"""

from auv_gym.rerun_log.writers.columns import (  # noqa: F401
    _as_1d,
    _as_2d,
    _indexes,
    _ns,
    _send_scalar,
    _series_style,
    _times_steps,
    log_scalars,
)
from auv_gym.rerun_log.writers.episode import (  # noqa: F401
    _quat_xyzw,
    _trail_strips,
    log_episode,
    log_states,
    log_static_geometry,
)
from auv_gym.rerun_log.writers.moments import (  # noqa: F401
    _BOUNDS_LOGGED,
    BOUNDS,
    FEW_TIMES,
    _log_bands,
    _log_with_bounds,
    _sigma,
    _source_name,
    log_estimate,
    log_moments,
    log_sample_paths,
)
