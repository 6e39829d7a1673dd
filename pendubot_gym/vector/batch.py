"""What every native vector env of the package shares: :class:`NativeBatch`.

A native batch is N envs of one registered id under one model-error condition,
stepped by one compiled kernel of its own. Whatever the kernel, the batch has the
same outside, Gymnasium's :class:`~gymnasium.vector.SyncVectorEnv` of N
:func:`~pendubot_gym.wrappers.make_condition_env` envs (``gym.make`` envs): its
arguments and their checks, a template env built from the kwargs (their checks, the
spaces, the condition's wrappers), each env's generators and their seeding, the
condition's draws per env and episode, ``reset`` and its options, ``step`` around
the kernel (the action check, a ``max_episode_steps`` TimeLimit, the autoreset
modes, ``final_obs`` and ``final_info``), the infos' ``_key`` masks, the threads and
the training hook :attr:`NativeBatch.start_sampler`. A batch (``swingup``,
``throw``, ``flip``, ``pivot``) adds its kernel, its episode starts and its infos
through the hooks that :class:`NativeBatch` names.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pendubot_gym.checks import finite_vector, positive_integer
from pendubot_gym.vector.streams import NormalStreams
from pendubot_gym.wrappers import ActionDelay, ActionNoise, PlantPerturbation, make_condition_env

__all__ = ["NativeBatch", "compiled_twice"]


def _wrappers(env) -> dict[type, object]:
    """The wrappers of ``env`` by type, outermost first."""
    found = {}
    while hasattr(env, "env"):
        found.setdefault(type(env), env)
        env = env.env
    return found


def _seeds(seed, n: int) -> list:
    """Each env's seed of ``reset(seed=seed)``, as ``SyncVectorEnv`` gives them: None
    for none, ``seed + i`` for an int, a list of n seeds each; else a ValueError."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (list, tuple)) and len(seed) == n:
        return list(seed)
    raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {seed!r}")


def _option_array(name: str, value, k: int, n: int) -> np.ndarray:
    """A reset option of every env, ``(k,)`` for all or ``(n, k)`` one each, as a
    float64 array; a ValueError naming it unless finite numbers of those shapes."""
    arr = None
    if not isinstance(value, (str, bytes, dict)):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None  # finite_vector names what is wrong
    if arr is not None and arr.ndim == 2:
        if arr.shape != (n, k) or not np.all(np.isfinite(arr)):
            raise ValueError(
                f'options["{name}"] must be {k} finite numbers or ({n}, {k}), got shape {arr.shape}'
            )
        return arr
    return finite_vector(f'options["{name}"]', value, k)


def compiled_twice(impl):
    """A batch kernel ``impl`` (its envs in a ``numba.prange`` loop) compiled twice:
    serial, and with the loop over numba's threads (``parallel=True``), for
    :meth:`NativeBatch._run`."""
    return numba.njit(impl), numba.njit(parallel=True)(impl)


def _read_only(mask: np.ndarray) -> np.ndarray:
    """``mask`` as a read-only array of its own (a copy)."""
    mask = mask.copy()
    mask.flags.writeable = False
    return mask


class NativeBatch(VectorEnv):
    """``num_envs`` envs of ``ID`` under one condition, stepped together in compiled code:
    the part every native batch shares, Gymnasium's ``SyncVectorEnv`` of N ``gym.make``
    envs (under :func:`~pendubot_gym.wrappers.make_condition_env`) as its rule.

    Args:
        num_envs: the number of envs N, a positive integer.
        autoreset_mode: Gymnasium's :class:`~gymnasium.vector.AutoresetMode` (or its
            value): ``NEXT_STEP`` (default; the step after an episode's end resets that
            env, its action ignored, reward 0), ``SAME_STEP`` (the ending step resets it
            and returns the start's observation and info, the last observation in
            ``info["final_obs"]`` and the last info in ``info["final_info"]``) or
            ``DISABLED`` (reset envs yourself, ``reset(options={"reset_mask": m})``; a
            step after a termination that was not reset is a RuntimeError, a truncated
            env steps on as the single env does).
        condition: a model-error condition of :data:`pendubot_gym.wrappers.CONDITIONS`
            that the env models (default ``"nominal"``), each env drawing its own plant,
            delay and noise level per episode from its own generators: the batch of N
            :func:`~pendubot_gym.wrappers.make_condition_env` envs.
        num_threads: the threads that step the batch, 1 (default: the calling thread)
            up to numba's ``NUMBA_NUM_THREADS``; a batch of at most 64 envs steps on the
            calling thread. How a batch splits its envs is its own (its docstring); the
            numbers are the same bit for bit whatever the count.
        **kwargs: the single env's (checked by building one, the template), for every
            env of the batch, but ``render_mode`` (the batch does not render: render a
            single env); ``max_episode_steps`` as ``gym.make``'s (``gym.make_vec``
            passes the spec's, None): a TimeLimit, each episode truncated after that
            many steps.

    Seeding: ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list seeds each, None
    leaves an env's generators going on), its condition's generators too, as
    ``SyncVectorEnv`` does; with a ``reset_mask``, only the masked envs.

    Options of ``reset``: ``"state"``, a start state of the single env's for every env
    ((S,)) or for each ((N, S)); the batch's own start options (the single env's, read
    only without a state, as the single env reads them); ``"reset_mask"`` (N,) bool, the
    envs to reset (at least one; some but not all only with autoreset ``DISABLED`` and
    after a reset of every env). Bad options are a ValueError naming them.

    Infos: a dict of arrays over the envs, each key's mask ``_key``, after every reset
    and step: the single env's keys (a number's None as NaN, its dict ``plant`` as
    ``plant_mass``, ``plant_length`` and ``plant_friction`` under a condition that
    changes the plant). The values are the batch's copies; the masks are read only, one
    array shared by the keys of one mask (a key that the single env gives only at some
    steps has its own). ``final_info`` holds copies of the ending step's arrays, masked
    to the envs that ended (read-only masks too).

    Training hook: :attr:`start_sampler`, where episodes start (see there); the batch
    counts its ``step()`` calls in :attr:`steps_taken` for it.

    A subclass sets ``ID`` (and :attr:`_start_options`, its reset options besides the
    state) and defines :meth:`_setup` (its constants and arrays, ``states`` (N, S)
    among them), :meth:`_set_plant`, :meth:`_own_starts` (or ``_start_state`` and
    ``_start_noise``), :meth:`_begin`, :meth:`_advance`, :meth:`_info_arrays` and
    :meth:`_ended`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    #: The env id of the batch's envs.
    ID = ""
    #: The batch's reset options besides ``"state"``, with their lengths.
    _start_options: dict[str, int] = {}
    #: A batch of at most this many envs steps on the calling thread.
    _serial_envs = 64

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        condition: str = "nominal",
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            choices = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(
                f"autoreset_mode must be one of {choices}, got {autoreset_mode!r}"
            ) from None
        most = numba.config.NUMBA_NUM_THREADS
        if (
            isinstance(num_threads, bool)
            or not isinstance(num_threads, (int, np.integer))
            or not 1 <= num_threads <= most
        ):
            raise ValueError(
                f"num_threads must be an integer from 1 to {most} (numba's threads), "
                f"got {num_threads!r}"
            )
        #: Threads the kernel runs on (1: the calling thread).
        self.num_threads = int(num_threads)
        limit = kwargs.pop("max_episode_steps", None)
        #: The TimeLimit's steps per episode (``max_episode_steps``), None for none.
        self.max_episode_steps = (
            None if limit is None else positive_integer("max_episode_steps", limit)
        )
        if kwargs.get("render_mode") is not None:
            raise ValueError(
                "render_mode: the native vector env does not render; render a single env"
            )
        #: One env under the condition, built from the kwargs: their checks, the
        #: constants, the spaces and the condition's wrappers (what each env draws).
        self.template = make_condition_env(self.ID, condition, **kwargs)
        self.condition = condition
        wrappers = _wrappers(self.template)
        self._plant = wrappers.get(PlantPerturbation)
        self._delayer = wrappers.get(ActionDelay)
        self._noiser = wrappers.get(ActionNoise)
        t = self.template.unwrapped
        self.num_envs = n = int(num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.single_observation_space = t.observation_space
        self.single_action_space = t.action_space
        self.observation_space = batch_space(t.observation_space, n)
        self.action_space = batch_space(t.action_space, n)
        self._n_act = t.action_space.shape[0]
        self._obs = np.zeros((n, *t.observation_space.shape), dtype=np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._elapsed = np.zeros(n, dtype=np.int64)  # the TimeLimit's count
        #: The mask of every env, read only (shared by the infos of every step).
        self._every = np.ones(n, dtype=bool)
        self._every.flags.writeable = False
        # The condition's draws per episode: each env's plant (as the single env's
        # info["plant"]), delay (steps) and noise level, and per step the action noise
        # of each action entry (N,) and the delays' rings (N, D) float32 per entry.
        self._plants = {
            "plant_mass": np.ones(n),
            "plant_length": np.ones(n),
            "plant_friction": np.zeros((n, 2)),
        }
        self._delay = np.zeros(n, dtype=np.int64)
        longest = 0
        if self._delayer is not None:
            spec = self._delayer.delay_spec
            longest = int(max(spec) if isinstance(spec, (tuple, list)) else spec)
        self._queue = np.zeros((self._n_act, n, max(longest, 1)), dtype=np.float32)
        self._queue_k = np.zeros((self._n_act, n), dtype=np.int64)
        self._sigma = np.zeros(n)
        self._noise = np.zeros((self._n_act, n))
        # Each env's generators: the env's own (start states, per-step normals) and its
        # condition's (plants, delays, action noise), as the single env's wrappers hold.
        self._env_rng = NormalStreams(n)
        self._noise_rng = NormalStreams(n)
        self._plant_rng: list = [None] * n
        self._delay_rng: list = [None] * n
        self._needs_reset = True
        #: The ``step()`` calls since construction (what a start sampler counts by).
        self.steps_taken = 0
        #: A hook for where episodes start (training's start distributions,
        #: :class:`train.shaping.BatchStarts`), None for the env's own start: an object
        #: with ``seed(seeds)`` (each env's seed of a ``reset(seed=...)``, None for an
        #: env not seeded) and ``__call__(indices, steps_taken)``, the starts (k, S) of
        #: the envs ``indices`` (k,) starting without a state option (S the length of
        #: the env's ``info["state"]``), a row of NaN for the env's own start.
        self.start_sampler = None
        self._setup(t)

    # --- hooks -----------------------------------------------------------------------
    def _setup(self, t) -> None:
        """The batch's constants and arrays from the template's env ``t`` (the single
        env, unwrapped): ``states`` (N, S) among them."""
        raise NotImplementedError

    def _set_plant(self, i: int, plant: dict) -> None:
        """Env ``i``'s plant for its new episode: ``plant`` the condition's draw
        (:meth:`~pendubot_gym.wrappers.PlantPerturbation.draw`)."""
        raise NotImplementedError

    def _own_starts(self, idx: np.ndarray, **options) -> None:
        """The envs ``idx``' start states into ``states``, as each single env starts
        without a state option (``options``: the batch's other start options, None if
        not given). Here: ``_start_state`` (S,) plus uniform noise in
        ``+-_start_noise``, each env's from its generator."""
        size = self.states.shape[1]
        width, env_rng = self._start_noise, self._env_rng
        noise = np.empty((len(idx), size))
        for j, i in enumerate(idx.tolist()):
            noise[j] = env_rng.sync(i).uniform(-width, width, size)
        self.states[idx] = self._start_state + noise

    def _begin(self, mask: np.ndarray) -> None:
        """The start of an episode in the envs of ``mask`` (N,), their states, plants
        and the condition's draws set: the kernel's counters and rings, ``_obs`` and
        what the infos read."""
        raise NotImplementedError

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """One step of the ``active`` envs (N,) bool by the kernel, ``actions`` (N, k)
        float64 (finite; the condition's noise in ``_noise``): ``_obs``,
        ``_rewards``, ``_terminated``, ``_truncated`` and what the infos read."""
        raise NotImplementedError

    def _info_arrays(self) -> dict[str, np.ndarray]:
        """The single env's info keys (but the plant's), each an array over the envs
        (copies)."""
        raise NotImplementedError

    #: A method ``(mask) -> dict``: the read-only masks of the info keys that the
    #: single env gives at some steps only (within ``mask``); None for none.
    _narrow_masks = None

    def _ended(self, i: int) -> str:
        """Why env ``i`` terminated, for an error message."""
        raise NotImplementedError

    # --- seeding and starts ----------------------------------------------------------
    def _seed(self, seeds: list, mask: np.ndarray) -> None:
        """The generators of the envs of ``mask``, as the single env's
        ``reset(seed=...)`` and its condition's wrappers make them from each env's seed
        ``seeds[i]`` (SyncVectorEnv reseeds the envs a ``reset_mask`` resets only); an
        unseeded env that has none gets fresh entropy. The start sampler is given the
        seeds too (None for an env not in ``mask``)."""
        seeds = list(seeds)
        for i in range(self.num_envs):
            s = seeds[i]
            if not mask[i]:
                seeds[i] = None
            elif s is not None or self._env_rng.rngs[i] is None:  # else: generators go on
                self._env_rng.set(i, seeding.np_random(s)[0])
                self._noise_rng.set(i, ActionNoise.generator(s))
                self._plant_rng[i] = PlantPerturbation.generator(s)
                self._delay_rng[i] = ActionDelay.generator(s)
        if self.start_sampler is not None:
            self.start_sampler.seed(seeds)

    def _start(self, mask: np.ndarray, state=None, **options) -> None:
        """Start a new episode in every env of ``mask`` (N,): its condition's draws (its
        plant first, which its start may be built on; its delay and noise level), then
        its state: ``state`` ((S,) or (N, S)), else the start sampler's, else the env's
        own (:meth:`_own_starts`, with the other start ``options``); then :meth:`_begin`.
        A start that fails (a start sampler's error) leaves the batch to a reset of
        every env."""
        try:
            self._start_envs(mask, state, **options)
        except BaseException:
            self._needs_reset = True
            raise

    def _start_envs(self, mask: np.ndarray, state, **options) -> None:
        idx = np.flatnonzero(mask)
        if self._plant is not None:
            for i in idx.tolist():
                plant = self._plant.draw(self._plant_rng[i])
                self._plants["plant_mass"][i] = plant["mass"]
                self._plants["plant_length"][i] = plant["length"]
                self._plants["plant_friction"][i] = plant["friction"]
                self._set_plant(i, plant)
        if state is not None:
            self.states[idx] = state if state.ndim == 1 else state[idx]
        else:
            own = idx if self.start_sampler is None else self._sampled_starts(idx)
            if own.size:
                self._own_starts(own, **options)
        if self._delayer is not None:  # (the rings are written only under a delay)
            for i in idx.tolist():
                self._delay[i] = self._delayer.draw(self._delay_rng[i])
            self._queue[:, idx] = 0.0
            self._queue_k[:, idx] = 0
        if self._noiser is not None:
            for i in idx.tolist():
                self._sigma[i] = self._noiser.draw(self._noise_rng.sync(i))
        if self.max_episode_steps is not None:
            self._elapsed[idx] = 0
        self._begin(mask)

    def _sampled_starts(self, idx: np.ndarray) -> np.ndarray:
        """The start sampler's starts of the envs ``idx`` into ``states``; returns the
        envs (of ``idx``) that take their own start (a row of NaN)."""
        size = self.states.shape[1]
        drawn = np.asarray(self.start_sampler(idx, self.steps_taken), dtype=np.float64)
        if drawn.shape != (len(idx), size):
            raise ValueError(
                f"start_sampler must give starts of shape ({len(idx)}, {size}), got {drawn.shape}"
            )
        own = np.isnan(drawn).all(axis=1)
        if not np.isfinite(drawn[~own]).all():
            raise ValueError(
                "start_sampler's starts must be finite (a row of NaN: the env's own start)"
            )
        self.states[idx[~own]] = drawn[~own]
        return idx[own]

    def _reset_options(self, options: dict | None):
        """``(state, others, reset_mask)`` of the reset options: ``state`` (S,) or
        (N, S) float64 or None; ``others`` the batch's other start options (each (k,)
        or (N, k), or None; read only without a state); the mask (N,) bool with at least
        one True, or None. A ValueError naming what is wrong."""
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {options!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        names = ("state", *self._start_options)
        unknown = set(options) - set(names)
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(map(str, unknown))}; supported: "
                + ", ".join(repr(k) for k in (*names, "reset_mask"))
            )
        n = self.num_envs
        state = options.get("state")
        others = dict.fromkeys(self._start_options)
        if state is not None:
            state = _option_array("state", state, self.states.shape[1], n)
        else:  # the single env reads them only without a state
            for name, k in self._start_options.items():
                if options.get(name) is not None:
                    others[name] = _option_array(name, options[name], k, n)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (n,) or not mask.any():
                raise ValueError(
                    f'options["reset_mask"] must be a bool array of shape ({n},) with at '
                    f"least one True, got {mask!r}"
                )
        return state, others, mask

    # --- the VectorEnv API -----------------------------------------------------------
    def reset(self, *, seed=None, options: dict | None = None):
        state, others, mask = self._reset_options(options)
        if mask is not None and not mask.all():
            if self.autoreset_mode != AutoresetMode.DISABLED:
                raise ValueError(
                    'options["reset_mask"] resets some envs only with autoreset_mode DISABLED'
                )
            if self._needs_reset:
                raise ValueError(
                    'options["reset_mask"] resets some envs only after a reset of every env '
                    "(the batch has not been reset, or a step failed)"
                )
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        self._seed(_seeds(seed, self.num_envs), mask)
        self._start(mask, state, **others)
        self._autoreset[mask] = False
        self._rewards[mask] = 0.0
        self._terminated[mask] = self._truncated[mask] = False
        self._needs_reset = False
        return self._obs.copy(), self._info(mask)

    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}: call reset() before step()")
        a = self._actions(actions)
        self.steps_taken += 1
        active = ~self._autoreset
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._terminated.any():
            i = int(np.flatnonzero(self._terminated)[0])
            raise RuntimeError(
                f"{type(self).__name__}: step() after env {i} terminated ({self._ended(i)}) "
                'with autoreset_mode DISABLED; reset it: reset(options={"reset_mask": mask})'
            )
        if self._noiser is not None:  # one normal per action entry, in the entries' order
            noisy = active & (self._sigma != 0.0)
            for c in range(self._n_act):
                # numpy's normal(0, sigma) is 0.0 + sigma z (a -0.0 is +0.0)
                self._noise[c] = self._noise_rng.take(noisy) * self._sigma + 0.0
        self._advance(a, active)
        if self.max_episode_steps is not None:  # the TimeLimit
            self._elapsed += 1
            self._truncated |= self._elapsed >= self.max_episode_steps
        if mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            restart = self._autoreset
            self._start(restart)
            self._rewards[restart] = 0.0
            self._terminated[restart] = self._truncated[restart] = False
        done = self._terminated | self._truncated
        rewards = self._rewards.copy()
        terminated, truncated = self._terminated.copy(), self._truncated.copy()
        infos = self._info(self._every)
        obs = self._obs.copy()
        if mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            ended = _read_only(done)
            final_info = self._final_info(infos, ended)
            self._start(done)
            self._terminated[done] = self._truncated[done] = False  # new episodes
            obs = self._obs.copy()
            infos = self._info(self._every)  # the ended envs' are their starts'
            infos["final_obs"], infos["_final_obs"] = final_obs, ended
            infos["final_info"], infos["_final_info"] = final_info, ended
        if mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, terminated, truncated, infos

    def _actions(self, actions) -> np.ndarray:
        """The actions as (N, k) float64 (a (N,) array too when k is 1), a ValueError for
        another shape, a non-number or a non-finite entry."""
        n, k = self.num_envs, self._n_act
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"actions must be numbers of shape ({n}, {k}), got {actions!r}"
            ) from None
        if a.shape != (n, k) and not (k == 1 and a.shape == (n,)):
            raise ValueError(f"actions must have shape ({n}, {k}), got {a.shape}")
        a = a.reshape(n, k)
        # A finite sum says every action is finite (an overflow of large ones is checked)
        if not math.isfinite(a.sum()) and not np.isfinite(a).all():
            raise ValueError(f"actions must be finite, got {actions!r}")
        return np.ascontiguousarray(a)

    def _run(self, serial, threaded, args: tuple) -> None:
        """The kernel on ``args``: ``serial`` on the calling thread (one thread, or a
        batch of at most :attr:`_serial_envs` envs), else ``threaded`` (the same kernel
        compiled with ``prange``) on ``num_threads`` of numba's threads (the caller's
        thread count kept)."""
        if self.num_threads == 1 or self.num_envs <= self._serial_envs:
            serial(*args)
            return
        threads = numba.get_num_threads()
        numba.set_num_threads(self.num_threads)
        try:
            threaded(*args)
        finally:
            numba.set_num_threads(threads)

    # --- infos -----------------------------------------------------------------------
    def _info(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The infos of every env (:meth:`_info_arrays` and the plants), masked ``mask``
        (one read-only array) but for the :meth:`_narrow_masks` keys."""
        info = self._info_arrays()
        if self._plant is not None:
            info.update({k: v.copy() for k, v in self._plants.items()})
        if mask is not self._every:
            mask = _read_only(mask)
        if self._narrow_masks is None:
            for key in list(info):
                info[f"_{key}"] = mask
        else:
            narrow = self._narrow_masks(mask)
            for key in list(info):
                info[f"_{key}"] = narrow.get(key, mask)
        return info

    def _final_info(self, infos: dict, ended: np.ndarray) -> dict[str, np.ndarray]:
        """``final_info`` of a step's ``infos``: copies of its arrays, each key's mask
        its mask in ``infos`` within ``ended`` (read only, one array per mask: ``ended``
        itself for the keys of every env)."""
        out, masks = {}, {id(self._every): ended}
        for key, value in infos.items():
            if key.startswith("_"):
                continue
            mask = infos[f"_{key}"]
            final = masks.get(id(mask))
            if final is None:
                final = masks[id(mask)] = _read_only(mask & ended)
            out[key] = np.array(value, copy=True)
            out[f"_{key}"] = final
        return out

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._every.flags.writeable = False  # (a pickle's arrays come back writeable)
