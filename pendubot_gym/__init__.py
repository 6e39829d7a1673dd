"""pendubot_gym: Gymnasium environments for underactuated robots.

Importing the package registers its environments with Gymnasium::

    import gymnasium as gym
    import pendubot_gym

    env = gym.make("PendubotSwingUp-v0")
    policy = pendubot_gym.reference_policy(env)
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: The package's environments and their classes. None sets a step budget: each
#: env ends its episodes itself after its ``episode_time`` at any control period
#: (swing-up 10 s, throw 3 s, spring arm 40 s, three links 40 s or 80 s with the
#: knee bends, flip at touchdown or 3 s); gym.make(..., max_episode_steps=N) adds one.
_ENTRY_POINTS = {
    "PendubotSwingUp-v0": "pendubot_gym.envs.swingup:PendubotSwingUpEnv",
    "PendubotThrow-v0": "pendubot_gym.envs.throw:PendubotThrowEnv",
    "SpringAcrobotBalance-v0": "pendubot_gym.envs.pivot:SpringAcrobotBalanceEnv",
    "ThreeLinkBalance-v0": "pendubot_gym.envs.pivot:ThreeLinkBalanceEnv",
    "TwoLinkFlip-v0": "pendubot_gym.envs.flip:TwoLinkFlipEnv",
}

#: Environment ids registered by this package.
ENV_IDS = tuple(_ENTRY_POINTS)

for _env_id, _entry_point in _ENTRY_POINTS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point)

from pendubot_gym.control.reference import reference_policy  # noqa: E402
from pendubot_gym.evaluation import evaluate_policy  # noqa: E402

__all__ = ["ENV_IDS", "__version__", "evaluate_policy", "reference_policy"]
