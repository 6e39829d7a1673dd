"""Training-only wrappers: where training episodes start, what the training reward
adds, and a privileged teacher's observation.

The run keys of :class:`train.config.RunConfig` put them over the training envs
(:func:`train.make_env.make_env`); the evaluation envs keep the env's own start and
reward. Each checks its own arguments too, as it can be built by hand.

* starts (PendubotSwingUp-v0): :class:`RandomStarts`, :class:`FixedStart`;
* reward: :class:`TopBonus`, :class:`EnergyShaping` (PendubotSwingUp-v0),
  :class:`ActionRatePenalty`, :class:`SuccessBonus` (any env);
* observation: :class:`PrivilegedResidual`, the teacher of ``python -m train distill``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.checks import finite_state, is_count, is_weight
from pendubot_gym.envs.swingup import EnergyGap, require_swingup
from pendubot_gym.wrappers.model_error import FRICTION
from pendubot_gym.wrappers.residual import ResidualAction, SwitchResidual

__all__ = [
    "ActionRatePenalty",
    "EnergyShaping",
    "FixedStart",
    "PrivilegedResidual",
    "RandomStarts",
    "SuccessBonus",
    "TopBonus",
]


def reward_weight(name: str, value) -> float:
    """``value`` as a reward weight (a number >= 0), else a ValueError naming ``name``."""
    if not is_weight(value):
        raise ValueError(f"{name} must be a weight >= 0, got {value!r}")
    return float(value)


class RandomStarts(gym.Wrapper):
    """Training only: start some episodes of the Pendubot elsewhere than the env's own
    start (hanging): a fraction ``p_target`` near the target (its state plus uniform
    noise of +-``spread`` = (rad, rad/s)) and a fraction ``p`` anywhere (angles uniform
    on the circle, speeds uniform in +-``speed`` rad/s). The agent then meets the
    balancing region from its first episodes instead of only after it has learned to
    swing up: exploration of the state space, not a change of the task (the
    evaluation envs keep the env's own start). For its first ``balance_steps`` steps
    every episode starts near the target (a balance-first curriculum: the agent
    learns to hold the top before it learns to get there). Draws from its own
    generator, seeded by the first ``reset(seed=...)``."""

    def __init__(
        self,
        env: gym.Env,
        p: float,
        p_target: float = 0.0,
        spread=(0.2, 0.5),
        speed: float = 2.0,
        balance_steps: int = 0,
    ) -> None:
        super().__init__(env)
        require_swingup(env, "random_starts")
        if not is_count(balance_steps):
            raise ValueError(f"balance_steps must be a whole number >= 0, got {balance_steps!r}")
        self.balance_steps, self.steps = balance_steps, 0
        for name, value in (("random_starts", p), ("target_starts", p_target)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
        if p + p_target > 1.0:
            raise ValueError(f"random_starts + target_starts must be <= 1, got {p} + {p_target}")
        self.p, self.p_target, self.speed = float(p), float(p_target), float(speed)
        self.spread = np.repeat(np.asarray(spread, dtype=np.float64), 2)
        self._rng = np.random.default_rng()

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng([seed, 1])
        u = self._rng.random()
        if options is None and (self.steps < self.balance_steps or u < self.p_target):
            x0 = self.env.unwrapped.target_state + self._rng.uniform(-self.spread, self.spread)
            options = {"state": x0}
        elif options is None and u < self.p_target + self.p:
            q = self._rng.uniform(-np.pi, np.pi, 2)
            dq = self._rng.uniform(-self.speed, self.speed, 2)
            options = {"state": np.concatenate([q, dq])}
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


class FixedStart(gym.Wrapper):
    """Training only: every episode of the Pendubot starts exactly at ``state`` (q1,
    q2, dq1, dq2; rad, rad/s) instead of the env's noisy start, e.g. the RealAIGym
    protocol's hanging rest, the one start the protocol scores (run key ``fixed_start``)."""

    def __init__(self, env: gym.Env, state) -> None:
        super().__init__(env)
        require_swingup(env, "fixed_start")
        x = finite_state(state)
        if x is None:
            raise ValueError(
                f"fixed_start must be 4 finite numbers (q1, q2, dq1, dq2), got {state!r}"
            )
        self.state = x

    def reset(self, *, seed=None, options=None):
        return self.env.reset(
            seed=seed, options={"state": self.state} if options is None else options
        )


class TopBonus(gym.Wrapper):
    """Training only: add ``weight * exp(-(e1^2 + e2^2) / 0.05 - (dq1^2 + dq2^2) / 2)``
    to the Pendubot swing-up reward (``e`` the wrapped errors from the target, rad;
    ``dq`` rad/s): a smooth bonus that peaks at rest on the target, where the env's
    own +1 is a box. It rewards holding still at the top over passing through the
    box; evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self._base = require_swingup(env, "top_bonus")
        self.weight = reward_weight("top_bonus", weight)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        x = info["state"]
        # The env's wrapped angle errors from its target.
        e1, e2 = self._base.angle_errors(x[0], x[1])
        c = (e1 * e1 + e2 * e2) / 0.05 + (x[2] * x[2] + x[3] * x[3]) / 2.0
        return obs, reward + self.weight * float(np.exp(-c)), terminated, truncated, info


class EnergyShaping(gym.Wrapper):
    """Training only: potential-based shaping (Ng, Harada & Russell, ICML 1999) of the
    Pendubot swing-up reward by the energy, ``F = gamma Phi(x') - Phi(x)`` with
    ``Phi(x) = -weight |E(x) - E*| / (E* - E_hang)`` (``E`` the total energy of the
    true state in the nominal model, J; ``E*`` that of the target equilibrium,
    ``E_hang`` that of the hanging rest) and ``Phi = 0`` after a termination.
    Shaping of this form leaves the optimal policies of the discounted task
    unchanged; it pays at once for the energy a swing-up must gain, where the
    env's reward pays only once link 2 is up. Evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float, gamma: float) -> None:
        super().__init__(env)
        base = require_swingup(env, "energy_shaping")
        self.weight = reward_weight("energy_shaping", weight)
        self.gamma = float(gamma)
        self._gap = EnergyGap(base.nominal_params, base.target_state)
        self._phi = 0.0

    def potential(self, x) -> float:
        """``Phi(x)`` of the true state ``x`` (4,)."""
        return -self.weight * self._gap(x)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._phi = self.potential(info["state"])
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi = 0.0 if terminated else self.potential(info["state"])
        shaped = reward + self.gamma * phi - self._phi
        self._phi = phi
        return obs, shaped, terminated, truncated, info


class ActionRatePenalty(gym.Wrapper):
    """Training only: subtract ``weight * |a - a_prev|^2`` (the agent's actions, in
    [-1, 1]^k, of this step and the one before; nothing on an episode's first step)
    from the reward (any env): a price on the torque chatter a deterministic policy
    falls into when nothing else prices it. Evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = reward_weight("action_rate_penalty", weight)
        self._previous = None

    def reset(self, **kwargs):
        self._previous = None
        return self.env.reset(**kwargs)

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._previous is not None:
            reward -= self.weight * float(np.sum((a - self._previous) ** 2))
        self._previous = a
        return obs, reward, terminated, truncated, info


class SuccessBonus(gym.Wrapper):
    """Training only: add ``weight`` to the reward of every step whose ``info`` says
    ``is_success`` (any env). Where the env's reward cannot tell the success
    tolerance from near misses (the pivot envs': within 0.01 rad and 0.05 rad/s,
    where ``exp(-|q - q^e|^2)`` is flat), it pays for the precision the evaluation
    asks; evaluation keeps the env's reward."""

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = reward_weight("success_bonus", weight)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        bonus = self.weight if info.get("is_success") else 0.0
        return obs, reward + bonus, terminated, truncated, info


class PrivilegedResidual(gym.Wrapper):
    """A teacher for the ``randomized`` residual experiments (docs/lessons.md,
    "Residuals under randomized: the elbow friction"); not package API.

    ``ResidualAction(env, scale, gate)`` whose observation gains, last, the plant's
    elbow Coulomb friction over ``FRICTION[1]`` times the torque limit (from the
    ``plant`` that :class:`~pendubot_gym.wrappers.model_error.PlantPerturbation`
    puts in ``info``; 0 without it, U(0, 1) under ``randomized``): information no
    controller has on a rig. It tells whether PPO fails to find a balance for both
    plants because it cannot tell them apart or because of the search, and it is
    the teacher that ``python -m train distill`` distils into a student without it.
    ``switch``: keyword arguments of a :class:`~pendubot_gym.wrappers.SwitchResidual`
    to build inside instead of a plain ``ResidualAction``.

    An ``env_wrapper`` for ``python -m train --residual`` (it takes the residual
    itself, ``residual_capable``)::

        python -m train --env PendubotSwingUp-v0 --algo ppo --residual \\
            --hp 'env_wrapper={"train.shaping:PrivilegedResidual":
                  {"scale": 1.0, "gate": "balance", "switch": {"latch": true}}}' ...
    """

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
