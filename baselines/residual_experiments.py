"""Two residual variants for the ``randomized`` experiments in NOTES.md (not package API).

Both are ``env_wrapper`` classes for ``python -m train --residual`` (they take the
residual themselves, ``residual_capable``); put ``baselines/`` on the path::

    PYTHONPATH=baselines python -m train --env PendubotSwingUp-v0 --algo ppo --residual \\
        --hp 'env_wrapper={"residual_experiments:SwitchResidual": {"open_above": -0.5}}' ...

* :class:`SwitchResidual`: the agent's action gains one entry ``s`` that opens the
  residual (``s > open_above``), a policy with two modes, "the reference" and
  "the reference plus the residual", between which the agent chooses per step.
* :class:`PrivilegedResidual`: the observation gains the episode's elbow Coulomb
  friction over the ``friction`` condition's (0 nominal, U(0, 1) under
  ``randomized``), information no controller has on a rig: a teacher, to tell
  whether PPO fails to find a balance for both plants because it cannot tell
  them apart or because of the search.

Both keep :class:`~pendubot_gym.wrappers.ResidualAction`'s ``gate`` and the
zero-residual-equals-reference property (with ``SwitchResidual`` and the zero
output layer, ``s = 0`` and the residual 0).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.wrappers.model_error import FRICTION
from pendubot_gym.wrappers.residual import ResidualAction


class SwitchResidual(gym.Wrapper):
    """``ResidualAction(env, scale, gate)`` with the agent's last action entry as a
    switch: the residual (the entries before it) acts only where it is above
    ``open_above`` (in [-1, 1); -0.5 opens it for an untrained agent). With
    ``latch``, the first step the switch is at or below it while ``gate`` is open
    closes the residual for the rest of the episode: one decision per episode,
    "this plant needs the reference as it is"."""

    residual_capable = True

    def __init__(self, env, residual=True, scale=1.0, gate="balance", open_above=0.0, latch=False):
        if not -1.0 <= open_above < 1.0:
            raise ValueError(f"open_above must be in [-1, 1), got {open_above!r}")
        super().__init__(ResidualAction(env, scale=scale, gate=gate))
        k = self.env.action_space.shape[0]
        self.action_space = spaces.Box(-1.0, 1.0, (k + 1,), dtype=np.float32)
        self.open_above, self.latch = float(open_above), bool(latch)
        self._latched = False

    def reset(self, **kwargs):
        self._latched = False
        return self.env.reset(**kwargs)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        residual, switch = a[:-1], a[-1]
        opened = switch > self.open_above and not self._latched
        if self.latch and not opened and self.env.gate_open():
            self._latched = True
        obs, reward, terminated, truncated, info = self.env.step(
            residual if opened else np.zeros_like(residual)
        )
        return obs, reward, terminated, truncated, dict(info, latched=self._latched)


class PrivilegedResidual(gym.Wrapper):
    """``ResidualAction(env, scale, gate)`` whose observation gains, last, the plant's
    elbow Coulomb friction over ``FRICTION[1]`` times the torque limit (from the
    ``plant`` that :class:`~pendubot_gym.wrappers.model_error.PlantPerturbation`
    puts in ``info``; 0 without it)."""

    residual_capable = True

    def __init__(self, env, residual=True, scale=1.0, gate="balance"):
        super().__init__(ResidualAction(env, scale=scale, gate=gate))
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
