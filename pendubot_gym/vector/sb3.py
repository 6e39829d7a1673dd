"""stable-baselines3's ``VecEnv`` interface on a native vector env.

:func:`make_sb3_vec_env` gives an SB3 ``VecEnv`` whose ``n_envs`` envs are one
native batch (:mod:`pendubot_gym.vector`): SB3's own semantics (an env that ends is
reset in the same step, its last observation in ``info["terminal_observation"]``,
``info["TimeLimit.truncated"]`` for a truncation) from the batch's ``SAME_STEP``
autoreset, and ``info["is_success"]`` at an episode's end where the env reports it.
It works under ``VecNormalize`` and ``VecMonitor``. This module imports
stable-baselines3 (the ``train`` extra); the rest of the package does not need it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from pendubot_gym.checks import positive_integer

__all__ = ["NativeVecEnv", "make_sb3_vec_env"]


class NativeVecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a Gymnasium vector env in ``SAME_STEP`` autoreset mode.

    Args:
        venv: the vector env (``autoreset_mode`` ``SAME_STEP``).
        seed: the seed of the first ``reset`` (env ``i`` gets ``seed + i``), None for
            fresh entropy; :meth:`seed` sets another.
    """

    def __init__(self, venv: gym.vector.VectorEnv, seed: int | None = None) -> None:
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("NativeVecEnv needs a vector env with autoreset_mode SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None

    def reset(self):
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # a later reset goes on from the generators
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        #: This step's rewards in float64 (what a single env returns; SB3 gets float32).
        self.rewards64 = rewards
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs, final_info = info["final_obs"], info["final_info"]
            success = final_info.get("is_success")
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final_obs[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if success is not None:
                    infos[i]["is_success"] = bool(success[i])
        return obs, rewards.astype(np.float32), dones, infos

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """The seed of the next ``reset`` (env ``i``: ``seed + i``)."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The batch's attribute, once per env of ``indices`` (the envs share it)."""
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"set_attr({attr_name!r}): the envs of a native batch share their attributes"
        )

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        raise AttributeError(
            f"env_method({method_name!r}): a native batch has no per-env objects; use a single env"
        )

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


def make_sb3_vec_env(env_id: str, n_envs: int, seed: int | None = None, **kwargs) -> NativeVecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` envs of ``env_id`` as one native batch
    (``gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
    autoreset_mode="SameStep", **kwargs)``), reset first with ``seed`` (env ``i``
    ``seed + i``). ``kwargs`` are the env's (and the batch's ``condition``)."""
    positive_integer("n_envs", n_envs)
    if "autoreset_mode" in kwargs:
        raise ValueError("autoreset_mode: an SB3 VecEnv resets in the same step (SAME_STEP)")
    try:
        venv = gym.make_vec(
            env_id,
            num_envs=int(n_envs),
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )
    except gym.error.Error as e:  # an unknown id, or one without a native batch
        raise ValueError(f"{env_id}: no native vector env ({e})") from None
    return NativeVecEnv(venv, seed)
