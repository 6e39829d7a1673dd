"""Wrappers: residual RL on top of the reference controllers, and model error."""

from pendubot_gym.wrappers.model_error import (
    CONDITIONS,
    ActionDelay,
    ActionNoise,
    PlantPerturbation,
    make_condition_env,
)
from pendubot_gym.wrappers.residual import ResidualAction

__all__ = [
    "CONDITIONS",
    "ActionDelay",
    "ActionNoise",
    "PlantPerturbation",
    "ResidualAction",
    "make_condition_env",
]
