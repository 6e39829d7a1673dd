"""PendubotSwingUp-v0 as a native Gymnasium vector env: N arms advanced in one
compiled call.

``gym.make_vec("PendubotSwingUp-v0", num_envs=N, vectorization_mode="vector_entry_point",
**kwargs)`` builds :class:`PendubotSwingUpVectorEnv`. One numba kernel
(:func:`_step_batch`) steps every env: the action's clip, the RK4 substeps of the
model the single env integrates, the divergence check, the balancing region, the
reward and the observation, in the single env's order of operations, so that a
vector env of N and N single envs seeded alike give the same numbers bit for bit
(``tests/test_vector_swingup.py``). Python runs only per episode: the start states
of the envs that reset, drawn from each env's own generator as the single env
draws them.

The layout is for the CPU's vector units: the envs go in chunks of 64, whose states
are copied into one array of rows of 64 (structure of arrays, :data:`_ROWS` rows)
and advanced together, stage by stage, by loops over the chunk that LLVM
vectorises (:func:`_rk4_chunk`, :func:`_derive_chunk`): the arithmetic of
:func:`pendubot_gym.sim.rk4_integrator` on
:func:`pendubot_gym.models.pendubot.state_derivative`, operation for operation, its
sines and cosines by :mod:`pendubot_gym.models.trig` (no libm call, which would keep
the loop scalar). The Coulomb impulse runs per env after each substep, only in
chunks with friction; an env whose angles leave the range of the branch-free sin
and cos is stepped again by the single env's integrator. The observation's float32
cosines and sines, which the single env takes from libm, come vectorised too where
they are certainly libm's float32s, from libm elsewhere (:func:`_observe_chunk`).
``num_threads`` spreads the chunks over threads.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from pendubot_gym.envs import swingup as su
from pendubot_gym.envs.hardware import EncoderSensor
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models import trig
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector.batch import NativeBatch, compiled_twice

__all__ = ["PendubotSwingUpVectorEnv"]

ID = "PendubotSwingUp-v0"
_INTEGRATE = rk4_integrator(pb.state_derivative)
_TWO_PI_SQ = 2.0 * math.pi**2


@numba.njit
def _wrap(a):  # pragma: no cover - compiled
    """:func:`pendubot_gym.models.pendubot.wrap_angle` of a float: [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit
def _observe(obs, i, q1, q2, dq1, dq2, v1, v2):  # pragma: no cover - compiled
    """The single env's ``_obs`` into row ``i`` of ``obs``: (cos q1, sin q1, cos q2,
    sin q2, dq1, dq2) (float32, libm's sin and cos as the single env's ``math``), the
    velocities clipped to (v1, v2)."""
    obs[i, 0] = math.cos(q1)
    obs[i, 1] = math.sin(q1)
    obs[i, 2] = math.cos(q2)
    obs[i, 3] = math.sin(q2)
    obs[i, 4] = min(max(dq1, -v1), v1)
    obs[i, 5] = min(max(dq2, -v2), v2)


@numba.njit
def _stopped(v, speed):  # pragma: no cover - compiled
    """A diverged state's value as the single env stops it: NaN 0, +-inf +-speed."""
    if math.isnan(v):
        return 0.0
    if v == math.inf:
        return speed
    if v == -math.inf:
        return -speed
    return v


@numba.njit
def _in_region(x, target):  # pragma: no cover - compiled
    e1 = _wrap(x[0] - target[0])
    e2 = _wrap(x[1] - target[1])
    return (
        abs(e1) < su.REGION_Q1
        and abs(e2) < su.REGION_Q2
        and abs(x[2]) < su.REGION_DQ
        and abs(x[3]) < su.REGION_DQ
    )


@numba.njit
def _action(i, a, noise_on, noise, delay_on, delay, queue, queue_k):  # pragma: no cover
    """The action env ``i`` acts on: through the condition's ActionNoise (``a + noise``
    clipped, as float32) and ActionDelay (clipped, as float32, ``delay[i]`` steps
    late from the ring ``queue[i]``), as :mod:`pendubot_gym.wrappers.model_error`
    passes it on."""
    if noise_on:
        a = np.float32(min(max(a + noise[i], -1.0), 1.0))
    if delay_on:
        a = np.float32(min(max(a, -1.0), 1.0))
        d = delay[i]
        if d > 0:
            j = queue_k[i] % d
            late = queue[i, j]
            queue[i, j] = a
            queue_k[i] += 1
            a = late
    return min(max(float(a), -1.0), 1.0)


@numba.njit
def _actuate(i, command, limit, lag, lag_queue, lag_k, sigma, z):  # pragma: no cover
    """The applied torque: :class:`~pendubot_gym.envs.hardware.TorqueActuator`'s
    ``apply`` (the command ``lag`` steps late, plus ``sigma z``, clipped)."""
    u = command
    if lag > 0:
        j = lag_k[i] % lag
        u = lag_queue[i, j]
        lag_queue[i, j] = command
    lag_k[i] += 1
    if sigma != 0.0:
        u += sigma * z[i]
    return min(max(u, -limit), limit)


@numba.njit
def _measure(i, q1, q2, dt, step, last, diffs, k):  # pragma: no cover - compiled
    """:class:`~pendubot_gym.envs.hardware.EncoderSensor`'s ``measure`` of env ``i``'s
    angles ``(q1, q2)``: the quantised angles and the means of the last finite
    differences ``(m1, m2, v1, v2)``."""
    n = diffs.shape[1]
    row = k[i] % n
    m1 = step * np.rint(q1 / step)
    m2 = step * np.rint(q2 / step)
    diffs[i, row, 0] = (m1 - last[i, 0]) / dt
    diffs[i, row, 1] = (m2 - last[i, 1]) / dt
    last[i, 0], last[i, 1] = m1, m2
    k[i] += 1
    t1 = t2 = 0.0
    for r in range(n):
        t1 += diffs[i, r, 0]
        t2 += diffs[i, r, 1]
    return m1, m2, t1 / n, t2 / n


#: Envs per chunk of the batch kernel: the lanes its loops run over (vectorised), with
#: their work rows of _LANES float64 each in one array of _ROWS * _LANES (13 kB, in L1).
_LANES = 64
_X, _T, _A = 0, 4, 8  # first rows of the state, a stage's state, the RK4 sum (4 rows each)
_K = 12  # a stage's accelerations (2 rows)
_U, _P, _S = 14, 15, 25  # the torque, the 10 parameter rows, the sum of |q1| + |q2|
_ROWS = 26


@numba.njit(error_model="numpy")
def _derive_chunk(W, m):  # pragma: no cover - compiled
    """The accelerations of the ``m`` lanes of a chunk's work ``W`` (:data:`_ROWS`
    rows of :data:`_LANES`) at their stage states (rows ``_T``), into rows ``_K``: the
    arithmetic of :func:`~pendubot_gym.models.pendubot.state_derivative`, its sines
    and cosines by the branch-free :func:`~pendubot_gym.models.trig.sincos_reduced`,
    so that the loop vectorises. Those are the single env's bits while
    ``|q| <= TRIG_BOUND``: row ``_S`` sums ``|q1| + |q2|`` to tell (NaN for a NaN).
    (numpy's error model: a division without a zero check, which the single env's
    never takes, D(q) being positive definite.)"""
    L = _LANES
    for j in range(m):
        o = _T * L + j
        q1, q2, dq1, dq2 = W[o], W[o + L], W[o + 2 * L], W[o + 3 * L]
        o = _P * L + j
        p = (
            W[o], W[o + L], W[o + 2 * L], W[o + 3 * L], W[o + 4 * L],
            W[o + 5 * L], W[o + 6 * L], W[o + 7 * L], W[o + 8 * L], W[o + 9 * L],
        )  # fmt: skip
        W[_S * L + j] += abs(q1) + abs(q2)
        s1, c1 = trig.sincos_reduced(q1)
        s2, c2 = trig.sincos_reduced(q2)
        s12, c12 = trig.sincos_reduced(q1 + q2)
        ddq1, ddq2 = pb.kernel_accelerations(p, c1, c2, s2, c12, dq1, dq2, W[_U * L + j])
        W[_K * L + j] = ddq1
        W[(_K + 1) * L + j] = ddq2


@numba.njit
def _rk4_chunk(W, m, h, n_sub, P, i0, kick, tmp):  # pragma: no cover - compiled
    """``n_sub`` RK4 steps of ``h`` (s) of the ``m`` lanes of a chunk's work ``W``:
    :func:`pendubot_gym.sim.rk4_integrator`'s arithmetic, stage by stage over the lanes
    (:func:`_derive_chunk` and the stages' sums, loops that LLVM vectorises). With
    ``kick``, each lane's Coulomb impulse after each step
    (:func:`~pendubot_gym.models.pendubot.coulomb_impulse`, of env ``i0 + j``'s
    parameters ``P[i0 + j]``, on the lane's state copied to ``tmp`` (4,)), as the
    integrator applies it."""
    L = _LANES
    X0, X1, X2, X3 = _X * L, (_X + 1) * L, (_X + 2) * L, (_X + 3) * L
    T0, T1, T2, T3 = _T * L, (_T + 1) * L, (_T + 2) * L, (_T + 3) * L
    A0, A1, A2, A3 = _A * L, (_A + 1) * L, (_A + 2) * L, (_A + 3) * L
    K0, K1 = _K * L, (_K + 1) * L
    for _ in range(n_sub):
        for j in range(m):  # k1 at x
            W[T0 + j], W[T1 + j] = W[X0 + j], W[X1 + j]
            W[T2 + j], W[T3 + j] = W[X2 + j], W[X3 + j]
        _derive_chunk(W, m)
        for j in range(m):
            d0, d1, d2, d3 = W[T2 + j], W[T3 + j], W[K0 + j], W[K1 + j]
            W[A0 + j], W[A1 + j], W[A2 + j], W[A3 + j] = d0, d1, d2, d3
            W[T0 + j] = W[X0 + j] + 0.5 * h * d0
            W[T1 + j] = W[X1 + j] + 0.5 * h * d1
            W[T2 + j] = W[X2 + j] + 0.5 * h * d2
            W[T3 + j] = W[X3 + j] + 0.5 * h * d3
        _derive_chunk(W, m)  # k2
        for j in range(m):
            d0, d1, d2, d3 = W[T2 + j], W[T3 + j], W[K0 + j], W[K1 + j]
            W[A0 + j] += 2.0 * d0
            W[A1 + j] += 2.0 * d1
            W[A2 + j] += 2.0 * d2
            W[A3 + j] += 2.0 * d3
            W[T0 + j] = W[X0 + j] + 0.5 * h * d0
            W[T1 + j] = W[X1 + j] + 0.5 * h * d1
            W[T2 + j] = W[X2 + j] + 0.5 * h * d2
            W[T3 + j] = W[X3 + j] + 0.5 * h * d3
        _derive_chunk(W, m)  # k3
        for j in range(m):
            d0, d1, d2, d3 = W[T2 + j], W[T3 + j], W[K0 + j], W[K1 + j]
            W[A0 + j] += 2.0 * d0
            W[A1 + j] += 2.0 * d1
            W[A2 + j] += 2.0 * d2
            W[A3 + j] += 2.0 * d3
            W[T0 + j] = W[X0 + j] + h * d0
            W[T1 + j] = W[X1 + j] + h * d1
            W[T2 + j] = W[X2 + j] + h * d2
            W[T3 + j] = W[X3 + j] + h * d3
        _derive_chunk(W, m)  # k4
        for j in range(m):
            d0, d1, d2, d3 = W[T2 + j], W[T3 + j], W[K0 + j], W[K1 + j]
            W[X0 + j] += h / 6.0 * (W[A0 + j] + d0)
            W[X1 + j] += h / 6.0 * (W[A1 + j] + d1)
            W[X2 + j] += h / 6.0 * (W[A2 + j] + d2)
            W[X3 + j] += h / 6.0 * (W[A3 + j] + d3)
        if kick:
            for j in range(m):
                for k in range(4):
                    tmp[k] = W[(_X + k) * L + j]
                pb.coulomb_impulse(tmp, P[i0 + j], h)
                for k in range(4):
                    W[(_X + k) * L + j] = tmp[k]


#: Relative margin of :func:`_observe_chunk`: libm's sin and cos are within 2^-40 of
#: :mod:`pendubot_gym.models.trig`'s (both are within 1 ulp, 2^-52, of the exact values).
_LIBM_MARGIN = 2.0**-40


@numba.njit(inline="always")
def _as_float32(v):  # pragma: no cover - compiled
    """``float32(v)`` (as a float64) if every double within ``|v| 2^-40`` of ``v`` rounds
    to it, NaN otherwise (a rounding boundary nearby, or ``v`` NaN)."""
    e = abs(v) * _LIBM_MARGIN
    f = np.float32(v)
    return np.float64(f) if np.float32(v - e) == np.float32(v + e) else math.nan


@numba.njit
def _observe_chunk(W, X, i0, m):  # pragma: no cover - compiled
    """The observation's sines and cosines of the ``m`` envs of a chunk (states ``X[i0 +
    j]``), vectorised: rows ``_A .. _A + 3`` of ``W`` get (cos q1, sin q1, cos q2, sin q2)
    as float32 (in float64) where they are certainly the float32 of libm's values, the
    single env's, and NaN where that takes libm (q beyond TRIG_BOUND, or a float32
    rounding boundary within 2^-40 of the value: about 1 in 30000), as
    :func:`_observe_from` does then."""
    L = _LANES
    for j in range(m):
        W[_T * L + j], W[(_T + 1) * L + j] = X[i0 + j, 0], X[i0 + j, 1]
    for j in range(m):
        q1, q2 = W[_T * L + j], W[(_T + 1) * L + j]
        s1, c1 = trig.sincos_reduced(q1)
        s2, c2 = trig.sincos_reduced(q2)
        near1 = abs(q1) <= trig.TRIG_BOUND
        near2 = abs(q2) <= trig.TRIG_BOUND
        W[_A * L + j] = _as_float32(c1) if near1 else math.nan
        W[(_A + 1) * L + j] = _as_float32(s1) if near1 else math.nan
        W[(_A + 2) * L + j] = _as_float32(c2) if near2 else math.nan
        W[(_A + 3) * L + j] = _as_float32(s2) if near2 else math.nan


@numba.njit
def _observe_from(obs, i, W, j, q1, q2, dq1, dq2, v1, v2):  # pragma: no cover - compiled
    """:func:`_observe` of env ``i`` (lane ``j`` of its chunk) from :func:`_observe_chunk`'s
    values, libm's sin and cos where those are NaN."""
    L = _LANES
    c1, s1 = W[_A * L + j], W[(_A + 1) * L + j]
    c2, s2 = W[(_A + 2) * L + j], W[(_A + 3) * L + j]
    obs[i, 0] = math.cos(q1) if math.isnan(c1) else c1
    obs[i, 1] = math.sin(q1) if math.isnan(s1) else s1
    obs[i, 2] = math.cos(q2) if math.isnan(c2) else c2
    obs[i, 3] = math.sin(q2) if math.isnan(s2) else s2
    obs[i, 4] = min(max(dq1, -v1), v1)
    obs[i, 5] = min(max(dq2, -v2), v2)


@numba.njit
def _load_chunk(W, X, U, P, i0, m):  # pragma: no cover - compiled
    """Envs ``i0 .. i0 + m - 1`` into a chunk's work ``W``: states ``X`` (N, 4), torques
    ``U`` (N,), parameters ``P`` (N, 10), the sum of angles zeroed. Returns whether any
    of them has Coulomb friction (the impulse to apply)."""
    L = _LANES
    kick = False
    for j in range(m):
        i = i0 + j
        for k in range(4):
            W[(_X + k) * L + j] = X[i, k]
        W[_U * L + j] = U[i]
        for k in range(10):
            W[(_P + k) * L + j] = P[i, k]
        W[_S * L + j] = 0.0
        kick = kick or P[i, 8] != 0.0 or P[i, 9] != 0.0
    return kick


def _step_batch_impl(
    X, P, actions, active, h, n_sub, target, limit, max_steps, v1, v2,
    steps, entered, torque, command, applied, obs, rewards, terminated, truncated,
    in_region, W, tmp, work,
    noise_on, noise, delay_on, delay, queue, queue_k, z,
    ideal_io, lag, lag_queue, lag_k, sigma, encoder, dt, enc_step, enc_last, enc_diffs, enc_k,
):  # pragma: no cover - compiled  # fmt: skip
    """Advance every env ``i`` with ``active[i]`` by one control period.

    ``X`` (N, 4) states (rad, rad/s), ``P`` (N, p) each env's model parameters
    (:attr:`~pendubot_gym.models.pendubot.PendubotParams.vector`), ``actions`` (N, 1)
    normalised torques (float64, finite), ``h`` the RK4 step (s) and ``n_sub`` the
    substeps per period, ``target`` (4,) the target state, ``limit`` the torque limit,
    ``max_steps`` the episode's steps, ``(v1, v2)`` the observation's velocity bounds.
    Updates ``steps``, ``entered`` (the step the current stay in the region began,
    -1 outside), ``torque``, ``command`` and ``applied`` (the action acted on) (N,),
    and writes ``obs`` (N, 6) float32,
    ``rewards``, ``terminated`` (diverged), ``truncated`` and ``in_region`` (N,).
    The condition's action path (:func:`_action`: ``noise`` (N,) this step's,
    ``delay`` (N,) steps with the rings ``queue`` (N, D) float32), the actuator's
    unless ``ideal_io`` (:func:`_actuate`: ``lag`` steps, ``sigma z`` noise) and, with
    ``encoder``, the measured state (:func:`_measure`) the observation is of. The
    single env's ``step``, term for term.

    The envs go in chunks of :data:`_LANES` (chunk ``c`` owns the scratch ``W[c]``
    (_ROWS * _LANES), ``tmp[c]`` (4,) and ``work[c]`` (5, 4)):
    their actions, then their RK4 substeps together (:func:`_rk4_chunk`, vectorised
    over the chunk), the end of the step env by env, the observations' sines and
    cosines together (:func:`_observe_chunk`), then the rest env by env. An env whose angles reached
    :data:`~pendubot_gym.models.trig.TRIG_BOUND` (or went non-finite) during the step
    is integrated again from its start by the single env's integrator, whose sin and
    cos fall back to libm there: the same numbers as the single env in every case.
    Compiled twice: serial, and with the chunks over threads (``prange``).
    """
    speed = su.DIVERGENCE_SPEED
    n = X.shape[0]
    L = _LANES
    for c in numba.prange((n + L - 1) // L):
        i0 = c * L
        m = min(L, n - i0)
        for i in range(i0, i0 + m):
            if not active[i]:
                continue
            a = _action(i, actions[i, 0], noise_on, noise, delay_on, delay, queue, queue_k)
            applied[i] = a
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
            if Wc[_S * L + j] <= trig.TRIG_BOUND:
                q1, q2 = Wc[_X * L + j], Wc[(_X + 1) * L + j]
                dq1, dq2 = Wc[(_X + 2) * L + j], Wc[(_X + 3) * L + j]
            else:  # beyond the vectorised sin and cos: the single env's integrator
                _INTEGRATE(X[i], torque[i], P[i], h, n_sub, work[c])
                q1, q2, dq1, dq2 = X[i, 0], X[i, 1], X[i, 2], X[i, 3]
            steps[i] += 1
            diverged = not (
                math.isfinite(q1) and math.isfinite(q2) and abs(dq1) <= speed and abs(dq2) <= speed
            )
            if diverged:  # stop the arm where it is, at the speed bound (finite observations)
                q1, q2 = _stopped(q1, speed), _stopped(q2, speed)
                dq1 = min(max(_stopped(dq1, speed), -speed), speed)
                dq2 = min(max(_stopped(dq2, speed), -speed), speed)
            X[i, 0], X[i, 1], X[i, 2], X[i, 3] = q1, q2, dq1, dq2
            terminated[i] = diverged
        if not encoder:
            _observe_chunk(Wc, X, i0, m)
        for j in range(m):
            i = i0 + j
            if not active[i]:
                continue
            q1, q2, dq1, dq2 = X[i, 0], X[i, 1], X[i, 2], X[i, 3]
            e1 = _wrap(q1 - target[0])
            e2 = _wrap(q2 - target[1])
            inside = (
                abs(e1) < su.REGION_Q1
                and abs(e2) < su.REGION_Q2
                and abs(dq1) < su.REGION_DQ
                and abs(dq2) < su.REGION_DQ
            )
            if not inside:
                entered[i] = -1
            elif entered[i] < 0:
                entered[i] = steps[i]
            a = applied[i]
            rewards[i] = (
                -(e1 * e1 + e2 * e2) / _TWO_PI_SQ
                - 0.001 * (dq1 * dq1 + dq2 * dq2)
                - 0.01 * a * a
                + (1.0 if inside else 0.0)
            )
            if encoder:
                m1, m2, w1, w2 = _measure(i, q1, q2, dt, enc_step, enc_last, enc_diffs, enc_k)
                _observe(obs, i, m1, m2, w1, w2, v1, v2)
            else:
                _observe_from(obs, i, Wc, j, q1, q2, dq1, dq2, v1, v2)
            truncated[i] = not terminated[i] and steps[i] >= max_steps
            in_region[i] = inside


_step_batch, _step_batch_threads = compiled_twice(_step_batch_impl)


@numba.njit
def _start_batch(
    X, mask, target, entered, steps, torque, command, obs, in_region, v1, v2,
    lag_queue, lag_k, encoder, enc_step, enc_last, enc_diffs, enc_k,
):  # pragma: no cover - compiled  # fmt: skip
    """The start of an episode for every env ``i`` with ``mask[i]`` (its state set in
    ``X`` already): the counters, the actuator's delay ring, the encoders' reading, the
    region and the observation (of the quantised angles and zero velocities with
    ``encoder``)."""
    for i in range(X.shape[0]):
        if not mask[i]:
            continue
        steps[i] = 0
        torque[i] = command[i] = 0.0
        lag_queue[i, :] = 0.0
        lag_k[i] = 0
        inside = _in_region(X[i], target)
        in_region[i] = inside
        entered[i] = 0 if inside else -1
        if encoder:
            enc_diffs[i, :, :] = 0.0
            enc_k[i] = 0
            for j in range(2):
                enc_last[i, j] = enc_step * np.rint(X[i, j] / enc_step)
            o = obs[i]
            o[0] = math.cos(enc_last[i, 0])
            o[1] = math.sin(enc_last[i, 0])
            o[2] = math.cos(enc_last[i, 1])
            o[3] = math.sin(enc_last[i, 1])
            o[4] = 0.0
            o[5] = 0.0
        else:
            _observe(obs, i, X[i, 0], X[i, 1], X[i, 2], X[i, 3], v1, v2)


class _PendubotBatch(NativeBatch):
    """The Pendubot's part of a native batch, shared by the swing-up's and the throw's:
    the true states (N, 4) and each env's model parameters (N, 10) on its plant
    (:func:`~pendubot_gym.models.pendubot.scaled` of the nominal model), the actuator
    (``torque_delay``, ``torque_noise``: :func:`_actuate`, its normals from each env's
    own generator), the sensor (``sensor="encoder"``: :func:`_measure`) and the scratch
    of the chunked kernels (:data:`_LANES` envs a chunk, one thread a chunk)."""

    _serial_envs = _LANES  # one chunk: one thread

    def _setup(self, t) -> None:
        n = self.num_envs
        self.dt, self.torque_limit = t.dt, t.torque_limit
        self.nominal_params = t.nominal_params
        #: The true states (N, 4) (rad, rad/s) and each env's model parameters (N, 10).
        self.states = np.zeros((n, 4))
        self.plant_params = np.tile(t.params.vector, (n, 1))
        self._steps = np.zeros(n, dtype=np.int64)
        self._torque, self._command = np.zeros(n), np.zeros(n)
        # The kernel's scratch, per chunk of _LANES envs: its work rows, the Coulomb
        # impulse's state, the single env integrator's work.
        chunks = (n + _LANES - 1) // _LANES
        self._chunk_work = np.zeros((chunks, _ROWS * _LANES))
        self._kick_state = np.zeros((chunks, 4))
        self._work = np.zeros((chunks, 5, 4))
        # The env's actuator (torque_delay, torque_noise) and sensor (encoder).
        act = t.actuator
        self._lag, self._torque_noise = act.delay_steps, act.noise_std
        self._ideal_io = not (self._lag or self._torque_noise)  # the command as it is
        self._lag_queue = np.zeros((n, max(self._lag, 1)))
        self._lag_k = np.zeros(n, dtype=np.int64)
        self._encoder = isinstance(t.sensor, EncoderSensor)
        sensor = t.sensor if self._encoder else EncoderSensor(t.dt)
        self._enc_step, n_average = sensor.step, sensor.n_average
        self._enc_last = np.zeros((n, 2))
        self._enc_diffs = np.zeros((n, n_average, 2))
        self._enc_k = np.zeros(n, dtype=np.int64)
        #: The kernels' last arguments, the actuator's and the sensor's (the arrays
        #: updated in place: a pickle keeps them these very arrays).
        self._io = (
            self._ideal_io, self._lag, self._lag_queue, self._lag_k, self._torque_noise,
            self._encoder, self.dt, self._enc_step, self._enc_last, self._enc_diffs,
            self._enc_k,
        )  # fmt: skip

    def _set_plant(self, i: int, plant: dict) -> pb.PendubotParams:
        """Env ``i``'s model on its plant ``plant``; returns its parameters."""
        params = pb.scaled(self.nominal_params, **plant)
        self.plant_params[i] = params.vector
        return params

    def _start_arm(self, mask, target, entered, in_region, v1, v2) -> None:
        """:func:`_start_batch` of the envs of ``mask``: the counters, the actuator's
        delay ring, the encoders, the region of
        ``target`` (``entered`` and ``in_region``) and the observation (velocity bounds
        ``v1``, ``v2``)."""
        _start_batch(
            self.states, mask, target, entered, self._steps, self._torque, self._command,
            self._obs, in_region, v1, v2, self._lag_queue, self._lag_k, self._encoder,
            self._enc_step, self._enc_last, self._enc_diffs, self._enc_k,
        )  # fmt: skip

    def _normals(self, active: np.ndarray) -> np.ndarray:
        """The torque noise's standard normals of the ``active`` envs this step (N,), from
        each env's generator (without torque noise: any (N,) array, not read)."""
        return self._env_rng.take(active) if self._torque_noise else self._sigma


class PendubotSwingUpVectorEnv(_PendubotBatch):
    """``num_envs`` PendubotSwingUp-v0 envs stepped together in compiled code; what every
    native batch shares (the arguments, seeding, reset options and masks, autoreset
    modes, ``max_episode_steps``, the infos' masks, threads, the start sampler) is
    :class:`~pendubot_gym.vector.batch.NativeBatch`'s.

    The kwargs are the single env's (:class:`~pendubot_gym.envs.swingup.PendubotSwingUpEnv`).
    ``num_threads`` more than 1 splits the chunks of 64 envs (from 65 envs on) over
    numba's threading layer (``prange``; ``NUMBA_THREADING_LAYER`` chooses, e.g.
    ``omp`` or ``workqueue``): every env is computed by the same code whatever thread
    runs it.

    Spaces: ``single_observation_space`` (6,) and ``single_action_space`` (1,) are the
    single env's; ``observation_space`` (N, 6), ``action_space`` (N, 1).

    Reset options: ``"state"``, (4,) or (N, 4) (rad, rad/s); without it, each env starts
    hanging plus the single env's start noise (uniform, +-0.05) from its generator.

    ``info``: ``state`` (N, 4) float64 copies of the true states, ``time`` (s),
    ``torque`` and ``torque_command`` (N m), ``in_region``, ``is_success``,
    ``swingup_time`` (s; NaN where the single env's is None), ``diverged``; under a
    condition that changes the plant, ``plant_mass``, ``plant_length`` (scales) and
    ``plant_friction`` (N, 2).
    """

    ID = ID

    def _setup(self, t: su.PendubotSwingUpEnv) -> None:
        super()._setup(t)
        n = self.num_envs
        self.substeps = t.substeps
        self._h = t.dt / t.substeps
        self._target = np.array(t.target_state, dtype=np.float64)
        self._max_steps, self._hold_steps = t._max_steps, t._hold_steps
        self._v1, self._v2 = su.VELOCITY_BOUNDS
        self._start_state, self._start_noise = np.array(su.HANGING_STATE), 0.05
        self._entered = np.full(n, -1, dtype=np.int64)
        self._applied = np.zeros(n)
        self._in_region = np.zeros(n, dtype=bool)

    def _begin(self, mask: np.ndarray) -> None:
        self._start_arm(mask, self._target, self._entered, self._in_region, self._v1, self._v2)

    def _advance(self, actions: np.ndarray, active: np.ndarray) -> None:
        args = (
            self.states, self.plant_params, actions, active, self._h, self.substeps, self._target,
            self.torque_limit, self._max_steps, self._v1, self._v2, self._steps, self._entered,
            self._torque, self._command, self._applied, self._obs, self._rewards,
            self._terminated, self._truncated, self._in_region, self._chunk_work,
            self._kick_state, self._work,
            self._noiser is not None, self._noise[0], self._delayer is not None, self._delay,
            self._queue[0], self._queue_k[0], self._normals(active), *self._io,
        )  # fmt: skip
        self._run(_step_batch, _step_batch_threads, args)

    def _ended(self, i: int) -> str:
        return "diverged"

    def _info_arrays(self) -> dict[str, np.ndarray]:
        entered = self._entered
        return {
            "state": self.states.copy(),
            "time": self._steps * self.dt,
            "torque": self._torque.copy(),
            "torque_command": self._command.copy(),
            "in_region": self._in_region.copy(),
            "is_success": (entered >= 0) & (self._steps - entered >= self._hold_steps),
            "swingup_time": np.where(entered >= 0, entered * self.dt, np.nan),
            "diverged": self._terminated.copy(),
        }
