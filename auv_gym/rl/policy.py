"""A saved stable-baselines3 model as a policy with the controllers' interface.

:func:`load_sb3_policy` loads ``<stem>.zip`` (SAC or PPO, recognised from the file)
without running code from it (:mod:`auv_gym.rl.safe_load`: every pickled field through an
allowlist, tensors through torch's ``weights_only`` loader), checks its weights are finite,
and adds the observation normalization *the model's metadata names* (never a pickle merely
because it lies in the same folder; :func:`resolve_vecnormalize`), frozen in evaluation
mode. The result, :class:`SB3Policy`, has ``select_action(obs, info=None)`` like
:mod:`auv_gym.control`'s controllers and acts deterministically (the mean action; SAC's
squashed mean). ``auv-gym evaluate --policy FILE.zip`` goes through it.

Where the normalization comes from, in this order:

1. ``vecnormalize=`` (a path, or ``False`` for none);
2. the model's metadata: ``<stem>.json`` beside it (shipped / exported models) or the
   run's ``metadata.json`` in its folder (``auv-gym train``), whose ``"models"`` entry for
   the file records its sha256 and the statistics file (name and sha256) or ``null``;
   a hash that does not match refuses the file;
3. rl-zoo3's layout: ``DIR/<env id>.zip`` or ``DIR/best_model.zip`` with
   ``DIR/<env id>/config.yml``; when that config has ``normalize``,
   ``DIR/<env id>/vecnormalize.pkl`` is required;
4. nothing: a statistics file lying beside the model is refused (name it), otherwise a
   warning says the model runs without normalization.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from auv_gym.rl.safe_load import (
    load_vecnormalize,
    read_model_data,
    safe_custom_objects,
)

ALGOS = ("sac", "ppo")
#: Suffix of the VecNormalize statistics saved beside a model ``<stem>.zip``.
VECNORM_SUFFIX = "_vecnormalize.pkl"


class MissingNormalizationWarning(UserWarning):
    """A model is loaded without knowing whether it needs observation normalization."""


def sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def vecnormalize_path(model_path: str | os.PathLike[str]) -> Path:
    """Where ``auv-gym train`` saves the statistics of ``<stem>.zip``:
    ``<stem>_vecnormalize.pkl``."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return p.with_name(stem + VECNORM_SUFFIX)


def describe_models(folder: str | os.PathLike[str], models: list[str]) -> dict[str, Any]:
    """The ``"models"`` metadata entry of model files in ``folder``: for each, its sha256
    and its statistics file (``<stem>_vecnormalize.pkl`` if present) with its sha256."""
    d = Path(folder)
    out: dict[str, Any] = {}
    for name in models:
        m = d / name
        if not m.is_file():
            continue
        vn = vecnormalize_path(m)
        out[name] = {"sha256": sha256(m),
                     "vecnormalize": vn.name if vn.is_file() else None,
                     "vecnormalize_sha256": sha256(vn) if vn.is_file() else None}
    return out


def detect_algo(path: str | os.PathLike[str]) -> str:
    """``"sac"`` or ``"ppo"``: the algorithm a SB3 ``.zip`` was saved from.

    Read from the zip's ``data`` JSON (nothing unpickled): SAC's hold ``target_entropy``
    and ``ent_coef``, PPO's ``clip_range`` and ``n_epochs``.

    Raises:
        ValueError: not a readable SB3 zip, or another algorithm.
    """
    data = read_model_data(path)
    if "target_entropy" in data and "ent_coef" in data:
        return "sac"
    if "clip_range" in data and "n_epochs" in data and "target_entropy" not in data:
        return "ppo"
    cls = data.get("policy_class")
    module = cls.get("__module__", "?") if isinstance(cls, dict) else "?"
    raise ValueError(f"{path}: unsupported algorithm (policy from {module}); "
                     f"supported: {', '.join(ALGOS)}")


def _metadata_entry(p: Path) -> tuple[Path, dict[str, Any]] | None:
    """The ``"models"`` entry describing ``p`` in ``<stem>.json`` or ``metadata.json``."""
    found = _metadata(p)
    return None if found is None else (found[0], found[2])


def _metadata(p: Path) -> tuple[Path, dict[str, Any], dict[str, Any]] | None:
    """(file, whole metadata, ``"models"`` entry) of the metadata describing ``p``."""
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    for meta_path in (p.with_name(stem + ".json"), p.with_name("metadata.json")):
        if not meta_path.is_file():
            continue
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError, UnicodeDecodeError) as e:
            raise ValueError(f"{meta_path}: unreadable model metadata ({e})") from None
        models = meta.get("models") if isinstance(meta, dict) else None
        if isinstance(models, dict) and isinstance(models.get(p.name), dict):
            return meta_path, meta, models[p.name]
    return None


def trained_env(path: str | os.PathLike[str]) -> tuple[Path, dict[str, str]] | None:
    """The env a model was trained on, as its metadata records it: ``(metadata file,
    {"env_id", "obs", "actuation"})`` (only the keys it records), or None when no
    metadata describes the model (older files record no obs or actuation)."""
    found = _metadata(Path(path))
    if found is None:
        return None
    meta = found[1]
    keys = {k: meta[k] for k in ("env_id", "obs", "actuation") if isinstance(meta.get(k), str)}
    if "env_id" in keys:
        keys["env_id"] = keys["env_id"].removeprefix("auv_gym:")
    return found[0], keys


def _zoo_config(p: Path) -> tuple[Path, bool] | None:
    """rl-zoo3's layout: ``(DIR/<env>/vecnormalize.pkl, whether config.yml normalizes)``."""
    import yaml

    for sub in sorted(q for q in p.parent.iterdir() if q.is_dir()):
        cfg = sub / "config.yml"
        if not cfg.is_file() or p.name not in (sub.name + ".zip", "best_model.zip"):
            continue
        try:  # rl-zoo3 dumps a list of [key, value] pairs (an OrderedDict's items)
            text = cfg.read_text()
            items = yaml.load(text, Loader=_zoo_loader())  # a SafeLoader subclass
        except (OSError, yaml.YAMLError, UnicodeDecodeError) as e:
            raise ValueError(f"{cfg}: unreadable rl-zoo3 config ({e})") from None
        conf = dict(items) if isinstance(items, list) else (items or {})
        if not isinstance(conf, dict):
            raise ValueError(f"{cfg}: unreadable rl-zoo3 config (not a mapping)")
        return sub / "vecnormalize.pkl", bool(conf.get("normalize"))
    return None


def _ordered_dict(loader: Any, node: Any) -> Any:
    # !!python/object/apply:collections.OrderedDict [[[k, v], ...]]: read as its items
    seq = loader.construct_sequence(node, deep=True)
    return seq[0] if seq and isinstance(seq[0], list) else seq


def _zoo_loader() -> Any:
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           _ordered_dict)
    return Loader


def resolve_vecnormalize(path: str | os.PathLike[str],
                         vecnormalize: str | os.PathLike[str] | bool | None = None
                         ) -> Path | None:
    """The statistics file the model ``path`` needs, or None (module docstring, 1-4).

    Raises:
        ValueError: the metadata's hash does not match the model or the statistics, the
            named statistics are missing, or statistics lie beside the model unnamed.
    """
    p = Path(path)
    if vecnormalize is False:
        return None
    if vecnormalize is not None and vecnormalize is not True:
        q = Path(vecnormalize)
        if not q.is_file():
            raise ValueError(f"no such normalization statistics file: {q}")
        return q
    found = _metadata_entry(p)
    if found is not None:
        meta_path, entry = found
        if entry.get("sha256") != sha256(p):
            raise ValueError(f"{p}: its metadata {meta_path.name} records another file "
                             "(sha256 differs); refusing a model its metadata does not "
                             "describe")
        name = entry.get("vecnormalize")
        if name is None:
            return None
        q = p.with_name(str(name))
        if Path(str(name)).name != str(name) or not q.is_file():
            raise ValueError(f"{p} was trained with observation normalization, but its "
                             f"statistics {q.name} (named in {meta_path.name}) are missing")
        if entry.get("vecnormalize_sha256") != sha256(q):
            raise ValueError(f"{q}: not the statistics {meta_path.name} names "
                             "(sha256 differs)")
        return q
    zoo = _zoo_config(p)
    if zoo is not None:
        q, needed = zoo
        if not needed:
            return None
        if not q.is_file():
            raise ValueError(f"{p} was trained with observation normalization "
                             f"(rl-zoo3 config), but {q} is missing")
        return q
    beside = [c for c in (vecnormalize_path(p), p.with_name("vecnormalize.pkl"))
              if c.is_file()]
    if beside:
        raise ValueError(f"{p}: {beside[0].name} lies beside the model but no metadata "
                         "names it; pass it explicitly (vecnormalize=PATH) or run without "
                         "(vecnormalize=False)")
    warnings.warn(f"{p}: no metadata says whether this model needs observation "
                  "normalization; running without it (its actions are wrong if it was "
                  "trained with VecNormalize)", MissingNormalizationWarning, stacklevel=3)
    return None


class SB3Policy:
    """A trained SB3 model with frozen observation normalization, acting deterministically.

    Args:
        model: a loaded ``SAC`` or ``PPO``.
        vecnormalize: the training run's ``VecNormalize`` (unpickled; its obs statistics
            are used as they are, never updated), or None.
        name: reported name.
    """

    def __init__(self, model: Any, vecnormalize: Any | None = None, name: str = "sb3") -> None:
        self.model = model
        self.vecnormalize = vecnormalize
        if vecnormalize is not None:
            vecnormalize.training = False
            vecnormalize.norm_reward = False
        self.name = name
        self.obs_dim = int(np.prod(model.observation_space.shape))

    def normalize(self, obs: npt.ArrayLike) -> np.ndarray:
        """The observation as the network sees it (float32)."""
        o = np.asarray(obs, dtype=np.float32)
        if o.shape[-1] != self.obs_dim:
            raise ValueError(f"obs must have last axis {self.obs_dim}, got shape {o.shape}")
        if self.vecnormalize is not None and self.vecnormalize.norm_obs:
            o = self.vecnormalize.normalize_obs(o).astype(np.float32)
        return o

    def select_action(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None
                      ) -> np.ndarray:
        """Deterministic normalized action in [-1, 1]^6, float32; (6,) or (N, 6) like obs.

        The action of ``model.predict(normalized obs, deterministic=True)`` (tested),
        computed without predict's per-call checks: the policy's ``_predict`` under
        ``torch.no_grad``, unscaled for squashing policies (SAC; a ``GainSACPolicy``
        applies its gain and clip there), then clipped to [-1, 1], which binds only for
        files saved on a widened action box (before 2026-12-15), where the env clips the
        same way.
        """
        import torch

        o = self.normalize(obs)
        single = o.ndim == 1
        policy = self.model.policy
        with torch.no_grad():
            a = policy._predict(torch.as_tensor(o.reshape(-1, self.obs_dim)),
                                deterministic=True).numpy()
        if policy.squash_output:
            a = policy.unscale_action(a)
        # the model's action box may be wider than the env's (action_margin): the env
        # clips to [-1, 1], so clip here, where the controllers' interface promises it
        a = np.clip(a, -1.0, 1.0).astype(np.float32)
        return a[0] if single else a

    def __call__(self, obs: npt.ArrayLike, info: dict[str, Any] | None = None) -> np.ndarray:
        return self.select_action(obs, info)


def load_sb3_policy(path: str | os.PathLike[str], *, name: str | None = None,
                    torch_threads: int | None = 1,
                    vecnormalize: str | os.PathLike[str] | bool | None = None) -> SB3Policy:
    """Load a saved SAC/PPO ``.zip`` (and the normalization it needs) as a policy.

    Nothing of the file is executed (module docstring); what is trusted: the installed
    classes of :data:`auv_gym.rl.safe_load.ALLOWED_GLOBALS` and torch's ``weights_only``
    loader.

    Args:
        path: the model file.
        name: reported name (default: the file's stem).
        torch_threads: ``torch.set_num_threads`` (None leaves it).
        vecnormalize: statistics file, ``False`` for none, None to follow the metadata
            (:func:`resolve_vecnormalize`).

    Raises:
        ValueError: missing or unreadable file, unknown algorithm, a pickled field naming
            code, non-finite weights, a hash mismatch or missing statistics (one line).
    """
    import torch
    from stable_baselines3 import PPO, SAC

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no such model file: {p}")
    algo = detect_algo(p)
    custom, _replaced = safe_custom_objects(p)
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    cls = SAC if algo == "sac" else PPO
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SB3's "could not deserialize" notes
            model = cls.load(str(p), device="cpu", custom_objects=custom)
    except Exception as e:  # malformed tensors, mismatched shapes, wrong field types
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"{p}: cannot load the model ({type(e).__name__}: {msg})") from None
    for key, t in model.policy.state_dict().items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise ValueError(f"{p}: the policy's weights hold NaN or infinite values ({key})")
    obs_dim = int(np.prod(model.observation_space.shape))
    vn_path = resolve_vecnormalize(p, vecnormalize)
    vn = load_vecnormalize(vn_path, obs_dim) if vn_path is not None else None
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return SB3Policy(model, vn, name=name or stem)


def is_model_path(name: str) -> bool:
    """Whether a ``--policy`` value names a model file (ends in .zip or contains a '/')."""
    return name.endswith(".zip") or os.sep in name or "/" in name
