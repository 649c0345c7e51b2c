# SAC on AUVStabilize-v0 with obs "belief" (auv_gym.rl.belief: the sensor readings through
# LQG's EKF, the agent seeing the belief mean), for
#   auv-gym train --algo sac --obs belief --hyperparams auv_gym/rl/hyperparams/sac_belief.yml
# The values are a copy of run R (auv_gym/rl/TUNING.md, the default sac.yml of
# 2026-12-15), kept here so these runs stay reproducible when the default changes: the
# zero-at-rest actor (the belief mean is 0 at rest), 18k steps, 8,000 gradient steps.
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
