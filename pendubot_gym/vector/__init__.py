"""Native Gymnasium vector envs: N envs advanced in one compiled call.

``gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds the env's native vector env (registered as its ``vector_entry_point``,
:data:`pendubot_gym.registration.VECTOR_ENTRY_POINTS`), with the single env's kwargs;
its steps are those of N single envs seeded alike, bit for bit.
"""

from pendubot_gym.vector.flip import TwoLinkFlipVectorEnv
from pendubot_gym.vector.pivot import SpringAcrobotBalanceVectorEnv, ThreeLinkBalanceVectorEnv
from pendubot_gym.vector.swingup import PendubotSwingUpVectorEnv
from pendubot_gym.vector.throw import PendubotThrowVectorEnv

__all__ = [
    "PendubotSwingUpVectorEnv",
    "PendubotThrowVectorEnv",
    "SpringAcrobotBalanceVectorEnv",
    "ThreeLinkBalanceVectorEnv",
    "TwoLinkFlipVectorEnv",
]
