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

``s_rest`` is the zero vector: the policy is meant for unnormalized observations
(``normalize: false`` in the YAML; the env's state is already O(0.5)), where the rest
state's observation is 0. Use it with ``policy: baselines.sb3_policies:CenteredSACPolicy``.
"""

from __future__ import annotations

from typing import Any

import torch as th
from stable_baselines3.sac.policies import Actor, SACPolicy


class CenteredActor(Actor):
    """SAC's actor with its mean shifted so the rest state (observation 0) maps to 0."""

    def get_action_dist_params(self, obs: Any) -> tuple[th.Tensor, th.Tensor, dict]:
        mean, log_std, kwargs = super().get_action_dist_params(obs)
        rest = th.zeros((1, *self.observation_space.shape), dtype=mean.dtype,
                        device=mean.device)
        features = self.extract_features(rest, self.features_extractor)
        mean_rest = self.mu(self.latent_pi(features))
        return mean - mean_rest, log_std, kwargs


class CenteredSACPolicy(SACPolicy):
    """``SACPolicy`` whose actor is a :class:`CenteredActor` (MLP features, no sDE)."""

    def make_actor(self, features_extractor: Any = None) -> CenteredActor:
        if self.actor_kwargs.get("use_sde"):
            raise ValueError("CenteredSACPolicy does not support use_sde")
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return CenteredActor(**actor_kwargs).to(self.device)
