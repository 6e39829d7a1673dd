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

import numba
import numpy as np

from pendubot_gym.envs import throw as th
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models import trig
from pendubot_gym.vector.batch import compiled_twice
from pendubot_gym.vector.swingup import (
    _INTEGRATE,
    _LANES,
    _S,
    _X,
    _action,
    _actuate,
    _load_chunk,
    _measure,
    _observe,
    _observe_chunk,
    _observe_from,
    _PendubotBatch,
    _rk4_chunk,
    _stopped,
)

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
    noise_on, noise0, noise1, delay_on, delay, queue0, queue1, queue_k0, queue_k1, z,
    ideal_io, lag, lag_queue, lag_k, sigma, encoder, dt, enc_step, enc_last, enc_diffs, enc_k,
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
    command, unread with ``agent`` false), then :func:`_actuate` unless ``ideal_io``,
    and with ``encoder`` the measurement (:func:`_measure`). The single env's
    ``step``, term for term: a release ends the episode with the observation of the
    last measurement (the held flag 0); a divergence with the stopped true state's,
    reward 0.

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


_step_batch, _step_batch_threads = compiled_twice(_step_batch_impl)


@numba.njit
def _start_throw(
    mask, X, M, held, diverged, success, R, obs, encoder, enc_last
):  # pragma: no cover - compiled
    """The throw's part of an episode's start for every env ``i`` with ``mask[i]``
    (after the swing-up batch's :func:`~pendubot_gym.vector.swingup._start_batch`: the
    counters, the actuator's ring, the encoders and the observation): the ball held, no
    release record (NaN), the measured state ``M[i]`` the
    sensor's reset reading (the quantised angles and zero velocities with
    ``encoder``)."""
    for i in range(X.shape[0]):
        if not mask[i]:
            continue
        held[i] = True
        diverged[i] = success[i] = False
        R[i, :] = math.nan
        if encoder:
            M[i, 0], M[i, 1], M[i, 2], M[i, 3] = enc_last[i, 0], enc_last[i, 1], 0.0, 0.0
        else:
            M[i, :] = X[i, :]
        obs[i, 6] = 1.0


class PendubotThrowVectorEnv(_PendubotBatch):
    """``num_envs`` PendubotThrow-v0 envs stepped together in compiled code; what every
    native batch shares (the arguments, seeding, reset options and masks, autoreset
    modes, ``max_episode_steps``, the infos' masks, threads, the start sampler) is
    :class:`~pendubot_gym.vector.batch.NativeBatch`'s.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.throw.PendubotThrowEnv`).
    With autoreset ``DISABLED`` a step after a release or a divergence that was not
    reset is a RuntimeError. ``num_threads`` more than 1 splits the chunks of 64 envs
    (from 65 envs on) over numba's threading layer, with the same numbers bit for bit.

    Spaces: ``single_observation_space`` (7,) and ``single_action_space`` ((1,) with
    ``release="paper"``, (2,) with ``release="agent"``) are the single env's;
    ``observation_space`` (N, 7), ``action_space`` (N, 1) or (N, 2).

    Reset options: ``"state"``, (4,) or (N, 4) (rad, rad/s); without it, each env starts
    at the paper's x0 plus the single env's start noise (uniform, +-0.01) from its
    generator.

    ``info``, the single env's keys: ``state`` (N, 4) float64 copies of the true states
    (rad, rad/s), ``time`` (s), ``torque`` and ``torque_command`` (N m), ``held``,
    ``diverged``, ``is_success``; the release's ``release_time`` (s),
    ``release_position`` (N, 2) (m), ``release_velocity`` (N, 2) (m/s),
    ``landing_point`` (N, 2) (m), ``flight_time`` (s), ``apex_height`` and
    ``objective`` (m), masked to the envs whose ball left this step (NaN elsewhere,
    where the single env has no such key); under a condition that changes the plant,
    ``plant_mass``, ``plant_length`` (scales) and ``plant_friction`` (N, 2).
    """

    ID = ID

    def _setup(self, t: th.PendubotThrowEnv) -> None:
        super()._setup(t)
        n = self.num_envs
        self.release_mode, self.objective = t.release_mode, t.objective
        self._agent = t.release_mode == "agent"
        self.substeps, self.floor_y = t._sim.substeps, t.floor_y
        self._h = t._sim.h
        self._max_steps = t._max_steps
        self._start_state, self._start_noise = np.array(th.PAPER_X0), 0.01
        #: Each env's plant's l1, l2 (m) and g (m/s^2) (N, 3) and success reach (m).
        self._geo = np.tile([t.params.l1, t.params.l2, t.params.g], (n, 1))
        self._reach = np.full(n, th.SUCCESS_REACH * (t.params.l1 + t.params.l2))
        self._measured = np.zeros((n, 4))
        self._held = np.ones(n, dtype=bool)
        self._diverged = np.zeros(n, dtype=bool)
        self._success = np.zeros(n, dtype=bool)
        self._record = np.full((n, _RECORD), np.nan)
        self._let_go = np.zeros(n, dtype=bool)
        # The swing-up start's region bookkeeping, which the throw has not: scratch.
        self._no_target = np.zeros(4)
        self._no_entered = np.zeros(n, dtype=np.int64)
        self._no_region = np.zeros(n, dtype=bool)

    def _set_plant(self, i: int, plant: dict) -> pb.PendubotParams:
        params = super()._set_plant(i, plant)
        self._geo[i] = params.l1, params.l2, params.g
        self._reach[i] = th.SUCCESS_REACH * (params.l1 + params.l2)
        return params

    def _begin(self, mask: np.ndarray) -> None:
        vb = th.VELOCITY_BOUND
        self._start_arm(mask, self._no_target, self._no_entered, self._no_region, vb, vb)
        _start_throw(
            mask, self.states, self._measured, self._held, self._diverged, self._success,
            self._record, self._obs, self._encoder, self._enc_last,
        )  # fmt: skip

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        args = (
            self.states, self.plant_params, actions, active, self._h, self.substeps,
            self.torque_limit, self._max_steps, th.ESCAPE_SPEED, th.VELOCITY_BOUND, self._agent,
            self.objective == "height", self._geo, self._reach, self.floor_y, 2.0,
            self._steps, self._torque, self._command, self._let_go, self._measured,
            self._held, self._diverged, self._success, self._record, self._obs,
            self._rewards, self._terminated, self._truncated, self._chunk_work,
            self._kick_state, self._work,
            self._noiser is not None, self._noise[0], self._noise[-1],
            self._delayer is not None, self._delay, self._queue[0], self._queue[-1],
            self._queue_k[0], self._queue_k[-1], self._normals(active), *self._io,
        )  # fmt: skip
        self._run(_step_batch, _step_batch_threads, args)

    def _ended(self, i: int) -> str:
        return "diverged" if self._diverged[i] else "released the ball"

    def _info_arrays(self) -> dict[str, np.ndarray]:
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
        return info

    def _narrow_masks(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """The release's keys: masked to the envs of ``mask`` whose ball left."""
        released = mask & ~self._held
        released.flags.writeable = False
        return dict.fromkeys(_RELEASE, released)
