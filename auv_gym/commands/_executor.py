"""The ``--ray [ADDRESS]`` option of the commands that run independent work items
(``simulate``, ``bench estimators``, ``evaluate``, ``sweep``): see :mod:`auv_gym.executors`."""

from __future__ import annotations

import argparse
from typing import Any

from auv_gym.executors import add_ray_option

__all__ = ["add_ray_option", "executor_from_args"]


def executor_from_args(args: argparse.Namespace) -> Any:
    """The executor of ``--ray``, connected before any work: an address that cannot be
    reached (or Ray not installed) is a :class:`auv_gym.cli.UsageError` (one line, exit
    status 2) naming ``--ray``."""
    from auv_gym import executors
    from auv_gym.cli import UsageError

    value = getattr(args, "ray", None)
    try:
        runner = executors.ray_executor_from_option(value)
        if isinstance(runner, executors.RayExecutor):
            runner.start()
    except executors.ExecutorError as e:
        msg = str(e)
        raise UsageError(msg if msg.startswith("--ray") else f"--ray: {msg}") from None
    return runner
