"""The policy contract: ``predict(observation, state, episode_start, deterministic)``.

As in stable-baselines3, so that reference controllers, trained agents and
residual combinations run through the same evaluation code (including
``stable_baselines3.common.evaluation.evaluate_policy`` on vectorised envs).
A controller's memory (time since the episode started, mode of a supervisor)
travels in the returned ``state`` array, one row per environment, so one
controller object serves any number of environments.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Controller", "mid_step_hold", "pendubot_state_from_obs"]


def mid_step_hold(u, memory: np.ndarray, start: int):
    """The torque ``u`` (float or (k,)) extrapolated half a step ahead,
    ``u + (u - u_prev) / 2``, so that a torque held over a control period matches a
    continuous law to second order in the period.

    ``memory[start:start + k]`` keeps ``u_prev`` and ``memory[start + k]`` whether
    it is set (the first step holds ``u`` itself); both are updated here.
    """
    u = np.asarray(u, dtype=np.float64)
    k = u.size
    prev = memory[start : start + k]
    held = 1.5 * u - 0.5 * prev.reshape(u.shape) if memory[start + k] else u
    memory[start : start + k] = u.reshape(-1)
    memory[start + k] = 1.0
    return held if u.ndim else float(held)


def pendubot_state_from_obs(obs) -> np.ndarray:
    """State (4,) from a Pendubot observation: its first six entries are
    (cos q1, sin q1, cos q2, sin q2, dq1, dq2) in every Pendubot env."""
    c1, s1, c2, s2, dq1, dq2 = (float(v) for v in obs[:6])
    return np.array([math.atan2(s1, c1), math.atan2(s2, c2), dq1, dq2])


class Controller:
    """Base class of model-based controllers used as policies.

    Subclasses implement :meth:`torque`. ``memory`` is a float64 row of
    ``memory_size`` entries that a controller may change (entry 0 is the time
    since the episode started, kept by this class).

    Args:
        dt: control period (s) of the env the controller runs on.
        torque_limit: actuator limit; torques are saturated to it and scaled to
            actions in [-1, 1].
        state_from_obs: map from an observation to the model state.
    """

    memory_size = 1
    #: Number of torques (the action's length).
    n_actions = 1
    #: ``predict`` takes a batch (B, n) of observations, each row with its own
    #: memory row: :func:`pendubot_gym.episodes.batch_predictor` uses it as it is.
    predicts_batch = True

    def __init__(self, dt: float, torque_limit: float, state_from_obs=pendubot_state_from_obs):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        if not (torque_limit > 0 and math.isfinite(torque_limit)):
            raise ValueError(f"torque_limit must be positive and finite, got {torque_limit!r}")
        self.dt = float(dt)
        self.torque_limit = float(torque_limit)
        self.state_from_obs = state_from_obs
        self._memory: np.ndarray | None = None

    def torque(self, x: np.ndarray, memory: np.ndarray):
        """Torque (the model's unit) for state ``x``, a float or (n_actions,); may update
        ``memory``."""
        raise NotImplementedError

    def reset(self) -> None:
        """Forget the memory kept for calls without ``state`` and ``episode_start``.

        Call it at every ``env.reset()`` in the plain loop ``action, _ =
        policy.predict(obs)``; or pass the returned ``state`` back with
        ``episode_start``, as stable-baselines3's ``evaluate_policy`` does.
        """
        self._memory = None

    def initial_memory(self) -> np.ndarray:
        return np.zeros(self.memory_size)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions in [-1, 1] for one observation (n_obs,) or a batch (n_envs, n_obs).

        Returns ``(action, state)``: action (n_actions,) or (n_envs, n_actions)
        float32, and the
        controller memory (n_envs, memory_size) to pass back on the next call.
        ``episode_start`` (n_envs,) bool resets the memory of those rows. Called
        with neither ``state`` nor ``episode_start``, the controller keeps its
        memory itself, one episode at a time (:meth:`reset` starts a new one).
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = obs.reshape(-1, obs.shape[-1])
        n = obs.shape[0]
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation must be finite, got {observation!r}")
        if state is None and episode_start is None:
            # The plain loop `action, _ = policy.predict(obs)`: keep the memory here.
            if self._memory is None or self._memory.shape[0] != n:
                self._memory = np.tile(self.initial_memory(), (n, 1))
            memory = self._memory
        elif state is None:
            memory = np.tile(self.initial_memory(), (n, 1))
        else:
            memory = np.array(state, dtype=np.float64).reshape(n, self.memory_size)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape[0] != n:
                raise ValueError(
                    f"episode_start has {starts.shape[0]} entries for {n} observations"
                )
            memory[starts] = self.initial_memory()
        # Row by row: each env's torque from its observation and its own memory (a
        # batch of envs gives each the numbers it would get alone), then the clock and
        # the scaling to actions of every row at once (element-wise, the same bits).
        taus = np.empty((n, self.n_actions))
        for i in range(n):
            taus[i] = self.torque(self.state_from_obs(obs[i]), memory[i])
        memory[:, 0] += self.dt
        actions = np.clip(taus / self.torque_limit, -1.0, 1.0).astype(np.float32)
        return (actions[0] if single else actions), memory

    def __call__(self, observation):
        """The action alone, for a fresh episode's single step (convenience)."""
        return self.predict(observation)[0]
