"""TwoLinkFlip-v0 as a native Gymnasium vector env: N flights advanced in one compiled
call.

``gym.make_vec("TwoLinkFlip-v0", num_envs=N, vectorization_mode="vector_entry_point",
**kwargs)`` builds :class:`TwoLinkFlipVectorEnv`. One numba kernel
(:func:`_step_batch`) steps every env as the single env
(:class:`~pendubot_gym.envs.flip.TwoLinkFlipEnv`) steps: the action's clip, the RK4
steps of the compiled chain kernel (:func:`pendubot_gym.sim.rk4_integrator` on
:func:`pendubot_gym.models.chain_kernel.state_derivative`, the single env's
function, with the two-link free chain's shape compiled in:
:func:`~pendubot_gym.models.chain_kernel.specialised`), the divergence check, the
first contact of a mass with the ground found by Brent's method (:func:`_brentq`,
scipy's ``brentq`` operation for operation, on the single env's function: the height
after one RK4 step of the trial length from the step's start), the landing, the
reward, the observation and the momentum, in the single env's order of operations,
so that a vector env of N and N single envs seeded alike give the same numbers bit
for bit (``tests/test_vector_flip.py``). Python runs only per episode: each env's
plant, lift-off, delay and noise level, drawn from its own generators as the single
env and its condition's wrappers draw them, the lift-off state by the single env's
own :func:`~pendubot_gym.models.flight.liftoff_state` (numpy). ``num_threads``
splits the envs over threads running the same kernel.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np

from pendubot_gym.envs import flip as fl
from pendubot_gym.models import chain_kernel, chains
from pendubot_gym.models.flight import LIFTOFF, TARGET, liftoff_state
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector.batch import NativeBatch
from pendubot_gym.vector.swingup import _action

__all__ = ["TwoLinkFlipVectorEnv"]

ID = "TwoLinkFlip-v0"
#: The chain kernel for the flip's chain (two links, a free base): the single env's
#: functions with that shape compiled in (the same numbers, bit for bit), and its RK4.
_CHAIN = chain_kernel.specialised(2, "free")
_INTEGRATE = rk4_integrator(_CHAIN.state_derivative)
_POSITIONS, _MOMENTUM = _CHAIN.positions, _CHAIN.momentum
#: The single env's shaping potential, compiled.
_PHI = numba.njit(fl._phi)
#: ``scipy.optimize.brentq``'s defaults that the single env keeps: ``rtol`` (4 eps) and
#: ``maxiter``; its ``xtol``.
_XTOL, _RTOL, _MAXITER = 1e-14, 4.0 * np.finfo(float).eps, 100
#: :func:`_brentq`'s outcomes: converged, f(a) f(b) > 0, no convergence, f NaN.
_CONVERGED, _SIGN_ERROR, _NOT_CONVERGED, _NAN = 0, 1, 2, 3
#: ``info["contact"]`` of the contact codes -1 (none), 0, 1, 2 (shifted by one).
_CONTACTS = np.array([None, "m0", "m1", "m2"], dtype=object)
#: Lift-off states remembered (:meth:`TwoLinkFlipVectorEnv._liftoff_state`).
_REMEMBERED = 64
#: The fewest envs per thread worth a thread of their own.
_PER_THREAD = 64
_Q0T, _Q1T, _DQ1T = TARGET
_TOL0, _TOL1, _TOL2 = fl.TOLERANCE


@numba.njit(inline="always")
def _brentq(f, xa, xb, xtol, rtol, maxiter, args):  # pragma: no cover - compiled
    """A root of ``f(x, args)`` in ``[xa, xb]``: scipy's ``brentq`` (its C code,
    Zeros/brentq.c, operation for operation, with the check of ``brentq``'s Python
    wrapper that every value of ``f`` is a number), so the same calls of ``f`` and the
    same root. Returns ``(root, outcome)``, the outcome one of ``_CONVERGED``,
    ``_SIGN_ERROR`` (scipy's ValueError "f(a) and f(b) must have different signs"),
    ``_NOT_CONVERGED`` (its RuntimeError) and ``_NAN`` (its ValueError; the root is
    then the argument whose value was NaN)."""
    xpre, xcur = xa, xb
    xblk = fblk = spre = scur = 0.0
    fpre = f(xpre, args)
    if math.isnan(fpre):
        return xpre, _NAN
    fcur = f(xcur, args)
    if math.isnan(fcur):
        return xcur, _NAN
    if fpre * fcur > 0:
        return 0.0, _SIGN_ERROR
    if fpre == 0:
        return xpre, _CONVERGED
    if fcur == 0:
        return xcur, _CONVERGED
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur, _CONVERGED
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # a good short step
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:  # bisect
            spre = sbis
            scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = f(xcur, args)
        if math.isnan(fcur):
            return xcur, _NAN
    return xcur, _NOT_CONVERGED


@numba.njit(inline="always")
def _advance(x, x_start, u, p, h, n_sub, work):  # pragma: no cover - compiled
    """The single env's ``_advance``: ``x`` (8,) becomes ``x_start`` after ``n_sub`` RK4
    steps of ``h`` (s) with the torque ``u`` (1,) (N m) held, parameters ``p``."""
    for k in range(x.shape[0]):
        x[k] = x_start[k]
    _INTEGRATE(x, u, p, h, n_sub, work)


@numba.njit(inline="always")
def _height_above(s, args):  # pragma: no cover - compiled
    """The single env's ``g(s)`` of a mass ``k``: its height (m) above its contact level
    after one RK4 step of ``s`` (s) from ``x_start``. ``args``: ``(x_start, x, u, p,
    work, pos, k, level)``, ``x`` (8,) and ``pos`` (3, 2) scratch."""
    x_start, x, u, p, work, pos, k, level = args
    _advance(x, x_start, u, p, s, np.int64(1), work)
    _POSITIONS(x, p, pos)
    return pos[k, 1] - level


@numba.njit(inline="always")
def _observe(obs, i, x, t, lo, hi):  # pragma: no cover - compiled
    """The single env's ``_obs`` of the state ``x`` (8,) at the time ``t`` (s) into row
    ``i`` of ``obs``: (q0, q1, dq0, dq1, yc, dyc, t) clipped to ``[lo, hi]`` (7,), then
    float32."""
    o = (x[0], x[1], x[4], x[5], x[3], x[7], t)
    for k in range(7):
        obs[i, k] = min(max(o[k], lo[k]), hi[k])


@numba.njit(inline="always")
def _step_env(
    i, a, X, P, h, n_sub, dt, limit, max_steps, lo, hi, two,
    steps, t, torque, obs, rewards, terminated, truncated, diverged, contact, error,
    success, momentum, status, scratch,
):  # pragma: no cover - compiled  # fmt: skip
    """Env ``i``'s step with the action ``a`` (float, in [-1, 1]): the single env's
    ``step``, term for term (:func:`_step_batch` has the arrays). Scratch: ``xs``,
    ``xt`` (8,), ``u`` (1,), ``work`` (5, 8), ``pos`` (3, 2)."""
    xs, xt, u, work, pos = scratch
    x, p = X[i], P[i]
    torque[i] = a * limit
    u[0] = torque[i]
    for k in range(8):
        xs[k] = x[k]
    _INTEGRATE(x, u, p, h, n_sub, work)
    _POSITIONS(x, p, pos)
    crossed = (
        pos[0, 1] < -fl.CONTACT_SLACK,
        pos[1, 1] < -fl.CONTACT_SLACK,
        pos[2, 1] < 0.0,
    )
    tau = dt
    reward = -0.001 * a * a
    terminated[i] = False
    finite = True
    for k in range(8):
        finite = finite and math.isfinite(x[k])
    if not finite or max(abs(x[4]), abs(x[5])) > fl.MAX_SPEED:
        for k in range(8):
            x[k] = xs[k]
        diverged[i] = terminated[i] = True
        reward -= 10.0
    elif crossed[0] or crossed[1] or crossed[2]:
        # Cut the step at the first contact: the crossing time of each mass.
        first, soonest = -1, 0.0
        for k in range(3):
            if not crossed[k]:
                continue
            level = 0.0 if k == 2 else -fl.CONTACT_SLACK
            args = (xs, xt, u, p, work, pos, k, level)
            when = 0.0
            if _height_above(0.0, args) > 0:
                when, outcome = _brentq(_height_above, 0.0, dt, _XTOL, _RTOL, _MAXITER, args)
                if outcome != _CONVERGED:
                    status[i] = outcome
                    error[i, 0] = when
                    return
            if first < 0 or when < soonest:
                first, soonest = k, when
        tau = soonest
        _advance(x, xs, u, p, tau, np.int64(1), work)
        terminated[i] = True
        contact[i] = first
        if first == 2:
            e0, e1, e2 = x[0] - _Q0T, x[1] - _Q1T, x[5] - _DQ1T
            success[i] = abs(e0) <= _TOL0 and abs(e1) <= _TOL1 and abs(e2) <= _TOL2
            # libm's pow, as Python's ** (a constant exponent would be folded into e * e,
            # which differs from pow in about 1 in 1000 cases); summed left to right.
            score = (e0 / _TOL0) ** two + (e1 / _TOL1) ** two + (e2 / _TOL2) ** two
            reward += 10.0 * math.exp(-score)
            error[i, 0], error[i, 1], error[i, 2] = e0, e1, e2
        else:
            reward -= 10.0
    reward += _PHI(x) - _PHI(xs)
    t[i] += tau
    steps[i] += 1
    trunc = not terminated[i] and steps[i] >= max_steps
    if trunc:
        reward -= 10.0
    truncated[i] = trunc
    rewards[i] = reward
    _observe(obs, i, x, t[i], lo, hi)
    momentum[i] = _MOMENTUM(x, p)


@numba.njit(nogil=True)
def _step_batch(
    i0, i1, X, P, actions, active, h, n_sub, dt, limit, max_steps, lo, hi,
    two, steps, t, torque, applied, obs, rewards, terminated, truncated, diverged,
    contact, error, success, momentum, status, scratch,
    noise_on, noise, delay_on, delay, queue, queue_k,
):  # pragma: no cover - compiled  # fmt: skip
    """Advance every env ``i`` of ``i0 <= i < i1`` with ``active[i]`` by one control
    period.

    ``X`` (N, 8) states (rad, m, rad/s, m/s), ``P`` (N, 9) each env's chain parameters
    (:attr:`~pendubot_gym.models.chains.ChainParams.vector`), ``actions``
    (N, 1) normalised torques (float64, finite), ``h`` the RK4 step (s), ``n_sub`` the
    steps per period ``dt`` (s), ``limit`` the torque limit (N m), ``max_steps`` the
    episode's steps (the env's truncation, -10), ``(lo, hi)`` (7,) the observation's
    bounds, ``two`` the float 2.0 (the exponent of the touchdown score, a run-time
    value). Updates ``steps``, ``t`` (s), and writes
    ``torque`` (N m), ``applied`` (the action acted on), ``rewards``, ``terminated``,
    ``truncated``, ``diverged``, ``contact`` (-1 none, else the mass that touched
    first), ``error`` (N, 3) (the touchdown's errors of m2), ``success``,
    ``momentum`` (kg m^2/s) (N,) and ``obs`` (N, 7) float32 of the envs it steps;
    ``status[i]`` is a :func:`_brentq` outcome other than ``_CONVERGED`` if env
    ``i``'s root finding failed as the single env's would (a ValueError or
    RuntimeError there; the env's step is left unfinished, ``error[i, 0]`` the
    argument). The condition's action path (swing-up's ``_action``: ``noise`` (N,)
    this step's, ``delay`` (N,) steps with the rings ``queue`` (N, D) float32).
    ``scratch``: ``(xs, xt, u, work, pos)``, (8,), (8,), (1,), (5, 8), (3, 2), this
    call's own (calls on disjoint ranges run on threads at once: no GIL).
    """
    for i in range(i0, i1):
        if not active[i]:
            continue
        a = _action(i, actions[i, 0], noise_on, noise, delay_on, delay, queue, queue_k)
        applied[i] = a
        _step_env(
            i, a, X, P, h, n_sub, dt, limit, max_steps, lo, hi, two,
            steps, t, torque, obs, rewards, terminated, truncated, diverged, contact,
            error, success, momentum, status, scratch,
        )  # fmt: skip


@numba.njit
def _start_batch(
    X, P, mask, lo, hi, steps, t, torque, obs, diverged, contact, error, success,
    momentum,
):  # pragma: no cover - compiled  # fmt: skip
    """The start of an episode for every env ``i`` with ``mask[i]`` (its state set in
    ``X`` and its parameters in ``P`` already): the counters, the episode's end
    cleared (no contact, NaN touchdown errors), the observation and the momentum."""
    for i in range(X.shape[0]):
        if not mask[i]:
            continue
        steps[i] = 0
        t[i] = torque[i] = 0.0
        diverged[i] = success[i] = False
        contact[i] = -1
        error[i, :] = math.nan
        _observe(obs, i, X[i], 0.0, lo, hi)
        momentum[i] = _MOMENTUM(X[i], P[i])


class TwoLinkFlipVectorEnv(NativeBatch):
    """``num_envs`` TwoLinkFlip-v0 envs stepped together in compiled code; what every
    native batch shares (the arguments, seeding, reset options and masks, autoreset
    modes, ``max_episode_steps``, the infos' masks, threads, the start sampler) is
    :class:`~pendubot_gym.vector.batch.NativeBatch`'s.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.flip.TwoLinkFlipEnv`);
    the conditions those the flip models (``nominal``, ``mass+20``, ``mass-20``,
    ``delay``, ``noise``, ``randomized``). ``num_threads`` more than 1 splits the envs
    into that many ranges of at least 64 envs, the calling thread stepping one and a
    pool of Python threads the others, in the same compiled kernel (which releases the
    GIL): the same numbers bit for bit.

    Spaces: ``single_observation_space`` (7,) and ``single_action_space`` (1,) are
    the single env's; ``observation_space`` (N, 7), ``action_space`` (N, 1).

    Reset options: ``"state"``, (8,) or (N, 8); ``"liftoff"``, the lift-off ``(q0, q1,
    dq0, dq1)``, (4,) or (N, 4), as the single env's (read without a state only);
    without either, each env lifts off as the single env does (the case's lift-off plus
    its lift-off noise from the env's generator, on the env's plant, by the single env's
    :func:`~pendubot_gym.models.flight.liftoff_state`).

    ``info``: ``state`` (N, 8) float64 copies of the true states, ``time`` (s),
    ``torque`` (N m), ``momentum`` (kg m^2/s), ``touchdown``, ``contact`` (object:
    None, ``"m0"``, ``"m1"`` or ``"m2"``, the single env's values),
    ``touchdown_error`` (N, 3) (rad, rad, rad/s; NaN where the single env's is None),
    ``diverged``, ``is_success``; under a condition that changes the plant,
    ``plant_mass``, ``plant_length`` (scales) and ``plant_friction`` (N, 2) (N m, zero:
    the chains have no friction).

    A touchdown whose root finding fails in the single env (scipy's ``brentq``: no sign
    change over the step, which one RK4 step of ``dt`` and ``substeps`` steps can
    disagree on) fails here too: the same ValueError (or RuntimeError), naming the
    env; the batch then needs a ``reset()`` of every env.
    """

    ID = ID
    _start_options = {"liftoff": 4}

    def _setup(self, t: fl.TwoLinkFlipEnv) -> None:
        n = self.num_envs
        self._pool = None  # the threads of the ranges but the first (num_threads > 1)
        self.case, self.dt, self.substeps = t.case, t.dt, t.substeps
        self.torque_limit, self.liftoff_noise = t.torque_limit, t.liftoff_noise
        self.nominal_params = t.nominal_params
        self._h = t.dt / t.substeps
        self._max_steps = t._max_steps
        self._lo, self._hi = t._obs_low, t._obs_high
        #: The true states (N, 8), each env's chain (its parameter vectors (N, 9)).
        self.states = np.zeros((n, 8))
        self.params = [t.params] * n
        self._params = np.tile(t.params.vector, (n, 1))
        self._steps = np.zeros(n, dtype=np.int64)
        self._t, self._torque, self._applied = np.zeros(n), np.zeros(n), np.zeros(n)
        self._diverged = np.zeros(n, dtype=bool)
        self._contact = np.full(n, -1, dtype=np.int64)
        self._error = np.full((n, 3), math.nan)
        self._success = np.zeros(n, dtype=bool)
        self._momentum = np.zeros(n)
        self._status = np.zeros(n, dtype=np.int64)
        # The envs' ranges, one a thread, and each range's scratch for the kernel.
        parts = max(1, min(self.num_threads, n // _PER_THREAD))
        ends = [n * k // parts for k in range(parts + 1)]
        self._parts = list(zip(ends[:-1], ends[1:], strict=True))
        self._scratch = [
            (np.zeros(8), np.zeros(8), np.zeros(1), np.zeros((5, 8)), np.zeros((3, 2)))
            for _ in self._parts
        ]
        self._liftoffs: dict = {}

    @property
    def plant_params(self) -> np.ndarray:
        """Each env's chain parameter vector (N, 9), a read-only view (read only as
        ``ChainParams.vector`` is; the batch sets each env's per episode)."""
        view = self._params.view()
        view.flags.writeable = False
        return view

    # --- starts ----------------------------------------------------------------------
    def _set_plant(self, i: int, plant: dict) -> None:
        self.params[i] = chains.scaled(self.nominal_params, plant["mass"], plant["length"])
        self._params[i] = self.params[i].vector

    def _own_starts(self, idx: np.ndarray, liftoff=None) -> None:
        """The lift-off state of each env of ``idx`` on its plant: from ``liftoff``
        ((4,) or (N, 4)), else the case's lift-off plus the single env's noise from the
        env's generator. (Without lift-off noise the single env's draws are zeros, its
        lift-off the case's to the bit, and its generator serves nothing else: the
        batch draws none.)"""
        a, b = self.liftoff_noise
        nominal = np.array(LIFTOFF[self.case])
        noisy = a != 0.0 or b != 0.0
        for i in idx.tolist():
            if liftoff is not None:
                lift = liftoff if liftoff.ndim == 1 else liftoff[i]
            elif not noisy:
                lift = nominal
            else:
                rng = self._env_rng.sync(i)
                lift = nominal + np.concatenate([rng.uniform(-a, a, 2), rng.uniform(-b, b, 2)])
            self.states[i] = self._liftoff_state(self.params[i], lift)

    def _liftoff_state(self, params: chains.ChainParams, lift: np.ndarray) -> np.ndarray:
        """:func:`~pendubot_gym.models.flight.liftoff_state` of ``params`` and ``lift``
        ``(q0, q1, dq0, dq1)`` (4,), remembered for the lift-offs that recur (the case's
        own without lift-off noise, a ``liftoff`` option): the same function of the
        same numbers (keyed by their bits), its numpy kinematics once."""
        key = (params, lift.tobytes())
        x0 = self._liftoffs.get(key)
        if x0 is None:
            x0 = liftoff_state(params, *lift)
            if len(self._liftoffs) >= _REMEMBERED:
                self._liftoffs.clear()
            self._liftoffs[key] = x0
        return x0

    def _begin(self, mask: np.ndarray) -> None:
        _start_batch(
            self.states, self._params, mask, self._lo, self._hi, self._steps,
            self._t, self._torque, self._obs, self._diverged, self._contact, self._error,
            self._success, self._momentum,
        )  # fmt: skip

    # --- steps -----------------------------------------------------------------------
    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """:func:`_step_batch` over the ranges of envs, the first on the calling thread,
        the others on the pool's; a failed touchdown is the single env's error."""
        head = (
            self.states, self._params, actions, active, self._h, self.substeps, self.dt,
            self.torque_limit, self._max_steps, self._lo, self._hi, 2.0,
            self._steps, self._t, self._torque, self._applied, self._obs, self._rewards,
            self._terminated, self._truncated, self._diverged, self._contact, self._error,
            self._success, self._momentum, self._status,
        )  # fmt: skip
        tail = (
            self._noiser is not None, self._noise[0], self._delayer is not None, self._delay,
            self._queue[0], self._queue_k[0],
        )  # fmt: skip
        (i0, i1), *others = self._parts
        if others and self._pool is None:
            self._pool = ThreadPoolExecutor(len(others), thread_name_prefix="flip-batch")
        running = [
            self._pool.submit(_step_batch, j0, j1, *head, scratch, *tail)
            for (j0, j1), scratch in zip(others, self._scratch[1:], strict=True)
        ]
        _step_batch(i0, i1, *head, self._scratch[0], *tail)
        for job in running:
            job.result()
        if self._status.any():
            self._fail()

    def _fail(self) -> None:
        """Raise the single env's error of the first env whose touchdown's root finding
        failed (scipy's ``brentq``'s ValueError or RuntimeError); the batch needs a
        reset of every env."""
        self._needs_reset = True
        i = int(np.flatnonzero(self._status)[0])
        outcome, x = int(self._status[i]), float(self._error[i, 0])
        self._status[:] = _CONVERGED
        where = f"{type(self).__name__}: env {i}'s touchdown (root finding over the step): "
        if outcome == _SIGN_ERROR:
            raise ValueError(where + "f(a) and f(b) must have different signs")
        if outcome == _NAN:
            raise ValueError(where + f"The function value at x={x} is NaN; solver cannot continue.")
        raise RuntimeError(where + f"Failed to converge after {_MAXITER} iterations, value is {x}")

    def _ended(self, i: int) -> str:
        if self._diverged[i]:
            return "diverged"
        return f"{_CONTACTS[self._contact[i] + 1]} touched the ground"

    def close(self, **kwargs: Any) -> None:
        """Stop the thread pool (if ``num_threads`` made one)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        super().close(**kwargs)

    def __getstate__(self) -> dict:
        """A pickle without the thread pool (made again at the first step)."""
        state = self.__dict__.copy()
        state["_pool"] = None
        return state

    def _info_arrays(self) -> dict[str, np.ndarray]:
        return {
            "state": self.states.copy(),
            "time": self._t.copy(),
            "torque": self._torque.copy(),
            "momentum": self._momentum.copy(),
            "touchdown": self._contact == 2,
            "contact": _CONTACTS[self._contact + 1],
            "touchdown_error": self._error.copy(),
            "diverged": self._diverged.copy(),
            "is_success": self._success.copy(),
        }
