"""Balancing on an unactuated pivot by a relative-degree-three output (Theorem 1).

Grizzle, Moog & Chevallereau, section III-C, applied in IV-B (two links with a
spring, horizontal plane) and IV-C (three links under gravity). For a pivot
chain with ``n`` links (``q_0`` unactuated and cyclic, ``q_1..q_{n-1}``
actuated) the outputs are (15)::

    y_1 = K (p_1 - p_1^e) + sigma,      y_k = q_k - q_k^e   (k = 2..n-1)

with ``p_1`` the partial integral of the momentum (12) taken from ``q^* = q^e``
(so ``p_1^e = 0``) and ``sigma`` the momentum conjugate to ``q_0`` (9). After the
Spong normal form (75), ``ddq_k = v_k``, and the dynamic extension (16),
``v_1 = w_1``, ``dv_k = w_k`` (k >= 2), every output has relative degree three:
``y^(3) = L_f^3 h + M w`` with the decoupling matrix ``M`` of (21). The law (44) /
(51) places the poles of the output error; the zero dynamics (23),
``dp_1 = -K p_1 / d_00``, is exponentially stable for ``K > 0``.

The derivatives of the outputs are computed exactly from the model by
Taylor-mode differentiation (:mod:`pendubot_gym.control.jets`), not from the
printed Lie derivatives, which are wrong in IV-B (ERRATA item 1).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from pendubot_gym.control.jets import TimeJets
from pendubot_gym.control.policy import Controller, mid_step_hold
from pendubot_gym.models import chains

__all__ = [
    "PAPER_GAINS",
    "CyclicOutputBalance",
    "pivot_reference",
    "error_gains",
    "normal_form_torque",
    "output_derivatives",
]

_JETS = TimeJets(order=3, points=16)


def normal_form_torque(params: chains.ChainParams, x, v) -> np.ndarray:
    """Joint torques ``u`` (n - 1,) (N m) that give ``ddq_{1..n-1} = v`` (rad/s^2): (73)-(75).

    From the first row of ``D ddq + F = B u`` the unactuated acceleration is
    ``ddq_0 = -(D_{0,1:} v + F_0) / d_00``; the actuated rows then give
    ``u = D_{1:,0} ddq_0 + D_{1:,1:} v + F_{1:}`` (= ``Dbar v + Fbar`` of (74)-(75)).
    ``F = C(q, dq) dq + G(q)``. For a free chain only the body coordinates
    ``q_0..q_{n-1}`` enter (the centre of mass decouples, (3)).
    """
    x = np.asarray(x, dtype=np.float64)
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    n = params.n_links
    if v.shape != (params.n_inputs,):
        raise ValueError(f"v must hold {params.n_inputs} accelerations, got shape {v.shape}")
    D = chains.mass_matrix(params, x)[:n, :n]
    F = (chains.bias_vector(params, x) + chains.gravity_vector(params, x))[:n]
    ddq0 = -(D[0, 1:] @ v + F[0]) / D[0, 0]
    return D[1:, 0] * ddq0 + D[1:, 1:] @ v + F[1:]


def output_derivatives(
    params: chains.ChainParams, q_e, K: float, x, v_ext=()
) -> tuple[np.ndarray, np.ndarray]:
    """The outputs (15) of a pivot chain and their derivatives, with the decoupling matrix.

    Args:
        params: a pivot chain with ``n >= 2`` links.
        q_e: the equilibrium ``q^e`` (n,) (rad).
        K: the gain of ``y_1 = K p_1 + sigma`` (kg m^2/s per rad).
        x: state ``(q, dq)`` (2 n,).
        v_ext: the dynamic extension's states ``v_2..v_{n-1}`` (n - 2,) (rad/s^2).

    Returns:
        ``Y`` (n - 1, 4): per output ``y, dy, ddy`` and ``L_f^3 h`` (the third
        derivative at ``w = 0``); ``M`` (n - 1, n - 1): the decoupling matrix (21),
        ``y^(3) = L_f^3 h + M w``.
    """
    if params.base != "pivot":
        raise ValueError("output_derivatives needs a chain on a pivot (base='pivot')")
    n, m = params.n_links, params.n_inputs
    x = np.asarray(x, dtype=np.float64)
    q_e = np.asarray(q_e, dtype=np.float64)
    v_ext = np.asarray(v_ext, dtype=np.float64).reshape(-1)
    if x.shape != (2 * n,) or q_e.shape != (n,) or v_ext.shape != (m - 1,):
        raise ValueError(
            f"need x ({2 * n},), q_e ({n},) and v_ext ({m - 1},); got {x.shape}, "
            f"{q_e.shape}, {v_ext.shape}"
        )
    q, dq = x[:n], x[n:]
    sigma = float(chains.momentum(params, x))
    # One motion per input direction: w = 0, then w = e_j (y^(3) is affine in w).
    W = np.vstack([np.zeros(m), np.eye(m)])  # (B, m)
    act = np.zeros((m + 1, m, 4))  # Taylor coefficients of q_1..q_{n-1}
    act[:, :, 0], act[:, :, 1] = q[1:], dq[1:]
    act[:, 0, 2] = W[:, 0] / 2  # ddq_1 = w_1
    act[:, 1:, 2] = v_ext / 2  # ddq_k = v_k
    act[:, 1:, 3] = W[:, 1:] / 6  # q_k^(3) = w_k
    radius = 0.1 / (1.0 + np.abs(dq).max() + np.sqrt(np.abs(v_ext).max(initial=0.0)))
    act_values = _JETS.evaluate(act, radius)  # (B, m, M)
    act_rates = _JETS.derivative_values(act, radius)
    q0_jet = np.zeros((m + 1, 4))
    q0_jet[:, 0] = q[0]
    sigma_jet = np.zeros((m + 1, 4))
    sigma_jet[:, 0] = sigma

    def configurations():
        q0_values = _JETS.evaluate(q0_jet, radius)[:, None, :]
        return np.moveaxis(np.concatenate([q0_values, act_values], axis=1), 1, -1)  # (B, M, n)

    # Picard iteration of the modified Spong normal form (11):
    # dq_0 = (sigma - sum_k d_0k dq_k) / d_00, dsigma = -dV/dq_0.
    for _ in range(3):
        qv = configurations()
        D, G = chains.mass_matrix_and_gravity(params, qv)
        sigma_values = _JETS.evaluate(sigma_jet, radius)
        rate0 = (sigma_values - np.einsum("bmk,bkm->bm", D[..., 0, 1:], act_rates)) / D[..., 0, 0]
        G0 = -G[..., 0]
        q0_jet = _JETS.integral(q[0], rate0, radius)
        sigma_jet = _JETS.integral(sigma, G0, radius)
    qv = configurations()
    y1_values = K * chains.p1_closed_form(params, qv, q_star=q_e) + _JETS.evaluate(
        sigma_jet, radius
    )
    y1 = _JETS.derivatives(_JETS.coefficients(y1_values, radius))  # (B, 4)
    Y = np.zeros((m, 4))
    M = np.zeros((m, m))
    Y[0] = y1[0]
    M[0] = y1[1:, 3] - y1[0, 3]
    if m > 1:
        Y[1:, 0] = q[2:] - q_e[2:]
        Y[1:, 1] = dq[2:]
        Y[1:, 2] = v_ext
        M[1:, 1:] = np.eye(m - 1)
    return Y, M


def error_gains(pole: float) -> np.ndarray:
    """``(K0, K1, K2)`` of ``e^(3) + K2 e'' + K1 e' + K0 e = 0`` with a triple pole at ``-pole``."""
    if not pole > 0:
        raise ValueError(f"pole must be positive (the error decays as exp(-pole t)), got {pole!r}")
    return np.array([pole**3, 3 * pole**2, 3 * pole])


def _leading_state(obs, k: int) -> np.ndarray:
    """The state (k,) as the first ``k`` entries of an observation, float64."""
    return np.asarray(obs[:k], dtype=np.float64)


class CyclicOutputBalance(Controller):
    """The input-output linearising law (44) / (51) on the outputs (15), as a policy.

    ``w = M^-1 [y_r^(3) - L_f^3 h + sum_j K_j (y_r^(j) - y^(j))]``, ``v_1 = w_1``,
    the extension ``v_k`` (k >= 2) integrated over each control period, and the
    torque from the normal form (75).

    Sampling: the env holds each torque over a control period (zero-order
    hold). Evaluated at the sample instant, the law then lags the continuous one
    by half a period, which IV-C does not tolerate at 10 ms (the outputs
    oscillate and the pose drifts). With ``hold_compensation=True`` (default) the
    held torque is the law extrapolated to mid-period, ``u = u_k + (u_k - u_{k-1})
    / 2``, which matches the continuous law to second order in ``dt``.

    Args:
        params: the nominal pivot chain (the controller's own copy of the model).
        q_e: the equilibrium ``q^e`` (n,).
        K: the output gain of ``y_1`` (the paper: 4 in IV-B, 5 in IV-C).
        pole: the triple pole of the output error (the paper: 1.3 in IV-B, 1 in IV-C).
        dt: control period (s).
        torque_limit: actuator limit (N m) for the action scaling.
        reference: ``t -> R`` (n - 1, 4), the references ``y_r`` of the outputs and
            their first three derivatives at time ``t`` (s); None holds ``q^e``.
        state_from_obs: observation -> state (2 n,); default: its first ``2 n`` entries.

    Memory row: ``[t, v_2, ..., v_{n-1}, u_{k-1} (n - 1), 1 if u_{k-1} is set]``.
    """

    def __init__(
        self,
        params: chains.ChainParams,
        q_e,
        K: float,
        pole: float,
        dt: float,
        torque_limit: float,
        reference: Callable[[float], np.ndarray] | None = None,
        state_from_obs: Callable | None = None,
        hold_compensation: bool = True,
    ) -> None:
        n = params.n_links
        if state_from_obs is None:
            state_from_obs = partial(_leading_state, k=2 * n)  # picklable, unlike a closure
        super().__init__(dt, torque_limit, state_from_obs)
        if not K > 0:
            raise ValueError(f"K must be positive (zero dynamics (23)), got {K!r}")
        self.params = params
        self.q_e = np.array(q_e, dtype=np.float64)
        self.K = float(K)
        self.gains = error_gains(pole)
        self.reference = reference
        self.hold_compensation = bool(hold_compensation)
        m = params.n_inputs
        # [t, v_2..v_{n-1}, u_{k-1} (m), has u_{k-1}]
        self.memory_size = 1 + (m - 1) + m + 1
        self.n_actions = params.n_inputs

    def law(self, x, v_ext, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The continuous law at state ``x``, extension ``v_ext`` and time ``t``: ``(u, w)``."""
        Y, M = output_derivatives(self.params, self.q_e, self.K, x, v_ext)
        R = np.zeros_like(Y) if self.reference is None else self.reference(t)
        k0, k1, k2 = self.gains
        e = R - Y
        w = np.linalg.solve(M, R[:, 3] - Y[:, 3] + k2 * e[:, 2] + k1 * e[:, 1] + k0 * e[:, 0])
        return normal_form_torque(self.params, x, np.concatenate([w[:1], v_ext])), w

    def torque(self, x: np.ndarray, memory: np.ndarray) -> np.ndarray:
        m = self.params.n_inputs
        t, v_ext = memory[0], memory[1:m]
        u, w = self.law(x, v_ext, t)
        memory[1:m] += w[1:] * self.dt
        return mid_step_hold(u, memory, m) if self.hold_compensation else u


#: The paper's output gain ``K`` and triple error pole, by number of links:
#: IV-B (two links: K = 4, eigenvalues at -1.3) and IV-C (three: K = 5, at -1).
PAPER_GAINS = {2: (4.0, 1.3), 3: (5.0, 1.0)}


def pivot_reference(env, K: float | None = None, pole: float | None = None, **kwargs):
    """The paper's controller for a pivot-balancing env (``env.unwrapped``), from its
    nominal model: :class:`CyclicOutputBalance` with :data:`PAPER_GAINS` and, for a
    tracking task, the env's output references (``env.reference(t)``)."""
    base = env.unwrapped
    p = base.nominal_params
    K0, pole0 = PAPER_GAINS.get(p.n_links, PAPER_GAINS[3])
    reference = getattr(base, "reference", None)
    return CyclicOutputBalance(
        p,
        base.q_e,
        K0 if K is None else K,
        pole0 if pole is None else pole,
        base.dt,
        base.torque_limit,
        reference=reference,
        **kwargs,
    )
