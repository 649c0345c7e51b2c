# SAC for the domain-randomized agent (run U of auv_gym/rl/TUNING.md, 2026-12-21):
# auv-gym train --algo sac --randomize --hyperparams auv_gym/rl/hyperparams/sac_robust.yml
# The default (sac.yml, run T) with tau 0.005 (was 0.01) for 40k steps (was 20k; 19,000
# gradient steps, the learning rate decaying to 0 over them) and evaluations of 32
# episodes (default noise, one pass of the 32-row eval env; the best model kept).
# Format: as sac.yml (an rl-zoo3 file; the 'auv-gym' section holds what only
# `auv-gym train` uses).
AUVStabilize-v0:
  n_timesteps: 40000
  policy: auv_gym.rl.sb3_policies.CenteredSACPolicy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: lin_0.001
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  target_entropy: -18
  policy_kwargs: "dict(net_arch=[128, 128], optimizer_kwargs={'fused': True})"
auv-gym:
  AUVStabilize-v0:
    eval_freq: 2000
    n_eval_episodes: 32
    action_margin: 0.1
