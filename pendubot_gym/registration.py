"""The package's tables: each env id's class and its reference policy's builder.

Both hold ``"module:attribute"`` strings, resolved when used, so this ground-floor
module imports nothing of the package: :mod:`pendubot_gym` registers the envs from
:data:`ENTRY_POINTS`, and :func:`pendubot_gym.reference_policy` builds the
controller of :data:`REFERENCES` for an env.
"""

from __future__ import annotations

import importlib

__all__ = ["ENTRY_POINTS", "REFERENCES", "VECTOR_ENTRY_POINTS", "env_id_of", "resolve"]

#: The package's environments and their classes. None sets a step budget: each
#: env ends its episodes itself after its ``episode_time`` at any control period
#: (swing-up 10 s, throw 3 s, spring arm 40 s, three links 40 s or 80 s with the
#: knee bends, flip at touchdown or 3 s); gym.make(..., max_episode_steps=N) adds one.
ENTRY_POINTS = {
    "PendubotSwingUp-v0": "pendubot_gym.envs.swingup:PendubotSwingUpEnv",
    "PendubotThrow-v0": "pendubot_gym.envs.throw:PendubotThrowEnv",
    "SpringAcrobotBalance-v0": "pendubot_gym.envs.pivot:SpringAcrobotBalanceEnv",
    "ThreeLinkBalance-v0": "pendubot_gym.envs.pivot:ThreeLinkBalanceEnv",
    "TwoLinkFlip-v0": "pendubot_gym.envs.flip:TwoLinkFlipEnv",
}

#: The source paper's controller of each env: a function ``(env, **kwargs) ->
#: policy`` that reads the env's nominal model (``env.unwrapped``).
#: The native vector envs (:mod:`pendubot_gym.vector`), each registered as its env's
#: ``vector_entry_point`` (``gym.make_vec(id, num_envs=N,
#: vectorization_mode="vector_entry_point")``).
VECTOR_ENTRY_POINTS = {
    "PendubotSwingUp-v0": "pendubot_gym.vector.swingup:PendubotSwingUpVectorEnv",
    "PendubotThrow-v0": "pendubot_gym.vector.throw:PendubotThrowVectorEnv",
    "SpringAcrobotBalance-v0": "pendubot_gym.vector.pivot:SpringAcrobotBalanceVectorEnv",
    "ThreeLinkBalance-v0": "pendubot_gym.vector.pivot:ThreeLinkBalanceVectorEnv",
    "TwoLinkFlip-v0": "pendubot_gym.vector.flip:TwoLinkFlipVectorEnv",
}

REFERENCES = {
    "PendubotSwingUp-v0": "pendubot_gym.control.reference:swingup_policy",
    "PendubotThrow-v0": "pendubot_gym.control.reference:throw_policy",
    "SpringAcrobotBalance-v0": "pendubot_gym.control.pivot:pivot_reference",
    "ThreeLinkBalance-v0": "pendubot_gym.control.pivot:pivot_reference",
    "TwoLinkFlip-v0": "pendubot_gym.control.reference:flip_policy",
}

_IDS_BY_CLASS = {path: env_id for env_id, path in ENTRY_POINTS.items()}


def resolve(path: str):
    """The object named by ``"module:attribute"``."""
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def env_id_of(cls: type) -> str | None:
    """The id registered for ``cls`` or for the nearest of its bases, else None."""
    for klass in cls.__mro__:
        env_id = _IDS_BY_CLASS.get(f"{klass.__module__}:{klass.__qualname__}")
        if env_id is not None:
            return env_id
    return None
