"""Hyperparameter files: rl-zoo3's format, read safely, every mistake named.

A file is a real rl-zoo3 file (``python -m rl_zoo3.train --conf-file FILE`` takes it): one
mapping per env id with rl-zoo3's keys (``n_timesteps``, ``policy``, ``n_envs``,
``normalize``, ``policy_kwargs``, schedules ``lin_<x>``; everything else goes to the
algorithm). Settings only ``auv-gym train`` uses live in a separate top-level mapping
``auv-gym``, keyed by env id, which rl-zoo3 never reads (it reads only the env id's
entry)::

    AUVStabilize-v0:
      policy: auv_gym.rl.sb3_policies.CenteredSACPolicy
      policy_kwargs: "dict(net_arch=[128, 128])"
      ...
    auv-gym:
      AUVStabilize-v0: {eval_freq: 5000, n_eval_episodes: 20, action_margin: 0.1}

rl-zoo3 ``eval()``s string-valued ``policy_kwargs`` and ``normalize`` as Python; here they
are parsed (:func:`parse_kwargs`), never evaluated: a ``dict(...)`` call or mapping of
literals, with ``nn.<Activation>`` names for ``activation_fn``. A dotted ``policy``
(``module.Class``, or ``module:Class``) **imports that module** (here and in rl-zoo3):
a hyperparameter file is trusted as far as the modules it names.

:func:`check_hyperparams` validates a whole entry before anything is built and raises
``ValueError("hyperparams: <key>: ...")`` naming the key.
"""

from __future__ import annotations

import ast
import inspect
import math
import os
from pathlib import Path
from typing import Any

import yaml

ENV_ID = "AUVStabilize-v0"
ALGOS = ("sac", "ppo")
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: Top-level key of the project-only settings (not read by rl-zoo3).
PROJECT_SECTION = "auv-gym"
#: Project-only keys: run settings of ``auv-gym train``, not the algorithm's.
RUN_KEYS = ("eval_freq", "n_eval_episodes", "action_margin")
#: rl-zoo3 keys of the env entry that configure the run, not the algorithm's constructor.
ZOO_RUN_KEYS = ("n_timesteps", "n_envs", "normalize", "policy", "policy_kwargs")
#: rl-zoo3 keys ``auv-gym train`` does not implement (refused rather than ignored).
ZOO_UNSUPPORTED = ("env_wrapper", "vec_env_wrapper", "callback", "frame_stack",
                   "monitor_kwargs", "env_kwargs", "noise_type", "noise_std",
                   "replay_buffer_class", "replay_buffer_kwargs")
#: Hyperparameters that may be zoo-style linear schedules, ``"lin_<initial value>"``.
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
#: ``activation_fn`` names (``nn.Tanh`` in rl-zoo3's string form, or ``tanh``).
ACTIVATIONS = {"relu": "ReLU", "tanh": "Tanh", "elu": "ELU", "leaky_relu": "LeakyReLU",
               "silu": "SiLU", "gelu": "GELU"}
#: VecNormalize keyword arguments a ``normalize`` mapping may hold.
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
_INT_MIN = {"buffer_size": 1, "learning_starts": 0, "batch_size": 1, "n_steps": 1,
            "n_epochs": 1, "target_update_interval": 1, "stats_window_size": 1,
            "sde_sample_freq": -1, "gradient_steps": -1}
_FLOAT_RANGE = {"tau": (0.0, 1.0), "gamma": (0.0, 1.0), "gae_lambda": (0.0, 1.0),
                "vf_coef": (0.0, math.inf), "max_grad_norm": (0.0, math.inf)}
_BOOL = ("use_sde", "use_sde_at_warmup", "optimize_memory_usage", "normalize_advantage",
         "share_features_extractor")


def _err(key: str, msg: str) -> ValueError:
    return ValueError(f"hyperparams: {key}: {msg}")


def read_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The YAML file as a mapping (``yaml.safe_load``), with one-line errors."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"hyperparams: no such file {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"hyperparams: cannot read {p} ({e})") from None
    except yaml.YAMLError as e:
        where = getattr(e, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        problem = getattr(e, "problem", None) or type(e).__name__
        raise ValueError(f"hyperparams: {p} is not valid YAML{at} ({problem})") from None
    if not isinstance(data, dict):
        raise ValueError(f"hyperparams: {p} must be a mapping of env ids")
    return data


def load_hyperparams(algo: str, env_id: str = ENV_ID, path: str | os.PathLike[str] | None = None
                     ) -> dict[str, Any]:
    """The entry of ``env_id`` merged with its ``auv-gym`` section (module docstring).

    Args:
        algo: ``"sac"`` or ``"ppo"``.
        env_id: the top-level key.
        path: YAML file (default ``auv_gym/rl/hyperparams/<algo>.yml``).

    Returns:
        A new dict, not yet validated (:func:`check_hyperparams`).

    Raises:
        ValueError: unknown algo, missing or malformed file, no entry for ``env_id``.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    p = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    data = read_file(p)
    if env_id not in data:
        raise ValueError(f"hyperparams: {p} has no entry for {env_id!r}")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ValueError(f"hyperparams: the entry {env_id!r} of {p} must be a mapping")
    project = data.get(PROJECT_SECTION) or {}
    if not isinstance(project, dict) or not isinstance(project.get(env_id) or {}, dict):
        raise _err(PROJECT_SECTION, f"must map env ids to mappings of {', '.join(RUN_KEYS)}")
    extra = dict(project.get(env_id) or {})
    for k in extra:
        if k not in RUN_KEYS:
            raise _err(f"{PROJECT_SECTION}.{env_id}.{k}",
                       f"unknown project setting (known: {', '.join(RUN_KEYS)})")
    both = set(extra) & set(entry)
    if both:
        raise _err(sorted(both)[0], f"given both in {env_id!r} and in {PROJECT_SECTION!r}")
    return {**entry, **extra}


def _activation(key: str, node: Any) -> Any:
    import torch

    name = None
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
            and node.value.id in ("nn", "th.nn", "torch"):
        name = node.attr
    elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute):
        name = node.attr  # th.nn.Tanh / torch.nn.Tanh
    elif isinstance(node, ast.Constant) and isinstance(node.value, str):
        name = ACTIVATIONS.get(node.value, node.value)
    elif isinstance(node, str):
        name = ACTIVATIONS.get(node, node)
    if name not in ACTIVATIONS.values():
        raise _err(key, f"activation_fn must be one of nn.{', nn.'.join(ACTIVATIONS.values())}")
    return getattr(torch.nn, name)


def parse_kwargs(key: str, value: Any) -> dict[str, Any]:
    """A mapping, or rl-zoo3's string ``"dict(a=1, activation_fn=nn.Tanh)"`` / ``"{...}"``,
    parsed without evaluating it: literals only, plus ``nn.<Activation>`` for
    ``activation_fn``."""
    if value is None:
        return {}
    if isinstance(value, dict):
        out = dict(value)
        if "activation_fn" in out:
            out["activation_fn"] = _activation(f"{key}.activation_fn", out["activation_fn"])
        return out
    if not isinstance(value, str):
        raise _err(key, f"must be a mapping or a 'dict(...)' string, got {value!r}")
    try:
        tree = ast.parse(value.strip(), mode="eval").body
    except SyntaxError:
        raise _err(key, f"cannot parse {value!r}") from None
    pairs: list[tuple[str, Any]] = []
    if isinstance(tree, ast.Call) and isinstance(tree.func, ast.Name) \
            and tree.func.id == "dict" and not tree.args:
        pairs = [(kw.arg, kw.value) for kw in tree.keywords if kw.arg is not None]
        if len(pairs) != len(tree.keywords):
            raise _err(key, "dict(**x) is not supported")
    elif isinstance(tree, ast.Dict) and all(isinstance(k, ast.Constant) for k in tree.keys):
        pairs = [(k.value, v) for k, v in zip(tree.keys, tree.values)]  # type: ignore[union-attr]
    else:
        raise _err(key, f"must be 'dict(...)' or '{{...}}' of literals, got {value!r}")
    out = {}
    for name, node in pairs:
        if name == "activation_fn":
            out[name] = _activation(f"{key}.activation_fn", node)
            continue
        try:
            out[name] = ast.literal_eval(node)
        except ValueError:
            raise _err(f"{key}.{name}", "only literals are read (numbers, strings, lists, "
                                        "dicts; nn.<Activation> for activation_fn)") from None
    return out


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def check_int(key: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= minimum, else ``ValueError`` naming ``key``."""
    if not _is_int(value) or value < minimum:
        raise _err(key, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _schedule(key: str, value: Any) -> Any:
    from stable_baselines3.common.utils import LinearSchedule

    if isinstance(value, str):
        head, _, tail = value.partition("_")
        try:
            start = float(tail)
        except ValueError:
            start = math.nan
        if head != "lin" or not math.isfinite(start) or start <= 0:
            raise _err(key, f"must be a positive number or 'lin_<value>', got {value!r}")
        return LinearSchedule(start, 0.0, 1.0)
    if not _is_num(value) or value <= 0:
        raise _err(key, f"must be a positive number or 'lin_<value>', got {value!r}")
    return float(value)


def _policy(key: str, spec: Any, algo: str) -> Any:
    """An SB3 alias (``MlpPolicy``) as is, or ``module.Class`` / ``module:Class`` imported."""
    import importlib

    from stable_baselines3.common.policies import BasePolicy

    if not isinstance(spec, str) or not spec:
        raise _err(key, f"must be a policy name or module.Class, got {spec!r}")
    if ":" not in spec and "." not in spec:
        if spec not in ("MlpPolicy", "MultiInputPolicy"):
            raise _err(key, f"unknown policy alias {spec!r} (MlpPolicy, or module.Class)")
        return spec
    module, sep, name = spec.partition(":")
    if not sep:
        module, _, name = spec.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as e:
        raise _err(key, f"{spec!r} cannot be imported ({e})") from None
    if not (isinstance(cls, type) and issubclass(cls, BasePolicy)):
        raise _err(key, f"{spec!r} is not a stable-baselines3 policy class")
    return cls


def check_hyperparams(algo: str, hp: dict[str, Any]) -> dict[str, Any]:
    """Validate an entry (:func:`load_hyperparams`) and convert it for the constructor.

    Returns:
        ``{"n_timesteps", "n_envs", "normalize" (dict or None), "eval_freq",
        "n_eval_episodes", "action_margin", "policy", "algo_kwargs"}``.

    Raises:
        ValueError: ``"hyperparams: <key>: <problem>"`` for the first bad key.
    """
    from stable_baselines3 import PPO, SAC

    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    cls = SAC if algo == "sac" else PPO
    params = set(inspect.signature(cls.__init__).parameters) - {
        "self", "env", "policy", "seed", "device", "verbose", "_init_setup_model",
        "tensorboard_log", "policy_kwargs"}
    for key in hp:
        if not isinstance(key, str):
            raise _err(repr(key), "keys must be strings")
        if key in ZOO_UNSUPPORTED:
            raise _err(key, "rl-zoo3 key not supported by auv-gym train")
        if key not in params and key not in ZOO_RUN_KEYS and key not in RUN_KEYS:
            raise _err(key, f"unknown key (not a {cls.__name__} argument, nor one of "
                            f"{', '.join(ZOO_RUN_KEYS + RUN_KEYS)})")
    out: dict[str, Any] = {}
    if "n_timesteps" not in hp:
        raise _err("n_timesteps", "missing")
    out["n_timesteps"] = check_int("n_timesteps", hp["n_timesteps"], 1)
    out["n_envs"] = check_int("n_envs", hp.get("n_envs", 1), 1)
    norm = hp.get("normalize", False)
    if norm is True:
        norm = {}
    elif norm is False or norm is None:
        norm = None
    elif isinstance(norm, str | dict):
        norm = parse_kwargs("normalize", norm)
    else:
        raise _err("normalize", f"must be true, false or a mapping, got {norm!r}")
    for k, v in (norm or {}).items():
        if k not in NORMALIZE_KEYS:
            raise _err(f"normalize.{k}", f"unknown (known: {', '.join(NORMALIZE_KEYS)})")
        if k.startswith("norm_") and not isinstance(v, bool):
            raise _err(f"normalize.{k}", f"must be true or false, got {v!r}")
        if not k.startswith("norm_") and (not _is_num(v) or v <= 0):
            raise _err(f"normalize.{k}", f"must be a positive number, got {v!r}")
    out["normalize"] = norm
    out["eval_freq"] = check_int("eval_freq", hp.get("eval_freq", 10_000), 0)
    out["n_eval_episodes"] = check_int("n_eval_episodes", hp.get("n_eval_episodes", 10), 1)
    margin = hp.get("action_margin", 0.0)
    if not _is_num(margin) or not 0 <= margin < 10:
        raise _err("action_margin", f"must be a number in [0, 10), got {margin!r}")
    out["action_margin"] = float(margin)
    out["policy"] = _policy("policy", hp.get("policy", "MlpPolicy"), algo)
    kw: dict[str, Any] = {"policy_kwargs": parse_kwargs("policy_kwargs",
                                                        hp.get("policy_kwargs"))}
    net = kw["policy_kwargs"].get("net_arch")
    if net is not None and not (isinstance(net, list | dict)):
        raise _err("policy_kwargs.net_arch", f"must be a list or mapping, got {net!r}")
    if margin:
        from auv_gym.rl.sb3_policies import GainSACPolicy

        if not (isinstance(out["policy"], type) and issubclass(out["policy"], GainSACPolicy)):
            raise _err("action_margin", "needs policy auv_gym.rl.sb3_policies.GainSACPolicy "
                                        "or CenteredSACPolicy (saved models act in the "
                                        "env's box through their action_gain)")
    for key, value in hp.items():
        if key in ZOO_RUN_KEYS or key in RUN_KEYS:
            continue
        if key in SCHEDULE_KEYS:
            kw[key] = _schedule(key, value)
        elif key in _INT_MIN:
            kw[key] = check_int(key, value, _INT_MIN[key])
        elif key in _FLOAT_RANGE:
            lo, hi = _FLOAT_RANGE[key]
            if not _is_num(value) or not lo < value <= hi:
                raise _err(key, f"must be a number in ({lo:g}, {hi:g}], got {value!r}")
            kw[key] = float(value)
        elif key in _BOOL:
            if not isinstance(value, bool):
                raise _err(key, f"must be true or false, got {value!r}")
            kw[key] = value
        elif key == "train_freq":
            ok = (_is_int(value) and value >= 1) or (
                isinstance(value, list | tuple) and len(value) == 2 and _is_int(value[0])
                and value[0] >= 1 and value[1] in ("step", "episode"))
            if not ok:
                raise _err(key, f"must be an integer >= 1 or [n, step|episode], got {value!r}")
            kw[key] = tuple(value) if isinstance(value, list) else value
        elif key in ("ent_coef", "target_entropy"):
            ok = (_is_num(value) and (value >= 0 or key == "target_entropy")) or (
                algo == "sac" and isinstance(value, str) and (value == "auto" or (
                    value.startswith("auto_") and _is_float_text(value[5:]))))
            if not ok:
                raise _err(key, f"must be a number{' or auto[_<init>]' if algo == 'sac' else ''}"
                                f", got {value!r}")
            kw[key] = value
        elif key == "target_kl":
            if value is not None and (not _is_num(value) or value <= 0):
                raise _err(key, f"must be a positive number or null, got {value!r}")
            kw[key] = value
        else:
            if not isinstance(value, int | float | str | bool | list | dict | type(None)):
                raise _err(key, f"unsupported value {value!r}")
            kw[key] = value
    out["algo_kwargs"] = kw
    return out


def _is_float_text(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


__all__ = ["ALGOS", "ENV_ID", "HYPERPARAMS_DIR", "PROJECT_SECTION", "RUN_KEYS",
           "check_hyperparams", "check_int", "load_hyperparams", "parse_kwargs", "read_file"]
