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
:mod:`auv_gym.rl.train` at every step) keeps in sync with the running statistics. Use it
with ``policy: auv_gym.rl.sb3_policies.CenteredSACPolicy`` (rl-zoo3's dotted form).

:class:`GainSACPolicy` (the base of :class:`CenteredSACPolicy`) carries a training run's
``action_margin`` into the saved model: trained on a box widened to ±(1 + m) (the env
clips to [-1, 1]), the model is saved on the env's own box ``[-1, 1]^6`` with
``action_gain = 1 + m``, acting ``clip((1 + m)·tanh(μ), -1, 1)``: the same actions the
env applied during training, so a plain ``SAC.load(path, env=env)`` works and
``predict`` stays inside the env's box (:func:`fold_action_margin`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.sac.policies import Actor, SACPolicy


class GainSACPolicy(SACPolicy):
    """``SACPolicy`` whose env action is ``clip(action_gain · tanh(μ + σε), -1, 1)``.

    ``action_gain = 1`` is SAC's policy. With ``g > 1`` the squashed action in [-1, 1] is
    scaled by ``g`` and clipped to the action box in :meth:`unscale_action` (what
    ``predict`` and the rollouts send to the env) and :meth:`scale_action` divides by ``g``
    (what the replay buffer stores). A model trained with an ``action_margin`` m on the
    widened box is re-expressed with ``g = 1 + m`` by :func:`fold_action_margin`; trained
    directly with ``g > 1`` the buffer holds ``clip(g·a)/g`` instead of ``a`` where the
    action saturates (``auv-gym train`` never does that: it trains on the widened box).
    """

    def __init__(self, *args: Any, action_gain: float = 1.0, **kwargs: Any) -> None:
        g = action_gain
        if isinstance(g, bool) or not isinstance(g, int | float) or not 1.0 <= g < 11.0:
            raise ValueError(f"action_gain must be a number in [1, 11), got {g!r}")
        super().__init__(*args, **kwargs)
        self.action_gain = float(g)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["action_gain"] = self.action_gain
        return data

    def unscale_action(self, scaled_action: np.ndarray) -> np.ndarray:
        a = np.clip(self.action_gain * np.asarray(scaled_action), -1.0, 1.0)
        return super().unscale_action(a)

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        return super().scale_action(action) / self.action_gain


def fold_action_margin(model: Any, margin: float) -> Any:
    """Re-express ``model``, trained on the action box widened by ``margin``, on ``[-1, 1]``.

    The weights are untouched; the policy's action box becomes the env's and its
    ``action_gain`` ``1 + margin``, so the env actions are those of training (the env
    clipped the widened action: ``clip((1 + m)·tanh(μ))``). Returns ``model`` (changed in
    place; save it afterwards).

    Raises:
        ValueError: the policy is not a :class:`GainSACPolicy`, or its gain is not 1.
    """
    from gymnasium import spaces

    if margin == 0:
        return model
    policy = model.policy
    if not isinstance(policy, GainSACPolicy) or policy.action_gain != 1.0:
        raise ValueError("action_margin needs policy auv_gym.rl.sb3_policies.GainSACPolicy "
                         "or CenteredSACPolicy (trained with action_gain 1)")
    box = spaces.Box(-1.0, 1.0, shape=model.action_space.shape, dtype=np.float32)
    for module in (policy, getattr(policy, "actor", None), getattr(policy, "critic", None),
                   getattr(policy, "critic_target", None)):
        if module is not None:
            module.action_space = box
    policy.action_gain = 1.0 + float(margin)
    model.action_space = box
    model.policy_kwargs = {**model.policy_kwargs, "action_gain": policy.action_gain}
    return model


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


class CenteredSACPolicy(GainSACPolicy):
    """``GainSACPolicy`` whose actor is a :class:`CenteredActor` (MLP features, no sDE)."""

    def make_actor(self, features_extractor: Any = None) -> CenteredActor:
        if self.actor_kwargs.get("use_sde"):
            raise ValueError("CenteredSACPolicy does not support use_sde")
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return CenteredActor(**actor_kwargs).to(self.device)
