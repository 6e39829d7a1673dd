"""The Gymnasium environments, one module per task."""

from pendubot_gym.envs.flip import TwoLinkFlipEnv
from pendubot_gym.envs.pivot import SpringAcrobotBalanceEnv, ThreeLinkBalanceEnv
from pendubot_gym.envs.swingup import PendubotSwingUpEnv
from pendubot_gym.envs.throw import PendubotThrowEnv

__all__ = [
    "PendubotSwingUpEnv",
    "PendubotThrowEnv",
    "SpringAcrobotBalanceEnv",
    "ThreeLinkBalanceEnv",
    "TwoLinkFlipEnv",
]
