"""Agents for the RealAIGym protocol: the action is the torque's rate of change.

The protocol (:mod:`pendubot_gym.analysis.realaigym`) steps the arm at 2 ms and
scores, among others, the *smoothness* of the torque: the standard deviation of
its 2 ms differences, normalised by only 0.1 N m. A learned policy that sets the
torque directly jumps at every decision and loses that criterion whatever else it
does. :class:`TorqueRate` lets the agent command the torque's rate instead:

* one agent decision every ``repeat`` protocol steps (default 5: 10 ms);
* within it, at every 2 ms step, the agent's torque ``r`` moves by
  ``a * max_rate * 2 ms`` (``a`` in [-1, 1], ``max_rate`` in N m/s), clipped to
  the torque limit; the applied torque is ``u = r`` (from scratch) or
  ``u = clip(u_ref + r)`` (``residual=True``: ``u_ref`` the reference
  controller's torque at that 2 ms step, ``reference_policy(env,
  swingup="energy_fast")``, so ``a = 0`` is the reference exactly);
* so the 2 ms torque differences are bounded by ``max_rate * 2 ms`` (plus the
  reference's own for the residual), by construction.

The observation is the env's ``(cos q1, sin q1, cos q2, sin q2, dq1, dq2)`` with
``r / limit`` appended (and ``u_ref / limit`` for the residual). The reward is the
protocol's score, linearised and in seconds (one second earlier swing-up is worth
one unit), plus a dense height term for exploration; per 2 ms step of length dt::

    dt * (h + 1[h > 0.9])
      - K * (pi / 5) * (u^2 dt / 20 + |dq . (0, u)| dt / 60 + |dq|^2 dt / 400)
      - dt * W_RATE * a^2

with ``h`` the tip height over l1 + l2 (in [-1, 1]), ``K`` = 20 / (pi / 5) the
exchange rate of criteria for seconds of swing-up time in the score
``1 - 1/5 sum tanh(pi c_i / n_i)`` near zero (the normalisations 20 s, 60 J,
20 N^2 m^2 s, 400 rad^2/s of the protocol), and ``W_RATE`` a small price on rate.

``info`` carries the protocol's trajectory: ``protocol_states`` (repeat, 4), the
true state after each 2 ms step, and ``protocol_torques`` (repeat,), the torques
applied from the state before it (N m), for scoring with the protocol's criteria
(:func:`pendubot_gym.analysis.realaigym.score_agent`).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pendubot_gym.analysis.realaigym import NORMALIZATION
from pendubot_gym.models import pendubot as pb

__all__ = ["TorqueRate"]

#: The protocol's normalisations of energy, torque cost and velocity cost.
N_ENERGY, N_TORQUE, N_VELOCITY = (
    NORMALIZATION[k] for k in ("energy", "torque_cost", "velocity_cost")
)
#: Exchange rate (s per unit of summed normalised criterion) of the score near zero.
K_SECONDS = NORMALIZATION["swingup_time"] / (math.pi / 5.0)
#: Price (per second at full rate) of commanding torque rate: about what the
#: smoothness criterion charges at max_rate = 20 N m/s and an rms rate of half of it.
W_RATE = 1.0


class TorqueRate(gym.Wrapper):
    """A ``PendubotSwingUp-v0`` env driven by torque rates, rewarded by the protocol's score.

    Args:
        env: a ``PendubotSwingUp-v0`` env (the protocol's: ``realaigym.make_protocol_env``).
        max_rate: the largest torque rate (N m/s, > 0).
        repeat: protocol steps per agent decision (>= 1).
        residual: add the agent's torque to the reference controller's.

    Class attribute ``residual_capable``: ``python -m train --residual`` builds this
    wrapper with ``residual=True`` instead of wrapping it in ResidualAction.
    """

    residual_capable = True

    def __init__(
        self, env: gym.Env, max_rate: float = 30.0, repeat: int = 5, residual: bool = False
    ) -> None:
        super().__init__(env)
        from pendubot_gym.envs.swingup import require_swingup

        base = require_swingup(env, "TorqueRate")
        if not (isinstance(max_rate, (int, float)) and math.isfinite(max_rate) and max_rate > 0):
            raise ValueError(f"max_rate must be a positive number of N m/s, got {max_rate!r}")
        if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
            raise ValueError(f"repeat must be an integer >= 1, got {repeat!r}")
        self.max_rate, self.repeat, self.residual = float(max_rate), repeat, bool(residual)
        self.limit = base.torque_limit
        self._step_rate = self.max_rate * base.dt / self.limit  # normalised, per 2 ms step
        self.reference = None
        if self.residual:
            from pendubot_gym.control.reference import reference_policy

            self.reference = reference_policy(env, swingup="energy_fast")
        n = 8 if self.residual else 7
        low = np.concatenate([env.observation_space.low, -np.ones(n - 6)]).astype(np.float32)
        high = np.concatenate([env.observation_space.high, np.ones(n - 6)]).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._r = 0.0
        self._obs = None
        self._ref_state = None
        self._u_ref = 0.0

    def _reference(self, obs, start: bool) -> float:
        a, self._ref_state = self.reference.predict(
            obs, state=None if start else self._ref_state, episode_start=np.array([start])
        )
        return float(np.asarray(a, dtype=np.float64).reshape(-1)[0])

    def _observe(self) -> np.ndarray:
        extra = [self._r, self._u_ref] if self.residual else [self._r]
        return np.concatenate([self._obs, np.asarray(extra, dtype=np.float32)])

    def reset(self, *, seed=None, options=None):
        self._obs, info = self.env.reset(seed=seed, options=options)
        self._r = 0.0
        if self.residual:
            self._u_ref = self._reference(self._obs, start=True)
        return self._observe(), info

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        if not math.isfinite(a):
            raise ValueError(f"action must be finite, got {action!r}")
        base = self.env.unwrapped
        p, dt = base.params, base.dt
        length = p.l1 + p.l2
        states, torques, reward = [], [], 0.0
        x_prev = base._sim.x.copy()
        terminated = truncated = False
        for k in range(self.repeat):
            if k > 0 and self.residual:
                self._u_ref = self._reference(self._obs, start=False)
            self._r = min(max(self._r + a * self._step_rate, -1.0), 1.0)
            u = min(max(self._u_ref + self._r, -1.0), 1.0) if self.residual else self._r
            self._obs, _, terminated, truncated, info = self.env.step(np.array([u], np.float32))
            x = info["state"]
            tau = info["torque"]
            h = pb.tip_position(p, x[:2])[1] / length
            cost = (
                tau * tau * dt / N_TORQUE
                + abs((x[0] - x_prev[0]) * tau) / N_ENERGY
                + (x_prev[2] ** 2 + x_prev[3] ** 2) * dt / N_VELOCITY
            )
            reward += dt * (h + (1.0 if h > 0.9 else 0.0)) - K_SECONDS * (math.pi / 5) * cost
            reward -= dt * W_RATE * a * a
            states.append(x)
            torques.append(tau)
            x_prev = x
            if terminated or truncated:
                break
        if self.residual and not (terminated or truncated):
            self._u_ref = self._reference(self._obs, start=False)
        info = dict(info, protocol_states=np.array(states), protocol_torques=np.array(torques))
        return self._observe(), reward, terminated, truncated, info
