"""SpringAcrobotBalance-v0 and ThreeLinkBalance-v0 as native Gymnasium vector envs: N
chains on their pivots advanced in one compiled call.

``gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)``
builds :class:`SpringAcrobotBalanceVectorEnv` or :class:`ThreeLinkBalanceVectorEnv`
(both :class:`PivotBalanceVectorEnv`, as the single envs are both
:class:`~pendubot_gym.envs.pivot.PivotBalanceEnv`). One numba kernel (the step of
:func:`_kernels`) steps every env as
:meth:`~pendubot_gym.envs.pivot.PivotBalanceEnv.step` does: the condition's action
path (the swing-up batch's :func:`~pendubot_gym.vector.swingup._action`, per action
entry), the RK4 substeps of the chain (the single env's integrator,
:func:`pendubot_gym.sim.rk4_integrator`, on the single env's
:func:`pendubot_gym.models.chain_kernel.state_derivative` with the chain's shape
compiled in, :func:`~pendubot_gym.models.chain_kernel.specialised`, on each env's
plant), the divergence check and clamp, the fall (the spring arm: an angle beyond ``q^e +- pi``;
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
kernel looks it up. The chain kernel is scalar (libm's sin and cos, which a
vectorised loop would not call, a Cholesky solve per evaluation), so the envs go one
at a time, not in vectorised chunks; ``num_threads`` spreads them over threads. What
every native batch shares is :class:`~pendubot_gym.vector.batch.NativeBatch`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numba
import numpy as np
from gymnasium.vector import AutoresetMode

from pendubot_gym.envs import pivot as pv
from pendubot_gym.models import chain_kernel, chains
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector.batch import NativeBatch, compiled_twice
from pendubot_gym.vector.swingup import _action, _stopped

__all__ = ["PivotBalanceVectorEnv", "SpringAcrobotBalanceVectorEnv", "ThreeLinkBalanceVectorEnv"]

#: The fall rules: an angle beyond q^e +- pi (the spring arm), the centre of mass below
#: a height or link 1 out of (0, pi) (the three links).
_ANGLE_FALL, _BODY_FALL = 0, 1


@numba.njit
def _max_error(x, q_e):  # pragma: no cover - compiled
    """``max_i |q_i - q^e_i|`` (rad) of the state ``x``: the single env's ``error``."""
    err = abs(x[0] - q_e[0])
    for j in range(1, q_e.shape[0]):
        err = max(err, abs(x[j] - q_e[j]))
    return err


@numba.njit
def _report(i, x, q_e, failed, s, ref, obs, error, success, reference):  # pragma: no cover
    """Env ``i``'s observation and per-step infos at step count ``s``, as the single
    env's ``_obs`` and ``_info`` give them (but the momentum, the caller's):
    ``obs[i]`` (float32) the state ``x`` (2 n,) clipped to +-2 pi (angles) and
    +-MAX_SPEED (speeds), then, if ``obs`` has the two columns, the hip reference and
    its rate from ``ref`` (rows (r, dr, bending) per step count, zero beyond);
    ``error`` (rad), ``success`` (not ``failed``, every angle within SUCCESS_ANGLE of
    ``q_e`` and every speed below SUCCESS_SPEED) and ``reference`` (rad)."""
    n = q_e.shape[0]
    err = _max_error(x, q_e)
    fast = 0.0
    for j in range(n, 2 * n):
        fast = max(fast, abs(x[j]))
    error[i] = err
    success[i] = not failed and err < pv.SUCCESS_ANGLE and fast < pv.SUCCESS_SPEED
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


@cache
def _kernels(n_links: int) -> tuple[Callable, Callable, Callable]:
    """``(step, step_threads, start)``, the batch's kernels for chains of ``n_links``
    links on a pivot (one set per chain length, compiled at their first call): the
    single env's integrator (:func:`pendubot_gym.sim.rk4_integrator`), momentum and
    centre of mass, of :func:`pendubot_gym.models.chain_kernel.specialised`, the same
    operations as the single env's :mod:`~pendubot_gym.models.chain_kernel` with the
    chain's shape compiled in (the same numbers, bit for bit). ``step`` and
    ``step_threads`` are ``step_batch`` compiled twice (serial, and with the envs over
    numba's threads, ``prange``)."""
    chain = chain_kernel.specialised(n_links, "pivot")
    integrate = rk4_integrator(chain.state_derivative)
    momentum_of, center_of_mass = chain.momentum, chain.center_of_mass

    def step_batch(
        X, P, actions, active, h, n_sub, limit, q_e, max_steps, rule, fall_height, ref, two,
        steps, torque, obs, rewards, terminated, truncated, fallen, diverged, error,
        momentum, success, reference, work,
        noise_on, noise, delay_on, delay, queue, queue_k,
    ):  # pragma: no cover - compiled  # fmt: skip
        """Advance every env ``i`` with ``active[i]`` by one control period.

        ``X`` (N, 2 n) states (rad, rad/s), stepped in place; ``P`` (N, 5 + 2 n) each
        env's plant (:attr:`~pendubot_gym.models.chains.ChainParams.vector`); ``actions``
        (N, k) normalised torques (float64, finite, k = n - 1); ``h`` the RK4 step (s)
        and ``n_sub`` the substeps per period; ``limit`` the torque limit (N m); ``q_e``
        (n,) the equilibrium; ``max_steps`` the episode's steps; ``rule`` the fall rule
        (:data:`_ANGLE_FALL`, :data:`_BODY_FALL` with ``fall_height`` (m)); ``ref`` the
        hip reference per step count (rows (r, dr, 1.0 while bending), zero beyond its
        rows; the knee-bend cost while bending); ``two`` = 2.0, the exponent of the
        knee-bend cost's ``(x_c / 0.1) ** 2``, an argument so that LLVM keeps libm's
        pow (the single env's Python ``** 2``, which is not always ``x * x``) rather
        than folding it into a product. Updates ``steps`` and ``torque`` (N, k) (N m)
        and writes ``obs``, ``rewards``, ``terminated`` (= ``fallen``), ``truncated``,
        ``diverged``, ``momentum`` (kg m^2/s) and :func:`_report`'s ``error``,
        ``success`` and ``reference`` (N,). The condition's action path per action
        entry ``c`` (:func:`~pendubot_gym.vector.swingup._action`: ``noise[c]`` (N,)
        this step's, ``delay`` (N,) steps with the rings ``queue[c]`` (N, D) float32 and
        their counters ``queue_k[c]``). ``work`` (N, 5, 2 n) is the integrator's
        scratch, per env (the envs run on any thread). The single env's ``step``, term
        for term.
        """
        speed = pv.MAX_SPEED
        n = n_links
        for e in numba.prange(X.shape[0]):
            i = np.int64(e)  # (prange's index is unsigned: the callees' types as serial)
            if not active[i]:
                continue
            x, p = X[i], P[i]
            aa = 0.0  # a @ a, the clipped action's square, in numpy's order
            for c in range(n - 1):
                if noise_on or delay_on:  # the condition's action path
                    a = _action(
                        i, actions[i, c], noise_on, noise[c], delay_on, delay, queue[c],
                        queue_k[c],
                    )  # fmt: skip
                else:  # (its clip alone, without the views of its arrays)
                    a = min(max(actions[i, c], -1.0), 1.0)
                torque[i, c] = a * limit
                aa += a * a
            integrate(x, torque[i], p, h, n_sub, work[i])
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
                cx, cy = center_of_mass(x, p)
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
            momentum[i] = momentum_of(x, p)
            _report(i, x, q_e, failed, s, ref, obs, error, success, reference)

    @numba.njit
    def start_batch(
        X, P, mask, q_e, ref, steps, torque, obs, fallen, diverged, error, momentum,
        success, reference,
    ):  # pragma: no cover - compiled  # fmt: skip
        """The start of an episode for every env ``i`` with ``mask[i]`` (its state set
        in ``X`` and its plant in ``P`` already): the step count, the torque, the
        momentum and :func:`_report` at step 0 (not failed)."""
        for i in range(X.shape[0]):
            if not mask[i]:
                continue
            steps[i] = 0
            torque[i, :] = 0.0
            fallen[i] = diverged[i] = False
            momentum[i] = momentum_of(X[i], P[i])
            # (the step's argument types, not literals: _report compiled once)
            s, failed = steps[i], fallen[i]
            _report(i, X[i], q_e, failed, s, ref, obs, error, success, reference)

    return (*compiled_twice(step_batch), start_batch)


class PivotBalanceVectorEnv(NativeBatch):
    """``num_envs`` envs of a pivot chain (``ID``) stepped together in compiled code: the
    common shell of :class:`SpringAcrobotBalanceVectorEnv` and
    :class:`ThreeLinkBalanceVectorEnv`, which set ``ID`` and the fall rule; what every
    native batch shares (the arguments, seeding, reset options and masks, autoreset
    modes, ``max_episode_steps``, the infos' masks, threads, the start sampler) is
    :class:`~pendubot_gym.vector.batch.NativeBatch`'s.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.pivot.PivotBalanceEnv`'s
    subclass); the conditions those these envs model (``nominal``, ``mass+20``,
    ``mass-20``, ``delay``, ``noise``, ``randomized``). ``num_threads`` more than 1
    splits the envs (from 65 envs on) over numba's threading layer (``prange``), with
    the same numbers bit for bit.

    Spaces: ``single_observation_space`` and ``single_action_space`` are the single
    env's ((2 n,) or (2 n + 2,), and (n - 1,)); ``observation_space`` and
    ``action_space`` add the leading N.

    Reset options: ``"state"``, (2 n,) or (N, 2 n) (rad, rad/s); without it, each env
    starts at the single env's start plus its start noise (uniform, +-``start_noise``)
    from its generator.

    ``info``, the single env's keys: ``state`` (N, 2 n) float64 copies of the true
    states (rad, rad/s), ``time`` (s), ``torque`` (N, n - 1) (N m), ``error`` (rad),
    ``momentum`` (kg m^2/s), ``fallen``, ``diverged``, ``is_success`` (and the three
    links' ``reference``, rad); under a condition that changes the plant,
    ``plant_mass``, ``plant_length`` (scales) and ``plant_friction`` (N, 2).
    """

    #: The fall rule (``_ANGLE_FALL`` or ``_BODY_FALL``).
    _rule = _ANGLE_FALL

    def _setup(self, t: pv.PivotBalanceEnv) -> None:
        n = self.num_envs
        self.dt, self.substeps, self.torque_limit = t.dt, t.substeps, t.torque_limit
        self.nominal_params = t.nominal_params
        self._h = t.dt / t.substeps
        self._max_steps = t._max_steps
        self._q_e = np.array(t.q_e, dtype=np.float64)
        self._start_state, self._start_noise = t.start.copy(), t.start_noise
        self._fall_height = float(getattr(t, "FALL_HEIGHT", 0.0))
        self._n_links = t.params.n_links
        size = 2 * t.params.n_links
        #: The true states (N, 2 n) (rad, rad/s) and each env's plant (N, 5 + 2 n).
        self.states = np.zeros((n, size))
        self.plant_params = np.tile(t.params.vector, (n, 1))
        self._steps = np.zeros(n, dtype=np.int64)
        self._torque = np.zeros((n, self._n_act))
        self._fallen = np.zeros(n, dtype=bool)
        self._diverged = np.zeros(n, dtype=bool)
        self._error, self._momentum = np.zeros(n), np.zeros(n)
        self._success = np.zeros(n, dtype=bool)
        self._reference = np.zeros(n)
        self._work = np.zeros((n, 5, size))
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
    def _set_plant(self, i: int, plant: dict) -> None:
        params = chains.scaled(self.nominal_params, plant["mass"], plant["length"])
        self.plant_params[i] = params.vector

    def _begin(self, mask: np.ndarray) -> None:
        start = _kernels(self._n_links)[2]
        start(
            self.states, self.plant_params, mask, self._q_e, self._ref, self._steps,
            self._torque, self._obs, self._fallen, self._diverged, self._error,
            self._momentum, self._success, self._reference,
        )  # fmt: skip

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        """One step of the ``active`` envs (:func:`_kernels`' step), ``actions`` (N, n - 1)."""
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ref.shape[0] < self._ref_steps:
            self._tabulate(int(self._steps.max()) + 2)  # a truncated env steps on
        args = (
            self.states, self.plant_params, actions, active, self._h, self.substeps,
            self.torque_limit, self._q_e, self._max_steps, self._rule, self._fall_height,
            self._ref, 2.0, self._steps, self._torque, self._obs, self._rewards,
            self._terminated, self._truncated, self._fallen, self._diverged, self._error,
            self._momentum, self._success, self._reference, self._work,
            self._noiser is not None, self._noise, self._delayer is not None, self._delay,
            self._queue, self._queue_k,
        )  # fmt: skip
        step, step_threads, _ = _kernels(self._n_links)
        self._run(step, step_threads, args)

    def _ended(self, i: int) -> str:
        return "diverged" if self._diverged[i] else "fell"

    def _info_arrays(self) -> dict[str, np.ndarray]:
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
        return info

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
