"""Reading model files without running the code they may hold.

A stable-baselines3 ``.zip`` holds JSON (``data``), torch tensors (``*.pth``) and, inside
the JSON, base64 *cloudpickles* of the fields that are not plain JSON (the spaces, the
policy class, the schedules, buffers). ``SAC.load`` unpickles those with ``cloudpickle``,
which runs whatever code a crafted file names. VecNormalize statistics (``*.pkl``) are
plain pickles with the same problem. This module reads both through
:class:`RestrictedUnpickler`, which resolves only the globals in :data:`ALLOWED_GLOBALS`
(numpy arrays and random generators, Gymnasium spaces, stable-baselines3's policy,
buffer, schedule and VecNormalize classes, :mod:`auv_gym.rl.sb3_policies`, torch
activation classes) and refuses everything else (``os.system``, ``builtins.exec``,
cloudpickle's function rebuilders, ...) with :class:`UnsafeFileError` before anything is
called.

What loading still trusts (also in the README and ``auv-gym evaluate --help``): the
installed packages whose classes are allowed (their constructors and ``__setstate__``
run with the file's arguments, so a file can ask for a huge network: memory, not code),
and torch's ``weights_only`` tensor loader, which stable-baselines3 uses for ``*.pth``.
Schedules stored as code (functions: older files, and this project's files before
2026-12-15) are not loaded: they are replaced by :class:`NotLoadedSchedule` (0 everywhere),
which matters only for continuing training (pass the schedule in ``custom_objects``).
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

_NUMPY = [
    ("numpy", "dtype"), ("numpy", "ndarray"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"), ("numpy.core.multiarray", "scalar"),
    ("numpy._core.numeric", "_frombuffer"), ("numpy.core.numeric", "_frombuffer"),
    ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pcg64", "PCG64"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    ("numpy.random.bit_generator", "SeedSequence"),
]
_SB3 = [
    ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
    ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
    ("stable_baselines3.common.buffers", "ReplayBuffer"),
    ("stable_baselines3.common.buffers", "RolloutBuffer"),
    ("stable_baselines3.common.buffers", "DictReplayBuffer"),
    ("stable_baselines3.common.buffers", "NStepReplayBuffer"),
    ("stable_baselines3.common.buffers", "DictRolloutBuffer"),
    ("stable_baselines3.common.type_aliases", "TrainFreq"),
    ("stable_baselines3.common.type_aliases", "TrainFrequencyUnit"),
    ("stable_baselines3.common.utils", "FloatSchedule"),
    ("stable_baselines3.common.utils", "LinearSchedule"),
    ("stable_baselines3.common.utils", "ConstantSchedule"),
    ("stable_baselines3.common.policies", "ActorCriticPolicy"),
    ("stable_baselines3.common.policies", "MultiInputActorCriticPolicy"),
    ("stable_baselines3.sac.policies", "SACPolicy"),
    ("stable_baselines3.sac.policies", "MultiInputPolicy"),
    ("auv_gym.rl.sb3_policies", "CenteredSACPolicy"),
    ("auv_gym.rl.sb3_policies", "GainSACPolicy"),
]
_OTHER = [
    ("collections", "deque"), ("collections", "OrderedDict"),
    ("gymnasium.spaces.box", "Box"), ("gymnasium.spaces.discrete", "Discrete"),
    ("gymnasium.spaces.dict", "Dict"),
    *[("torch.nn.modules.activation", n) for n in
      ("Tanh", "ReLU", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid")],
]
#: The only ``(module, name)`` globals a model or statistics file may name.
ALLOWED_GLOBALS: frozenset[tuple[str, str]] = frozenset(_NUMPY + _SB3 + _OTHER)
#: Fields of a SB3 ``data`` JSON that may be code (schedules): replaced when refused.
SCHEDULE_FIELDS = ("learning_rate", "lr_schedule", "clip_range", "clip_range_vf",
                   "exploration_schedule")


class UnsafeFileError(ValueError):
    """A file names a global outside :data:`ALLOWED_GLOBALS` (nothing of it was run)."""


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` that resolves only :data:`ALLOWED_GLOBALS`."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise UnsafeFileError(f"it names {module}.{name}, which loading does not "
                                  "import (only numpy, Gymnasium spaces and "
                                  "stable-baselines3 classes are allowed)")
        return super().find_class(module, name)


def restricted_loads(data: bytes) -> Any:
    """``pickle.loads`` through :class:`RestrictedUnpickler`.

    Raises:
        UnsafeFileError: a global outside the allowlist.
        ValueError: not a pickle (truncated, garbage).
    """
    try:
        return RestrictedUnpickler(io.BytesIO(data)).load()
    except UnsafeFileError:
        raise
    except Exception as e:  # pickle.UnpicklingError, EOFError, TypeError, ...
        raise ValueError(f"not a readable pickle ({type(e).__name__}: {e})") from None


class NotLoadedSchedule:
    """Stands for a schedule the file held as code (not unpickled): 0 everywhere."""

    def __init__(self, field: str) -> None:
        self.field = field

    def __call__(self, progress_remaining: float) -> float:
        return 0.0

    def __repr__(self) -> str:
        return f"NotLoadedSchedule({self.field!r})"


def read_model_data(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``data`` JSON of a SB3 ``.zip`` (nothing unpickled).

    Raises:
        ValueError: not a zip, no ``data`` member, or not JSON.
    """
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: not a stable-baselines3 model file ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a stable-baselines3 model file (data is not a mapping)")
    return data


def safe_custom_objects(path: str | os.PathLike[str], data: dict[str, Any] | None = None
                        ) -> tuple[dict[str, Any], list[str]]:
    """Every serialized field of a SB3 zip, unpickled through the allowlist.

    Passed as ``custom_objects`` to ``SAC.load`` / ``PPO.load``, this leaves SB3 nothing to
    unpickle with cloudpickle (it uses ``custom_objects`` instead of a field's pickle).

    Returns:
        ``(custom_objects, replaced)``: ``replaced`` names the schedule fields that were
        code and became :class:`NotLoadedSchedule`.

    Raises:
        UnsafeFileError: a non-schedule field names a global outside the allowlist.
        ValueError: a field is not base64 or not a pickle.
    """
    data = read_model_data(path) if data is None else data
    out: dict[str, Any] = {}
    replaced: list[str] = []
    for key, value in data.items():
        if not (isinstance(value, dict) and ":serialized:" in value):
            continue
        try:
            raw = base64.b64decode(str(value[":serialized:"]).encode(), validate=True)
        except ValueError:
            raise ValueError(f"{path}: field {key!r} is not base64") from None
        try:
            out[key] = restricted_loads(raw)
        except UnsafeFileError as e:
            if key not in SCHEDULE_FIELDS:
                raise UnsafeFileError(f"{path}: field {key!r}: {e}") from None
            out[key] = NotLoadedSchedule(key)
            replaced.append(key)
        except ValueError as e:
            raise ValueError(f"{path}: field {key!r}: {e}") from None
    return out, replaced


def load_vecnormalize(path: str | os.PathLike[str], obs_dim: int | None = None) -> Any:
    """A ``VecNormalize`` statistics file (pickle) read through the allowlist, checked.

    The result is frozen (``training=False``, ``norm_reward=False``); its observation
    statistics must be finite, of ``obs_dim`` (when given), with non-negative variance.

    Raises:
        UnsafeFileError: the pickle names a global outside the allowlist.
        ValueError: unreadable, not VecNormalize statistics, or bad values.
    """
    import numpy as np
    from stable_baselines3.common.vec_env import VecNormalize

    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise ValueError(f"{p}: cannot read the normalization statistics "
                         f"({e.strerror or e})") from None
    try:
        vn = restricted_loads(raw)
    except UnsafeFileError as e:
        raise UnsafeFileError(f"{p}: {e}") from None
    except ValueError as e:
        raise ValueError(f"{p}: {e}") from None
    if not isinstance(vn, VecNormalize):
        raise ValueError(f"{p}: not VecNormalize statistics (a {type(vn).__name__})")
    try:
        mean = np.asarray(vn.obs_rms.mean, dtype=np.float64)
        var = np.asarray(vn.obs_rms.var, dtype=np.float64)
        clip, eps = float(vn.clip_obs), float(vn.epsilon)
        norm_obs = bool(vn.norm_obs)
    except (AttributeError, TypeError, ValueError) as e:
        raise ValueError(f"{p}: malformed VecNormalize statistics ({e})") from None
    if (mean.shape != var.shape or mean.ndim != 1 or not np.all(np.isfinite(mean))
            or not np.all(np.isfinite(var)) or np.any(var < 0) or not clip > 0
            or not eps > 0 or not np.isfinite(eps)):
        raise ValueError(f"{p}: malformed VecNormalize statistics (non-finite or "
                         "negative-variance observation statistics, or bad clip/epsilon)")
    if obs_dim is not None and mean.shape != (obs_dim,):
        raise ValueError(f"{p}: statistics of {mean.size}-D observations, the model "
                         f"takes {obs_dim}-D ones")
    vn.training = False
    vn.norm_reward = False
    vn.norm_obs = norm_obs
    return vn


__all__ = ["ALLOWED_GLOBALS", "SCHEDULE_FIELDS", "NotLoadedSchedule", "RestrictedUnpickler",
           "UnsafeFileError", "load_vecnormalize", "read_model_data", "restricted_loads",
           "safe_custom_objects"]
