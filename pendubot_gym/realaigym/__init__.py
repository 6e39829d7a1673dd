"""The RealAIGym pendubot benchmark as one package.

* :mod:`~pendubot_gym.realaigym.protocol`: the simulation v2 protocol (constants, the
  env, the episode, criteria and score, trajectory CSV in and out);
* :mod:`~pendubot_gym.realaigym.profile`: the optimised swing-up profile and its
  time-varying LQR tracker (``tvlqr``);
* :mod:`~pendubot_gym.realaigym.policies`: the protocol's model-based policies by name;
* :mod:`~pendubot_gym.realaigym.torque_rate`: :class:`TorqueRate`, the env an agent meets;
* :mod:`~pendubot_gym.realaigym.scoring`: a trained agent's protocol env and score;
* :mod:`~pendubot_gym.realaigym.conditions`: the protocol under the model-error conditions
  (``python -m pendubot_gym.realaigym conditions``).
"""

from pendubot_gym.metrics import realaigym_swingup_time as swingup_time
from pendubot_gym.realaigym.policies import POLICIES, fast_reference
from pendubot_gym.realaigym.profile import profile_tvlqr
from pendubot_gym.realaigym.protocol import (
    CRITERIA,
    DT,
    DURATION,
    ENV_KWARGS,
    HANGING,
    NORMALIZATION,
    PROTOCOL,
    PUBLISHED_SCORES,
    criteria,
    make_protocol_env,
    play_episode,
    read_trajectory_csv,
    run_protocol,
    score,
    scored,
    to_realaigym,
    write_trajectory_csv,
)
from pendubot_gym.realaigym.scoring import (
    MODELS_TASK,
    agent_scores,
    protocol_agent_env,
    score_agent,
    torque_rate_wrapper,
)
from pendubot_gym.realaigym.torque_rate import TorqueRate

__all__ = [
    "CRITERIA",
    "DT",
    "DURATION",
    "ENV_KWARGS",
    "HANGING",
    "MODELS_TASK",
    "NORMALIZATION",
    "POLICIES",
    "PROTOCOL",
    "PUBLISHED_SCORES",
    "TorqueRate",
    "agent_scores",
    "criteria",
    "fast_reference",
    "make_protocol_env",
    "play_episode",
    "profile_tvlqr",
    "protocol_agent_env",
    "read_trajectory_csv",
    "run_protocol",
    "score",
    "score_agent",
    "scored",
    "swingup_time",
    "to_realaigym",
    "torque_rate_wrapper",
    "write_trajectory_csv",
]
