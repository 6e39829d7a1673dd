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

Batched evaluation: each wrapper has a :meth:`~ResidualAction.vector_form`, the same
wrapper over a native vector env of the env it wraps (:class:`ResidualActionBatch`,
:class:`SwitchResidualBatch`: the reference's memory and the latch per env), so that
:func:`pendubot_gym.episodes.evaluate_policy` plays a residual agent's episodes many
at once, each the one-by-one loop's bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import batch_predictor
from pendubot_gym.wrappers.history import ObservationHistory

__all__ = [
    "GATES",
    "ResidualAction",
    "ResidualActionBatch",
    "SwitchResidual",
    "SwitchResidualBatch",
]

#: Gates of the residual: None (always on), ``"swingup"`` (off while balancing) or
#: ``"balance"`` (on only while balancing).
GATES = (None, "swingup", "balance")


def _finite(action, shape) -> np.ndarray:
    """``action`` as float64 of ``shape``; a ValueError if any entry is not finite."""
    a = np.asarray(action, dtype=np.float64).reshape(shape)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    return a


def _gate_open(reference, gate, memory: np.ndarray) -> np.ndarray:
    """Whether the residual acts on the next step, per memory row (k,) bool: always
    without a gate, else while the reference balances (``gate="balance"``) or while it
    does not (``"swingup"``)."""
    if gate is None:
        return np.ones(memory.shape[0], dtype=bool)
    balancing = np.array([reference.balancing(row) for row in memory], dtype=bool)
    return balancing == (gate == "balance")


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
        return bool(_gate_open(self.reference, self.gate, self._memory[:1])[0])

    @staticmethod
    def applied(base: np.ndarray, residual: np.ndarray, scale: float) -> np.ndarray:
        """The normalised action the env gets: ``clip(base + scale * residual, -1, 1)``
        as float32, of the reference's ``base`` (float32) and the clipped ``residual``
        (float64), one env's (k,) or a batch's (N, k). With a zero residual it is
        ``base`` exactly (float32 -> float64 -> float32 round-trips)."""
        return np.clip(base + scale * residual, -1.0, 1.0).astype(np.float32)

    def vector_form(self) -> tuple[gym.Env, Callable[[VectorEnv], VectorEnv]] | None:
        """How a native vector env plays this env: ``(inner, build)``, ``inner`` the env
        under this wrapper (under its :class:`ObservationHistory`, if it wraps one) and
        ``build(venv)`` this wrapper over ``venv``, a native vector env of ``inner``
        (:class:`ResidualActionBatch`); None if the reference predicts no batch."""
        predict = batch_predictor(self.reference)
        if predict is None:
            return None
        inner, history = self.env, 0
        if type(inner) is ObservationHistory:
            inner, history = inner.env, inner.n
        return inner, lambda venv: ResidualActionBatch(venv, self, predict, history)

    def step(self, action):
        a = np.clip(_finite(action, self.action_space.shape), -1.0, 1.0)
        if not self.gate_open():
            a = np.zeros_like(a)
        base = self._base
        obs, reward, terminated, truncated, info = self.env.step(self.applied(base, a, self.scale))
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

    @staticmethod
    def switched(settings, switch, latched, gate_open):
        """``(opened, latched)`` after a step's switch entry ``switch``: whether the
        residual acts (``switch > open_above`` and not latched) and the latch, closed
        by a step that does not open while the gate is open (with ``latch``), of
        ``settings``' ``open_above`` and ``latch``; one env's bools or a batch's (N,)
        arrays."""
        opened = (switch > settings.open_above) & ~np.asarray(latched)
        if settings.latch:
            latched = latched | (~opened & gate_open)
        return opened, latched

    def vector_form(self) -> tuple[gym.Env, Callable[[VectorEnv], VectorEnv]]:
        """``(inner, build)`` as :meth:`ResidualAction.vector_form`: ``inner`` the
        :class:`ResidualAction` under this wrapper, ``build(venv)`` this wrapper over
        its batch (:class:`SwitchResidualBatch`)."""
        return self.env, lambda venv: SwitchResidualBatch(venv, self)

    def step(self, action):
        a = _finite(action, self.action_space.shape)
        opened, latched = self.switched(self, a[-1], self._latched, self.env.gate_open())
        self._latched, residual = bool(latched), a[:-1]
        obs, reward, terminated, truncated, info = self.env.step(
            residual if opened else np.zeros_like(residual)
        )
        return obs, reward, terminated, truncated, dict(info, latched=self._latched)


def _all_true(n: int) -> np.ndarray:
    """A read-only (n,) mask of every env, for the infos the wrappers add."""
    mask = np.ones(n, dtype=bool)
    mask.flags.writeable = False
    return mask


def _batch_actions(actions, n: int, k: int) -> np.ndarray:
    """The actions as (n, k) float64; a ValueError for another size or a non-finite entry."""
    a = np.asarray(actions, dtype=np.float64)
    if a.size != n * k:
        raise ValueError(f"actions must have shape ({n}, {k}), got {a.shape}")
    a = a.reshape(n, k)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"actions must be finite, got {actions!r}")
    return a


def _reset_mask(options, n: int) -> np.ndarray:
    """The envs a ``reset`` resets: its ``reset_mask`` option, or every env."""
    mask = (options or {}).get("reset_mask")
    return np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)


class ResidualActionBatch(VectorWrapper):
    """:class:`ResidualAction` over a native vector env of the env it wraps: every env's
    action is its residual on the reference's action for its own observation and
    memory; each env's episode is the single wrapped env's, bit for bit.

    Args:
        env: the native vector env of ``wrapper``'s inner env (under its
            :class:`ObservationHistory` if ``history``), with autoreset ``DISABLED``
            (reset the envs that end yourself, ``reset(options={"reset_mask": m})``).
        wrapper: the :class:`ResidualAction` of one env (its reference, scale, gate and
            spaces).
        predict: the reference's batch predictor
            (:func:`pendubot_gym.episodes.batch_predictor`), row ``i`` bit for bit its
            ``predict`` of env ``i``'s observation and memory row.
        history: the length of the :class:`ObservationHistory` between ``wrapper`` and
            the env (0 for none): the observation history is kept here, per env.

    Observations (N, n_obs + k): the (stacked) observation and the reference's
    normalised action; ``info`` gains ``base_action`` (N, k) and ``residual`` (N, k),
    as the single wrapper's.
    """

    def __init__(
        self, env: VectorEnv, wrapper: ResidualAction, predict: Callable, history: int = 0
    ) -> None:
        super().__init__(env)
        if env.metadata.get("autoreset_mode") != AutoresetMode.DISABLED:
            raise ValueError("ResidualActionBatch needs a vector env with autoreset_mode DISABLED")
        n = env.num_envs
        self.reference, self.scale, self.gate = wrapper.reference, wrapper.scale, wrapper.gate
        self._predict = predict
        self.history = int(history)
        self.single_observation_space = wrapper.observation_space
        self.observation_space = batch_space(wrapper.observation_space, n)
        self.single_action_space = wrapper.action_space
        self.action_space = batch_space(wrapper.action_space, n)
        self._k = wrapper.action_space.shape[0]
        self._every = _all_true(n)
        self._base = np.zeros((n, self._k), dtype=np.float32)
        self._memory: np.ndarray | None = None
        self._seen: np.ndarray | None = None  # what the reference sees (N, ...)
        self._obs: np.ndarray | None = None

    def _observe(self, obs, rows: np.ndarray, start: bool) -> None:
        """The envs ``rows``' new observation ``obs`` (N, n): their history, the
        reference's action (a new episode's memory if ``start``) and the observation."""
        obs = np.asarray(obs)
        seen = obs
        if self.history:  # newest first; a new episode repeats its first observation
            if self._seen is None:
                self._seen = np.zeros((obs.shape[0], self.history * obs.shape[1]), obs.dtype)
            d = obs.shape[1]
            if start:
                self._seen[rows] = np.tile(obs[rows], self.history)
            else:
                self._seen[rows, d:] = self._seen[rows, :-d]
                self._seen[rows, :d] = obs[rows]
            seen = self._seen
        memory = None if start or self._memory is None else self._memory[rows]
        starts = np.full(len(rows), start)
        base, memory = self._predict(seen[rows], state=memory, episode_start=starts)
        if memory is not None:  # (a reference without memory returns None)
            memory = np.asarray(memory)
            if self._memory is None:
                self._memory = np.zeros((obs.shape[0], *memory.shape[1:]), memory.dtype)
            self._memory[rows] = memory
        self._base[rows] = np.asarray(base, dtype=np.float32).reshape(len(rows), self._k)
        observation = np.concatenate(
            [np.asarray(seen[rows], dtype=np.float32), self._base[rows]], 1
        )
        if self._obs is None:
            self._obs = np.zeros((obs.shape[0], observation.shape[1]), dtype=np.float32)
        self._obs[rows] = observation

    def gate_open(self) -> np.ndarray:
        """Whether the residual acts on the next step, per env (N,) bool."""
        return _gate_open(self.reference, self.gate, self._memory)

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        rows = np.flatnonzero(_reset_mask(options, self.num_envs))
        self._observe(obs, rows, start=True)
        return self._obs.copy(), info

    def step(self, actions):
        if self._obs is None:
            raise RuntimeError("ResidualActionBatch: call reset() before step()")
        a = np.clip(_batch_actions(actions, self.num_envs, self._k), -1.0, 1.0)
        a[~self.gate_open()] = 0.0
        base = self._base.copy()
        u = ResidualAction.applied(base, a, self.scale)
        obs, rewards, terminated, truncated, info = self.env.step(u)
        info = dict(info, base_action=base, _base_action=self._every)
        info.update(residual=a, _residual=self._every)
        self._observe(obs, np.arange(self.num_envs), start=False)
        return self._obs.copy(), rewards, terminated, truncated, info


class SwitchResidualBatch(VectorWrapper):
    """:class:`SwitchResidual` over a :class:`ResidualActionBatch`: each env's last action
    entry switches its residual, and its latch is its own.

    Args:
        env: the :class:`ResidualActionBatch` of ``wrapper``'s :class:`ResidualAction`.
        wrapper: the :class:`SwitchResidual` of one env (its threshold and latch).

    ``info`` gains ``latched`` (N,) bool.
    """

    def __init__(self, env: ResidualActionBatch, wrapper: SwitchResidual) -> None:
        super().__init__(env)
        n = env.num_envs
        self.open_above, self.latch = wrapper.open_above, wrapper.latch
        self.single_action_space = wrapper.action_space
        self.action_space = batch_space(wrapper.action_space, n)
        self._k = wrapper.action_space.shape[0]
        self._latched = np.zeros(n, dtype=bool)
        self._every = _all_true(n)

    def reset(self, *, seed=None, options=None):
        out = self.env.reset(seed=seed, options=options)
        self._latched[_reset_mask(options, self.num_envs)] = False
        return out

    def step(self, actions):
        a = _batch_actions(actions, self.num_envs, self._k)
        residual = a[:, :-1]
        opened, self._latched = SwitchResidual.switched(
            self, a[:, -1], self._latched, self.env.gate_open()
        )
        obs, rewards, terminated, truncated, info = self.env.step(
            np.where(opened[:, None], residual, 0.0)
        )
        info = dict(info, latched=self._latched.copy(), _latched=self._every)
        return obs, rewards, terminated, truncated, info
