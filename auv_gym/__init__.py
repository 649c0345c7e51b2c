"""auv_gym: stochastic six-degree-of-freedom underwater-vehicle dynamics.

The paper's Itô SDE (eq. 3), its Gaussian-closure moment predictor (eq. 5–8), a
Gymnasium environment, an estimation benchmark, RL baselines and Rerun logging.
See SPEC.md for the equations (with the paper's errata corrected).

``import auv_gym`` registers the Gymnasium ids of SPEC §7: at once if Gymnasium is already
imported, otherwise the moment it is (a one-shot import hook), so that code which never
touches Gymnasium (``auv-gym predict``, ``auv-gym --help``) does not pay for importing it.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

__version__ = "0.1.0"


def _register() -> None:
    # Gymnasium ids of SPEC §7; idempotent (see auv_gym.envs.register_envs).
    from auv_gym.envs import register_envs

    register_envs()


class _RegisterWhenGymnasiumLoads(importlib.abc.MetaPathFinder):
    """Finds nothing itself; when ``gymnasium`` is first imported, lets the ordinary
    finders load it and registers auv_gym's ids right after it has executed."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)  # one shot; and no recursion below
        spec = importlib.util.find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_register(module: Any) -> None:
            exec_module(module)
            _register()

        loader.exec_module = exec_then_register  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    _register()
elif not any(isinstance(f, _RegisterWhenGymnasiumLoads) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterWhenGymnasiumLoads())
