"""A saved stable-baselines3 model as a policy with the controllers' interface.

:func:`load_sb3_policy` loads ``<stem>.zip`` (SAC or PPO, recognised from the file) and,
if present beside it, its VecNormalize statistics ``<stem>_vecnormalize.pkl`` (or
``vecnormalize.pkl`` in the same folder), frozen in evaluation mode (``training=False``,
``norm_reward=False``). The result, :class:`SB3Policy`, has
``select_action(obs, info=None)`` like :mod:`auv_gym.control`'s controllers and acts
deterministically (the mean action; SAC's squashed mean). ``auv-gym evaluate --policy
FILE.zip`` goes through it.
"""

from __future__ import annotations

import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.train import vecnormalize_path

ALGOS = ("sac", "ppo")


def detect_algo(path: str | os.PathLike[str]) -> str:
    """``"sac"`` or ``"ppo"``: the algorithm a SB3 ``.zip`` was saved from.

    Read from the zip's ``data``: SAC's hold ``target_entropy`` and ``ent_coef``, PPO's
    ``clip_range`` and ``n_epochs`` (the policy class may be a custom one, e.g.
    :class:`baselines.sb3_policies.CenteredSACPolicy`).

    Raises:
        ValueError: not a readable SB3 zip, or another algorithm.
    """
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        module = str(data["policy_class"]["__module__"])
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path}: not a stable-baselines3 model file ({e})") from None
    if "target_entropy" in data and "ent_coef" in data:
        return "sac"
    if "clip_range" in data and "n_epochs" in data and "target_entropy" not in data:
        return "ppo"
    raise ValueError(f"{path}: unsupported algorithm (policy from {module}); "
                     f"supported: {', '.join(ALGOS)}")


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

        The action of ``model.predict(normalized obs, deterministic=True)`` clipped to
        [-1, 1] (tested; the clip binds only for a model trained with an ``action_margin``,
        where the env would clip the same way), computed without predict's per-call
        checks: the policy's ``_predict`` under ``torch.no_grad``, unscaled for squashing
        policies (SAC).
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


def find_vecnormalize(path: str | os.PathLike[str]) -> Path | None:
    """The statistics of ``<stem>.zip``: ``<stem>_vecnormalize.pkl``, else the folder's
    ``vecnormalize.pkl``, else None."""
    p = vecnormalize_path(path)
    if p.is_file():
        return p
    q = Path(path).with_name("vecnormalize.pkl")
    return q if q.is_file() else None


def load_sb3_policy(path: str | os.PathLike[str], *, name: str | None = None,
                    torch_threads: int | None = 1) -> SB3Policy:
    """Load a saved SAC/PPO ``.zip`` (and its VecNormalize statistics) as a policy.

    Args:
        path: the model file.
        name: reported name (default: the file's stem).
        torch_threads: ``torch.set_num_threads`` (None leaves it).

    Raises:
        ValueError: missing or unreadable file, unknown algorithm.
    """
    import torch
    from stable_baselines3 import PPO, SAC

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no such model file: {p}")
    algo = detect_algo(p)
    if torch_threads is not None:
        torch.set_num_threads(int(torch_threads))
    cls = SAC if algo == "sac" else PPO
    model = cls.load(str(p), device="cpu")
    vn_path = find_vecnormalize(p)
    vn = None
    if vn_path is not None:
        with vn_path.open("rb") as f:
            vn = pickle.load(f)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return SB3Policy(model, vn, name=name or stem)


def is_model_path(name: str) -> bool:
    """Whether a ``--policy`` value names a model file (ends in .zip or contains a '/')."""
    return name.endswith(".zip") or os.sep in name or "/" in name
