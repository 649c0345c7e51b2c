# SAC hyperparameters, the default of `auv-gym train --algo sac`: a real rl-zoo3 file
# (python -m rl_zoo3.train --algo sac --env AUVStabilize-v0 --gym-packages auv_gym
# --conf-file THIS), read by auv-gym through auv_gym.rl.hparams (parsed, never evaluated).
# The env id's entry holds rl-zoo3's keys: n_timesteps, policy (an SB3 alias or
# module.Class: naming a module imports it), n_envs, normalize, policy_kwargs, schedules
# 'lin_<initial value>'; everything else goes to stable_baselines3.SAC(...).
# The 'auv-gym' section holds what only `auv-gym train` uses (rl-zoo3 reads only the env
# id's entry): eval_freq and n_eval_episodes (its EvalCallback; rl-zoo3 has --eval-freq and
# --eval-episodes) and action_margin (the agent trains on the action box widened by this
# fraction, the env clipping to [-1, 1]; the saved model acts in the env's box through
# GainSACPolicy's action_gain = 1 + margin).
# AUVStabilize-v0: run T of auv_gym/rl/TUNING.md: run R (run E's zero-at-rest actor,
# CenteredSACPolicy, Adam fused, the learning rate decaying to 0, an evaluation of 20
# episodes every 2000 steps, the best one kept) with a lower entropy target (-18 instead
# of SAC's -6 = -dim(action)) and gamma 0.98 (was 0.99), for 20k steps (9,000 gradient
# steps; the gradient steps are what costs, see TUNING.md). Run R, the previous default,
# was gamma 0.99, target_entropy auto, 18k steps. The other tasks take run R's settings
# (gamma and target_entropy set back below) with the plain actor (their rest action is
# not zero: a current or a moving reference); not tuned.
AUVStabilize-v0: &sac_default
  n_timesteps: 20000
  policy: auv_gym.rl.sb3_policies.CenteredSACPolicy
  n_envs: 4
  normalize: "dict(norm_obs=True, norm_reward=False)"
  learning_rate: lin_0.001
  buffer_size: 300000
  learning_starts: 2000
  batch_size: 256
  tau: 0.01
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  target_entropy: -18
  policy_kwargs: "dict(net_arch=[128, 128], optimizer_kwargs={'fused': True})"
AUVStationKeep-v0:
  <<: *sac_default
  n_timesteps: 80000
  gamma: 0.99
  target_entropy: auto
  policy: auv_gym.rl.sb3_policies.GainSACPolicy
AUVTrack-v0:
  <<: *sac_default
  n_timesteps: 80000
  gamma: 0.99
  target_entropy: auto
  policy: auv_gym.rl.sb3_policies.GainSACPolicy
auv-gym:
  AUVStabilize-v0: &sac_run
    eval_freq: 2000
    n_eval_episodes: 20
    action_margin: 0.1
  AUVStationKeep-v0:
    <<: *sac_run
    eval_freq: 5000
  AUVTrack-v0:
    <<: *sac_run
    eval_freq: 5000
