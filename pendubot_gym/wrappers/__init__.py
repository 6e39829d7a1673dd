"""Wrappers: residual RL on top of the reference controllers, model error, torque-rate
agents for the RealAIGym protocol, observation history, and the env an agent meets."""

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
from pendubot_gym.wrappers.torque_rate import TorqueRate

__all__ = [
    "CONDITIONS",
    "ActionDelay",
    "ActionNoise",
    "ObservationHistory",
    "PlantPerturbation",
    "ResidualAction",
    "SwitchResidual",
    "TorqueRate",
    "make_agent_env",
    "make_condition_env",
]
