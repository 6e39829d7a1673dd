"""A teacher for the ``randomized`` residual experiments in NOTES.md (not package API).

:class:`PrivilegedResidual` is an ``env_wrapper`` for ``python -m train
--residual`` (it takes the residual itself, ``residual_capable``): a
:class:`~pendubot_gym.wrappers.ResidualAction`, or with ``switch`` a
:class:`~pendubot_gym.wrappers.SwitchResidual`, whose observation gains the
episode's elbow Coulomb friction over the ``friction`` condition's (0 nominal,
U(0, 1) under ``randomized``), information no controller has on a rig. It
tells whether PPO fails to find a balance for both plants because it cannot
tell them apart or because of the search, and it is the teacher that
``distill_residual.py`` distils into a student without it. Put ``baselines/``
on the path::

    PYTHONPATH=baselines python -m train --env PendubotSwingUp-v0 --algo ppo --residual \\
        --hp 'env_wrapper={"residual_experiments:PrivilegedResidual":
              {"scale": 1.0, "gate": "balance", "switch": {"latch": true}}}' ...

(``SwitchResidual`` is imported here too: the NOTES runs name it
``residual_experiments:SwitchResidual``.)
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.wrappers.model_error import FRICTION
from pendubot_gym.wrappers.residual import ResidualAction, SwitchResidual

__all__ = ["PrivilegedResidual", "SwitchResidual"]


class PrivilegedResidual(gym.Wrapper):
    """``ResidualAction(env, scale, gate)`` whose observation gains, last, the plant's
    elbow Coulomb friction over ``FRICTION[1]`` times the torque limit (from the
    ``plant`` that :class:`~pendubot_gym.wrappers.model_error.PlantPerturbation`
    puts in ``info``; 0 without it). ``switch``: keyword arguments of a
    :class:`SwitchResidual` to build inside instead of a plain ``ResidualAction``."""

    residual_capable = True

    def __init__(self, env, residual=True, scale=1.0, gate="balance", switch=None):
        if switch is None:
            inner = ResidualAction(env, scale=scale, gate=gate)
        else:  # {"open_above": ..., "latch": ...}: a SwitchResidual inside
            inner = SwitchResidual(env, scale=scale, gate=gate, **switch)
        super().__init__(inner)
        o = self.env.observation_space
        self.observation_space = spaces.Box(
            np.append(o.low, 0.0).astype(np.float32),
            np.append(o.high, 1.0).astype(np.float32),
            dtype=np.float32,
        )

    def _with_friction(self, obs, info) -> np.ndarray:
        fc = info.get("plant", {}).get("friction", (0.0, 0.0))[1]
        k = fc / (FRICTION[1] * self.env.unwrapped.torque_limit)
        return np.append(obs, np.float32(k)).astype(np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._with_friction(obs, info), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._with_friction(obs, info), reward, terminated, truncated, info
