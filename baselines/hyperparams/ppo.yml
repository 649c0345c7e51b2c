# PPO hyperparameters, rl-baselines3-zoo style: one mapping per env id.
# Read by baselines.train.load_hyperparams("ppo"); `auv-gym train --algo ppo` uses them.
# Keys as in sac.yml; everything not listed there goes to stable_baselines3.PPO(...).
AUVStabilize-v0:
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 16
  normalize:
    norm_obs: true
    norm_reward: true
  eval_freq: 50000
  n_eval_episodes: 20
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
