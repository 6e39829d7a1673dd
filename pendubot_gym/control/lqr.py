"""Linear-quadratic regulators: continuous, discrete, and MATLAB's ``lqrd``."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["dlqr_gain", "lqr_cost_to_go", "lqr_gain", "lqrd_gain", "zoh_discretize"]


def _check(A, B, Q, R):
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    B = np.asarray(B, dtype=np.float64).reshape(A.shape[0], -1)
    Q = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    R = np.atleast_2d(np.asarray(R, dtype=np.float64))
    n, m = B.shape
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ValueError(f"shapes do not match: A {A.shape}, B {B.shape}, Q {Q.shape}, R {R.shape}")
    return A, B, Q, R


def lqr_cost_to_go(A, B, Q, R) -> np.ndarray:
    """P (n, n) of the continuous LQR's cost-to-go x'Px (the algebraic Riccati solution)."""
    A, B, Q, R = _check(A, B, Q, R)
    return sla.solve_continuous_are(A, B, Q, R)


def lqr_gain(A, B, Q, R) -> np.ndarray:
    """Continuous LQR gain K (m, n) of u = -K x minimising the integral of x'Qx + u'Ru."""
    A, B, Q, R = _check(A, B, Q, R)
    return np.linalg.solve(R, B.T @ lqr_cost_to_go(A, B, Q, R))


def zoh_discretize(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: x[k+1] = Ad x[k] + Bd u[k] over dt seconds."""
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    B = np.asarray(B, dtype=np.float64).reshape(A.shape[0], -1)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def dlqr_gain(Ad, Bd, Q, R, N=None) -> np.ndarray:
    """Discrete LQR gain K of u[k] = -K x[k] minimising sum x'Qx + u'Ru + 2 x'N u."""
    Ad, Bd, Q, R = _check(Ad, Bd, Q, R)
    N = np.zeros(Bd.shape) if N is None else np.asarray(N, dtype=np.float64).reshape(Bd.shape)
    P = sla.solve_discrete_are(Ad, Bd, Q, R, s=N)
    return np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad + N.T)


def lqrd_gain(A, B, Q, R, dt: float) -> np.ndarray:
    """Discrete gain for a continuous plant and cost, as MATLAB's ``lqrd``.

    The plant is discretised with a zero-order hold and the continuous cost
    integral of x'Qx + u'Ru is integrated exactly over each sample interval
    (Van Loan's method), which gives a discrete cost with a cross term; the
    discrete Riccati equation then yields K for u[k] = -K x[k].
    """
    A, B, Q, R = _check(A, B, Q, R)
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    W = sla.block_diag(Q, R)
    # expm([[-M', W], [0, M]] dt) = [[., G], [0, F]] with F = e^{M dt}; the integral
    # of e^{M't} W e^{Mt} over [0, dt] is F' G.
    big = np.zeros((2 * (n + m), 2 * (n + m)))
    big[: n + m, : n + m] = -M.T
    big[: n + m, n + m :] = W
    big[n + m :, n + m :] = M
    E = sla.expm(big * dt)
    F, G = E[n + m :, n + m :], E[: n + m, n + m :]
    Wd = F.T @ G
    Wd = 0.5 * (Wd + Wd.T)
    Ad, Bd = F[:n, :n], F[:n, n:]
    return dlqr_gain(Ad, Bd, Wd[:n, :n], Wd[n:, n:], Wd[:n, n:])
