"""Wrappers: residual RL on top of the reference controllers."""

from pendubot_gym.wrappers.residual import ResidualAction

__all__ = ["ResidualAction"]
