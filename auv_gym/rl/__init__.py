"""RL baselines for ``AUVStabilize-v0`` (stable-baselines3): training, policies, evaluation.

- :mod:`auv_gym.rl.train`: ``train(algo, ...)``, driven by ``auv-gym train`` (staged
  outputs, metadata with hashes).
- :mod:`auv_gym.rl.hparams`: rl-zoo3 hyperparameter files
  (``auv_gym/rl/hyperparams/<algo>.yml``), read without evaluating them, every mistake
  named.
- :mod:`auv_gym.rl.policy`: :func:`~auv_gym.rl.policy.load_sb3_policy`, a saved model
  (``.zip`` + the statistics its metadata names) as a ``select_action(obs, info=None)``
  policy, which ``auv-gym evaluate --policy FILE`` loads; :mod:`auv_gym.rl.safe_load`
  reads the files without running their pickled code.
- :mod:`auv_gym.rl.sb3_policies`: ``CenteredSACPolicy`` (zero action at rest) and
  ``GainSACPolicy`` (a trained action margin, saved on the env's box).
- :mod:`auv_gym.rl.evaluate_table`: the comparison table of the classical controllers and
  the agents over several noise scenarios (``scripts/eval_table.py``).
- ``auv_gym/rl/models/``: the shipped trained policies, each with a ``.json`` that records
  how it was made and the sha256 of the model and its statistics; ``hyperparams/``,
  ``eval/`` and ``TUNING.md`` ship with the package too.

Needs the ``rl`` extra (stable-baselines3, torch); nothing here is imported by ``auv_gym``
at import time.
"""
