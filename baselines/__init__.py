"""RL baselines for ``AUVStabilize-v0`` (stable-baselines3): training, policies, evaluation.

- :mod:`baselines.train`: ``train(algo, ...)`` with zoo-style YAML hyperparameters
  (``baselines/hyperparams/<algo>.yml``), driven by ``auv-gym train``.
- :mod:`baselines.policy`: a saved model (``.zip`` + its VecNormalize statistics) as a
  ``select_action(obs, info=None)`` policy, which ``auv-gym evaluate --policy FILE`` loads.
- :mod:`baselines.evaluate_table`: the comparison table of the classical controllers and
  the agents over several noise scenarios (``scripts/eval_table.py``).
- ``baselines/models/``: the shipped trained policies, each with a ``.json`` that records
  how it was made.

Needs the ``rl`` extra (stable-baselines3, torch); nothing here is imported by ``auv_gym``
at import time.
"""
