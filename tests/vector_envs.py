"""The two sides of the native batches' bit-for-bit tests (tests/test_vector_*.py):
an env's native batch and Gymnasium's SyncVectorEnv of its single envs."""

import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from pendubot_gym.wrappers import make_condition_env


def native(env_id, n, mode=AutoresetMode.NEXT_STEP, **kwargs):
    """``n`` envs of ``env_id`` as its native batch, through ``gym.make_vec`` (the id's
    registered vector_entry_point), in autoreset ``mode``."""
    return gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )


def sync(env_id, n, mode=AutoresetMode.NEXT_STEP, condition="nominal", **kwargs):
    """``n`` single envs of ``env_id`` under ``condition`` in a SyncVectorEnv."""
    return SyncVectorEnv(
        [lambda: make_condition_env(env_id, condition, **kwargs) for _ in range(n)],
        autoreset_mode=mode,
    )
