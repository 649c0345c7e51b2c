"""A SAC policy with a structural prior of the stabilization task: no thrust at rest.

The set point ``x = 0`` is an equilibrium of the drift (eq. 2: every term is bilinear in x
or linear in tau) and the reward ``-(Σ w_i x_i² + λ|a|²)`` is maximal there with ``a = 0``,
so the optimal deterministic action at rest is zero (up to noise effects of second order).
A plain MLP learns that only approximately: its deterministic action at ``x = 0`` keeps a
bias of a few tenths, which parks the vehicle at a nearby offset where the bias balances
the feedback, and the critic cannot resolve that offset (a cost of ~1e-3 per step on Q
values of ~-15). :class:`CenteredActor` removes the bias by construction: its mean is
``μ(s) - μ(s_rest)``, with ``s_rest`` the observation of the rest state, so the
deterministic action ``tanh(μ(s) - μ(s_rest))`` is exactly 0 at rest; everything else
(squashed Gaussian, entropy tuning, critics) is SAC's.

``s_rest`` is the rest state's observation as the network sees it: 0, or under
VecNormalize its normalized value, which :func:`sync_rest_observation` (called by
:mod:`baselines.train` at every step) keeps in sync with the running statistics. Use it
with ``policy: baselines.sb3_policies:CenteredSACPolicy``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.sac.policies import Actor, SACPolicy


class CenteredActor(Actor):
    """SAC's actor with its mean shifted so that the rest state maps to 0.

    ``rest_obs`` (a buffer, saved with the weights) is the observation *as the network
    sees it* of the rest state ``x = 0``: 0 without normalization, ``normalize_obs(0)``
    under VecNormalize (kept in sync by :func:`sync_rest_observation` during training,
    and frozen with the statistics saved beside the model).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register_buffer("rest_obs", th.zeros((1, *self.observation_space.shape)))

    def get_action_dist_params(self, obs: Any) -> tuple[th.Tensor, th.Tensor, dict]:
        mean, log_std, kwargs = super().get_action_dist_params(obs)
        rest = self.rest_obs.to(dtype=mean.dtype)
        features = self.extract_features(rest, self.features_extractor)
        mean_rest = self.mu(self.latent_pi(features))
        return mean - mean_rest, log_std, kwargs


def sync_rest_observation(model: Any) -> None:
    """Set a centered actor's ``rest_obs`` from the model's VecNormalize (if any)."""
    actor = getattr(model.policy, "actor", None)
    if not isinstance(actor, CenteredActor):
        return
    vn = model.get_vec_normalize_env()
    zero = np.zeros((1, *actor.observation_space.shape), dtype=np.float32)
    if vn is not None and vn.norm_obs:
        zero = vn.normalize_obs(zero).astype(np.float32)
    actor.rest_obs.copy_(th.as_tensor(zero))


class CenteredSACPolicy(SACPolicy):
    """``SACPolicy`` whose actor is a :class:`CenteredActor` (MLP features, no sDE)."""

    def make_actor(self, features_extractor: Any = None) -> CenteredActor:
        if self.actor_kwargs.get("use_sde"):
            raise ValueError("CenteredSACPolicy does not support use_sde")
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return CenteredActor(**actor_kwargs).to(self.device)
