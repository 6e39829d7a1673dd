"""Model error: the plant a controller meets is not its nominal model.

Named conditions, drawn per episode from a generator that a seeded reset
reseeds (so ``reset(seed=s)`` reproduces the episode bit for bit):

=============  ===========================================================
``nominal``    the nominal model
``mass+20``    every mass and inertia 20 % larger (the plant), the controller
               keeps the nominal model
``mass-20``    20 % smaller
``friction``   viscous 1 % and Coulomb 3 % of the torque limit (per rad/s, per
               joint) added to both joints (Pendubot envs)
``delay``      each action applied one control step late
``noise``      Gaussian noise of 5 % of the torque limit on each applied action
``encoder``    1024 counts/rev encoders, velocities by finite differences
               (Pendubot envs, the lab's sensor)
``randomized`` all at once, random per episode: masses and lengths scaled by
               U(0.8, 1.2) and U(0.9, 1.1), friction U(0, 1) times the above,
               a delay of 0 or 1 step, noise U(0, 5 %), and encoders (Pendubot)
=============  ===========================================================

:func:`make_condition_env` builds an env under a condition. The perturbations
that change the plant go through the env's ``set_plant``; delay and noise act
on the action, :class:`ActionDelay` and :class:`ActionNoise`.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np

from pendubot_gym.checks import (
    action_vector,
    finite_vector,
    nonnegative_integer,
    nonnegative_quantity,
    positive_quantity,
    value_or_range,
)

__all__ = ["CONDITIONS", "ActionDelay", "ActionNoise", "PlantPerturbation", "make_condition_env"]

CONDITIONS = (
    "nominal",
    "mass+20",
    "mass-20",
    "friction",
    "delay",
    "noise",
    "encoder",
    "randomized",
)
#: Friction of the ``friction`` condition, as fractions of the torque limit:
#: viscous (per rad/s) and Coulomb, on each joint.
FRICTION = (0.01, 0.03)
#: Torque noise of the ``noise`` condition (standard deviation / torque limit).
NOISE = 0.05
PENDUBOT_ENVS = ("PendubotSwingUp-v0", "PendubotThrow-v0")
#: The longest delay (steps) :class:`ActionDelay` takes: it queues that many actions.
MAX_DELAY = 100_000


class _Seeded(gym.Wrapper):
    """A wrapper with its own generator, reseeded by ``reset(seed=s)`` (stream ``salt``)."""

    salt = 0
    #: A model-error condition's wrapper, which the native batches draw themselves.
    model_error_wrapper = True

    def __init__(self, env):
        super().__init__(env)
        self._rng = np.random.default_rng()

    def _reseed(self, seed) -> None:
        if seed is not None:
            self._rng = self.generator(seed)

    @classmethod
    def generator(cls, seed) -> np.random.Generator:
        """The wrapper's generator after ``reset(seed=seed)`` (an int; None: fresh entropy)."""
        return np.random.default_rng(None if seed is None else (int(seed), cls.salt))


class PlantPerturbation(_Seeded):
    """At each reset, a plant drawn from the wrapper's generator, set with ``set_plant``
    before the env resets (so its start state is built on the new plant).

    Args:
        env: an env whose unwrapped object has ``set_plant(mass, length, friction)``.
        mass, length: scale ranges ``(low, high)`` (uniform) or fixed numbers.
        friction: ``(b, fc)`` as fractions of the torque limit, scaled by U(0, 1) if
            ``random_friction``.
    """

    salt = 1

    def __init__(self, env, mass=1.0, length=1.0, friction=(0.0, 0.0), random_friction=False):
        super().__init__(env)
        if not hasattr(env.unwrapped, "set_plant"):
            raise ValueError(f"{type(env.unwrapped).__name__} cannot change its plant")
        for name, spec in (("mass", mass), ("length", length)):
            value_or_range(name, spec, lambda n, v: positive_quantity(n, v, "scale factor"))
        for v in finite_vector("friction", friction, 2):
            nonnegative_quantity("friction", float(v), "fractions of the torque limit")
        if not isinstance(random_friction, (bool, np.bool_)):
            raise ValueError(f"random_friction must be true or false, got {random_friction!r}")
        self.mass, self.length = mass, length
        self.friction, self.random_friction = tuple(friction), bool(random_friction)
        self.plant: dict = {}
        self._check_corners()

    def _check_corners(self) -> None:
        """ValueError naming the scales unless the plant at every corner of the ranges
        is one the env accepts (a scale of 1e-261 or 1e155 makes a singular or
        overflowing mass matrix); the env is left with its nominal plant."""
        base = self.env.unwrapped
        limit = base.torque_limit
        friction = (self.friction[0] * limit, self.friction[1] * limit)
        ends = [
            (m, n)
            for m in (self.mass if isinstance(self.mass, (tuple, list)) else (self.mass,))
            for n in (self.length if isinstance(self.length, (tuple, list)) else (self.length,))
        ]
        try:
            for m, n in ends:
                base.set_plant(float(m), float(n), friction)
        except (ValueError, ArithmeticError) as e:
            raise ValueError(
                f"mass={self.mass!r}, length={self.length!r}: the scaled plant is not valid ({e})"
            ) from None
        finally:
            base.set_plant()

    @staticmethod
    def _draw(rng, spec) -> float:
        if isinstance(spec, (tuple, list)):
            return float(rng.uniform(spec[0], spec[1]))
        return float(spec)

    def draw(self, rng: np.random.Generator) -> dict:
        """An episode's plant from ``rng``: ``mass`` and ``length`` scales, and
        ``friction`` ``(b, fc)`` in the torque unit (the native vector env draws each
        of its envs' plants with it too)."""
        mass, length = self._draw(rng, self.mass), self._draw(rng, self.length)
        k = float(rng.uniform()) if self.random_friction else 1.0
        limit = self.env.unwrapped.torque_limit
        friction = (k * self.friction[0] * limit, k * self.friction[1] * limit)
        return {"mass": mass, "length": length, "friction": friction}

    def reset(self, *, seed=None, options=None):
        self._reseed(seed)
        self.plant = self.draw(self._rng)
        self.env.unwrapped.set_plant(**self.plant)
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, dict(info, plant=self.plant)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return obs, r, term, trunc, dict(info, plant=self.plant)


class ActionDelay(_Seeded):
    """Each action reaches the env ``delay`` steps late (zeros first); with a range
    ``(0, k)`` the delay is drawn per episode."""

    salt = 2

    def __init__(self, env, delay=1):
        super().__init__(env)
        value_or_range("delay", delay, lambda n, v: nonnegative_integer(n, v, MAX_DELAY))
        self.delay_spec = delay
        self.delay = 0
        self._queue: deque = deque()

    def draw(self, rng: np.random.Generator) -> int:
        """An episode's delay (steps) from ``rng``."""
        if isinstance(self.delay_spec, (tuple, list)):
            lo, hi = self.delay_spec
            return int(rng.integers(lo, hi + 1))
        return int(self.delay_spec)

    def reset(self, *, seed=None, options=None):
        self._reseed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self.delay = self.draw(self._rng)
        zero = np.zeros(self.action_space.shape, dtype=np.float32)
        self._queue = deque([zero] * self.delay)
        return obs, info

    def step(self, action):
        # The env's own rule, applied now rather than when the action comes due: a
        # ValueError unless finite numbers of the action's size, clipped to [-1, 1]
        # (so 1e39, beyond float32, is 1 as the env makes it, not inf).
        a = action_vector(action, int(np.prod(self.action_space.shape)))
        a = np.clip(a, -1.0, 1.0).reshape(self.action_space.shape)
        self._queue.append(a.astype(np.float32))
        return self.env.step(self._queue.popleft())


class ActionNoise(_Seeded):
    """Gaussian noise of standard deviation ``sigma`` (a fraction of the torque limit, or
    a range drawn per episode) on each action."""

    salt = 3

    def __init__(self, env, sigma=NOISE):
        super().__init__(env)
        value_or_range(
            "sigma", sigma, lambda n, v: nonnegative_quantity(n, v, "fraction of the torque limit")
        )
        self.sigma_spec = sigma
        self.sigma = 0.0

    def draw(self, rng: np.random.Generator) -> float:
        """An episode's noise level (a fraction of the torque limit) from ``rng``."""
        spec = self.sigma_spec
        return float(rng.uniform(*spec)) if isinstance(spec, (tuple, list)) else spec

    def reset(self, *, seed=None, options=None):
        self._reseed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        self.sigma = self.draw(self._rng)
        return obs, info

    def step(self, action):
        a = action_vector(action, int(np.prod(self.action_space.shape)))
        a = a.reshape(self.action_space.shape)
        noise = self._rng.normal(0.0, self.sigma, a.shape) if self.sigma else 0.0
        return self.env.step(np.clip(a + noise, -1.0, 1.0).astype(np.float32))


def make_condition_env(env_id: str, condition: str, **env_kwargs) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)`` under a named condition of :data:`CONDITIONS`.

    The env's ``nominal_params`` (what ``reference_policy`` builds on) stay nominal.
    ValueError for an unknown condition, or one the env does not model (friction and
    encoders exist for the Pendubot envs only).
    """
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; choose one of {', '.join(CONDITIONS)}")
    pendubot = env_id in PENDUBOT_ENVS
    if condition in ("friction", "encoder") and not pendubot:
        raise ValueError(f"condition {condition!r} is modelled for {PENDUBOT_ENVS} only")
    kw = dict(env_kwargs)
    if condition == "encoder" or (condition == "randomized" and pendubot):
        kw["sensor"] = "encoder"
    env = gym.make(env_id, **kw)
    if condition == "mass+20":
        env = PlantPerturbation(env, mass=1.2)
    elif condition == "mass-20":
        env = PlantPerturbation(env, mass=0.8)
    elif condition == "friction":
        env = PlantPerturbation(env, friction=FRICTION)
    elif condition == "delay":
        env = ActionDelay(env, 1)
    elif condition == "noise":
        env = ActionNoise(env, NOISE)
    elif condition == "randomized":
        env = PlantPerturbation(
            env,
            mass=(0.8, 1.2),
            length=(0.9, 1.1),
            friction=FRICTION if pendubot else (0.0, 0.0),
            random_friction=True,
        )
        env = ActionDelay(env, (0, 1))
        env = ActionNoise(env, (0.0, NOISE))
    # Named for the native batches (pendubot_gym.episodes.native_batch): a batch
    # with this condition draws what these wrappers draw.
    env.model_error_condition = condition
    return env
