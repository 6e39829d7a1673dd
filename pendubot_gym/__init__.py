"""pendubot_gym: Gymnasium environments for underactuated robots.

Importing the package registers its environments with Gymnasium::

    import gymnasium as gym
    import pendubot_gym

    env = gym.make("PendubotSwingUp-v0")
    policy = pendubot_gym.reference_policy(env)
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Environment ids registered by this package.
ENV_IDS = (
    "PendubotSwingUp-v0",
    "PendubotThrow-v0",
    "SpringAcrobotBalance-v0",
    "ThreeLinkBalance-v0",
    "TwoLinkFlip-v0",
)

if "PendubotSwingUp-v0" not in registry:
    register(
        id="PendubotSwingUp-v0",
        entry_point="pendubot_gym.envs.swingup:PendubotSwingUpEnv",
        # No step budget here: the env ends its episodes after episode_time = 10 s
        # at any control period; gym.make(..., max_episode_steps=N) sets one.
    )

if "PendubotThrow-v0" not in registry:
    register(
        id="PendubotThrow-v0",
        entry_point="pendubot_gym.envs.throw:PendubotThrowEnv",
        # Episodes end after episode_time = 3 s at any dt (the env's own truncation).
    )

if "SpringAcrobotBalance-v0" not in registry:
    register(
        id="SpringAcrobotBalance-v0",
        entry_point="pendubot_gym.envs.pivot:SpringAcrobotBalanceEnv",
        # Episodes end after episode_time = 40 s (the env's own truncation).
    )

if "ThreeLinkBalance-v0" not in registry:
    register(
        id="ThreeLinkBalance-v0",
        entry_point="pendubot_gym.envs.pivot:ThreeLinkBalanceEnv",
        # Episodes end after episode_time (40 s balance, 80 s knee_bends).
    )

if "TwoLinkFlip-v0" not in registry:
    register(
        id="TwoLinkFlip-v0",
        entry_point="pendubot_gym.envs.flip:TwoLinkFlipEnv",
        # Episodes end at touchdown, or after episode_time = 3 s.
    )

from pendubot_gym.control.reference import reference_policy  # noqa: E402
from pendubot_gym.evaluation import evaluate_policy  # noqa: E402

__all__ = ["ENV_IDS", "__version__", "evaluate_policy", "reference_policy"]
