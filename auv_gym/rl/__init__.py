"""RL baselines for ``AUVStabilize-v0`` (stable-baselines3): training, policies, evaluation.

- :mod:`auv_gym.rl.train`: ``train(algo, ...)`` with zoo-style YAML hyperparameters
  (``auv_gym/rl/hyperparams/<algo>.yml``), driven by ``auv-gym train``.
- :mod:`auv_gym.rl.policy`: a saved model (``.zip`` + its VecNormalize statistics) as a
  ``select_action(obs, info=None)`` policy, which ``auv-gym evaluate --policy FILE`` loads.
- :mod:`auv_gym.rl.evaluate_table`: the comparison table of the classical controllers and
  the agents over several noise scenarios (``scripts/eval_table.py``).
- ``auv_gym/rl/models/``: the shipped trained policies, each with a ``.json`` that records
  how it was made.

Needs the ``rl`` extra (stable-baselines3, torch); nothing here is imported by ``auv_gym``
at import time.
"""
