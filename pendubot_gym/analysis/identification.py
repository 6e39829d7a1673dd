"""Energy-based identification of the Pendubot's parameters.

Block & Spong, "Identification using the energy theorem". The kinetic and the
potential energy of the arm are linear in theta1..theta5 (eqs. 5, 6)::

    K = sum_i DK_i theta_i,   V = sum_i DV_i theta_i,   DL_i = DK_i + DV_i

with, for the five parameters of eq. (2)::

    DK_1 = dq1^2 / 2        DK_2 = dq1^2 / 2 + dq1 dq2 + dq2^2 / 2
    DK_3 = cos q2 (dq1^2 + dq1 dq2)                     DK_4 = DK_5 = 0
    DV_4 = g sin q1         DV_5 = g sin(q1 + q2)       DV_1 = DV_2 = DV_3 = 0.

The energy theorem (eq. 7, friction neglected) equates the work of the motor
to the change of the total energy, one linear equation per sample ``t_k``
(eq. 8, with ``DL_i(t_0)`` subtracted)::

    integral_{t_0}^{t_k} tau dq1 dt = sum_i (DL_i(t_k) - DL_i(t_0)) theta_i.

The paper approximates the integral by the trapezoidal rule, drops the first
ten samples and solves the stacked equations by non-negative least squares
(MATLAB ``nnls``); :func:`identify_energy` does exactly that, and needs no
acceleration. :func:`record_trajectory` records the data from a Pendubot env
driven by an open-loop torque (:func:`make_excitation`).

Which input identifies best. With exact measurements (``sensor="ideal"``)
any input that moves the arm does (errors of order 1e-4). With 1024-count
encoders the velocity is a three-sample finite difference: noisy (about 0.2
rad/s) and late by 1.5 control periods. The lag matters in the work integral
wherever the torque changes while link 1 moves, which ruins sinusoidal inputs
(their net work is a small difference of large in- and outflows); it matters in
the kinetic energy the more the faster the arm moves, and the noise the more
the slower it moves. The default, ``"pulse"``, is the paper's step switched off
at the end of the first swing (2.5 V for 0.6 s on the ``block_spong`` arm):
its work is fixed once link 1 is at rest, and the free swinging that follows
is fast enough for the encoders but bounded by the energy put in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import nnls

from pendubot_gym.episodes import run_episode
from pendubot_gym.models import pendubot as pb

__all__ = [
    "DEFAULT_AMPLITUDE",
    "EXCITATIONS",
    "PULSE_WIDTH",
    "THETA_NAMES",
    "EnergyIdentification",
    "Trajectory",
    "energy_identification",
    "energy_regressors",
    "identify_energy",
    "make_excitation",
    "paired_torque",
    "record_trajectory",
    "torque_unit",
    "work_integral",
]

#: Names of the parameters, in the order :func:`identify_energy` returns them.
THETA_NAMES = ("theta1", "theta2", "theta3", "theta4", "theta5")


# --------------------------------------------------------------------------
# The identification (the paper's MATLAB listing).
# --------------------------------------------------------------------------


def _is_real(value: Any) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


def _array(name: str, value: Any, shape: tuple[int, ...], text: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers of shape {text}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {text} = {shape}, got {arr.shape}")
    finite = np.isfinite(arr).reshape(shape[0], -1).all(axis=1) if arr.size else np.ones(0, bool)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        raise ValueError(f"{name} must be finite; sample {k} is {arr[k]}")
    return arr


def _check_inputs(t, q, dq, tau, g, skip):
    try:
        t = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("t must be an array of numbers of shape (N,)") from None
    if t.ndim != 1:
        raise ValueError(f"t must have shape (N,), got {t.shape}")
    n = t.shape[0]
    t = _array("t", t, (n,), "(N,)")
    q = _array("q", q, (n, 2), "(N, 2)")
    dq = _array("dq", dq, (n, 2), "(N, 2)")
    tau = _array("tau", tau, (n,), "(N,)")
    if not (_is_real(g) and math.isfinite(g) and g > 0):
        raise ValueError(f"g must be a positive finite number, got {g!r}")
    if not (isinstance(skip, (int, np.integer)) and not isinstance(skip, bool) and skip >= 1):
        raise ValueError(f"skip must be a positive integer (samples), got {skip!r}")
    if n < int(skip) + 5:
        raise ValueError(
            f"need at least skip + 5 = {int(skip) + 5} samples for five parameters, got {n}"
        )
    if not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    return t, q, dq, tau, float(g), int(skip)


def energy_regressors(q, dq, g: float = 9.81) -> np.ndarray:
    """The energy regressors DL_i = DK_i + DV_i of Block & Spong (eqs. 5, 6), shape (..., 5).

    ``DL @ (theta1, ..., theta5)`` is the total energy K + V of each sample.

    Args:
        q: joint angles (..., 2) (rad): q1 from the horizontal, q2 relative to link 1.
        dq: joint velocities (..., 2) (rad/s).
        g: gravitational acceleration in the parameters' length unit per s^2
            (9.81 for the per-metre ``block_spong`` set, 386 for the per-inch one).

    Returns:
        (..., 5): DL_1..DL_3 = DK_1..DK_3 in rad^2/s^2 (times theta1..theta3,
        [torque unit] s^2, they give energy in torque unit x rad), DL_4, DL_5 =
        DV_4, DV_5 in length unit / s^2.
    """
    q = np.asarray(q, dtype=np.float64)
    dq = np.asarray(dq, dtype=np.float64)
    q1, q2 = q[..., 0], q[..., 1]
    dq1, dq2 = dq[..., 0], dq[..., 1]
    dl1 = 0.5 * dq1**2
    dl2 = 0.5 * dq1**2 + dq1 * dq2 + 0.5 * dq2**2
    dl3 = np.cos(q2) * (dq1**2 + dq1 * dq2)
    dl4 = g * np.sin(q1)
    dl5 = g * np.sin(q1 + q2)
    return np.stack([dl1, dl2, dl3, dl4, dl5], axis=-1)


def work_integral(t, dq1, tau) -> np.ndarray:
    """Work of the motor from ``t[0]`` to each ``t[k]``, shape (N,), the left side of eq. (8).

    The cumulative trapezoidal rule on ``tau * dq1`` (the paper's repeated
    ``trapz(t(1:k), taudq1(1:k))``), 0 at ``t[0]``. Units: torque unit x rad.
    """
    return cumulative_trapezoid(
        np.asarray(tau, dtype=np.float64) * np.asarray(dq1, dtype=np.float64),
        np.asarray(t, dtype=np.float64),
        initial=0.0,
    )


@dataclass(frozen=True)
class EnergyIdentification:
    """The result of :func:`energy_identification`.

    Attributes:
        theta: identified theta1..theta5 (5,), units of eq. (2): [torque unit] s^2
            for theta1..theta3, [torque unit] s^2 / [length unit] for theta4, theta5.
        residual: ``||DL theta - W||`` of the least-squares problem (torque unit x rad).
        relative_residual: ``residual / ||W||``.
        condition_number: 2-norm condition number of the regressor DL with each
            column scaled to unit norm (how well the motion separates the
            parameters, independent of their units); ``inf`` if a column is zero.
        n_equations: rows of the least-squares problem, ``N - skip``.
        regressor: DL (N - skip, 5), rows ``DL_i(t_k) - DL_i(t_0)``, ``k >= skip``.
        work: W (N - skip,), the work integrals from ``t_0`` to ``t_k``.
    """

    theta: np.ndarray
    residual: float
    relative_residual: float
    condition_number: float
    n_equations: int
    regressor: np.ndarray = field(repr=False)
    work: np.ndarray = field(repr=False)

    def as_params(self, base: pb.PendubotParams) -> pb.PendubotParams:
        """``base`` with theta1..theta5 replaced by the identified ones (validated again)."""
        return base.replace(
            **{name: float(v) for name, v in zip(THETA_NAMES, self.theta, strict=True)}
        )

    def as_dict(self) -> dict[str, Any]:
        """theta1..theta5 and the diagnostics as plain floats (for JSON)."""
        return {
            **{name: float(v) for name, v in zip(THETA_NAMES, self.theta, strict=True)},
            "residual": self.residual,
            "relative_residual": self.relative_residual,
            "condition_number": self.condition_number,
            "n_equations": self.n_equations,
        }


def energy_identification(t, q, dq, tau, g: float = 9.81, skip: int = 10) -> EnergyIdentification:
    """Identify theta1..theta5 by the energy theorem; the parameters and diagnostics.

    Block & Spong, "Identification using the energy theorem" and its MATLAB
    listing: the regressors DL_i (eqs. 5, 6; :func:`energy_regressors`) at
    ``t_k`` minus those at ``t_0``; the work integral of ``tau dq1`` from ``t_0``
    to ``t_k`` by the cumulative trapezoidal rule (eq. 8; :func:`work_integral`);
    one equation per sample ``k = skip, ..., N - 1`` (the listing: ``skip = 10``);
    solved by non-negative least squares (:func:`scipy.optimize.nnls`).
    Friction is neglected, as in the paper.

    Args:
        t: sample times (N,) (s), strictly increasing.
        q: joint angles (N, 2) (rad) in the model's convention (q1 from the
            horizontal, counter-clockwise; q2 relative to link 1), wrapped or not.
        dq: joint velocities (N, 2) (rad/s).
        tau: shoulder torque (N,) in the parameters' torque unit (volts for
            ``block_spong``), the value that multiplies ``dq[k, 0]`` in the
            trapezoid; for a torque held over each control period use
            :func:`paired_torque` (what :func:`record_trajectory` returns).
        g: gravitational acceleration of the parameters (length unit / s^2).
        skip: samples dropped at the start; the first equation uses ``t[skip]``.

    Raises:
        ValueError: on arrays of the wrong shape or with non-finite values, a
            ``t`` that does not increase, a bad ``g`` or ``skip``, or fewer than
            ``skip + 5`` samples.
    """
    t, q, dq, tau, g, skip = _check_inputs(t, q, dq, tau, g, skip)
    dl = energy_regressors(q, dq, g)
    regressor = dl[skip:] - dl[0]
    work = work_integral(t, dq[:, 0], tau)[skip:]
    theta, residual = nnls(regressor, work)
    norms = np.linalg.norm(regressor, axis=0)
    if np.all(norms > 0):
        cond = float(np.linalg.cond(regressor / norms))
    else:
        cond = math.inf
    w_norm = float(np.linalg.norm(work))
    return EnergyIdentification(
        theta=theta,
        residual=float(residual),
        relative_residual=float(residual) / w_norm if w_norm > 0 else math.inf,
        condition_number=cond,
        n_equations=int(regressor.shape[0]),
        regressor=regressor,
        work=work,
    )


def identify_energy(t, q, dq, tau, g: float = 9.81, skip: int = 10) -> np.ndarray:
    """theta1..theta5 (5,) from a recorded trajectory by the energy theorem (Block & Spong).

    The paper's method (eqs. 5-8 and its MATLAB listing): the least-squares
    problem ``sum_i (DL_i(t_k) - DL_i(t_0)) theta_i = integral_{t_0}^{t_k} tau
    dq1 dt`` for ``k = skip .. N-1``, the integral by the cumulative trapezoidal
    rule, solved by non-negative least squares.

    Args:
        t: sample times (N,) (s).
        q: joint angles (N, 2) (rad), q1 from the horizontal, q2 relative.
        dq: joint velocities (N, 2) (rad/s).
        tau: shoulder torque (N,) (torque unit), paired with ``dq`` sample by
            sample (see :func:`paired_torque`).
        g: gravitational acceleration (length unit / s^2) of the parameters.
        skip: samples dropped at the start (10 in the paper).

    Returns:
        (5,) float64: theta1..theta3 in [torque unit] s^2, theta4 and theta5 in
        [torque unit] s^2 / [length unit] (eq. 2).

    :func:`energy_identification` takes the same arguments and returns the
    residual and the condition number of the regressor too; both raise
    ValueError on bad input.
    """
    return energy_identification(t, q, dq, tau, g=g, skip=skip).theta


# --------------------------------------------------------------------------
# Open-loop excitation and recording from an env.
# --------------------------------------------------------------------------

#: Named open-loop inputs of :func:`make_excitation`.
EXCITATIONS = ("pulse", "step", "chirp", "multisine")

#: Default amplitude of each named excitation, as a fraction of the env's torque limit.
DEFAULT_AMPLITUDE = {"pulse": 0.25, "step": 0.25, "chirp": 0.1, "multisine": 0.1}

#: Width (s) of the ``"pulse"``: about the first swing of the ``block_spong`` arm.
PULSE_WIDTH = 0.6

#: Frequencies (Hz) of the chirp (start, end) and of the multisine components.
CHIRP_BAND = (0.2, 3.0)
MULTISINE_FREQUENCIES = (0.3, 0.7, 1.1, 1.7, 2.3)


def make_excitation(
    name: str, amplitude: float, duration: float, *, width: float = PULSE_WIDTH
) -> Callable[[float], float]:
    """An open-loop torque ``u(t)`` (t in s, u in the torque unit) by name.

    * ``"pulse"``: ``amplitude`` for ``0 <= t < width``, then 0 (the paper's
      step, switched off at the end of the first swing; the default).
    * ``"step"``: ``amplitude`` from ``t = 0`` on (the paper's input).
    * ``"chirp"``: ``amplitude sin(2 pi (f0 t + (f1 - f0) t^2 / (2 duration)))``,
      a linear sweep from ``CHIRP_BAND = (f0, f1)`` Hz over ``duration``.
    * ``"multisine"``: the sum of sines at ``MULTISINE_FREQUENCIES`` (Hz) with
      Schroeder phases, scaled to a peak of ``amplitude``.

    ``|u(t)| <= |amplitude|`` for every t.
    """
    if not (_is_real(amplitude) and math.isfinite(amplitude)):
        raise ValueError(f"amplitude must be a finite number, got {amplitude!r}")
    if not (_is_real(duration) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if not (_is_real(width) and math.isfinite(width) and width > 0):
        raise ValueError(f"width must be a positive number of seconds, got {width!r}")
    a, T, w = float(amplitude), float(duration), float(width)
    if name == "pulse":
        return lambda t: a if t < w else 0.0
    if name == "step":
        return lambda t: a
    if name == "chirp":
        f0, f1 = CHIRP_BAND
        rate = (f1 - f0) / T
        return lambda t: a * math.sin(2.0 * math.pi * (f0 * t + 0.5 * rate * t * t))
    if name == "multisine":
        freqs = np.asarray(MULTISINE_FREQUENCIES)
        m = freqs.size
        phases = -np.pi * np.arange(1, m + 1) * np.arange(m) / m  # Schroeder
        # The components are multiples of 0.1 Hz: the sum repeats every 10 s.
        grid = np.linspace(0.0, 10.0, 200_001)
        peak = np.abs(np.sin(2 * np.pi * np.outer(grid, freqs) + phases).sum(axis=1)).max()
        scale, bound = a / peak, abs(a)
        return lambda t: float(
            np.clip(scale * np.sin(2 * np.pi * freqs * t + phases).sum(), -bound, bound)
        )
    raise ValueError(f"unknown excitation {name!r}; choose one of {list(EXCITATIONS)}")


@dataclass(frozen=True)
class Trajectory:
    """A recorded open-loop run, the input of :func:`identify_energy`.

    Attributes:
        t: sample times (N + 1,) (s), ``k dt``.
        q: observed joint angles (N + 1, 2) (rad, in [-pi, pi], atan2 of the
            observation's cos and sin).
        dq: observed joint velocities (N + 1, 2) (rad/s): the true ones with
            ``sensor="ideal"``; with ``sensor="encoder"`` the mean of the last
            three finite differences of the quantised angles.
        tau: the torque paired with each sample (N + 1,) for the trapezoid of
            ``tau dq1``: :func:`paired_torque` of ``torque``.
        torque: the applied torque ``u[k]`` (N,) held from ``t_k`` to ``t_{k+1}``
            (``info["torque"]`` of step k).
        state: the true state (N + 1, 4) (``info["state"]``), for reference.
        sensor: the env's sensor, ``"ideal"`` or ``"encoder"``.
        excitation: what drove the arm, in words.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    torque: np.ndarray
    state: np.ndarray
    sensor: str
    excitation: str


def paired_torque(torque) -> np.ndarray:
    """Torques at the sample times (N + 1,) from the torques held over N control periods.

    ``tau[k] = (u[k-1] + u[k]) / 2`` inside, ``u[0]`` and ``u[N-1]`` at the ends,
    where ``u[k]`` is held from ``t_k`` to ``t_{k+1}`` (zero-order hold).

    Why: the work of a held torque over one period is ``u[k] (q1[k+1] - q1[k])``,
    about ``u[k] (dq1[k] + dq1[k+1]) dt / 2``. With this pairing the cumulative
    trapezoid of ``tau dq1`` up to ``t_K`` is exactly the sum of those terms
    plus ``(u[K] - u[K-1]) dq1[K] dt / 4``, which does not accumulate. Pairing
    ``dq1[k]`` with ``u[k]`` or with ``u[k-1]`` instead adds ``+- sum (u[k+1] -
    u[k]) dq1[k+1] dt / 2``, a first-order error that grows along the run.
    """
    u = np.asarray(torque, dtype=np.float64)
    if u.ndim != 1 or u.size < 1:
        raise ValueError(f"torque must have shape (N,) with N >= 1, got {u.shape}")
    return np.concatenate([u[:1], 0.5 * (u[:-1] + u[1:]), u[-1:]])


def torque_unit(params: pb.PendubotParams) -> str:
    """The torque unit of a parameter set: ``"N m"`` for SI, else its ``units`` up to the comma."""
    return "N m" if params.units == "SI" else params.units.split(",")[0].strip()


def _angles(obs: np.ndarray) -> tuple[float, float]:
    return math.atan2(obs[1], obs[0]), math.atan2(obs[3], obs[2])


class _OpenLoop:
    """The open-loop torque ``u_of_t(t_k)`` as a policy (the normalised action), each
    torque checked; it keeps the observations it is given in ``observed``."""

    def __init__(self, u_of_t, dt: float, limit: float, observed: list) -> None:
        self.u_of_t, self.dt, self.limit, self.observed, self.k = u_of_t, dt, limit, observed, 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        t = self.k * self.dt
        u = float(self.u_of_t(t))
        if not math.isfinite(u):
            raise ValueError(f"the excitation gave a non-finite torque {u!r} at t = {t:g} s")
        if abs(u) > self.limit * (1 + 1e-9):
            raise ValueError(
                f"the excitation gave {u:g} at t = {t:g} s, beyond the torque limit {self.limit:g}"
            )
        if self.k == 0:
            self.observed.append(observation)
        self.k += 1
        return np.array([u / self.limit], dtype=np.float32), state


def record_trajectory(
    env,
    excitation: str | Callable[[float], float] = "pulse",
    *,
    duration: float = 10.0,
    amplitude: float | None = None,
    width: float = PULSE_WIDTH,
    seed: int | None = None,
    x0=None,
) -> Trajectory:
    """Drive a Pendubot env with an open-loop torque and record what it observes.

    Args:
        env: a ``gym.make("PendubotSwingUp-v0", ...)`` env (with any wrappers);
            its ``sensor`` (``"ideal"`` or ``"encoder"``) decides what is
            observed. Its episode must last at least ``duration`` (make it with
            ``episode_time=duration`` for runs longer than the default 10 s).
        excitation: a name of :data:`EXCITATIONS` (see :func:`make_excitation`)
            or a callable ``t -> torque`` (s -> torque unit), evaluated at the
            start ``t_k`` of each control period and held over it.
        duration: length of the run (s): ``round(duration / dt)`` control steps.
        amplitude: torque (torque unit) of a named excitation; default
            :data:`DEFAULT_AMPLITUDE` times the env's torque limit.
        width: length (s) of the ``"pulse"``.
        seed: seed of ``env.reset`` (the env's random start near hanging, noise).
        x0: an exact initial state (4,) instead of the env's random start.

    Returns:
        A :class:`Trajectory` of N + 1 samples: angles from the observation
        (atan2 of its cos and sin), velocities as observed, and the applied
        torque from ``info["torque"]``, both as held (``torque``, N) and paired
        with the samples for the trapezoid (``tau``, N + 1; :func:`paired_torque`).

    Raises:
        ValueError: if the excitation is unknown, non-finite or beyond the
            torque limit, if the episode ends before ``duration``, if the arm
            diverges, or if an observed speed reaches the observation's bound
            (the env clips it there, which would corrupt the identification).
    """
    base = env.unwrapped
    dt, limit = float(base.dt), float(base.torque_limit)
    if not (_is_real(duration) and math.isfinite(duration) and duration >= 20 * dt):
        raise ValueError(
            f"duration must be a number of seconds of at least 20 control periods "
            f"({20 * dt:g} s), got {duration!r}"
        )
    n = int(round(duration / dt))
    if callable(excitation):
        u_of_t = excitation
        described = f"callable {getattr(excitation, '__name__', type(excitation).__name__)}"
    elif isinstance(excitation, str) and excitation in EXCITATIONS:
        if amplitude is None:
            amplitude = DEFAULT_AMPLITUDE[excitation] * limit
        u_of_t = make_excitation(excitation, amplitude, n * dt, width=width)
        a = f"{float(amplitude):g} {torque_unit(base.params)}"
        described = {
            "pulse": f"pulse of {a} for {float(width):g} s, then 0",
            "step": f"step of {a}",
            "chirp": f"chirp of {a}, {CHIRP_BAND[0]:g} to {CHIRP_BAND[1]:g} Hz",
            "multisine": f"multisine of peak {a} at "
            f"{', '.join(f'{f:g}' for f in MULTISINE_FREQUENCIES)} Hz",
        }[excitation]
    else:
        raise ValueError(
            f"unknown excitation {excitation!r}; choose one of {list(EXCITATIONS)} "
            "or a callable t -> torque"
        )
    bounds = np.asarray(env.observation_space.high[4:6], dtype=np.float64) * (1 - 1e-6)
    observed = []

    def check(info_before, memory, obs, info):
        t_next = info["time"]
        if info.get("diverged"):
            raise ValueError(f"the arm diverged at t = {t_next:g} s")
        if np.any(np.abs(obs[4:6]) >= bounds):
            raise ValueError(
                f"the observed joint speeds {np.round(obs[4:6], 2).tolist()} rad/s reached the "
                f"observation's bounds at t = {t_next:g} s; clipped velocities would corrupt "
                "the identification: lower the amplitude"
            )
        observed.append(obs)

    policy = _OpenLoop(u_of_t, dt, limit, observed)
    episode = run_episode(
        policy,
        gym.wrappers.TimeLimit(env, max_episode_steps=n),
        seed=seed,
        options=None if x0 is None else {"state": x0},
        on_step=check,
    )
    if episode["length"] < n:
        raise ValueError(
            f"the episode ended after {episode['length'] * dt:g} s of the {n * dt:g} s asked "
            f"for: make the env with a longer episode (gym.make(..., episode_time={n * dt:g}))"
        )
    q = np.array([_angles(o) for o in observed], dtype=np.float64)
    dq = np.array([o[4:6] for o in observed], dtype=np.float64)
    torque = episode["torques"]
    state = np.vstack([episode["states"], episode["info"]["state"]])
    return Trajectory(
        t=dt * np.arange(n + 1),
        q=q,
        dq=dq,
        tau=paired_torque(torque),
        torque=torque,
        state=state,
        sensor=str(getattr(getattr(base, "sensor", None), "name", "ideal")),
        excitation=described,
    )
