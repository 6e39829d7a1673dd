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

    @staticmethod
    def generator(seed) -> np.random.Generator:
        """The starts' generator of an env reset with ``seed``."""
        return np.random.default_rng([seed, 1])

    def draw(self, rng: np.random.Generator, steps: int, target) -> np.ndarray | None:
        """One episode's start from ``rng`` after ``steps`` of the env's steps: a state
        (4,) near ``target`` (4,) or anywhere, None for the env's own start."""
        u = rng.random()
        if steps < self.balance_steps or u < self.p_target:
            return target + rng.uniform(-self.spread, self.spread)
        if u < self.p_target + self.p:
            q = rng.uniform(-np.pi, np.pi, 2)
            dq = rng.uniform(-self.speed, self.speed, 2)
            return np.concatenate([q, dq])
        return None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = self.generator(seed)
        if options is None:
            x0 = self.draw(self._rng, self.steps, self.env.unwrapped.target_state)
            options = None if x0 is None else {"state": x0}
        else:
            self._rng.random()  # the draw of a start it does not need, as ever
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

    @staticmethod
    def bonus(weight: float, errors, dq1, dq2):
        """``weight * exp(-c)`` of the errors ``(e1, e2)`` (rad) and speeds (rad/s):
        floats, or arrays of a batch's envs."""
        e1, e2 = errors
        c = (e1 * e1 + e2 * e2) / 0.05 + (dq1 * dq1 + dq2 * dq2) / 2.0
        return weight * np.exp(-c)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        x = info["state"]
        # The env's wrapped angle errors from its target.
        bonus = self.bonus(self.weight, self._base.angle_errors(x[0], x[1]), x[2], x[3])
        return obs, reward + float(bonus), terminated, truncated, info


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


class BatchStarts:
    """Where the episodes of a native batch of PendubotSwingUp-v0 envs start in training
    (:mod:`train.native`): each env's starts as its own :class:`RandomStarts` (the
    ``starts`` given, a wrapper over the batch's template env that lends its
    distribution) or :class:`FixedStart` (``fixed``, a state (4,)) would draw them,
    from each env's own generator. The batch's ``start_sampler``."""

    def __init__(self, num_envs: int, target, starts: RandomStarts | None, fixed=None) -> None:
        self.target = np.asarray(target, dtype=np.float64)
        self.starts = starts
        self.fixed = None if fixed is None else np.asarray(fixed, dtype=np.float64)
        self.rngs = [np.random.default_rng() for _ in range(num_envs)]

    def seed(self, seeds) -> None:
        """Each env's generator of a ``reset(seed=...)`` (None: it goes on)."""
        for i, s in enumerate(seeds):
            if s is not None:
                self.rngs[i] = RandomStarts.generator(s)

    def __call__(self, indices: np.ndarray, steps: int) -> np.ndarray:
        """The starts (k, 4) of the envs ``indices`` (k,) after ``steps`` of each env's
        steps; a row of NaN for the env's own start."""
        out = np.full((len(indices), 4), np.nan)
        for j, i in enumerate(indices):
            x0 = None
            if self.starts is not None:
                x0 = self.starts.draw(self.rngs[i], steps, self.target)
            if x0 is None:
                x0 = self.fixed
            if x0 is not None:
                out[j] = x0
        return out


class BatchShaping(gym.vector.VectorWrapper):
    """The training rewards of :class:`TopBonus`, :class:`EnergyShaping`,
    :class:`ActionRatePenalty` and :class:`SuccessBonus` (a weight of 0 leaves one
    out) over a native batch in ``SAME_STEP`` autoreset mode (:mod:`train.native`):
    per env, the numbers those wrappers give its single env, in their order
    (:func:`train.make_env.make_env`). An env that ends is judged by its final
    state (``info["final_info"]``), and its next episode starts afresh."""

    def __init__(
        self,
        env: gym.vector.VectorEnv,
        top_bonus: float = 0.0,
        energy_shaping: float = 0.0,
        gamma: float = 0.99,
        action_rate_penalty: float = 0.0,
        success_bonus: float = 0.0,
    ) -> None:
        super().__init__(env)
        self.top_bonus = reward_weight("top_bonus", top_bonus)
        self.energy_shaping = reward_weight("energy_shaping", energy_shaping)
        self.action_rate_penalty = reward_weight("action_rate_penalty", action_rate_penalty)
        self.success_bonus = reward_weight("success_bonus", success_bonus)
        template = getattr(env, "template", None)
        if self.top_bonus or self.energy_shaping:
            self._base = require_swingup(template, "top_bonus or energy_shaping")
        if self.energy_shaping:
            self._energy = EnergyShaping(template, self.energy_shaping, gamma)
        n = env.num_envs
        self._phi = np.zeros(n)
        self._previous = np.zeros((n, env.single_action_space.shape[0]))
        self._has_previous = np.zeros(n, dtype=bool)

    def _potentials(self, states: np.ndarray) -> np.ndarray:
        return np.array([self._energy.potential(x) for x in states])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self.energy_shaping:
            self._phi = self._potentials(info["state"])
        self._has_previous[:] = False
        return obs, info

    def step(self, actions):
        n = self.num_envs
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(n, -1), -1.0, 1.0)
        obs, rewards, terminated, truncated, info = self.env.step(actions)
        done = terminated | truncated
        x, success = info["state"], info["is_success"]
        if done.any():  # an ended env's own last state and success
            final = info["final_info"]
            x, success = x.copy(), success.copy()
            x[done], success[done] = final["state"][done], final["is_success"][done]
        r = rewards.copy()
        if self.top_bonus:
            errors = self._base.angle_errors(x[:, 0], x[:, 1])
            r = r + TopBonus.bonus(self.top_bonus, errors, x[:, 2], x[:, 3])
        if self.energy_shaping:
            phi = np.where(terminated, 0.0, self._potentials(x))
            r = r + self._energy.gamma * phi - self._phi
            self._phi = phi
            if done.any():
                self._phi[done] = self._potentials(info["state"][done])
        if self.action_rate_penalty:
            rate = self.action_rate_penalty * np.sum((a - self._previous) ** 2, axis=1)
            r[self._has_previous] -= rate[self._has_previous]
            self._previous = a
            self._has_previous = ~done
        if self.success_bonus:
            r = r + np.where(success, self.success_bonus, 0.0)
        return obs, r, terminated, truncated, info
