"""SpringAcrobotBalance-v0 and ThreeLinkBalance-v0 as native Gymnasium vector envs: N
chains on their pivots advanced in one compiled call.

``gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds :class:`SpringAcrobotBalanceVectorEnv` or :class:`ThreeLinkBalanceVectorEnv`
(both :class:`PivotBalanceVectorEnv`, as the single envs are both
:class:`~pendubot_gym.envs.pivot.PivotBalanceEnv`). One numba kernel
(:func:`_step_batch`) steps every env as
:meth:`~pendubot_gym.envs.pivot.PivotBalanceEnv.step` does: the condition's action
path (the swing-up batch's :func:`~pendubot_gym.vector.swingup._action`, per action
entry), the RK4 substeps of the chain (the single env's own integrator,
:func:`pendubot_gym.sim.rk4_integrator` on
:func:`pendubot_gym.models.chain_kernel.state_derivative`, on each env's plant), the
divergence check and clamp, the fall (the spring arm: an angle beyond ``q^e +- pi``;
the three links: the centre of mass below the pivot or link 1 below the horizontal),
the reward (the knee-bend cost while the three links bend, the quadratic one
otherwise), the truncation, the observation and the info's error, momentum and
success. A vector env of N and N single envs seeded alike give the same numbers bit
for bit (``tests/test_vector_pivot.py``). Python runs only per episode: each env's
condition draws (plant, delay, noise level) and start state, from its own generators
as the single env and its wrappers draw them.

The knee bends' hip reference is the single env's
(:meth:`~pendubot_gym.envs.pivot.ThreeLinkBalanceEnv.reference`), tabulated per step
count once (its value, rate and whether the body bends at ``t = s dt``), so the
kernel looks it up. The chain kernel is scalar (libm's sin and cos, a Cholesky
solve per evaluation), so the envs go one at a time, not in vectorised chunks;
``num_threads`` spreads them over threads. What a native batch needs whatever its
kernel (its arguments, the condition's generators and their seeding, ``reset``, the
autoreset modes) is :class:`_NativeBatch`.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pendubot_gym.checks import finite_vector
from pendubot_gym.envs import pivot as pv
from pendubot_gym.models import chain_kernel, chains
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector.streams import NormalStreams
from pendubot_gym.vector.swingup import _action, _masked, _stopped, _wrappers
from pendubot_gym.wrappers import ActionDelay, ActionNoise, PlantPerturbation, make_condition_env

__all__ = ["PivotBalanceVectorEnv", "SpringAcrobotBalanceVectorEnv", "ThreeLinkBalanceVectorEnv"]

#: The single envs' integrator (one compiled kernel per model: the very same function).
_INTEGRATE = rk4_integrator(chain_kernel.state_derivative)
#: The fall rules: an angle beyond q^e +- pi (the spring arm), the centre of mass below
#: a height or link 1 out of (0, pi) (the three links).
_ANGLE_FALL, _BODY_FALL = 0, 1
#: A batch of at most this many envs steps on the calling thread whatever num_threads.
_SERIAL_ENVS = 64


@numba.njit
def _max_error(x, q_e):  # pragma: no cover - compiled
    """``max_i |q_i - q^e_i|`` (rad) of the state ``x``: the single env's ``error``."""
    err = abs(x[0] - q_e[0])
    for j in range(1, q_e.shape[0]):
        err = max(err, abs(x[j] - q_e[j]))
    return err


@numba.njit
def _report(i, x, p, q_e, failed, s, ref, obs, error, momentum, success, reference):
    """Env ``i``'s observation and per-step infos at step count ``s``, as the single
    env's ``_obs`` and ``_info`` give them: ``obs[i]`` (float32) the state ``x`` (2 n,)
    clipped to +-2 pi (angles) and +-MAX_SPEED (speeds), then, if ``obs`` has the two
    columns, the hip reference and its rate from ``ref`` (rows (r, dr, bending) per
    step count, zero beyond); ``error`` (rad), ``momentum`` (kg m^2/s, of the plant
    ``p``), ``success`` (not ``failed``, every angle within SUCCESS_ANGLE of ``q_e``
    and every speed below SUCCESS_SPEED) and ``reference`` (rad)."""
    n = q_e.shape[0]
    err = _max_error(x, q_e)
    fast = 0.0
    for j in range(n, 2 * n):
        fast = max(fast, abs(x[j]))
    error[i] = err
    success[i] = not failed and err < pv.SUCCESS_ANGLE and fast < pv.SUCCESS_SPEED
    momentum[i] = chain_kernel.momentum(x, p)
    for j in range(2 * n):
        hi = 2.0 * math.pi if j < n else pv.MAX_SPEED
        obs[i, j] = min(max(x[j], -hi), hi)
    r = dr = 0.0
    if s < ref.shape[0]:
        r, dr = ref[s, 0], ref[s, 1]
    reference[i] = r
    if obs.shape[1] > 2 * n:
        obs[i, 2 * n] = r
        obs[i, 2 * n + 1] = dr


def _step_batch_impl(
    X, P, actions, active, h, n_sub, limit, q_e, max_steps, rule, fall_height, ref, two,
    steps, torque, obs, rewards, terminated, truncated, fallen, diverged, error, momentum,
    success, reference, work,
    noise_on, noise, delay_on, delay, queue, queue_k,
):  # pragma: no cover - compiled  # fmt: skip
    """Advance every env ``i`` with ``active[i]`` by one control period.

    ``X`` (N, 2 n) states (rad, rad/s), stepped in place; ``P`` (N, 5 + 2 n) each env's
    plant (:attr:`~pendubot_gym.models.chains.ChainParams.vector`); ``actions`` (N, k)
    normalised torques (float64, finite, k = n - 1); ``h`` the RK4 step (s) and
    ``n_sub`` the substeps per period; ``limit`` the torque limit (N m); ``q_e`` (n,)
    the equilibrium; ``max_steps`` the episode's steps; ``rule`` the fall rule
    (:data:`_ANGLE_FALL`, :data:`_BODY_FALL` with ``fall_height`` (m)); ``ref`` the
    hip reference per step count (rows (r, dr, 1.0 while bending), zero beyond its
    rows; the knee-bend cost while bending); ``two`` = 2.0, the exponent of the
    knee-bend cost's ``(x_c / 0.1) ** 2``, an argument so that LLVM keeps libm's pow
    (the single env's Python ``** 2``, which is not always ``x * x``) rather than
    folding it into a product. Updates ``steps`` and ``torque`` (N, k) (N m) and
    writes ``obs``, ``rewards``, ``terminated`` (= ``fallen``), ``truncated``,
    ``diverged`` and :func:`_report`'s ``error``, ``momentum``, ``success`` and
    ``reference`` (N,). The condition's action path per action entry ``c``
    (:func:`~pendubot_gym.vector.swingup._action`: ``noise[c]`` (N,) this step's,
    ``delay`` (N,) steps with the rings ``queue[c]`` (N, D) float32 and their counters
    ``queue_k[c]``). ``work`` (N, 5, 2 n) is the integrator's scratch, per env (the
    envs run on any thread). The single env's ``step``, term for term. Compiled twice:
    serial, and with the envs over threads (``prange``).
    """
    speed = pv.MAX_SPEED
    n = q_e.shape[0]
    k = torque.shape[1]
    for e in numba.prange(X.shape[0]):
        i = np.int64(e)  # (prange's index is unsigned: the callees' types as serial)
        if not active[i]:
            continue
        x, p = X[i], P[i]
        aa = 0.0  # a @ a, the clipped action's square, in numpy's order
        for c in range(k):
            if noise_on or delay_on:  # the condition's action path
                a = _action(
                    i, actions[i, c], noise_on, noise[c], delay_on, delay, queue[c], queue_k[c]
                )
            else:  # (its clip alone, without the views of its arrays)
                a = min(max(actions[i, c], -1.0), 1.0)
            torque[i, c] = a * limit
            aa += a * a
        _INTEGRATE(x, torque[i], p, h, n_sub, work[i])
        steps[i] += 1
        s = steps[i]
        ok = True
        for j in range(2 * n):
            ok = ok and math.isfinite(x[j]) and (j < n or abs(x[j]) <= speed)
        if not ok:  # NaN 0, +-inf +-speed, the speeds clipped: a finite state
            for j in range(2 * n):
                v = _stopped(x[j], speed)
                x[j] = v if j < n else min(max(v, -speed), speed)
        cx = cy = 0.0
        if rule == _BODY_FALL:
            cx, cy = chain_kernel.center_of_mass(x, p)
            fell = cy < fall_height or not 0.0 < x[0] < math.pi
        else:
            fell = _max_error(x, q_e) > math.pi
        failed = not ok or fell
        if s < ref.shape[0] and ref[s, 2] != 0.0:  # the knee bends' cost
            e2 = x[2] - q_e[2] - ref[s, 0]
            dd = 0.0
            for j in range(n, 2 * n):
                dd += 0.01 * x[j] * x[j]
            cost = e2 * e2 + (cx / 0.1) ** two + dd
        else:
            s1 = 0.0
            for j in range(n):
                d = x[j] - q_e[j]
                s1 += d * d
            s2 = 0.0
            for j in range(n, 2 * n):
                s2 += x[j] * x[j]
            cost = s1 + 0.01 * s2
        rewards[i] = math.exp(-cost) - 0.01 * aa - (10.0 if failed else 0.0)
        terminated[i] = fallen[i] = failed
        diverged[i] = not ok
        truncated[i] = not failed and s >= max_steps
        _report(i, x, p, q_e, failed, s, ref, obs, error, momentum, success, reference)


_step_batch = numba.njit(_step_batch_impl)
_step_batch_threads = numba.njit(parallel=True)(_step_batch_impl)


@numba.njit
def _start_batch(
    X, P, mask, q_e, ref, steps, torque, obs, fallen, diverged, error, momentum, success,
    reference, queue, queue_k,
):  # pragma: no cover - compiled  # fmt: skip
    """The start of an episode for every env ``i`` with ``mask[i]`` (its state set in
    ``X`` and its plant in ``P`` already): the step count, the torque, the rings of the
    delays, and :func:`_report` at step 0 (not failed)."""
    for i in range(X.shape[0]):
        if not mask[i]:
            continue
        steps[i] = 0
        torque[i, :] = 0.0
        queue[:, i, :] = 0.0
        queue_k[:, i] = 0
        fallen[i] = diverged[i] = False
        # (the step's argument types, not literals: _report compiled once)
        s, failed = steps[i], fallen[i]
        _report(i, X[i], P[i], q_e, failed, s, ref, obs, error, momentum, success, reference)


def _action_array(actions, n: int, k: int) -> np.ndarray:
    """``actions`` as (n, k) float64 (a (n,) one too when k is 1); a ValueError for
    another shape, a non-number or a non-finite entry."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"actions must be numbers of shape ({n}, {k}), got {actions!r}") from None
    if a.shape != (n, k) and not (k == 1 and a.shape == (n,)):
        raise ValueError(f"actions must have shape ({n}, {k}), got {a.shape}")
    a = a.reshape(n, k)
    # A finite sum says every action is finite (an overflow of large ones is checked)
    if not math.isfinite(a.sum()) and not np.isfinite(a).all():
        raise ValueError(f"actions must be finite, got {actions!r}")
    return np.ascontiguousarray(a)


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


def _reset_options(options, n: int, size: int):
    """The options of a batch's ``reset``: ``state`` as (size,) or (n, size) float64 (None
    if not given) and ``reset_mask`` (n,) bool with at least one True (None if not
    given); a ValueError naming what is wrong."""
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict, got {options!r}")
    options = dict(options or {})
    mask = options.pop("reset_mask", None)
    unknown = set(options) - {"state"}
    if unknown:
        raise ValueError(
            f"unknown reset option(s) {sorted(map(str, unknown))}; supported: 'state', 'reset_mask'"
        )
    state = options.get("state")
    if state is not None:
        try:
            arr = np.asarray(state, dtype=np.float64)
        except (TypeError, ValueError):
            arr = None  # finite_vector names what is wrong
        if arr is not None and arr.ndim == 2:
            if arr.shape != (n, size) or not np.all(np.isfinite(arr)):
                raise ValueError(
                    f'options["state"] must be {size} finite numbers or ({n}, {size}), '
                    f"got shape {arr.shape}"
                )
            state = arr
        else:
            state = finite_vector('options["state"]', state, size)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.dtype != np.bool_ or mask.shape != (n,) or not mask.any():
            raise ValueError(
                f'options["reset_mask"] must be a bool array of shape ({n},) with at least '
                f"one True, got {mask!r}"
            )
    return state, mask


class _NativeBatch(VectorEnv):
    """What a native batch of the env ``ID`` shares, whatever its kernel: the batch's
    arguments and its template env (the kwargs' checks, the spaces, the condition's
    wrappers), each env's generators and their seeding, ``reset``, and ``step`` around
    the kernel (the action's checks, the autoreset modes, ``final_obs`` and
    ``final_info``).

    A subclass sets ``ID`` and, after this ``__init__``, ``_state_size`` (the length
    of ``options["state"]``) and its arrays; it defines ``_start(mask, state)`` (the
    start of an episode in the envs of ``mask``: the condition's draws from the
    generators, the state, ``_obs`` and the infos), ``_advance(actions, active)`` (the
    step of the ``active`` envs: ``_obs``, ``_rewards``, ``_terminated``,
    ``_truncated``), ``_info(mask)`` (the infos, through :meth:`_with_masks`) and
    ``_ended(i)`` (why env ``i`` terminated).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}
    ID = ""

    def __init__(
        self,
        num_envs: int,
        autoreset_mode: AutoresetMode | str,
        condition: str,
        num_threads: int,
        kwargs: dict,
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
        #: Threads the kernel runs on (1: the calling thread; more: numba's ``prange``).
        self.num_threads = int(num_threads)
        kwargs = dict(kwargs)
        kwargs.pop("max_episode_steps", None)  # gym.make_vec passes the spec's (none)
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
        self._obs = np.zeros((n,) + t.observation_space.shape, dtype=np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        #: The mask of every env, read only (shared by the infos of every step).
        self._every = np.ones(n, dtype=bool)
        self._every.flags.writeable = False
        # Each env's generators: the env's own (start states, per-step normals) and its
        # condition's (plants, delays, action noise), as the single env's wrappers hold.
        self._env_rng = NormalStreams(n)
        self._noise_rng = NormalStreams(n)
        self._plant_rng: list = [None] * n
        self._delay_rng: list = [None] * n
        self._needs_reset = True

    def _seed(self, seed, mask: np.ndarray) -> list:
        """The generators of the envs of ``mask``, as the single env's
        ``reset(seed=...)`` and its condition's wrappers make them (SyncVectorEnv
        reseeds the envs a ``reset_mask`` resets only). Returns each env's seed (None
        for an env not in ``mask``)."""
        seeds = _seeds(seed, self.num_envs)
        for i in range(self.num_envs):
            s = seeds[i]
            if not mask[i]:
                seeds[i] = None
            elif s is not None or self._env_rng.rngs[i] is None:  # else: generators go on
                self._env_rng.set(i, seeding.np_random(s)[0])
                self._noise_rng.set(i, ActionNoise.generator(s))
                self._plant_rng[i] = PlantPerturbation.generator(s)
                self._delay_rng[i] = ActionDelay.generator(s)
        return seeds

    def reset(self, *, seed=None, options: dict | None = None):
        state, mask = _reset_options(options, self.num_envs, self._state_size)
        if mask is not None and self.autoreset_mode != AutoresetMode.DISABLED and not mask.all():
            raise ValueError(
                'options["reset_mask"] resets some envs only with autoreset_mode DISABLED'
            )
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        self._seed(seed, mask)
        self._start(mask, state)
        self._autoreset[mask] = False
        self._terminated[mask] = self._truncated[mask] = False
        self._needs_reset = False
        return self._obs.copy(), self._info(mask)

    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}: call reset() before step()")
        a = _action_array(actions, self.num_envs, self.single_action_space.shape[0])
        active = ~self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED and self._terminated.any():
            i = int(np.flatnonzero(self._terminated)[0])
            raise RuntimeError(
                f"{type(self).__name__}: step() after env {i} terminated ({self._ended(i)}) "
                'with autoreset_mode DISABLED; reset it: reset(options={"reset_mask": mask})'
            )
        self._advance(a, active)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            restart = self._autoreset.copy()
            self._start(restart)
            self._rewards[restart] = 0.0
            self._terminated[restart] = self._truncated[restart] = False
        done = self._terminated | self._truncated
        rewards = self._rewards.copy()
        terminated, truncated = self._terminated.copy(), self._truncated.copy()
        infos = self._info(self._every)
        obs = self._obs.copy()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = obs[i].copy()
            final_info = _masked(infos, done)
            self._start(done)
            obs = self._obs.copy()
            infos = self._info(self._every)  # the ended envs' are their starts'
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, terminated, truncated, infos

    def _run(self, serial, threaded, args: tuple) -> None:
        """The kernel on ``args``: ``serial`` on the calling thread (one thread, or a
        batch of at most :data:`_SERIAL_ENVS` envs), else ``threaded`` (``prange``) on
        ``num_threads`` of numba's threads (the caller's thread count restored)."""
        if self.num_threads == 1 or self.num_envs <= _SERIAL_ENVS:
            serial(*args)
            return
        threads = numba.get_num_threads()
        numba.set_num_threads(self.num_threads)
        try:
            threaded(*args)
        finally:
            numba.set_num_threads(threads)

    def _with_masks(self, info: dict, mask: np.ndarray) -> dict[str, np.ndarray]:
        """``info`` with the mask ``mask`` of each key (``_key``, one read-only array)."""
        if mask is not self._every:
            mask = mask.copy()
            mask.flags.writeable = False
        for key in list(info):
            info[f"_{key}"] = mask
        return info


class PivotBalanceVectorEnv(_NativeBatch):
    """``num_envs`` envs of a pivot chain (``ID``) stepped together in compiled code: the
    common shell of :class:`SpringAcrobotBalanceVectorEnv` and
    :class:`ThreeLinkBalanceVectorEnv`, which set ``ID`` and the fall rule.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.pivot.PivotBalanceEnv`'s
    subclass, checked by building one), for every env of the batch, but ``render_mode``
    (the batch does not render: render a single env).

    Args:
        num_envs: the number of envs N, a positive integer.
        autoreset_mode: Gymnasium's :class:`~gymnasium.vector.AutoresetMode` (or its
            value): ``NEXT_STEP`` (default; the step after an episode's end resets that
            env, its action ignored, reward 0), ``SAME_STEP`` (the ending step resets it
            and returns the start's observation, the last one in
            ``info["final_obs"]`` and its info in ``info["final_info"]``) or
            ``DISABLED`` (reset envs yourself, ``reset(options={"reset_mask": m})``;
            a step after a fall that was not reset is a RuntimeError, a truncated env
            steps on as the single env does).
        condition: a model-error condition of :data:`pendubot_gym.wrappers.CONDITIONS`
            that these envs model (``nominal``, ``mass+20``, ``mass-20``, ``delay``,
            ``noise``, ``randomized``), each env drawing its own per episode: the batch
            of N :func:`~pendubot_gym.wrappers.make_condition_env` envs.
        num_threads: the threads that step the batch, 1 (default: the calling thread)
            up to numba's ``NUMBA_NUM_THREADS``; more than 1 splits the envs (from 65
            envs on) over numba's threading layer, with the same numbers bit for bit.
        **kwargs: the single env's.

    Spaces: ``single_observation_space`` and ``single_action_space`` are the single
    env's ((2 n,) or (2 n + 2,), and (n - 1,)); ``observation_space`` and
    ``action_space`` add the leading N.

    ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list seeds each), as
    Gymnasium's ``SyncVectorEnv`` does, its condition's generators too (with a
    ``reset_mask``, the masked envs only); ``options={"state": x0}`` starts every env
    (x0 of shape (2 n,)) or each ((N, 2 n)) from exactly that state.

    ``info`` after every step and reset, each an array over the envs with its
    ``_key`` mask, the single env's keys: ``state`` (N, 2 n) float64 copies of the true
    states (rad, rad/s), ``time`` (s), ``torque`` (N, n - 1) (N m), ``error`` (rad),
    ``momentum`` (kg m^2/s), ``fallen``, ``diverged``, ``is_success`` (and the three
    links' ``reference``, rad); under a condition that changes the plant,
    ``plant_mass``, ``plant_length`` (scales) and ``plant_friction`` (N, 2) (the single
    env's ``info["plant"]``).
    """

    #: The fall rule (``_ANGLE_FALL`` or ``_BODY_FALL``).
    _rule = _ANGLE_FALL

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        condition: str = "nominal",
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        super().__init__(num_envs, autoreset_mode, condition, num_threads, kwargs)
        t: pv.PivotBalanceEnv = self.template.unwrapped
        n = self.num_envs
        self.dt, self.substeps, self.torque_limit = t.dt, t.substeps, t.torque_limit
        self.nominal_params = t.nominal_params
        self._h = t.dt / t.substeps
        self._max_steps = t._max_steps
        self._q_e = np.array(t.q_e, dtype=np.float64)
        self._start_state, self._start_noise = t.start.copy(), t.start_noise
        self._fall_height = float(getattr(t, "FALL_HEIGHT", 0.0))
        self._state_size, self._n_act = 2 * t.params.n_links, t.params.n_inputs
        #: The true states (N, 2 n) (rad, rad/s) and each env's plant (N, 5 + 2 n).
        self.states = np.zeros((n, self._state_size))
        self.plant_params = np.tile(t.params.vector, (n, 1))
        self._plants = {
            "plant_mass": np.ones(n),
            "plant_length": np.ones(n),
            "plant_friction": np.zeros((n, 2)),
        }
        self._steps = np.zeros(n, dtype=np.int64)
        self._torque = np.zeros((n, self._n_act))
        self._fallen = np.zeros(n, dtype=bool)
        self._diverged = np.zeros(n, dtype=bool)
        self._error, self._momentum = np.zeros(n), np.zeros(n)
        self._success = np.zeros(n, dtype=bool)
        self._reference = np.zeros(n)
        self._work = np.zeros((n, 5, self._state_size))
        # The condition's action path: noise levels and delays per episode, per entry.
        self._sigma = np.zeros(n)
        self._noise = np.zeros((self._n_act, n))
        self._delay = np.zeros(n, dtype=np.int64)
        longest = 0
        if self._delayer is not None:
            spec = self._delayer.delay_spec
            longest = int(max(spec) if isinstance(spec, (tuple, list)) else spec)
        self._queue = np.zeros((self._n_act, n, max(longest, 1)), dtype=np.float32)
        self._queue_k = np.zeros((self._n_act, n), dtype=np.int64)
        # The hip reference per step count (none for a reference that is always 0).
        self._ref = np.zeros((0, 3))
        self._ref_steps = self._bending_steps()
        self._tabulate(self._max_steps + 1)

    # --- the hip reference ---------------------------------------------------------------
    def _bending_steps(self) -> int:
        """The step counts ``s`` at which the single env's reference is not zero: 0 here
        (the spring arm has none)."""
        return 0

    def _tabulate(self, upto: int) -> None:
        """The reference table :attr:`_ref` for the step counts below ``upto`` (at most
        :meth:`_bending_steps`): rows ``(R[1, 0], R[1, 1], R.any())`` of the single env's
        ``reference(s dt)``."""
        upto = min(upto, self._ref_steps)
        rows = self._ref.shape[0]
        if upto <= rows:
            return
        upto = min(max(upto, 2 * rows), self._ref_steps)
        t = self.template.unwrapped
        table = np.zeros((upto, 3))
        table[:rows] = self._ref
        for s in range(rows, upto):
            R = t.reference(s * t.dt)
            table[s] = R[1, 0], R[1, 1], 1.0 if R.any() else 0.0
        self._ref = table

    # --- starts and steps ----------------------------------------------------------------
    def _start(self, mask: np.ndarray, state=None) -> None:
        """Start a new episode in every env of ``mask``: its condition's draws (plant,
        delay, noise level), then its state: ``state`` ((2 n,) or (N, 2 n)), else the
        single env's start plus its start noise from the env's generator."""
        idx = np.flatnonzero(mask)
        width, size, env_rng = self._start_noise, self._state_size, self._env_rng
        if state is None:
            noise = np.empty((len(idx), size))
        for j, i in enumerate(idx.tolist()):
            if self._plant is not None:
                plant = self._plant.draw(self._plant_rng[i])
                params = chains.scaled(self.nominal_params, plant["mass"], plant["length"])
                self.plant_params[i] = params.vector
                self._plants["plant_mass"][i] = plant["mass"]
                self._plants["plant_length"][i] = plant["length"]
                self._plants["plant_friction"][i] = plant["friction"]
            if state is None:
                noise[j] = env_rng.sync(i).uniform(-width, width, size)
            if self._delayer is not None:
                self._delay[i] = self._delayer.draw(self._delay_rng[i])
            if self._noiser is not None:
                self._sigma[i] = self._noiser.draw(self._noise_rng.sync(i))
        if state is None:
            self.states[idx] = self._start_state + noise
        else:
            self.states[idx] = state if state.ndim == 1 else state[idx]
        _start_batch(
            self.states, self._plants_read_only(), mask, self._q_e, self._ref, self._steps,
            self._torque, self._obs, self._fallen, self._diverged, self._error,
            self._momentum, self._success, self._reference, self._queue, self._queue_k,
        )  # fmt: skip

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """One step of the ``active`` envs (:func:`_step_batch`), ``actions`` (N, n - 1)."""
        if self._noiser is not None:  # one normal per action entry, in the entries' order
            noisy = active & (self._sigma != 0.0)
            for c in range(self._n_act):
                # numpy's normal(0, sigma) is 0.0 + sigma z (a -0.0 is +0.0)
                self._noise[c] = self._noise_rng.take(noisy) * self._sigma + 0.0
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ref.shape[0] < self._ref_steps:
            self._tabulate(int(self._steps.max()) + 2)  # a truncated env steps on
        args = (
            self.states, self._plants_read_only(), actions, active, self._h, self.substeps,
            self.torque_limit, self._q_e, self._max_steps, self._rule, self._fall_height,
            self._ref, 2.0, self._steps, self._torque, self._obs, self._rewards,
            self._terminated, self._truncated, self._fallen, self._diverged, self._error,
            self._momentum, self._success, self._reference, self._work,
            self._noiser is not None, self._noise, self._delayer is not None, self._delay,
            self._queue, self._queue_k,
        )  # fmt: skip
        self._run(_step_batch, _step_batch_threads, args)

    def _plants_read_only(self) -> np.ndarray:
        """A read-only view of :attr:`plant_params` for the kernels: the single env's
        parameter type (its ``ChainParams.vector`` is read only), so that the
        integrator, the momentum and the centre of mass are the single env's compiled
        specialisations, not new ones (a view made per call: a pickled batch keeps no
        view of its own arrays)."""
        view = self.plant_params.view()
        view.flags.writeable = False
        return view

    def _ended(self, i: int) -> str:
        return "diverged" if self._diverged[i] else "fell"

    def _info(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The info arrays of every env (their masks ``mask``), the single env's keys."""
        info = {
            "state": self.states.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque.copy(),
            "error": self._error.copy(),
            "momentum": self._momentum.copy(),
            "fallen": self._fallen.copy(),
            "diverged": self._diverged.copy(),
            "is_success": self._success.copy(),
        }
        self._extra_info(info)
        if self._plant is not None:
            info.update({k: v.copy() for k, v in self._plants.items()})
        return self._with_masks(info, mask)

    def _extra_info(self, info: dict) -> None:
        """The env's own info keys, added to ``info``: none here."""


class SpringAcrobotBalanceVectorEnv(PivotBalanceVectorEnv):
    """``num_envs`` SpringAcrobotBalance-v0 envs
    (:class:`~pendubot_gym.envs.pivot.SpringAcrobotBalanceEnv`) stepped together in
    compiled code; :class:`PivotBalanceVectorEnv` has the arguments, spaces, seeding
    and infos.

    Observations (N, 4) float32, actions (N, 1); the episode ends at a fall (an angle
    beyond ``q^e +- pi``) or a divergence (terminated), or after ``episode_time``
    (truncated).
    """

    ID = "SpringAcrobotBalance-v0"
    _rule = _ANGLE_FALL


class ThreeLinkBalanceVectorEnv(PivotBalanceVectorEnv):
    """``num_envs`` ThreeLinkBalance-v0 envs
    (:class:`~pendubot_gym.envs.pivot.ThreeLinkBalanceEnv`) stepped together in compiled
    code, ``task="balance"`` or ``"knee_bends"`` (the hip reference and the knee-bend
    cost for the first ``KNEE_BENDS["duration"]`` s, from the single env's
    ``reference``); :class:`PivotBalanceVectorEnv` has the arguments, spaces, seeding
    and infos, with ``info["reference"]`` (N,) (rad) besides.

    Observations (N, 8) float32 (the state and the hip reference and its rate), actions
    (N, 2); the episode ends at a fall (the centre of mass below the pivot, or link 1
    out of (0, pi)) or a divergence (terminated), or after ``episode_time`` (truncated).
    """

    ID = "ThreeLinkBalance-v0"
    _rule = _BODY_FALL

    def _bending_steps(self) -> int:
        """The step counts ``s`` with ``s dt`` before the end of the knee bends (the
        single env's reference is zero from there on, and always with ``"balance"``)."""
        t = self.template.unwrapped
        if t.task == "balance":
            return 0
        duration = pv.KNEE_BENDS["duration"]
        s = math.ceil(duration / t.dt)
        while s > 0 and (s - 1) * t.dt >= duration:
            s -= 1
        while s * t.dt < duration:
            s += 1
        return s

    def _extra_info(self, info: dict) -> None:
        info["reference"] = self._reference.copy()
