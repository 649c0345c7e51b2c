"""Subcommands of ``auv-gym`` (one module each; see :mod:`auv_gym.cli`)."""
