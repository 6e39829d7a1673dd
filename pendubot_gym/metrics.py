"""Criteria computed from trajectories, one definition each.

Two families share words but not formulas, so they have distinct names:

* :func:`swingup_metrics`, the package's swing-up costs per episode (the ``energy``
  key is the shoulder's work ``sum |dq1 u| dt``, one joint, from the velocities);
* :func:`realaigym_criteria` and :func:`realaigym_score`, the RealAIGym
  leaderboard's criteria (its ``energy`` sums ``|dq_i u_i|`` over both joints,
  from the position increments) and score.

And :func:`step_response_metrics`, the lab's step-response criteria (overshoot,
settling and rise time). Also the summaries of many episodes, :func:`summarize` and
:func:`wilson_interval`, and :func:`format_value` for tables.
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym.models import pendubot as pb

__all__ = [
    "REALAIGYM_CRITERIA",
    "REALAIGYM_HEIGHT_FRACTION",
    "REALAIGYM_NORMALIZATION",
    "STEP_METRICS",
    "SWINGUP_METRICS",
    "format_value",
    "peak_magnitude",
    "realaigym_criteria",
    "realaigym_score",
    "realaigym_step_cost",
    "realaigym_swingup_time",
    "settling_time",
    "step_response_metrics",
    "summarize",
    "swingup_metrics",
    "wilson_interval",
]


def format_value(v, digits: int = 2) -> str:
    """A number for a results table: ``-`` if missing or not finite, small non-zero
    values in scientific notation (so their size stays visible), else ``digits`` decimals."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return str(v)
    if v != 0 and abs(v) < 0.5 * 10.0**-digits:
        return f"{v:.1e}"
    return f"{v:.{digits}f}"


def peak_magnitude(values) -> float:
    """``max |v|`` over ``values`` (e.g. the torques of an episode), 0.0 if there are none."""
    v = np.asarray(values, dtype=np.float64)
    return float(np.max(np.abs(v))) if v.size else 0.0


def settling_time(t, outside) -> float:
    """The time from ``t[0]`` of the first sample after the last one ``outside`` a band.

    Args:
        t: sample times (N,) in s.
        outside: (N,) bool, True where the sample is outside the band.

    Returns 0.0 if no sample is outside, NaN ("not settled") if the last one is.
    """
    idx = np.flatnonzero(outside)
    if idx.size == 0:
        return 0.0
    if int(idx[-1]) + 1 >= len(t):
        return math.nan
    return float(t[int(idx[-1]) + 1] - t[0])


#: Names of the metrics :func:`swingup_metrics` returns, besides success.
SWINGUP_METRICS = (
    "swingup_time",
    "max_abs_torque",
    "energy",
    "torque_cost",
    "torque_smoothness",
    "velocity_cost",
)


def swingup_metrics(dq: np.ndarray, u: np.ndarray, dt: float) -> dict[str, float]:
    """Cost criteria of one episode of a swing-up.

    Args:
        dq: joint velocities (N, 2) (rad/s) at the start of each control step.
        u: torque (N,) applied over each step (held for ``dt`` seconds).
        dt: control period (s).

    Returns a dict of: ``max_abs_torque`` max |u|; ``energy`` sum |dq1 u| dt
    (mechanical work put in); ``torque_cost`` integral of u^2 dt;
    ``torque_smoothness`` std of the step-to-step change of u;
    ``velocity_cost`` integral of |dq|^2 dt.
    """
    dq = np.asarray(dq, dtype=np.float64).reshape(-1, 2)
    u = np.asarray(u, dtype=np.float64).reshape(-1)
    if dq.shape[0] != u.shape[0]:
        raise ValueError(f"dq has {dq.shape[0]} rows but u has {u.shape[0]}")
    if u.size == 0:
        raise ValueError("an episode needs at least one step")
    return {
        "max_abs_torque": peak_magnitude(u),
        "energy": float(np.sum(np.abs(dq[:, 0] * u)) * dt),
        "torque_cost": float(np.sum(u**2) * dt),
        "torque_smoothness": float(np.std(np.diff(u))) if u.size > 1 else 0.0,
        "velocity_cost": float(np.sum(dq**2) * dt),
    }


def summarize(values) -> dict[str, float | None]:
    """Mean and median of the finite values (None when there are none)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return {"mean": None, "median": None, "n": 0}
    return {"mean": float(v.mean()), "median": float(np.median(v)), "n": int(v.size)}


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


#: The RealAIGym criteria, in the order of the score's sum.
REALAIGYM_CRITERIA = ("swingup_time", "energy", "torque_cost", "torque_smoothness", "velocity_cost")
#: Their normalisations ``n_i`` in the score (s, J, N^2 m^2 s, N m, rad^2/s).
REALAIGYM_NORMALIZATION = {
    "swingup_time": 20.0,
    "energy": 60.0,
    "torque_cost": 20.0,
    "torque_smoothness": 0.1,
    "velocity_cost": 400.0,
}
#: The tip counts as up above this fraction of ``l1 + l2``.
REALAIGYM_HEIGHT_FRACTION = 0.9


def realaigym_swingup_time(T: np.ndarray, tip_height: np.ndarray, threshold: float) -> float:
    """Start of the final stretch above ``threshold`` (the leaderboard's rule), else ``T[-1]``."""
    T, up = np.asarray(T), np.asarray(tip_height) > threshold
    index = len(T) - 1
    for i in range(len(up) - 2, 0, -1):
        if not up[i]:
            break
        index = i
    return float(T[index])


def realaigym_criteria(T, X, U, params: pb.PendubotParams | None = None) -> dict[str, float]:
    """The protocol's criteria and ``success`` from a trajectory in the leaderboard's convention.

    Args:
        T: times (N,) in s. X: states (N, 4), q1 = 0 hanging. U: torques (N, 2) in N m.
        params: the arm (default: the ``"realaigym"`` preset), for the tip height.
    """
    T = np.asarray(T, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    n = T.shape[0]
    if T.ndim != 1 or X.shape != (n, 4) or U.shape != (n, 2) or n < 3:
        raise ValueError(
            f"need T (N,), X (N, 4), U (N, 2) with N >= 3; got {T.shape}, {X.shape}, {U.shape}"
        )
    params = params or pb.PendubotParams.preset("realaigym")
    q_ours = X[:, :2] - np.array([np.pi / 2, 0.0])
    height = pb.tip_position(params, q_ours)[:, 1]
    t_up = realaigym_swingup_time(T, height, REALAIGYM_HEIGHT_FRACTION * (params.l1 + params.l2))
    dt = np.diff(T)
    return {
        "success": float(t_up < T[-1]),
        "swingup_time": t_up,
        "energy": float(np.sum(np.abs(np.diff(X[:, :2], axis=0) * U[:-1]))),
        "torque_cost": float(np.sum((U[:-1] ** 2).sum(axis=1) * dt)),
        "torque_smoothness": float(np.std(np.diff(U[:, 0])) + np.std(np.diff(U[:, 1]))),
        "velocity_cost": float(np.sum((X[:-1, 2:] ** 2).sum(axis=1) * dt)),
    }


def realaigym_step_cost(x_prev, x, tau: float, dt: float) -> float:
    """One step's part of the three additive RealAIGym criteria, each over its
    normalisation: ``tau^2 dt / n_torque + |(q1 - q1_prev) tau| / n_energy +
    |dq_prev|^2 dt / n_velocity`` for a shoulder torque ``tau`` (N m) held over ``dt``
    (s) from the state ``x_prev`` (4,) to ``x`` (4,). Summed over an episode it gives
    ``sum_i c_i / n_i`` of :func:`realaigym_criteria`'s torque cost, energy and
    velocity cost (the reward of :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate`)."""
    n = REALAIGYM_NORMALIZATION
    return (
        tau * tau * dt / n["torque_cost"]
        + abs((x[0] - x_prev[0]) * tau) / n["energy"]
        + (x_prev[2] ** 2 + x_prev[3] ** 2) * dt / n["velocity_cost"]
    )


def realaigym_score(c: dict[str, float]) -> float:
    """RealAI score ``success * (1 - 1/5 sum tanh(pi c_i / n_i))`` of :func:`realaigym_criteria`."""
    n = REALAIGYM_NORMALIZATION
    penalty = sum(math.tanh(math.pi * c[k] / n[k]) for k in REALAIGYM_CRITERIA) / len(
        REALAIGYM_CRITERIA
    )
    return float(c["success"]) * (1.0 - penalty)


#: Keys of the dict returned by :func:`step_response_metrics`.
STEP_METRICS = (
    "overshoot",
    "overshoot_target",
    "steady_state_error",
    "final_value",
    "peak_time",
    "settling_time",
    "rise_time",
    "peak_to_peak_final",
)


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time the increasing-direction signal ``y`` reaches ``level`` (interpolated)."""
    idx = np.flatnonzero(y >= level)
    if idx.size == 0:
        return math.nan
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    frac = (level - y0) / (y1 - y0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def step_response_metrics(
    t, q1, q1d: float, *, band: float = 0.02, final_window: float = 1.0
) -> dict[str, float]:
    """Overshoot, steady-state error, settling and rise time of a step response.

    Definitions (for a record ``q1(t)`` of a step from ``q1[0]`` to the target ``q1d``):

    * ``final_value`` ``y_f``: the mean of ``q1`` over the last ``final_window``
      seconds of the record (default 1 s): ``t >= t[-1] - final_window``.
    * ``steady_state_error``: ``q1d - y_f`` (same unit as ``q1``; positive when the
      response stops short of a positive step).
    * ``overshoot`` (percent): how far the response goes past its own final value,
      in percent of the step it made, ``100 max(0, max_t s (q1 - y_f)) / |y_f - q1[0]|``
      with ``s = sign(y_f - q1[0])``. This is the textbook (Ogata) definition; it
      stays meaningful when a steady-state error keeps the response short of the
      target, as plain PD against gravity does.
    * ``overshoot_target`` (percent): how far the response goes past the *target*,
      in percent of the commanded step, ``100 max(0, max_t s_d (q1 - q1d)) / |q1d - q1[0]|``
      with ``s_d = sign(q1d - q1[0])``. Both overshoots are equal when there is no
      steady-state error.
    * ``peak_time``: time (from ``t[0]``) of the largest excursion ``s (q1 - q1[0])``.
    * ``settling_time``: time from ``t[0]`` after which ``q1`` stays within the band
      ``|q1 - y_f| <= band |y_f - q1[0]|`` (``band`` = 0.02: the 2 % band, centred on
      the final value, its width relative to the step made) to the end of the record:
      the first sample after the last one outside the band. NaN ("not settled") if
      any sample of the final window is outside the band.
    * ``rise_time``: time from the first crossing of 10 % to the first crossing of
      90 % of the step made (``q1[0] + 0.1 (y_f - q1[0])`` and ``+ 0.9 (...)``),
      crossing instants interpolated linearly between samples; NaN if 90 % is never reached.
    * ``peak_to_peak_final``: ``max - min`` of ``q1`` over the final window, a
      measure of oscillation left at the end (same unit as ``q1``).

    Overshoots and rise/settling times are NaN when the response did not move
    (``y_f == q1[0]``). Times are in the unit of ``t`` (seconds), angles in the unit
    of ``q1`` and ``q1d`` (both the same, rad or degrees).

    Args:
        t: sample times (N,), strictly increasing (s).
        q1: the response (N,), its first sample the initial value.
        q1d: the target (same unit as ``q1``); must differ from ``q1[0]``.
        band: half-width of the settling band as a fraction of the step made
            (0.02: the 2 % band), in (0, 1).
        final_window: length (s) of the end of the record over which the final
            value is averaged; the record must be at least this long.

    Returns a dict with the keys of :data:`STEP_METRICS`, defined in the module
    docstring (overshoots in percent, times in s from ``t[0]``, the rest in the
    unit of ``q1``).

    Raises:
        ValueError: arrays of different lengths, not one-dimensional, with fewer
            than 3 samples or non-finite values; ``t`` not strictly increasing;
            a record shorter than ``final_window``; ``q1d == q1[0]``; ``band`` or
            ``final_window`` out of range.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(q1, dtype=np.float64)
    if t.ndim != 1 or y.ndim != 1:
        raise ValueError(f"t and q1 must be one-dimensional, got shapes {t.shape} and {y.shape}")
    if t.shape != y.shape:
        raise ValueError(f"t and q1 must have the same length, got {t.size} and {y.size}")
    if t.size < 3:
        raise ValueError(f"a step response needs at least 3 samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and q1 must be finite (a diverged run has no step metrics)")
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    try:
        q1d = float(q1d)
    except (TypeError, ValueError):
        raise ValueError(f"q1d must be a number, got {q1d!r}") from None
    if not math.isfinite(q1d):
        raise ValueError(f"q1d must be finite, got {q1d!r}")
    if not (0.0 < band < 1.0):
        raise ValueError(f"band must be in (0, 1), got {band!r}")
    if not (final_window > 0 and math.isfinite(final_window)):
        raise ValueError(f"final_window must be a positive number of seconds, got {final_window!r}")
    duration = t[-1] - t[0]
    if duration < final_window:
        raise ValueError(
            f"the record lasts {duration:g} s, shorter than final_window = {final_window:g} s"
        )
    y0 = float(y[0])
    step_cmd = q1d - y0
    if step_cmd == 0.0:
        raise ValueError(f"q1d ({q1d}) equals the initial value q1[0]: there is no step")

    final = t >= t[-1] - final_window
    y_f = float(np.mean(y[final]))
    s_d = math.copysign(1.0, step_cmd)
    out = {
        "steady_state_error": q1d - y_f,
        "final_value": y_f,
        "overshoot_target": 100.0 * max(0.0, float(np.max(s_d * (y - q1d)))) / abs(step_cmd),
        "peak_to_peak_final": float(np.ptp(y[final])),
    }
    made = y_f - y0
    if made == 0.0:
        nan = math.nan
        out.update(overshoot=nan, peak_time=nan, settling_time=nan, rise_time=nan)
        return {k: out[k] for k in STEP_METRICS}
    s = math.copysign(1.0, made)
    z = s * (y - y0)  # the response as an increasing signal from 0 towards |made|
    out["overshoot"] = 100.0 * max(0.0, float(np.max(z)) - abs(made)) / abs(made)
    out["peak_time"] = float(t[int(np.argmax(z))] - t[0])

    outside = np.abs(y - y_f) > band * abs(made)
    out["settling_time"] = math.nan if np.any(outside[final]) else settling_time(t, outside)

    t10 = _first_crossing(t, z, 0.1 * abs(made))
    t90 = _first_crossing(t, z, 0.9 * abs(made))
    out["rise_time"] = t90 - t10 if math.isfinite(t90) else math.nan
    return {k: out[k] for k in STEP_METRICS}
