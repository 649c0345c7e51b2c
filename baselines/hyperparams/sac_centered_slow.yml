# SAC with the zero-at-rest actor (baselines.sb3_policies.CenteredSACPolicy: the
# deterministic action is exactly 0 at x = 0); as sac_centered.yml with half the
# learning rate and 100k steps. Use: auv-gym train --algo sac --hyperparams baselines/hyperparams/sac_centered_slow.yml
# SAC hyperparameters, rl-baselines3-zoo style: one mapping per env id.
# Read by baselines.train.load_hyperparams("sac"); `auv-gym train --algo sac` uses them.
# Keys: n_timesteps, n_envs, normalize (VecNormalize kwargs or false), eval_freq and
# n_eval_episodes (EvalCallback), policy_kwargs (net_arch; activation_fn by name),
# action_margin (the agent's action box widened by this fraction; the env clips to
# [-1, 1]), learning_rate / clip_range as a number or 'lin_<initial>' (linear decay to 0);
# everything else goes to stable_baselines3.SAC(...) unchanged.
AUVStabilize-v0:
  n_timesteps: 100000
  policy: baselines.sb3_policies:CenteredSACPolicy
  n_envs: 4
  normalize:
    norm_obs: true
    norm_reward: false
  eval_freq: 5000
  action_margin: 0.1
  n_eval_episodes: 20
  learning_rate: lin_0.0005
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
