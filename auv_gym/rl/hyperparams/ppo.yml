# PPO hyperparameters: a real rl-zoo3 file (python -m rl_zoo3.train --algo ppo
# --env AUVStabilize-v0 --gym-packages auv_gym --conf-file THIS), also read by
# `auv-gym train --algo ppo`. Keys as described in sac.yml; policy_kwargs in rl-zoo3's
# string form (auv-gym parses it without evaluating: literals and nn.<Activation>).
# The other tasks take AUVStabilize-v0's settings (not tuned).
AUVStabilize-v0: &ppo_default
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 16
  normalize: "dict(norm_obs=True, norm_reward=True)"
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  learning_rate: lin_0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-1.0)"
AUVStationKeep-v0: *ppo_default
AUVTrack-v0: *ppo_default
auv-gym:
  AUVStabilize-v0: &ppo_run
    eval_freq: 50000
    n_eval_episodes: 20
  AUVStationKeep-v0: *ppo_run
  AUVTrack-v0: *ppo_run
