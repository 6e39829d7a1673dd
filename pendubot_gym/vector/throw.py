"""PendubotThrow-v0 as a native Gymnasium vector env: N throwing arms advanced in one
compiled call.

``gym.make_vec("PendubotThrow-v0", num_envs=N, vectorization_mode="vector_entry_point",
**kwargs)`` builds :class:`PendubotThrowVectorEnv`. One numba kernel
(:func:`_step_batch`) steps every env as
:meth:`~pendubot_gym.envs.throw.PendubotThrowEnv.step` does: the condition's action
path and the actuator, the release event (the agent's command, ``release="agent"``:
from the state at the step's start, without integrating; the paper's rule,
``release="paper"``: the tip in the first quadrant turning counter-clockwise after the
step), the RK4 substeps of the arm with the ball, the divergence check (the zero
dynamics' finite escape, 100 rad/s), the ball's closed-form flight to the floor
(:func:`pendubot_gym.sim.ballistic_flight`'s arithmetic), the reward (the objective at
the release), the sensor and the observation. A vector env of N and N single envs
seeded alike give the same numbers bit for bit (``tests/test_vector_throw.py``).
Python runs only per episode: each env's condition draws (plant, delay, noise level)
and start state, from its own generators as the single env and its wrappers draw them.

The integration and the observation's sines and cosines are those of the swing-up
batch (:mod:`pendubot_gym.vector.swingup`: chunks of 64 envs in a structure-of-arrays
work array, stage by stage, vectorised; the single env's integrator where an angle
leaves the vectorised sin and cos's range). The release rule and the flight take
libm's sin, cos, sqrt and pow per env, as the single env's numpy does.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pendubot_gym.checks import reset_state
from pendubot_gym.envs import throw as th
from pendubot_gym.envs.hardware import EncoderSensor
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models import trig
from pendubot_gym.vector.streams import NormalStreams
from pendubot_gym.vector.swingup import (
    _INTEGRATE,
    _LANES,
    _ROWS,
    _S,
    _X,
    _action,
    _actuate,
    _load_chunk,
    _masked,
    _measure,
    _observe,
    _observe_chunk,
    _observe_from,
    _rk4_chunk,
    _start_batch,
    _stopped,
    _wrappers,
)
from pendubot_gym.wrappers import ActionDelay, ActionNoise, PlantPerturbation, make_condition_env

__all__ = ["PendubotThrowVectorEnv"]

ID = "PendubotThrow-v0"
#: Columns of the release record (N, 10): the single env's release infos.
_RELEASE = {
    "release_time": 0,  # s
    "release_position": slice(1, 3),  # m, (x, y) from joint 1
    "release_velocity": slice(3, 5),  # m/s
    "landing_point": slice(5, 7),  # m, (x, floor_y)
    "flight_time": 7,  # s
    "apex_height": 8,  # m
    "objective": 9,  # m
}
_RECORD = 10


@numba.njit
def _tip(l1, l2, q1, q2, dq1, dq2):  # pragma: no cover - compiled
    """The tip of link 2 (x, y) (m) and its velocity (vx, vy) (m/s), as
    :func:`~pendubot_gym.models.pendubot.tip_position` and
    :func:`~pendubot_gym.models.pendubot.tip_velocity` compute them (libm's sin and cos,
    the same operations)."""
    q12 = q1 + q2
    c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q12), math.sin(q12)
    w12 = dq1 + dq2
    x = l1 * c1 + l2 * c12
    y = l1 * s1 + l2 * s12
    vx = -l1 * s1 * dq1 - l2 * s12 * w12
    vy = l1 * c1 * dq1 + l2 * c12 * w12
    return x, y, vx, vy


@numba.njit
def _release(
    i, X, geo, reach, floor_y, height, two, steps, dt, R, success, rewards, held, terminated
):  # pragma: no cover - compiled
    """Env ``i`` lets the ball go from its state ``X[i]``: the single env's ``_release``.
    The tip's position and velocity on the env's plant (``geo[i]``: l1, l2 (m), g
    (m/s^2)), the ball's flight to the floor ``y = floor_y`` (m) in closed form
    (:func:`pendubot_gym.sim.ballistic_flight`'s arithmetic; ``two`` is 2.0, given at
    run time so that ``t**2`` stays libm's ``pow`` as Python's is, not ``t * t``), or no
    flight from below the floor. Writes the record ``R[i]`` (:data:`_RELEASE`) and
    ``success[i]`` (the objective beyond ``reach[i]``, m), and ends the episode: the
    reward ``rewards[i]`` the objective (m: the apex height with ``height``, else the
    landing distance), ``held[i]`` false, ``terminated[i]`` true."""
    l1, l2, g = geo[i, 0], geo[i, 1], geo[i, 2]
    px, py, vx, vy = _tip(l1, l2, X[i, 0], X[i, 1], X[i, 2], X[i, 3])
    if py < floor_y:  # a plant longer than the floor allows: the ball lands where it is
        t, landing, apex = 0.0, px, py
    else:
        t = (vy + math.sqrt(vy * vy + 2.0 * g * (py - floor_y))) / g
        t_apex = vy / g
        if 0.0 > t_apex:  # Python's max(vy / g, 0.0)
            t_apex = 0.0
        landing = px + vx * t
        apex = py + vy * t_apex - 0.5 * g * math.pow(t_apex, two)
    value = apex if height else landing
    r = R[i]
    r[0] = steps[i] * dt
    r[1], r[2], r[3], r[4] = px, py, vx, vy
    r[5], r[6] = landing, floor_y
    r[7], r[8], r[9] = t, apex, value
    success[i] = value > reach[i]
    rewards[i] = value
    held[i] = False
    terminated[i] = True


@numba.njit
def _paper_rule(i, X, geo):  # pragma: no cover - compiled
    """The single env's ``_paper_rule`` for env ``i``: the tip in the first quadrant,
    turning counter-clockwise about joint 1."""
    x, y, vx, vy = _tip(geo[i, 0], geo[i, 1], X[i, 0], X[i, 1], X[i, 2], X[i, 3])
    return x > 0 and y > 0 and x * vy - y * vx > 0


def _step_batch_impl(
    X, P, actions, active, h, n_sub, limit, max_steps, speed, vb, agent, height, geo, reach,
    floor_y, two, steps, torque, command, let_go, M, held, diverged, success, R, obs,
    rewards, terminated, truncated, W, tmp, work,
    noise_on, noise0, noise1, delay_on, delay, queue0, queue1, queue_k0, queue_k1,
    ideal_io, lag, lag_queue, lag_k, sigma, z,
    encoder, dt, enc_step, enc_last, enc_diffs, enc_k,
):  # pragma: no cover - compiled  # fmt: skip
    """Advance every env ``i`` with ``active[i]`` by one control period.

    ``X`` (N, 4) the true states (rad, rad/s), ``P`` (N, 10) each env's model of the
    arm with the ball (:attr:`~pendubot_gym.models.pendubot.PendubotParams.vector`),
    ``actions`` (N, 1) or (N, 2) the normalised torque and, with ``agent``, the
    release command (float64, finite); ``h`` the RK4 step (s), ``n_sub`` the substeps
    per period, ``limit`` the torque limit (N m), ``max_steps`` the episode's steps,
    ``speed`` the escape speed (rad/s) and ``vb`` the observation's velocity bound;
    ``height`` the objective (apex height, else distance), ``geo`` (N, 3) the plants'
    l1, l2 (m) and g (m/s^2), ``reach`` (N,) their success distance (m), ``floor_y``
    (m), ``two`` 2.0 (see :func:`_release`).

    Updates ``steps``, ``torque`` and ``command`` (N m), ``M`` (N, 4) the measured
    state the observation shows, ``held``, and writes ``obs`` (N, 7) float32,
    ``rewards``, ``terminated`` (a release or a divergence), ``truncated``,
    ``diverged``, ``success`` and, at a release, the record ``R`` (N, 10)
    (:data:`_RELEASE`). ``let_go`` (N,) is scratch: the agent's release this step.
    The action path is the swing-up batch's, per action entry (:func:`_action` on
    ``noise0``/``queue0`` for the torque, ``noise1``/``queue1`` for the release
    command), then :func:`_actuate` unless ``ideal_io``, and with ``encoder`` the
    measurement (:func:`_measure`). The single env's ``step``, term for term: a
    release ends the episode with the observation of the last measurement (the
    held flag 0); a divergence with the stopped true state's, reward 0.

    The envs go in chunks of :data:`_LANES` (chunk ``c`` owns the scratch ``W[c]``,
    ``tmp[c]``, ``work[c]``), integrated together by :func:`_rk4_chunk` (an agent's
    release lane too, its result dropped), an env beyond the vectorised sin and cos
    again by the single env's integrator. Compiled twice: serial, and with the chunks
    over threads (``prange``).
    """
    n = X.shape[0]
    L = _LANES
    for c in numba.prange((n + L - 1) // L):
        i0 = c * L
        m = min(L, n - i0)
        for i in range(i0, i0 + m):
            if not active[i]:
                continue
            a = _action(i, actions[i, 0], noise_on, noise0, delay_on, delay, queue0, queue_k0)
            if agent:
                r = _action(i, actions[i, 1], noise_on, noise1, delay_on, delay, queue1, queue_k1)
                let_go[i] = r > 0.0
            command[i] = a * limit
            if ideal_io:
                torque[i] = command[i]
            else:
                torque[i] = _actuate(i, command[i], limit, lag, lag_queue, lag_k, sigma, z)
        Wc = W[c]
        kick = _load_chunk(Wc, X, torque, P, i0, m)
        _rk4_chunk(Wc, m, h, n_sub, P, i0, kick, tmp[c])
        for j in range(m):
            i = i0 + j
            if not active[i]:
                continue
            rewards[i] = 0.0
            terminated[i] = diverged[i] = False
            release = (i, X, geo, reach, floor_y, height, two, steps, dt, R, success)
            if agent and let_go[i]:  # from the step's start, not integrated
                _release(*release, rewards, held, terminated)
            else:
                if Wc[_S * L + j] <= trig.TRIG_BOUND:
                    q1, q2 = Wc[_X * L + j], Wc[(_X + 1) * L + j]
                    dq1, dq2 = Wc[(_X + 2) * L + j], Wc[(_X + 3) * L + j]
                else:  # beyond the vectorised sin and cos: the single env's integrator
                    _INTEGRATE(X[i], torque[i], P[i], h, n_sub, work[c])
                    q1, q2, dq1, dq2 = X[i, 0], X[i, 1], X[i, 2], X[i, 3]
                steps[i] += 1
                escaped = not (
                    math.isfinite(q1)
                    and math.isfinite(q2)
                    and abs(dq1) <= speed
                    and abs(dq2) <= speed
                )
                if escaped:  # stopped where it is, at the speed bound (finite observations)
                    q1, q2 = _stopped(q1, speed), _stopped(q2, speed)
                    dq1 = min(max(_stopped(dq1, speed), -speed), speed)
                    dq2 = min(max(_stopped(dq2, speed), -speed), speed)
                X[i, 0], X[i, 1], X[i, 2], X[i, 3] = q1, q2, dq1, dq2
                if escaped:  # the observation shows the true state
                    M[i, 0], M[i, 1], M[i, 2], M[i, 3] = q1, q2, dq1, dq2
                    diverged[i] = terminated[i] = True
                elif not agent and _paper_rule(i, X, geo):
                    _release(*release, rewards, held, terminated)
            truncated[i] = not terminated[i] and steps[i] >= max_steps
            if not terminated[i]:
                if encoder:
                    m1, m2, w1, w2 = _measure(
                        i, X[i, 0], X[i, 1], dt, enc_step, enc_last, enc_diffs, enc_k
                    )
                    M[i, 0], M[i, 1], M[i, 2], M[i, 3] = m1, m2, w1, w2
                else:
                    M[i, 0], M[i, 1], M[i, 2], M[i, 3] = X[i, 0], X[i, 1], X[i, 2], X[i, 3]
        if not encoder:
            _observe_chunk(Wc, M, i0, m)
        for j in range(m):
            i = i0 + j
            if not active[i]:
                continue
            if encoder:
                _observe(obs, i, M[i, 0], M[i, 1], M[i, 2], M[i, 3], vb, vb)
            else:
                _observe_from(obs, i, Wc, j, M[i, 0], M[i, 1], M[i, 2], M[i, 3], vb, vb)
            obs[i, 6] = 1.0 if held[i] else 0.0


_step_batch = numba.njit(_step_batch_impl)
_step_batch_threads = numba.njit(parallel=True)(_step_batch_impl)


@numba.njit
def _start_throw(
    mask, X, M, held, diverged, success, R, obs, queue1, queue_k1, encoder, enc_last
):  # pragma: no cover - compiled
    """The throw's part of an episode's start for every env ``i`` with ``mask[i]``
    (after the swing-up batch's :func:`~pendubot_gym.vector.swingup._start_batch`: the
    counters, rings, encoders and observation): the ball held, no release record
    (NaN), the release command's delay ring emptied, the measured state ``M[i]`` the
    sensor's reset reading (the quantised angles and zero velocities with
    ``encoder``)."""
    for i in range(X.shape[0]):
        if not mask[i]:
            continue
        held[i] = True
        diverged[i] = success[i] = False
        R[i, :] = math.nan
        queue1[i, :] = 0.0
        queue_k1[i] = 0
        if encoder:
            M[i, 0], M[i, 1], M[i, 2], M[i, 3] = enc_last[i, 0], enc_last[i, 1], 0.0, 0.0
        else:
            M[i, :] = X[i, :]
        obs[i, 6] = 1.0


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


def _batch_settings(num_envs, autoreset_mode, num_threads, kwargs: dict):
    """A batch's ``num_envs`` (a positive integer), ``autoreset_mode`` (an
    :class:`~gymnasium.vector.AutoresetMode` or its value) and ``num_threads`` (1 up to
    numba's ``NUMBA_NUM_THREADS``), checked: ``(n, mode, threads)``. ``kwargs`` are the
    single env's: ``max_episode_steps`` is taken out (``gym.make_vec`` passes the
    spec's None; a number is a ValueError: the env's ``episode_time`` is its
    episodes' length), a ``render_mode`` is a ValueError (the batch does not render)."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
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
    if kwargs.pop("max_episode_steps", None) is not None:
        raise ValueError(
            "max_episode_steps: a native vector env's episodes last the env's episode_time; "
            "give episode_time="
        )
    if kwargs.get("render_mode") is not None:
        raise ValueError("render_mode: the native vector env does not render; render a single env")
    return int(num_envs), mode, int(num_threads)


def _seed_list(seed, n: int) -> list:
    """Each env's seed of ``reset(seed=seed)``: None for every env, ``seed + i`` for an
    int, or a list of ``n`` seeds as it is (Gymnasium's ``SyncVectorEnv`` rule)."""
    if seed is None:
        return [None] * n
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (list, tuple)) and len(seed) == n:
        return list(seed)
    raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {seed!r}")


def _run_kernel(serial, threaded, args: tuple, num_threads: int, n: int) -> None:
    """``serial(*args)`` on the calling thread, or ``threaded(*args)`` (the same kernel
    compiled with ``prange``) on ``num_threads`` of numba's threads when there are
    more than one and more than one chunk of :data:`_LANES` envs of ``n``; the
    caller's numba thread count is kept."""
    if num_threads == 1 or n <= _LANES:  # one chunk: one thread
        serial(*args)
        return
    threads = numba.get_num_threads()
    numba.set_num_threads(num_threads)
    try:
        threaded(*args)
    finally:
        numba.set_num_threads(threads)  # the caller's again


class PendubotThrowVectorEnv(VectorEnv):
    """``num_envs`` PendubotThrow-v0 envs stepped together in compiled code.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.throw.PendubotThrowEnv`,
    checked by building one), for every env of the batch, but ``render_mode`` (the
    batch does not render: render a single env) and ``max_episode_steps`` (the env's
    ``episode_time`` sets its episodes' length).

    Args:
        num_envs: the number of envs N, a positive integer.
        autoreset_mode: Gymnasium's :class:`~gymnasium.vector.AutoresetMode` (or its
            value): ``NEXT_STEP`` (default; the step after an episode's end resets that
            env, its action ignored, reward 0), ``SAME_STEP`` (the ending step resets it
            and returns the start's observation, the last one in
            ``info["final_obs"]`` and its info in ``info["final_info"]``) or
            ``DISABLED`` (reset envs yourself, ``reset(options={"reset_mask": m})``;
            a step after a release or divergence that was not reset is a RuntimeError).
        condition: a model-error condition of :data:`pendubot_gym.wrappers.CONDITIONS`,
            each env drawing its own per episode: the batch of N
            :func:`~pendubot_gym.wrappers.make_condition_env` envs (default ``"nominal"``).
        num_threads: the threads that step the batch, 1 (default: the calling thread)
            up to numba's ``NUMBA_NUM_THREADS``; more than 1 splits the chunks of 64
            envs (from 65 envs on) over numba's threading layer, with the same numbers
            bit for bit.
        **kwargs: the single env's.

    Spaces: ``single_observation_space`` (7,) and ``single_action_space`` ((1,) with
    ``release="paper"``, (2,) with ``release="agent"``) are the single env's;
    ``observation_space`` (N, 7), ``action_space`` (N, 1) or (N, 2).

    ``reset(seed=s)`` seeds env ``i`` with ``s + i`` (a list seeds each), as
    Gymnasium's ``SyncVectorEnv`` does, its condition's generators too;
    ``options={"state": x0}`` starts every env (x0 of shape (4,)) or each (N, 4) from
    exactly that state.

    ``info`` after every step and reset, each an array over the envs with its
    ``_key`` mask, the single env's keys: ``state`` (N, 4) float64 copies of the
    true states (rad, rad/s), ``time`` (s), ``torque`` and ``torque_command`` (N m),
    ``held``, ``diverged``, ``is_success``; the release's ``release_time`` (s),
    ``release_position`` (N, 2) (m), ``release_velocity`` (N, 2) (m/s),
    ``landing_point`` (N, 2) (m), ``flight_time`` (s), ``apex_height`` and
    ``objective`` (m), masked to the envs whose ball left this step (NaN elsewhere,
    where the single env has no such key); under a condition that changes the
    plant, ``plant_mass``, ``plant_length`` (scales) and ``plant_friction`` (N, 2)
    (the single env's ``info["plant"]``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        condition: str = "nominal",
        num_threads: int = 1,
        **kwargs: Any,
    ) -> None:
        n, mode, threads = _batch_settings(num_envs, autoreset_mode, num_threads, kwargs)
        #: Threads the kernel runs on (1: the calling thread; more: numba's ``prange``).
        self.num_threads = threads
        #: One env under the condition, built from the kwargs: their checks, the
        #: constants, the spaces and the condition's wrappers (what each env draws).
        self.template = make_condition_env(ID, condition, **kwargs)
        self.condition = condition
        wrappers = _wrappers(self.template)
        self._plant = wrappers.get(PlantPerturbation)
        self._delayer = wrappers.get(ActionDelay)
        self._noiser = wrappers.get(ActionNoise)
        t: th.PendubotThrowEnv = self.template.unwrapped
        self.num_envs = n
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.single_observation_space = t.observation_space
        self.single_action_space = t.action_space
        self.observation_space = batch_space(t.observation_space, n)
        self.action_space = batch_space(t.action_space, n)
        self.release_mode, self.objective = t.release_mode, t.objective
        self._agent = t.release_mode == "agent"
        self._n_act = 2 if self._agent else 1
        self.dt, self.substeps, self.torque_limit = t.dt, t._sim.substeps, t.torque_limit
        self.floor_y = t.floor_y
        self.nominal_params = t.nominal_params
        self._h = t._sim.h
        self._max_steps = t._max_steps
        #: The true states (N, 4) (rad, rad/s), each env's model of the arm with the
        #: ball (N, 10) and its plant's l1, l2 (m) and g (m/s^2) (N, 3), success reach (m).
        self.states = np.zeros((n, 4))
        self.plant_params = np.tile(t.params.vector, (n, 1))
        self._geo = np.tile([t.params.l1, t.params.l2, t.params.g], (n, 1))
        self._reach = np.full(n, th.SUCCESS_REACH * (t.params.l1 + t.params.l2))
        self._plants = {
            "plant_mass": np.ones(n),
            "plant_length": np.ones(n),
            "plant_friction": np.zeros((n, 2)),
        }
        self._steps = np.zeros(n, dtype=np.int64)
        self._torque, self._command = np.zeros(n), np.zeros(n)
        self._measured = np.zeros((n, 4))
        self._held = np.ones(n, dtype=bool)
        self._diverged = np.zeros(n, dtype=bool)
        self._success = np.zeros(n, dtype=bool)
        self._record = np.full((n, _RECORD), np.nan)
        self._let_go = np.zeros(n, dtype=bool)
        self._obs = np.zeros((n, 7), dtype=np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        # The swing-up start's region bookkeeping, which the throw has not: scratch.
        self._no_target = np.zeros(4)
        self._no_entered = np.zeros(n, dtype=np.int64)
        self._no_region = np.zeros(n, dtype=bool)
        # The kernel's scratch, per chunk of _LANES envs: its work rows, the Coulomb
        # impulse's state, the single env integrator's work.
        chunks = (n + _LANES - 1) // _LANES
        self._chunk_work = np.zeros((chunks, _ROWS * _LANES))
        self._kick_state = np.zeros((chunks, 4))
        self._work = np.zeros((chunks, 5, 4))
        # The condition's action path: noise levels per episode, delays per episode,
        # a ring of delayed values per action entry.
        self._sigma = np.zeros(n)
        self._no_noise = np.zeros(n)
        #: The mask of every env, read only (shared by the infos of every step).
        self._every = np.ones(n, dtype=bool)
        self._every.flags.writeable = False
        self._delay = np.zeros(n, dtype=np.int64)
        longest = 0
        if self._delayer is not None:
            spec = self._delayer.delay_spec
            longest = int(max(spec) if isinstance(spec, (tuple, list)) else spec)
        self._queue = np.zeros((n, max(longest, 1)), dtype=np.float32)
        self._queue_k = np.zeros(n, dtype=np.int64)
        self._queue1 = np.zeros((n, max(longest, 1)), dtype=np.float32)
        self._queue_k1 = np.zeros(n, dtype=np.int64)
        # The env's actuator (torque_delay, torque_noise) and sensor (encoder).
        act = t.actuator
        self._lag, self._torque_noise = act.delay_steps, act.noise_std
        self._ideal_io = not (self._lag or self._torque_noise)
        self._lag_queue = np.zeros((n, max(self._lag, 1)))
        self._lag_k = np.zeros(n, dtype=np.int64)
        self._encoder = isinstance(t.sensor, EncoderSensor)
        sensor = t.sensor if self._encoder else EncoderSensor(t.dt)
        self._enc_step, n_average = sensor.step, sensor.n_average
        self._enc_last = np.zeros((n, 2))
        self._enc_diffs = np.zeros((n, n_average, 2))
        self._enc_k = np.zeros(n, dtype=np.int64)
        # Each env's generators: the env's own (start states, torque noise) and its
        # condition's (plants, delays, action noise), as the single env's wrappers hold.
        self._env_rng = NormalStreams(n)
        self._noise_rng = NormalStreams(n)
        self._plant_rng: list = [None] * n
        self._delay_rng: list = [None] * n
        self._needs_reset = True

    # --- seeding and starts ------------------------------------------------------------
    def _seed(self, seed, mask: np.ndarray) -> None:
        """The generators of each env of ``mask`` (N,) bool, as the single env's
        ``reset(seed=...)`` and its condition's wrappers make them: env ``i`` seeded
        ``seed + i``, or ``seed[i]`` (Gymnasium's ``SyncVectorEnv`` rule, which reseeds
        only the envs it resets)."""
        for i, s in enumerate(_seed_list(seed, self.num_envs)):
            if not mask[i] or (s is None and self._env_rng.rngs[i] is not None):
                continue  # no seed: every generator goes on
            self._env_rng.set(i, seeding.np_random(s)[0])
            self._noise_rng.set(i, ActionNoise.generator(s))
            self._plant_rng[i] = PlantPerturbation.generator(s)
            self._delay_rng[i] = ActionDelay.generator(s)

    def _start(self, mask: np.ndarray, state=None) -> None:
        """Start a new episode in every env of ``mask``: its condition's draws (plant,
        delay, noise level), then its state: ``state`` ((4,) or (N, 4)), else the
        paper's x0 plus the single env's start noise from the env's generator."""
        idx = np.flatnonzero(mask)
        x0 = np.array(th.PAPER_X0)
        for i in idx:
            if self._plant is not None:
                plant = self._plant.draw(self._plant_rng[i])
                params = pb.scaled(self.nominal_params, **plant)
                self.plant_params[i] = params.vector
                self._geo[i] = params.l1, params.l2, params.g
                self._reach[i] = th.SUCCESS_REACH * (params.l1 + params.l2)
                self._plants["plant_mass"][i] = plant["mass"]
                self._plants["plant_length"][i] = plant["length"]
                self._plants["plant_friction"][i] = plant["friction"]
            if state is None:
                rng = self._env_rng.sync(i)
                self.states[i] = x0 + rng.uniform(-0.01, 0.01, size=4)
            if self._delayer is not None:
                self._delay[i] = self._delayer.draw(self._delay_rng[i])
            if self._noiser is not None:
                self._sigma[i] = self._noiser.draw(self._noise_rng.sync(i))
        if state is not None:
            self.states[idx] = state if state.ndim == 1 else state[idx]
        vb = th.VELOCITY_BOUND
        _start_batch(
            self.states, mask, self._no_target, self._no_entered, self._steps, self._torque,
            self._command, self._obs, self._no_region, vb, vb, self._queue, self._queue_k,
            self._lag_queue, self._lag_k, self._encoder, self._enc_step, self._enc_last,
            self._enc_diffs, self._enc_k,
        )  # fmt: skip
        _start_throw(
            mask, self.states, self._measured, self._held, self._diverged, self._success,
            self._record, self._obs, self._queue1, self._queue_k1, self._encoder,
            self._enc_last,
        )  # fmt: skip

    def _options(self, options: dict | None):
        """``options["state"]`` as (4,) or (N, 4) float64 and ``options["reset_mask"]``
        as (N,) bool, each None if not given; a ValueError for anything else."""
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {options!r}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options.get("state") is not None and np.ndim(options["state"]) == 2:
            state = np.asarray(options.pop("state"), dtype=np.float64)
            reset_state(options, 4)  # no other option
            if state.shape != (self.num_envs, 4) or not np.all(np.isfinite(state)):
                raise ValueError(
                    f'options["state"] must be 4 finite numbers or ({self.num_envs}, 4), '
                    f"got shape {state.shape}"
                )
        else:  # one state for every env, the single env's check
            state = reset_state(options, 4)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f'options["reset_mask"] must be a bool array of shape ({self.num_envs},), '
                    f"got {mask!r}"
                )
            if self.autoreset_mode != AutoresetMode.DISABLED and not mask.all():
                raise ValueError(
                    'options["reset_mask"] resets some envs only with autoreset_mode DISABLED'
                )
        return state, mask

    # --- the VectorEnv API ---------------------------------------------------------------
    def reset(self, *, seed=None, options: dict | None = None):
        state, mask = self._options(options)
        mask = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        if self._needs_reset and not mask.all():
            raise ValueError('the first reset starts every env: no options["reset_mask"]')
        self._seed(seed, mask)
        self._start(mask, state)
        self._autoreset[mask] = False
        self._rewards[mask] = 0.0
        self._terminated[mask] = self._truncated[mask] = False
        self._needs_reset = False
        return self._obs.copy(), self._info(mask)

    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}: call reset() before step()")
        a = _action_array(actions, self.num_envs, self._n_act)
        active = ~self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED and self._terminated.any():
            i = int(np.flatnonzero(self._terminated)[0])
            why = "diverged" if self._diverged[i] else "released the ball"
            raise RuntimeError(
                f"{type(self).__name__}: step() after env {i} terminated ({why}) with "
                'autoreset_mode DISABLED; reset it: reset(options={"reset_mask": mask})'
            )
        noise0 = noise1 = self._no_noise
        if self._noiser is not None:  # one normal per action entry, in the entries' order
            noisy = active & (self._sigma != 0.0)
            noise0 = self._noise_rng.take(noisy) * self._sigma
            if self._agent:
                noise1 = self._noise_rng.take(noisy) * self._sigma
        z = self._env_rng.take(active) if self._torque_noise else self._no_noise
        args = (
            self.states, self.plant_params, a, active, self._h, self.substeps,
            self.torque_limit, self._max_steps, th.ESCAPE_SPEED, th.VELOCITY_BOUND, self._agent,
            self.objective == "height", self._geo, self._reach, self.floor_y, 2.0,
            self._steps, self._torque, self._command, self._let_go, self._measured,
            self._held, self._diverged, self._success, self._record, self._obs,
            self._rewards, self._terminated, self._truncated, self._chunk_work,
            self._kick_state, self._work,
            self._noiser is not None, noise0, noise1, self._delayer is not None, self._delay,
            self._queue, self._queue1, self._queue_k, self._queue_k1,
            self._ideal_io, self._lag, self._lag_queue, self._lag_k, self._torque_noise, z,
            self._encoder, self.dt, self._enc_step, self._enc_last, self._enc_diffs,
            self._enc_k,
        )  # fmt: skip
        _run_kernel(_step_batch, _step_batch_threads, args, self.num_threads, self.num_envs)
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
            for key in _RELEASE:  # the single env has them after a release only
                final_info[f"_{key}"] = done & ~self._held
            self._start(done)
            obs = self._obs.copy()
            infos = self._info(self._every)  # the ended envs' are their starts'
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = done
        return obs, rewards, terminated, truncated, infos

    def _info(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The info arrays of every env (their masks ``mask``; the release's keys
        masked to the envs of ``mask`` whose ball left), the single env's keys."""
        info = {
            "state": self.states.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque.copy(),
            "torque_command": self._command.copy(),
            "held": self._held.copy(),
            "diverged": self._diverged.copy(),
            "is_success": self._success.copy(),
        }
        for key, col in _RELEASE.items():
            info[key] = self._record[:, col].copy()
        if self._plant is not None:
            info.update({k: v.copy() for k, v in self._plants.items()})
        if mask is not self._every:
            mask = mask.copy()
            mask.flags.writeable = False  # one mask for every key: read only
        released = mask & ~self._held
        released.flags.writeable = False
        for key in list(info):
            info[f"_{key}"] = released if key in _RELEASE else mask
        return info
