"""Flight mechanics of the free two-link body of the flip (Grizzle, Moog, Chevallereau IV-D).

The body is :func:`pendubot_gym.models.chains.flip_two_link`, state ``x = (q0, q1, xc,
yc, dq0, dq1, dxc, dyc)`` (8,) in rad, m, rad/s, m/s. In flight its centre of mass is
ballistic (52); these are the lift-off states of D.5 and D.6, the touchdown target and
the flight time (D.2), shared by the env and the planner.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from pendubot_gym.models import chains

__all__ = [
    "LIFTOFF",
    "TARGET",
    "check_flip_chain",
    "flight_time",
    "flip_coefficients",
    "flip_state",
    "liftoff_state",
]

#: Lift-off of D.5 and D.6: ``(q0, q1, dq0, dq1)`` (rad, rad/s), ``m_0`` on the ground at rest.
LIFTOFF: dict[str, tuple[float, float, float, float]] = {
    "D5": (3 * math.pi / 4, -math.pi / 4, -5.0, 0.0),
    "D6": (3 * math.pi / 4, math.pi / 4, -5.0, 0.0),
}
#: Touchdown ``(q0, q1, dq1)`` (rad, rad/s) of D.5 and D.6, with ``m_2`` on the ground;
#: ``dq1(T) = 0`` in both cases (ERRATA item 8), ``dq0(T)`` follows from ``sigma``.
TARGET: tuple[float, float, float] = (-0.5, -math.pi / 4, 0.0)


def check_flip_chain(params) -> None:
    """ValueError unless ``params`` is a free two-link chain under gravity."""
    if not isinstance(params, chains.ChainParams):
        raise ValueError(f"params must be a chains.ChainParams, got {type(params).__name__}")
    if params.base != "free" or params.n_links != 2:
        raise ValueError(
            "the flip planner needs a free-flying two-link chain (base='free', n_links=2, "
            f"as chains.flip_two_link()), got base={params.base!r}, n_links={params.n_links}"
        )
    if not params.g > 0:
        raise ValueError(f"a ballistic flight needs gravity g > 0, got g = {params.g}")


def flip_coefficients(params) -> dict[str, float]:
    """The ``a_ij`` of (53) (kg m^2) after checking that ``params`` is a free two-link chain."""
    check_flip_chain(params)
    return dict(_cached_coefficients(params))


@functools.lru_cache(maxsize=32)
def _cached_coefficients(params: chains.ChainParams) -> tuple[tuple[str, float], ...]:
    a = {k: float(v) for k, v in chains.lemma2_coefficients(params, np.zeros(4)).items()}
    if abs(a["a02"]) > 1e-12 or abs(a["a12"]) > 1e-12 or not a["a01"] > 0:
        raise ValueError(f"d00, d01 are not of the form (53): {a}")
    return tuple(a.items())


def flip_state(x, name: str = "x") -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (8,):
        raise ValueError(
            f"{name} must be a state (q0, q1, xc, yc, dq0, dq1, dxc, dyc) of shape (8,), "
            f"got shape {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def liftoff_state(params, q0: float, q1: float, dq0: float, dq1: float) -> np.ndarray:
    """The state (8,) at lift-off with ``m_0`` at the origin and at rest (D.5, D.6).

    ``(xc, yc)`` puts ``m_0`` at ``(0, 0)``; ``(dxc, dyc) = -J_0[:, :2] (dq0, dq1)``
    makes its velocity zero (ERRATA, IV-D conventions), so the centre of mass leaves
    the ground as a rigid rotation about ``m_0``. Angles in rad, rates in rad/s.
    """
    flip_coefficients(params)
    q = np.array([q0, q1, 0.0, 0.0], dtype=np.float64)
    dq = np.array([dq0, dq1], dtype=np.float64)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise ValueError(f"lift-off values must be finite, got {(q0, q1, dq0, dq1)}")
    q[2:] = -chains.positions(params, q)[0]
    J0 = chains.jacobians(params, q)[0]  # (2, 4)
    return np.concatenate([q, dq, -J0[:, :2] @ dq])


def flight_time(params, x, target_q=TARGET[:2]) -> float:
    """Duration ``T`` (s) of the flight from state ``x`` (8,) to touchdown in ``target_q``.

    Touchdown is ``m_2`` on the ground (``y = 0``) with the body in the target
    configuration ``(q0, q1)``: the centre of mass is then at the height
    ``h = yc - y_2`` of that configuration, and the ballistic ``yc(t) = yc + dyc t -
    g t^2 / 2`` (52) reaches ``h`` at the later root, which is returned (D.2).
    Raises ValueError if the centre of mass never reaches ``h`` after ``t = 0``.
    """
    flip_coefficients(params)
    x = flip_state(x)
    q0T, q1T = (float(v) for v in target_q)
    height = -float(chains.positions(params, np.array([q0T, q1T, 0.0, 0.0]))[2, 1])
    yc, dyc, g = float(x[3]), float(x[7]), params.g
    disc = dyc * dyc + 2.0 * g * (yc - height)
    if disc < 0:
        raise ValueError(
            f"no touchdown: the centre of mass peaks at {yc + dyc * dyc / (2 * g):.4f} m, "
            f"below the {height:.4f} m it must reach in the target configuration"
        )
    T = (dyc + math.sqrt(disc)) / g
    if not T > 0:
        raise ValueError(f"no touchdown after t = 0 (later root of the flight at t = {T:.4g} s)")
    return T
