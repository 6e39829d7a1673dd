"""Criteria computed from trajectories, one definition each.

Two families share words but not formulas, so they have distinct names:

* :func:`swingup_metrics`, the package's swing-up costs per episode (the ``energy``
  key is the shoulder's work ``sum |dq1 u| dt``, one joint, from the velocities);
* :func:`realaigym_criteria` and :func:`realaigym_score`, the RealAIGym
  leaderboard's criteria (its ``energy`` sums ``|dq_i u_i|`` over both joints from
  the position increments) and score.

Also the summaries of many episodes: :func:`summarize`, :func:`wilson_interval`,
and :func:`format_value` for tables.
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym.models import pendubot as pb

__all__ = [
    "REALAIGYM_CRITERIA",
    "REALAIGYM_HEIGHT_FRACTION",
    "REALAIGYM_NORMALIZATION",
    "SWINGUP_METRICS",
    "format_value",
    "realaigym_criteria",
    "realaigym_score",
    "realaigym_swingup_time",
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


def realaigym_score(c: dict[str, float]) -> float:
    """RealAI score ``success * (1 - 1/5 sum tanh(pi c_i / n_i))`` of :func:`realaigym_criteria`."""
    n = REALAIGYM_NORMALIZATION
    penalty = sum(math.tanh(math.pi * c[k] / n[k]) for k in REALAIGYM_CRITERIA) / len(
        REALAIGYM_CRITERIA
    )
    return float(c["success"]) * (1.0 - penalty)
