"""Residual RL: an agent's action added to a reference controller's.

``ResidualAction`` turns an env into one whose action is a *correction* of the
reference controller (by default :func:`pendubot_gym.reference_policy`): with
the agent's action ``a`` in [-1, 1]^k and the reference's normalised action
``a_ref`` (the torque over the torque limit), the env receives::

    u = clip(a_ref(obs) + scale * a, -1, 1)

so ``scale`` is the largest correction as a fraction of the torque limit. With
``gate="swingup"`` the correction acts only while the reference swings up
(``a`` is ignored while its supervisor balances): the residual then corrects the
swing-up and leaves the paper's balancing controller as it is; with
``gate="balance"`` the other way round, the correction acts only while the
supervisor balances and leaves the paper's swing-up as it is. The
observation is the env's with ``a_ref`` appended (k more entries in [-1, 1]), so
the agent sees what the reference is about to do. With ``a = 0`` the episode is
exactly the reference's, bit for bit (tested), which is why a residual agent
should start with a zero output layer and without random warm-up actions.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.control.reference import reference_policy
from pendubot_gym.wrappers.history import ObservationHistory

__all__ = ["GATES", "ResidualAction", "SwitchResidual"]

#: Gates of the residual: None (always on), ``"swingup"`` (off while balancing) or
#: ``"balance"`` (on only while balancing).
GATES = (None, "swingup", "balance")


def _finite(action, shape) -> np.ndarray:
    """``action`` as float64 of ``shape``; a ValueError if any entry is not finite."""
    a = np.asarray(action, dtype=np.float64).reshape(shape)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    return a


class ResidualAction(gym.Wrapper):
    """The env seen through a reference controller: the action is a residual.

    Args:
        env: a pendubot_gym env (wrapped or not) with a Box action space in [-1, 1].
        reference: a policy with the stable-baselines3 ``predict`` contract, built
            for ``env`` (default: ``pendubot_gym.reference_policy(env)``).
        scale: the residual's authority, a fraction of the torque limit in (0, 2].
        gate: None (the residual acts on every step), ``"swingup"`` (only while
            the reference's supervisor is not balancing) or ``"balance"`` (only
            while it is); a gate needs a reference with a ``balancing(memory)``
            method, as :class:`~pendubot_gym.control.supervisor.SwitchingController` has.

    ``info`` gains ``base_action`` (the reference's normalised action) and
    ``residual`` (the agent's as applied: clipped, and 0 where the gate holds it)
    on every step.
    """

    def __init__(self, env: gym.Env, reference=None, scale: float = 0.2, gate=None) -> None:
        super().__init__(env)
        space = env.action_space
        if not (
            isinstance(space, spaces.Box) and np.all(space.low == -1) and np.all(space.high == 1)
        ):
            raise ValueError(f"ResidualAction needs a Box(-1, 1) action space, got {space}")
        if not (isinstance(scale, (int, float)) and 0 < scale <= 2):
            raise ValueError(f"scale must be in (0, 2] (a fraction of the limit), got {scale!r}")
        if reference is None:
            reference = reference_policy(env)
        if gate not in GATES:
            raise ValueError(f"gate must be one of {GATES}, got {gate!r}")
        if gate is not None and not callable(getattr(reference, "balancing", None)):
            raise ValueError(
                f"gate={gate!r} needs a reference with a balancing(memory) method "
                f"(a SwitchingController), got {type(reference).__name__}"
            )
        self.reference = reference
        self.scale = float(scale)
        self.gate = gate
        obs = env.observation_space
        if not isinstance(obs, spaces.Box) or len(obs.shape) != 1:
            raise ValueError(f"ResidualAction needs a flat Box observation space, got {obs}")
        k = space.shape[0]
        self.observation_space = spaces.Box(
            np.concatenate([obs.low, -np.ones(k)]).astype(np.float32),
            np.concatenate([obs.high, np.ones(k)]).astype(np.float32),
            dtype=np.float32,
        )
        self._base = np.zeros(k, dtype=np.float32)
        self._memory = None

    def _observe(self, obs, start: bool) -> np.ndarray:
        base, self._memory = self.reference.predict(
            obs, state=None if start else self._memory, episode_start=np.array([start])
        )
        self._base = np.asarray(base, dtype=np.float32).reshape(self.action_space.shape)
        return np.concatenate([np.asarray(obs, dtype=np.float32), self._base])

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observe(obs, start=True), info

    def gate_open(self) -> bool:
        """Whether the residual acts on the next step (always without a gate)."""
        if self.gate is None:
            return True
        balancing = self.reference.balancing(self._memory[0])
        return balancing == (self.gate == "balance")

    def step(self, action):
        a = np.clip(_finite(action, self.action_space.shape), -1.0, 1.0)
        if not self.gate_open():
            a = np.zeros_like(a)
        base = self._base
        # With a = 0 this is base exactly (float32 -> float64 -> float32 round-trips).
        u = np.clip(base + self.scale * a, -1.0, 1.0).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(u)
        info = dict(info, base_action=base.copy(), residual=a)
        return self._observe(obs, start=False), reward, terminated, truncated, info


class SwitchResidual(gym.Wrapper):
    """A residual the agent switches on and off: ``ResidualAction(env, scale=scale,
    gate=gate)`` whose action gains a last entry ``s``; the residual (the entries
    before it) acts only while ``s > open_above``. With ``latch``, the first step
    on which ``s <= open_above`` while the gate is open closes the residual for the
    rest of the episode: one decision per episode, "this plant wants the reference
    as it is" (a policy with two modes, the reference's and the corrected one).
    ``history`` > 0 puts :class:`~pendubot_gym.wrappers.ObservationHistory` of that
    length under the residual (the observation: the last ``history`` observations,
    newest first, then the reference's action). An ``env_wrapper`` for residual
    agents (``residual_capable``); with a zero action and ``open_above`` < 0 the
    episode is the reference's, bit for bit (tested).

    ``info`` gains ``latched`` (whether the latch has closed the residual).
    """

    residual_capable = True

    def __init__(
        self,
        env: gym.Env,
        residual: bool = True,
        scale: float = 1.0,
        gate=None,
        open_above: float = -0.5,
        latch: bool = False,
        history: int = 0,
    ) -> None:
        if not residual:
            raise ValueError("SwitchResidual is for residual agents (residual=True)")
        if not (isinstance(open_above, (int, float)) and -1.0 <= open_above < 1.0):
            raise ValueError(f"open_above must be in [-1, 1), got {open_above!r}")
        if history:
            env = ObservationHistory(env, history)
        super().__init__(ResidualAction(env, scale=scale, gate=gate))
        k = self.env.action_space.shape[0]
        self.action_space = spaces.Box(-1.0, 1.0, (k + 1,), dtype=np.float32)
        self.open_above, self.latch = float(open_above), bool(latch)
        self._latched = False

    def reset(self, **kwargs):
        self._latched = False
        return self.env.reset(**kwargs)

    def step(self, action):
        a = _finite(action, self.action_space.shape)
        residual, switch = a[:-1], a[-1]
        opened = switch > self.open_above and not self._latched
        if self.latch and not opened and self.env.gate_open():
            self._latched = True
        obs, reward, terminated, truncated, info = self.env.step(
            residual if opened else np.zeros_like(residual)
        )
        return obs, reward, terminated, truncated, dict(info, latched=self._latched)
