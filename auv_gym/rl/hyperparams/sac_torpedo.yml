# SAC on AUVStabilize-v0 with actuation "torpedo" (surge force + fin moments,
# underactuated: no sway or heave force), for
#   auv-gym train --algo sac --actuation torpedo --hyperparams auv_gym/rl/hyperparams/sac_torpedo.yml
# The values are a copy of run R (auv_gym/rl/TUNING.md, the default sac.yml of
# 2026-12-15), kept here so these runs stay reproducible when the default changes: the
# zero-at-rest actor (rest is an equilibrium of eq. 2 with zero thrust for every
# actuation), 18k steps, 8,000 gradient steps. Not tuned for the torpedo.
AUVStabilize-v0:
  n_timesteps: 18000
  policy: auv_gym.rl.sb3_policies.CenteredSACPolicy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: lin_0.001
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[128, 128], optimizer_kwargs={'fused': True})"
auv-gym:
  AUVStabilize-v0:
    eval_freq: 2000
    n_eval_episodes: 20
    action_margin: 0.1
