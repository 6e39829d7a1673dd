"""The last few observations side by side, the newest first.

A policy that sees only the current state cannot tell an elbow that static
friction holds from a free one at the same state; a few steps of history can
(a stuck elbow does not move whatever the shoulder does). Gymnasium's
``FrameStackObservation`` stacks the oldest first in a 2-D array; here the
observation stays flat and starts with the current one, so a reference
controller that reads the env's own observation (its first entries) reads it
unchanged, e.g. inside :class:`~pendubot_gym.wrappers.ResidualAction`.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.checks import positive_integer

__all__ = ["ObservationHistory"]


class ObservationHistory(gym.Wrapper):
    """Observation ``[o_t, o_(t-1), ..., o_(t-n+1)]`` (flat, ``n`` times the env's
    length); after a reset the missing past is the first observation repeated.

    Args:
        env: an env with a flat Box observation space.
        n: the number of observations kept (>= 2).
    """

    def __init__(self, env: gym.Env, n: int = 4) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"ObservationHistory needs a flat Box observation space, got {space}")
        self.n = positive_integer("n", n)
        if self.n < 2:
            raise ValueError(f"n must be >= 2 (one observation is the env's own), got {n!r}")
        self.observation_space = spaces.Box(
            np.tile(space.low, self.n), np.tile(space.high, self.n), dtype=space.dtype
        )
        self._past: deque = deque(maxlen=self.n)

    def _stacked(self) -> np.ndarray:
        return np.concatenate(list(self._past)[::-1]).astype(self.observation_space.dtype)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._past.extend([obs] * self.n)
        return self._stacked(), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._past.append(obs)
        return self._stacked(), reward, terminated, truncated, info
