# SAC hyperparameters, rl-baselines3-zoo style: one mapping per env id.
# Read by baselines.train.load_hyperparams("sac"); `auv-gym train --algo sac` uses them.
# Keys: n_timesteps, n_envs, normalize (VecNormalize kwargs or false), eval_freq and
# n_eval_episodes (EvalCallback), policy_kwargs (net_arch; activation_fn by name),
# everything else goes to stable_baselines3.SAC(...) unchanged.
AUVStabilize-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  n_envs: 4
  normalize:
    norm_obs: true
    norm_reward: false
  eval_freq: 5000
  n_eval_episodes: 20
  learning_rate: 0.001
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto
  policy_kwargs:
    net_arch: [256, 256]
