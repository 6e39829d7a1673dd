"""Wrappers: residual RL on top of the reference controllers, model error, observation
history, and the env an agent meets. (The RealAIGym agents' ``TorqueRate`` is in
:mod:`pendubot_gym.realaigym`.)"""

from pendubot_gym.wrappers.agent_env import make_agent_env
from pendubot_gym.wrappers.history import ObservationHistory
from pendubot_gym.wrappers.model_error import (
    CONDITIONS,
    ActionDelay,
    ActionNoise,
    PlantPerturbation,
    make_condition_env,
)
from pendubot_gym.wrappers.residual import ResidualAction, SwitchResidual

__all__ = [
    "CONDITIONS",
    "ActionDelay",
    "ActionNoise",
    "ObservationHistory",
    "PlantPerturbation",
    "ResidualAction",
    "SwitchResidual",
    "make_agent_env",
    "make_condition_env",
]
