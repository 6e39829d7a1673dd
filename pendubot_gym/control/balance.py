"""Balancing on the equilibrium manifold with LQR (Block & Spong, balancing control)."""

from __future__ import annotations

import math
from functools import cache

import numba
import numpy as np

from pendubot_gym.checks import positive_quantity
from pendubot_gym.control.lqr import lqr_gain, lqrd_gain
from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import rk4_integrator

__all__ = [
    "BALANCE_Q",
    "BALANCE_R",
    "FIGURE5_K_TOP",
    "FIGURE6_K_MID",
    "HELD_TOLERANCE",
    "LQRBalance",
    "LQRBasin",
    "ManifoldBalance",
    "SteppedBalance",
    "StictionBalance",
    "balance_gain",
]

#: The paper's weights, Q = diag(1, 0, 1, 0) in its order [q1, dq1, q2, dq2], R = 1.
BALANCE_Q = np.diag([1.0, 1.0, 0.0, 0.0])
BALANCE_R = np.array([[1.0]])
#: The pole-placement gains of the experiments (Block & Spong, V/rad and V s/rad),
#: printed in the paper's order [q1, dq1, q2, dq2], here in ours (q1, q2, dq1, dq2).
FIGURE5_K_TOP = np.array([-27.48, -28.58, -6.07, -4.24])
FIGURE6_K_MID = np.array([15.31, 22.86, 1.76, 3.38])


def balance_gain(
    params: pb.PendubotParams, q1: float, dt: float | None = 0.005, Q=BALANCE_Q, R=BALANCE_R
) -> np.ndarray:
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

    def __init__(
        self, params: pb.PendubotParams, q1: float, dt: float, torque_limit: float, K=None, **kw
    ):
        super().__init__(dt, torque_limit, **kw)
        self.params = params
        self.x_eq, self.u_eq = pb.equilibrium(params, q1)
        self.K = balance_gain(params, q1, dt) if K is None else np.asarray(K, float).reshape(4)

    def error(self, x: np.ndarray, memory=None) -> np.ndarray:
        return pb.state_error(x, self.x_eq)

    def torque(self, x, memory=None) -> float:
        return float(self.u_eq - self.K @ self.error(x))


class ManifoldBalance(LQRBalance):
    """Balance, then move the balanced pose along the equilibrium manifold to ``q1_target``.

    After the catch at ``q1_start`` (the top or the mid position) the reference
    equilibrium travels to ``q1_target`` on a smooth (cosine) profile at a peak
    speed of ``speed`` rad/s; at every instant the controller is the LQR of the
    equilibrium it is at (gains precomputed on a grid of 0.01 rad and
    interpolated: gain scheduling, Block & Spong Figure 7) with that
    equilibrium's holding torque as feedforward.

    ``memory[2]`` holds the time of the catch (set by :class:`SwitchingController`).
    """

    def __init__(
        self,
        params: pb.PendubotParams,
        q1_start: float,
        q1_target: float,
        dt: float,
        torque_limit: float,
        speed: float = 0.5,
        **kw,
    ):
        super().__init__(params, q1_start, dt, torque_limit, **kw)
        self.params = params
        self.q1_start, self.q1_target = float(q1_start), float(q1_target)
        delta = self.q1_target - self.q1_start
        self.duration = 0.5 * math.pi * abs(delta) / speed
        n = max(2, math.ceil(abs(delta) / 0.01) + 1)
        self.grid = np.linspace(self.q1_start, self.q1_target, n)
        self.gains = np.array([balance_gain(params, q, dt) for q in self.grid])

    def reference(self, memory) -> float:
        """q1 of the reference equilibrium at this step."""
        if memory is None or memory[1] != 1.0:
            return self.q1_start
        s = min(max((memory[0] - memory[2]) / self.duration, 0.0), 1.0) if self.duration else 1.0
        return self.q1_start + (self.q1_target - self.q1_start) * 0.5 * (
            1.0 - math.cos(math.pi * s)
        )

    def _at(self, q1: float):
        x_eq, u_eq = pb.equilibrium(self.params, q1)
        if self.grid[0] == self.grid[-1]:
            return x_eq, u_eq, self.gains[0]
        K = np.array(
            [
                np.interp(q1, self.grid, self.gains[:, i])
                if self.grid[0] < self.grid[-1]
                else np.interp(q1, self.grid[::-1], self.gains[::-1, i])
                for i in range(4)
            ]
        )
        return x_eq, u_eq, K

    def error(self, x: np.ndarray, memory=None) -> np.ndarray:
        x_eq, _, _ = self._at(self.reference(memory))
        return pb.state_error(x, x_eq)

    def torque(self, x, memory=None) -> float:
        x_eq, u_eq, K = self._at(self.reference(memory))
        return float(u_eq - K @ pb.state_error(x, x_eq))


class SteppedBalance(ManifoldBalance):
    """Block & Spong Figure 7: after the catch, step the balanced pose by ``step`` rad
    every ``period`` seconds from ``q1_start`` towards ``q1_end`` (then stay there).

    Each pose is balanced by its own LQR (the scheduled gains) with its holding
    torque theta4 g cos q1 as feedforward.
    """

    def __init__(
        self,
        params: pb.PendubotParams,
        q1_start: float,
        q1_end: float,
        dt: float,
        torque_limit: float,
        step: float = math.radians(5.0),
        period: float = 2.0,
        **kw,
    ):
        super().__init__(params, q1_start, q1_end, dt, torque_limit, **kw)
        if not (step > 0 and period > 0):
            raise ValueError(f"step and period must be positive, got {step!r}, {period!r}")
        self.step, self.period = float(step), float(period)
        self.n_steps = int(math.floor(abs(q1_end - q1_start) / self.step + 1e-9))

    def reference(self, memory) -> float:
        if memory is None or memory[1] != 1.0:
            return self.q1_start
        k = min(int((memory[0] - memory[2]) // self.period), self.n_steps)
        return self.q1_start + math.copysign(k * self.step, self.q1_target - self.q1_start)


class StictionBalance(Controller):
    """Balance at the top as one rigid body, for an elbow that static friction holds.

    While the elbow sticks (dq2 = 0) the arm is a single body about the shoulder,
    fully actuated: D11(q2) ddq1 + G1(q) = u (eq. (3) with ddq2 = 0). This law
    puts that body's centre of mass over the pivot,

        u = G1(q) - D11(q2) (kp (psi - pi/2) + kd dpsi),

    ``psi`` the direction of ``theta4 (cos q1, sin q1) + theta5 (cos q12, sin q12)``
    (the first moment of the links' masses, q12 = q1 + q2), so that the error
    obeys e'' + kd e' + kp e = 0 exactly while the elbow sticks. It comes to rest
    with the elbow where it stuck; the elbow stays stuck there while
    ``|G2| = theta5 g |cos q12|`` and the coupling torque stay below its Coulomb
    friction. Under an elbow with little friction it does not balance (link 2
    is not controlled): it is the counterpart of :class:`LQRBalance`, which
    assumes a free elbow and loses the top from a few hundredths of a volt of
    elbow friction on (``python -m pendubot_gym.lab randomized-balance``).

    Not in the papers. Args: the nominal ``params``; ``kp`` (1/s^2) and ``kd``
    (1/s), the error dynamics' stiffness and damping (defaults: 7.1 rad/s,
    damping ratio 0.71).
    """

    def __init__(
        self,
        params: pb.PendubotParams,
        dt: float,
        torque_limit: float,
        kp: float = 50.0,
        kd: float = 10.0,
        **kw,
    ):
        super().__init__(dt, torque_limit, **kw)
        self.params = params
        self.kp = positive_quantity("kp", kp, "1/s^2")
        self.kd = positive_quantity("kd", kd, "1/s")

    def mass_direction(self, x: np.ndarray) -> tuple[float, float]:
        """(psi, dpsi): the direction (rad) of the links' first mass moment and its rate."""
        p = self.params
        q1, q12, w1, w12 = x[0], x[0] + x[1], x[2], x[2] + x[3]
        X = p.theta4 * math.cos(q1) + p.theta5 * math.cos(q12)
        Y = p.theta4 * math.sin(q1) + p.theta5 * math.sin(q12)
        dX = -p.theta4 * math.sin(q1) * w1 - p.theta5 * math.sin(q12) * w12
        dY = p.theta4 * math.cos(q1) * w1 + p.theta5 * math.cos(q12) * w12
        return math.atan2(Y, X), (X * dY - Y * dX) / (X * X + Y * Y)

    def torque(self, x, memory=None) -> float:
        psi, dpsi = self.mass_direction(x)
        e = float(pb.wrap_angle(psi - math.pi / 2))
        d11 = pb.mass_matrix(self.params, x[:2])[0, 0]
        return float(
            pb.gravity_vector(self.params, x[:2])[0] - d11 * (self.kp * e + self.kd * dpsi)
        )


@cache
def _closed_loop():
    """The compiled saturated-LQR rollout of :class:`LQRBasin` (built once)."""

    integrate = rk4_integrator(pb.state_derivative)
    two_pi = 2.0 * math.pi

    @numba.njit
    def run(x, x_eq, u_eq, K, limit, p, h, n_sub, n_steps, w1, w2, tol_q, tol_dq, work):
        # pragma: no cover - compiled
        for _ in range(n_steps + 1):
            e0 = x[0] - x_eq[0]
            e0 -= two_pi * math.floor(e0 / two_pi + 0.5)
            e1 = x[1] - x_eq[1]
            e1 -= two_pi * math.floor(e1 / two_pi + 0.5)
            if abs(e0) > w1 or abs(e1) > w2:
                return False
            e2, e3 = x[2] - x_eq[2], x[3] - x_eq[3]
            u = u_eq - (K[0] * e0 + K[1] * e1 + K[2] * e2 + K[3] * e3)
            u = min(max(u, -limit), limit)
            integrate(x, u, p, h, n_sub, work)
        return abs(e0) < tol_q and abs(e1) < tol_q and abs(e2) < tol_dq and abs(e3) < tol_dq

    return run


#: The errors (rad, rad/s) below which a rollout of :class:`LQRBasin` ends held.
HELD_TOLERANCE = (0.01, 0.1)


class LQRBasin:
    """Whether a fixed-gain :class:`LQRBalance` holds the arm from a state, on its own
    nominal model: a test of membership in the LQR's basin of attraction (with the
    torque limit), far larger than Block & Spong's catch windows.

    Each call rolls the nominal model (RK4, ``substeps`` per control period
    ``balance.dt``, the torque held over the period and saturated to
    ``balance.torque_limit``) under the LQR for ``horizon`` s. The arm is held if
    the angle errors stay within ``windows`` (rad, the supervisor's exit windows)
    throughout and end below :data:`HELD_TOLERANCE` (0.01 rad, 0.1 rad/s).
    The model's parameters and the integrator's work array are built once here:
    a supervisor asks at every control step near the top.

    Args:
        balance: the fixed-gain LQR (not a subclass: their gains vary).
        horizon: s of rollout per question.
        substeps: RK4 steps per control period.
        windows: (e1, e2) rad, the bounds the errors must stay within.
    """

    def __init__(
        self,
        balance: LQRBalance,
        horizon: float = 1.5,
        substeps: int = 1,
        windows: tuple[float, float] = (0.5, 0.8),
    ):
        if type(balance) is not LQRBalance:
            raise TypeError(f"LQRBasin needs a fixed-gain LQRBalance, got {type(balance).__name__}")
        self.balance = balance
        self.horizon, self.substeps = float(horizon), int(substeps)
        self.windows = (float(windows[0]), float(windows[1]))
        self._params = np.asarray(balance.params.vector, np.float64)
        self._work = np.zeros((5, 4))
        self._n_steps = int(round(self.horizon / balance.dt))

    def __call__(self, x) -> bool:
        """``x`` (4,): [q1, q2, dq1, dq2] (rad, rad/s). True if the LQR holds it."""
        b = self.balance
        return bool(
            _closed_loop()(
                np.array(x, dtype=np.float64).reshape(4),
                b.x_eq,
                float(b.u_eq),
                b.K,
                b.torque_limit,
                self._params,
                b.dt / self.substeps,
                self.substeps,
                self._n_steps,
                self.windows[0],
                self.windows[1],
                HELD_TOLERANCE[0],
                HELD_TOLERANCE[1],
                self._work,
            )
        )
