"""pendubot_gym: Gymnasium environments for underactuated robots.

Importing the package registers its environments with Gymnasium::

    import gymnasium as gym
    import pendubot_gym

    env = gym.make("PendubotSwingUp-v0")
    policy = pendubot_gym.reference_policy(env)
"""

from gymnasium.envs.registration import register, registry

from pendubot_gym.registration import ENTRY_POINTS, VECTOR_ENTRY_POINTS

__version__ = "0.1.0"

#: Environment ids registered by this package.
ENV_IDS = tuple(ENTRY_POINTS)

for _env_id, _entry_point in ENTRY_POINTS.items():
    if _env_id not in registry:
        register(
            id=_env_id,
            entry_point=_entry_point,
            vector_entry_point=VECTOR_ENTRY_POINTS.get(_env_id),
        )

from pendubot_gym.control.reference import reference_policy  # noqa: E402
from pendubot_gym.episodes import evaluate_policy  # noqa: E402

__all__ = ["ENV_IDS", "__version__", "evaluate_policy", "reference_policy"]
