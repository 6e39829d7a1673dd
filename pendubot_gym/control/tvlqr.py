"""Time-varying LQR: tracking a nominal trajectory of the Pendubot, then a fixed LQR.

The plant is the env's own discrete map, one control period of RK4 with the
torque held (:func:`pendubot_gym.sim.rk4_integrator`), linearised along the
nominal trajectory by central differences: x[k+1] - X[k+1] ~ A_k (x[k] - X[k]) +
B_k (u[k] - U[k]). The gains come from the discrete Riccati recursion backwards
from the cost-to-go of the fixed LQR that takes over at the end, so the gains run
continuously into the balancing (the method of the RealAIGym project's TVLQR
entry, there on its continuous model).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from pendubot_gym.control.balance import LQRBalance
from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import Simulator

__all__ = [
    "TRACKING_Q",
    "TRACKING_R",
    "TrajectoryLQR",
    "model_step",
    "step_jacobians",
    "tvlqr_gains",
]

#: Default weights of the tracking cost, our state order (q1, q2, dq1, dq2), and R.
TRACKING_Q = np.diag([10.0, 10.0, 1.0, 1.0])
TRACKING_R = np.array([[10.0]])


def model_step(params: pb.PendubotParams, dt: float, substeps: int = 1):
    """``step(x (4,), u N m) -> x after dt``: one control period of the nominal model,
    the env's integrator (:class:`~pendubot_gym.sim.Simulator`), the torque held."""

    sim = Simulator(pb.state_derivative, params.vector, dt, substeps, np.zeros(4))

    def step(x, u: float) -> np.ndarray:
        sim.set_state(x)
        return sim.step(u).copy()

    return step


def step_jacobians(step, x, u: float, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """``(A (4, 4), B (4, 1))``: central differences of ``step(x, u)`` at ``(x, u)``
    with steps ``eps`` (rad, rad/s, N m); truncation error O(eps^2)."""
    x = np.asarray(x, dtype=np.float64)
    A = np.empty((4, 4))
    for i in range(4):
        d = np.zeros(4)
        d[i] = eps
        A[:, i] = (step(x + d, u) - step(x - d, u)) / (2 * eps)
    B = ((step(x, u + eps) - step(x, u - eps)) / (2 * eps)).reshape(4, 1)
    return A, B


def tvlqr_gains(step, X, U, Q, R, P_end) -> np.ndarray:
    """Gains K (N, 4) of u[k] = U[k] - K[k] (x[k] - X[k]) minimising
    sum_k e_k' Q e_k + du_k' R du_k + e_N' P_end e_N on the linearisation of
    ``step`` along ``X`` (N + 1, 4), ``U`` (N,): the Riccati recursion
    K = (R + B'PB)^-1 B'PA, P <- Q + A'P (A - B K), from ``P_end`` (4, 4)."""
    X, U = np.asarray(X, np.float64), np.asarray(U, np.float64).reshape(-1)
    n = U.shape[0]
    if X.shape != (n + 1, 4):
        raise ValueError(f"need X (N + 1, 4) for U (N,); got X {X.shape}, U {U.shape}")
    K = np.empty((n, 4))
    P = np.asarray(P_end, np.float64)
    for k in range(n - 1, -1, -1):
        A, B = step_jacobians(step, X[k], U[k])
        K[k] = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A).reshape(4)
        P = Q + A.T @ P @ (A - B @ K[k].reshape(1, 4))
        P = 0.5 * (P + P.T)
    return K


class TrajectoryLQR(Controller):
    """u = U[k] - K[k] (x - X[k]) at the k-th control period (angles wrapped), then the
    fixed LQR ``balance`` from the end of the trajectory on, saturated to the limit.

    Args:
        params: the nominal model (the plant it was planned on).
        dt: control period (s), that of the trajectory's samples.
        torque_limit: N m.
        X: nominal states (N + 1, 4) at the start of each period and after the last.
        U: nominal torques (N,) in N m, held over each period.
        balance: the fixed-gain LQR after the trajectory; its cost-to-go (the
            discrete Riccati solution of ``Q``, ``R`` at its equilibrium) ends the
            recursion.
        catch_index: the period from which the trajectory is the balancing's
            (memory's mode 1 from there, as :class:`SwitchingController`'s
            ``balancing``); default the end.
        Q, R: tracking weights (our state order; per period).
        substeps: RK4 steps per period of the model the gains are computed on.

    Memory: (time, mode, catch time), the layout of :class:`SwitchingController`.
    """

    memory_size = 3

    def __init__(
        self,
        params: pb.PendubotParams,
        dt: float,
        torque_limit: float,
        X,
        U,
        balance: LQRBalance,
        catch_index: int | None = None,
        Q=TRACKING_Q,
        R=TRACKING_R,
        substeps: int = 1,
    ):
        super().__init__(dt, torque_limit)
        self.X = np.array(X, dtype=np.float64)
        self.U = np.array(U, dtype=np.float64).reshape(-1)
        n = self.U.shape[0]
        if self.X.shape != (n + 1, 4) or not (np.all(np.isfinite(self.X)) and n > 0):
            raise ValueError(f"need finite X (N + 1, 4) for U (N,); got {self.X.shape}, {n}")
        if abs(balance.dt - self.dt) > 1e-12:
            raise ValueError("the trajectory and the balancing LQR must share one control period")
        self.balance = balance
        self.catch_index = n if catch_index is None else int(catch_index)
        if not 0 <= self.catch_index <= n:
            raise ValueError(f"catch_index must be in [0, {n}], got {catch_index!r}")
        step = model_step(params, self.dt, substeps)
        Q, R = np.asarray(Q, np.float64), np.asarray(R, np.float64).reshape(1, 1)
        A, B = step_jacobians(step, balance.x_eq, balance.u_eq)
        P_end = sla.solve_discrete_are(A, B, Q, R)
        self.K = tvlqr_gains(step, self.X, self.U, Q, R, P_end)

    @staticmethod
    def balancing(memory: np.ndarray) -> bool:
        """Whether the last output for ``memory`` (one row) was past the catch."""
        return bool(memory[1] == 1.0)

    def torque(self, x: np.ndarray, memory: np.ndarray) -> float:
        k = int(math.floor(memory[0] / self.dt + 0.5))
        if k >= self.catch_index and memory[1] != 1.0:
            memory[1], memory[2] = 1.0, memory[0]
        if k >= self.U.shape[0]:
            return self.balance.torque(x)
        return float(self.U[k] - self.K[k] @ pb.state_error(x, self.X[k]))
