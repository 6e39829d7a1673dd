"""Per-episode metrics of swing-up tasks."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["SWINGUP_METRICS", "format_value", "swingup_metrics", "summarize"]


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
        "max_abs_torque": float(np.max(np.abs(u))),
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
