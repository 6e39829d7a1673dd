"""Collocated partial feedback linearisation swing-up (Block & Spong eqs. 9-12)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models.pendubot import (
    _bias_terms,
    _friction_terms,
    _gravity_terms,
    _mass_terms,
)

__all__ = [
    "MID_TRAJECTORY_END",
    "PFLSwingUp",
    "collocated_pfl_torque",
    "mid_trajectory",
    "step_trajectory",
]


def collocated_pfl_torque(params: pb.PendubotParams, x, v):
    """Torque that makes ddq1 = v on the model ``params`` (eqs. 9-11).

    Row 2 of (1) gives ddq2 = -(d21 v + h2 + phi2 - f2) / d22; row 1 then gives
    tau = d11 v + d12 ddq2 + h1 + phi1 - f1 (the paper's dbar11 v + cbar dq + phibar1).
    ``x`` (..., 4), ``v`` (...) in rad/s^2; returns torques (...).
    """
    x = np.asarray(x, dtype=np.float64)
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    p = params
    d11, d12, d22 = _mass_terms(p.theta1, p.theta2, p.theta3, q2)
    h1, h2 = _bias_terms(p.theta3, q2, dq1, dq2)
    phi1, phi2 = _gravity_terms(p.theta4, p.theta5, p.g, q1, q2)
    f1, f2 = _friction_terms(p.b1, p.b2, p.fc1, p.fc2, dq1, dq2)
    ddq2 = -(d12 * v + h2 + phi2 - f2) / d22
    return d11 * v + d12 * ddq2 + h1 + phi1 - f1


Trajectory = Callable[[float], tuple[float, float, float]]

#: End of the paper's mid swing-up trajectory, 2 pi / 5 s.
MID_TRAJECTORY_END = 2.0 * math.pi / 5.0


@dataclass(frozen=True)
class SineTrajectory:
    """``q1d = amplitude sin(omega t) - pi/2`` for ``t < 2 pi / omega``, then ``-pi/2``:
    ``t -> (q1d, dq1d, ddq1d)`` (rad, rad/s, rad/s^2). A class, not a closure, so a
    policy that tracks it can be pickled."""

    amplitude: float = 1.4
    omega: float = 5.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        a, w = self.amplitude, self.omega
        if t < 2.0 * math.pi / w:
            s, c = math.sin(w * t), math.cos(w * t)
            return (a * s - math.pi / 2, a * w * c, -a * w**2 * s)
        return -math.pi / 2, 0.0, 0.0


@dataclass(frozen=True)
class StepTrajectory:
    """A step of the link-1 reference to ``q1d`` (rad): ``t -> (q1d, 0, 0)``."""

    q1d: float = math.pi / 2

    def __call__(self, t: float) -> tuple[float, float, float]:
        return self.q1d, 0.0, 0.0


def mid_trajectory(amplitude: float = 1.4, omega: float = 5.0) -> Trajectory:
    """The paper's mid swing-up: q1d = 1.4 sin(5t) - pi/2 for t < 2 pi / 5, then -pi/2.

    Returns t -> (q1d, dq1d, ddq1d).
    """
    return SineTrajectory(amplitude, omega)


def step_trajectory(q1d: float = math.pi / 2) -> Trajectory:
    """A step of the link-1 reference to ``q1d`` (the paper's top swing-up, which is fragile)."""
    return StepTrajectory(q1d)


class PFLSwingUp(Controller):
    """Collocated PFL with the outer loop v = ddq1d + Kd (dq1d - dq1) + Kp (q1d - q1).

    The position error is wrapped to [-pi, pi). Defaults are the paper's mid
    swing-up: :func:`mid_trajectory`, Kp = 32, Kd = 4.85 (Figure 6).
    """

    def __init__(
        self,
        params: pb.PendubotParams,
        dt: float,
        torque_limit: float,
        trajectory: Trajectory | None = None,
        Kp: float = 32.0,
        Kd: float = 4.85,
        **kw,
    ):
        super().__init__(dt, torque_limit, **kw)
        self.params = params
        self.trajectory = mid_trajectory() if trajectory is None else trajectory
        self.Kp, self.Kd = float(Kp), float(Kd)

    def torque(self, x, memory) -> float:
        q1d, dq1d, ddq1d = self.trajectory(memory[0])
        e = pb.wrap_angle(q1d - x[0])
        v = ddq1d + self.Kd * (dq1d - x[2]) + self.Kp * e
        return float(collocated_pfl_torque(self.params, x, v))
