"""Step-response metrics: overshoot, steady-state error, settling and rise time.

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
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["STEP_METRICS", "step_response_metrics"]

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
    if np.any(outside[final]):
        out["settling_time"] = math.nan
    else:
        idx = np.flatnonzero(outside)
        out["settling_time"] = 0.0 if idx.size == 0 else float(t[int(idx[-1]) + 1] - t[0])

    t10 = _first_crossing(t, z, 0.1 * abs(made))
    t90 = _first_crossing(t, z, 0.9 * abs(made))
    out["rise_time"] = t90 - t10 if math.isfinite(t90) else math.nan
    return {k: out[k] for k in STEP_METRICS}
