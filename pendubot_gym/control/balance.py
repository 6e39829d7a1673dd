"""Balancing on the equilibrium manifold with LQR (Block & Spong, balancing control)."""

from __future__ import annotations

import numpy as np

from pendubot_gym.control.lqr import lqr_gain, lqrd_gain
from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb

__all__ = ["BALANCE_Q", "BALANCE_R", "LQRBalance", "balance_gain"]

#: The paper's weights, Q = diag(1, 0, 1, 0) in its order [q1, dq1, q2, dq2], R = 1.
BALANCE_Q = np.diag([1.0, 1.0, 0.0, 0.0])
BALANCE_R = np.array([[1.0]])


def balance_gain(params: pb.PendubotParams, q1: float, dt: float | None = 0.005,
                 Q=BALANCE_Q, R=BALANCE_R) -> np.ndarray:
    """LQR gain K (4,) at the equilibrium with link 1 at ``q1`` (our state order).

    ``dt`` given: the discrete gain of MATLAB's ``lqrd`` on the zero-order-hold
    model (the paper's "LQRD"); ``dt=None``: the continuous gain.
    """
    x_eq, u_eq = pb.equilibrium(params, q1)
    A, B = pb.linearize(params, x_eq, u_eq)
    K = lqr_gain(A, B, Q, R) if dt is None else lqrd_gain(A, B, Q, R, dt)
    return K.reshape(4)


class LQRBalance(Controller):
    """u = u_eq - K (x - x_eq), angles wrapped, at the equilibrium with link 1 at ``q1``.

    ``u_eq = theta4 g cos q1`` is the holding torque (Figure 7's feedforward).
    ``K`` defaults to :func:`balance_gain` at the env's control period.
    """

    def __init__(self, params: pb.PendubotParams, q1: float, dt: float, torque_limit: float,
                 K=None, **kw):
        super().__init__(dt, torque_limit, **kw)
        self.x_eq, self.u_eq = pb.equilibrium(params, q1)
        self.K = balance_gain(params, q1, dt) if K is None else np.asarray(K, float).reshape(4)

    def error(self, x: np.ndarray) -> np.ndarray:
        e = x - self.x_eq
        e[:2] = pb.wrap_angle(e[:2])
        return e

    def torque(self, x, memory=None) -> float:
        return float(self.u_eq - self.K @ self.error(x))
