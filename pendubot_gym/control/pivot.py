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

import math
from collections.abc import Callable
from functools import partial

import numba
import numpy as np
from numba.extending import register_jitable

from pendubot_gym.control.jets import TimeJets
from pendubot_gym.control.policy import Controller, mid_step_hold
from pendubot_gym.models import chain_kernel, chains

__all__ = [
    "PAPER_GAINS",
    "CyclicOutputBalance",
    "pivot_reference",
    "error_gains",
    "normal_form_torque",
    "output_derivatives",
]

_JETS = TimeJets(order=3, points=16)
#: The jets' nodes on the unit circle (M,), for the compiled law.
_ROOTS = _JETS.nodes(1.0)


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
    D, G = chains.mass_matrix_and_gravity(params, x)  # (one pass of the kinematics)
    D = D[:n, :n]
    F = (chains.bias_vector(params, x) + G)[:n]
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


# --------------------------------------------------------------------------
# The law compiled: the controller's per-step work (output_derivatives, the law
# and normal_form_torque) in one numba kernel, the same steps element-wise; the
# tests (tests/test_demo_speed_pivot.py) keep it equal to the numpy form to
# round-off. The mechanics run in complex arithmetic only (the jets' nodes are
# complex times; a real state is taken with zero imaginary parts, which gives its
# real results exactly), so numba compiles each helper once.
# --------------------------------------------------------------------------


@register_jitable
def _sincos(z):  # pragma: no cover - compiled
    """``(sin z, cos z)`` of a complex ``z`` from one sine, cosine, sinh and cosh of its
    parts (a real angle as ``complex(angle, 0.0)`` gives its real sine and cosine)."""
    sa, ca = math.sin(z.real), math.cos(z.real)
    sh, ch = math.sinh(z.imag), math.cosh(z.imag)
    return complex(sa * ch, ca * sh), complex(ca * ch, -sa * sh)


@register_jitable
def _jacobians(p, c, s, jx, jy):  # pragma: no cover - compiled
    """The point masses' Jacobians of the pivot chain ``p`` (its parameter vector,
    :mod:`pendubot_gym.models.chain_kernel`'s layout) from the cosines ``c`` and sines
    ``s`` (n,) (complex) of the links' absolute angles, into ``jx``, ``jy`` (n, n)
    (complex): ``d(x_i, y_i)/dq_j = sum_{j <= k <= i} L_k (-s_k, c_k)``, 0 for ``j > i``
    (:func:`pendubot_gym.models.chains.jacobians`)."""
    n = int(p[0])
    for i in range(n):
        jx[i, i] = -p[4 + i] * s[i]
        jy[i, i] = p[4 + i] * c[i]
        for j in range(i - 1, -1, -1):
            jx[i, j] = jx[j, j] + jx[i, j + 1]
            jy[i, j] = jy[j, j] + jy[i, j + 1]
        for j in range(i + 1, n):
            jx[i, j] = 0.0
            jy[i, j] = 0.0


@register_jitable
def _mass_entry(p, jx, jy, j, l):  # pragma: no cover - compiled
    """``D[j, l] = sum_i m_i J_i[:, j] . J_i[:, l]`` from :func:`_jacobians`' arrays
    (:func:`pendubot_gym.models.chains.mass_matrix`)."""
    n = int(p[0])
    i = max(j, l)
    d = p[5 + n + i] * (jx[i, j] * jx[i, l] + jy[i, j] * jy[i, l])
    for i in range(max(j, l) + 1, n):
        d = d + p[5 + n + i] * (jx[i, j] * jx[i, l] + jy[i, j] * jy[i, l])
    return d


@register_jitable
def _gravity_entry(p, jy, q0, j):  # pragma: no cover - compiled
    """``G[j] = g sum_i m_i J_i[y, j]`` (+ ``Ks q_0`` for ``j = 0``)
    (:func:`pendubot_gym.models.chains.gravity_vector`)."""
    n = int(p[0])
    total = p[5 + n + j] * jy[j, j]
    for i in range(j + 1, n):
        total = total + p[5 + n + i] * jy[i, j]
    total = p[2] * total
    if j == 0:
        total = total + p[3] * q0
    return total


@register_jitable
def _normal_form(p, x, v, u):  # pragma: no cover - compiled
    """:func:`normal_form_torque` of the pivot chain ``p`` at the state ``x`` (2 n,)
    for the accelerations ``v`` (n - 1,), into ``u`` (n - 1,) (N m)."""
    n = int(p[0])
    c = np.empty(n, dtype=np.complex128)
    s = np.empty(n, dtype=np.complex128)
    jx = np.empty((n, n), dtype=np.complex128)
    jy = np.empty((n, n), dtype=np.complex128)
    D = np.empty((n, n))
    F = np.empty(n)
    phi = 0.0
    for k in range(n):
        phi += x[k]
        s[k], c[k] = _sincos(complex(phi, 0.0))
    _jacobians(p, c, s, jx, jy)
    for j in range(n):
        for l in range(n):
            D[j, l] = _mass_entry(p, jx, jy, j, l).real
    # C dq = sum_i m_i J_i^T (dJ_i/dt dq), dJ_i/dt dq = -sum_{k <= i} L_k w_k^2 e_k
    # (w_k = dq_0 + ... + dq_k, the absolute rate of link k), plus G.
    ax = np.empty(n)
    ay = np.empty(n)
    w, sx, sy = 0.0, 0.0, 0.0
    for k in range(n):
        w += x[n + k]
        sx -= p[4 + k] * w * w * c[k].real
        sy -= p[4 + k] * w * w * s[k].real
        ax[k], ay[k] = sx, sy
    for j in range(n):
        f = 0.0
        for i in range(j, n):
            f += p[5 + n + i] * (jx[i, j].real * ax[i] + jy[i, j].real * ay[i])
        F[j] = f + _gravity_entry(p, jy, complex(x[0], 0.0), j).real
    ddq0 = 0.0
    for k in range(n - 1):
        ddq0 += D[0, 1 + k] * v[k]
    ddq0 = -(ddq0 + F[0]) / D[0, 0]
    for j in range(1, n):
        t = 0.0
        for k in range(n - 1):
            t += D[j, 1 + k] * v[k]
        u[j - 1] = D[j, 0] * ddq0 + t + F[j]


@register_jitable
def _evaluate(jet, powers, node, k):  # pragma: no cover - compiled
    """The polynomial of the ``k`` Taylor coefficients ``jet`` at a node, ``powers``
    (M, 4) the nodes' powers (:meth:`TimeJets.evaluate`)."""
    value = jet[0] * powers[node, 0]
    for i in range(1, k):
        value = value + jet[i] * powers[node, i]
    return value


@register_jitable
def _coefficient(values, roots, radius, order):  # pragma: no cover - compiled
    """Taylor coefficient ``order`` (real) of a function from its values (M,) at the
    nodes, the discrete Cauchy integral (:meth:`TimeJets.coefficients`)."""
    M = values.shape[0]
    total = values[0]
    for k in range(1, M):
        total = total + values[k] * np.conj(roots[(k * order) % M])
    return ((total / M) / radius**order).real


@register_jitable
def _integral(start, values, roots, radius, out):  # pragma: no cover - compiled
    """The jet (4,) of ``start + int_0^t rate`` into ``out``, the rate's values (M,)
    given at the nodes (:meth:`TimeJets.integral`)."""
    out[0] = start
    for k in range(3):
        out[k + 1] = _coefficient(values, roots, radius, k) / (k + 1)


@register_jitable
def _first_row(p, c, s, jx, jy, row):  # pragma: no cover - compiled
    """``D[0, :]`` (n,) into ``row`` from the links' directions ``c``, ``s``."""
    _jacobians(p, c, s, jx, jy)
    for l in range(row.shape[0]):
        row[l] = _mass_entry(p, jx, jy, 0, l)


@register_jitable
def _lemma2_antiderivative(angle, a00, a01, a02, a10, c1, c2, c3, beta):  # pragma: no cover
    """``F(angle)`` of :func:`pendubot_gym.models.chains.lemma2_integral`."""
    x = np.tan(0.5 * angle)
    x2 = x * x
    return (
        c1 / c2 * angle
        + 2.0 * (a10 - a00 * c1 / c2) / c3 * np.arctan(((a00 - a01) * x + a02) / c3)
        + beta * np.log(a00 * (1 + x2) + a01 * (1 - x2) + 2 * a02 * x)
        - beta * np.log(1 + x2)
    )


@register_jitable
def _lemma2_coefficients(p, cu, su, c, s, jx, jy, row):  # pragma: no cover - compiled
    """Lemma 2's ``(a00, a01, a02, a10, a11, a12)`` (35) from ``D[0, :2]`` at ``q_1 = 0,
    pi/2, pi`` (:func:`pendubot_gym.models.chains.lemma2_coefficients`), given the
    cosines ``cu`` and sines ``su`` (n,) of ``u_k = q_2 + ... + q_k`` (``u_0 = u_1 = 0``),
    (complex); ``c``, ``s``, ``jx``, ``jy``, ``row``: complex scratch. ``D``
    is taken with ``q_0 = 0`` (it does not depend on ``q_0``)."""
    n = int(p[0])
    c[0], s[0] = cu[0], su[0]
    for k in range(1, n):  # q_1 = 0
        c[k], s[k] = cu[k], su[k]
    _first_row(p, c, s, jx, jy, row)
    d00_0, d01_0 = row[0], row[1]
    for k in range(1, n):  # q_1 = pi/2
        c[k], s[k] = -su[k], cu[k]
    _first_row(p, c, s, jx, jy, row)
    d00_1, d01_1 = row[0], row[1]
    for k in range(1, n):  # q_1 = pi
        c[k], s[k] = -cu[k], -su[k]
    _first_row(p, c, s, jx, jy, row)
    d00_2, d01_2 = row[0], row[1]
    a00 = 0.5 * (d00_0 + d00_2)
    a10 = 0.5 * (d01_0 + d01_2)
    return a00, 0.5 * (d00_0 - d00_2), d00_1 - a00, a10, 0.5 * (d01_0 - d01_2), d01_1 - a10


@register_jitable
def _p1_closed_form(q0, q1, q_e, a00, a01, a02, a10, a11, a12):  # pragma: no cover - compiled
    """``p_1`` (12) from ``q^* = q_e``, Lemma 2 with Remark 7 (corrected), at ``q_0``,
    ``q_1`` and the coefficients of :func:`_lemma2_coefficients` (complex)
    (:func:`pendubot_gym.models.chains.p1_closed_form`)."""
    c1 = a01 * a11 + a02 * a12
    c2 = a01 * a01 + a02 * a02
    c3 = np.sqrt(a00 * a00 - c2)
    beta = (a02 * a11 - a01 * a12) / c2
    return (
        q0
        - q_e[0]
        + _lemma2_antiderivative(q1, a00, a01, a02, a10, c1, c2, c3, beta)
        - _lemma2_antiderivative(q_e[1], a00, a01, a02, a10, c1, c2, c3, beta)
    )


@register_jitable
def _output_derivatives(p, q_e, K, x, v_ext, roots, Y, Md):  # pragma: no cover - compiled
    """:func:`output_derivatives` into ``Y`` (n - 1, 4) and ``Md`` (n - 1, n - 1), the
    same steps on the same nodes (``roots``, :class:`TimeJets`' (M,)): the jets of
    the actuated coordinates, three Picard iterations of ``q_0`` and ``sigma``, then
    ``y_1`` on the circle and its Taylor coefficients.

    The mass matrix does not depend on ``q_0``: at each node the links' directions
    relative to link 1 and ``D[0, :]`` are computed once, and each iteration turns
    them by its ``q_0`` for the gravity."""
    n = int(p[0])
    m = n - 1
    M = roots.shape[0]
    c = np.empty(n, dtype=np.complex128)
    s = np.empty(n, dtype=np.complex128)
    jx = np.empty((n, n), dtype=np.complex128)
    jy = np.empty((n, n), dtype=np.complex128)
    row = np.empty(n, dtype=np.complex128)
    phi = 0.0
    for k in range(n):
        phi += x[k]
        s[k], c[k] = _sincos(complex(phi, 0.0))
    _first_row(p, c, s, jx, jy, row)
    sigma = 0.0
    for k in range(n):
        sigma += row[k].real * x[n + k]
    fastest, v_most = 0.0, 0.0
    for k in range(n):
        fastest = max(fastest, abs(x[n + k]))
    for k in range(m - 1):
        v_most = max(v_most, abs(v_ext[k]))
    radius = 0.1 / (1.0 + fastest + math.sqrt(v_most))
    powers = np.empty((M, 4), dtype=np.complex128)
    for node in range(M):
        t = radius * roots[node]
        powers[node, 0] = 1.0
        powers[node, 1] = t
        powers[node, 2] = t * t
        powers[node, 3] = t * t * t
    act = np.zeros(4)
    rate = np.zeros(3)
    values = np.empty((m, M), dtype=np.complex128)
    rates = np.empty((m, M), dtype=np.complex128)
    q0_jet = np.empty(4)
    sigma_jet = np.empty(4)
    rc = np.empty((M, n), dtype=np.complex128)  # directions relative to link 1
    rs = np.empty((M, n), dtype=np.complex128)
    d0 = np.empty((M, n), dtype=np.complex128)  # D[0, :] at each node
    cc = np.empty(n, dtype=np.complex128)
    cs = np.empty(n, dtype=np.complex128)
    cu = np.empty(n, dtype=np.complex128)
    su = np.empty(n, dtype=np.complex128)
    cjx = np.empty((n, n), dtype=np.complex128)
    cjy = np.empty((n, n), dtype=np.complex128)
    crow = np.empty(n, dtype=np.complex128)
    rate0 = np.empty(M, dtype=np.complex128)
    g0 = np.empty(M, dtype=np.complex128)
    y1_values = np.empty(M, dtype=np.complex128)
    y1 = np.empty((m + 1, 4))
    factorial = (1.0, 1.0, 2.0, 6.0)
    # One motion per input direction b: w = 0, then w = e_b (y^(3) is affine in w).
    for b in range(m + 1):
        for j in range(m):  # the Taylor coefficients of q_1..q_{n-1}
            act[0], act[1] = x[1 + j], x[n + 1 + j]
            if j == 0:
                act[2], act[3] = (1.0 if b == 1 else 0.0) / 2, 0.0  # ddq_1 = w_1
            else:  # ddq_k = v_k, q_k^(3) = w_k
                act[2], act[3] = v_ext[j - 1] / 2, (1.0 if b == j + 1 else 0.0) / 6
            for k in range(3):
                rate[k] = act[k + 1] * (k + 1)
            for node in range(M):
                values[j, node] = _evaluate(act, powers, node, 4)
                rates[j, node] = _evaluate(rate, powers, node, 3)
        for node in range(M):
            theta = values[0, node] * 0.0
            rc[node, 0], rs[node, 0] = 1.0, 0.0
            for k in range(1, n):
                theta = theta + values[k - 1, node]
                rs[node, k], rc[node, k] = _sincos(theta)
            for k in range(n):
                cc[k], cs[k] = rc[node, k], rs[node, k]
            _first_row(p, cc, cs, cjx, cjy, crow)
            for k in range(n):
                d0[node, k] = crow[k]
        for k in range(4):
            q0_jet[k], sigma_jet[k] = 0.0, 0.0
        q0_jet[0], sigma_jet[0] = x[0], sigma
        # Picard iteration of the modified Spong normal form (11):
        # dq_0 = (sigma - sum_k d_0k dq_k) / d_00, dsigma = -dV/dq_0.
        for _ in range(3):
            for node in range(M):
                q0 = _evaluate(q0_jet, powers, node, 4)
                sq, cq = _sincos(q0)
                for k in range(n):
                    cc[k] = cq * rc[node, k] - sq * rs[node, k]
                    cs[k] = sq * rc[node, k] + cq * rs[node, k]
                _jacobians(p, cc, cs, cjx, cjy)
                d = d0[node, 1] * rates[0, node]
                for k in range(1, m):
                    d = d + d0[node, 1 + k] * rates[k, node]
                sigma_value = _evaluate(sigma_jet, powers, node, 4)
                rate0[node] = (sigma_value - d) / d0[node, 0]
                g0[node] = -_gravity_entry(p, cjy, q0, 0)
            _integral(x[0], rate0, roots, radius, q0_jet)
            _integral(sigma, g0, roots, radius, sigma_jet)
        for node in range(M):
            u = values[0, node] * 0.0
            cu[0], su[0] = 1.0, 0.0
            cu[1], su[1] = 1.0, 0.0
            for k in range(2, n):
                u = u + values[k - 1, node]
                su[k], cu[k] = _sincos(u)
            a00, a01, a02, a10, a11, a12 = _lemma2_coefficients(p, cu, su, cc, cs, cjx, cjy, crow)
            q0 = _evaluate(q0_jet, powers, node, 4)
            p1 = _p1_closed_form(q0, values[0, node], q_e, a00, a01, a02, a10, a11, a12)
            y1_values[node] = K * p1 + _evaluate(sigma_jet, powers, node, 4)
        for k in range(4):
            y1[b, k] = _coefficient(y1_values, roots, radius, k) * factorial[k]
    for k in range(4):
        Y[0, k] = y1[0, k]
    for j in range(m):
        Md[0, j] = y1[1 + j, 3] - y1[0, 3]
    for i in range(1, m):
        Y[i, 0] = x[1 + i] - q_e[1 + i]
        Y[i, 1] = x[n + 1 + i]
        Y[i, 2] = v_ext[i - 1]
        Y[i, 3] = 0.0
        for j in range(m):
            Md[i, j] = 1.0 if i == j else 0.0


@register_jitable
def _solve(A, b):  # pragma: no cover - compiled
    """``b`` becomes ``A^-1 b`` (A (k, k) small, overwritten) by Gaussian elimination
    with partial pivoting; a ValueError if ``A`` is singular."""
    k = b.shape[0]
    for col in range(k):
        pivot = col
        for i in range(col + 1, k):
            if abs(A[i, col]) > abs(A[pivot, col]):
                pivot = i
        if A[pivot, col] == 0.0:
            raise ValueError("the decoupling matrix M is singular")
        if pivot != col:
            for j in range(k):
                A[col, j], A[pivot, j] = A[pivot, j], A[col, j]
            b[col], b[pivot] = b[pivot], b[col]
        for i in range(col + 1, k):
            f = A[i, col] / A[col, col]
            for j in range(col, k):
                A[i, j] -= f * A[col, j]
            b[i] -= f * b[col]
    for i in range(k - 1, -1, -1):
        t = b[i]
        for j in range(i + 1, k):
            t -= A[i, j] * b[j]
        b[i] = t / A[i, i]


@numba.njit(error_model="numpy")
def _cyclic_output_law(p, q_e, K, gains, x, v_ext, R, roots, u, w, Y, Md):  # pragma: no cover
    """:meth:`CyclicOutputBalance.law` compiled: the torques into ``u`` (n - 1,) (N m),
    ``w`` (n - 1,) into ``w`` and :func:`output_derivatives`' ``Y`` (n - 1, 4) and ``M``
    into ``Y`` and ``Md``, for the state ``x`` (2 n,), the extension ``v_ext`` (n - 2,)
    and the references ``R`` (n - 1, 4); ``p`` the chain's parameter vector, ``gains``
    :func:`error_gains`', ``roots`` the jets' nodes on the unit circle."""
    m = int(p[0]) - 1
    _output_derivatives(p, q_e, K, x, v_ext, roots, Y, Md)
    k0, k1, k2 = gains[0], gains[1], gains[2]
    for i in range(m):
        e0, e1, e2 = R[i, 0] - Y[i, 0], R[i, 1] - Y[i, 1], R[i, 2] - Y[i, 2]
        w[i] = R[i, 3] - Y[i, 3] + k2 * e2 + k1 * e1 + k0 * e0
    A = Md.copy()
    _solve(A, w)
    v = np.empty(m)
    v[0] = w[0]
    for k in range(1, m):
        v[k] = v_ext[k - 1]
    _normal_form(p, x, v, u)


def _leading_state(obs, k: int) -> np.ndarray:
    """The state (k,) as the first ``k`` entries of an observation, float64."""
    return np.asarray(obs[:k], dtype=np.float64)


class CyclicOutputBalance(Controller):
    """The input-output linearising law (44) / (51) on the outputs (15), as a policy.

    ``w = M^-1 [y_r^(3) - L_f^3 h + sum_j K_j (y_r^(j) - y^(j))]``, ``v_1 = w_1``,
    the extension ``v_k`` (k >= 2) integrated over each control period, and the
    torque from the normal form (75). Each step's law is one compiled call
    (:meth:`compiled_law`, about 0.1 ms; :meth:`law` is its numpy form, 1.6 ms).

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
        # The compiled law's parameter vector (None past the kernels' MAX_DOF: numpy).
        self._vector = params.vector if params.n_dof <= chain_kernel.MAX_DOF else None
        self._no_reference = np.zeros((m, 4))

    def law(self, x, v_ext, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The continuous law at state ``x``, extension ``v_ext`` and time ``t``: ``(u, w)``.

        The numpy form (:func:`output_derivatives`, :func:`normal_form_torque`) of what
        :meth:`torque` computes compiled (``_cyclic_output_law``, equal to round-off).
        """
        Y, M = output_derivatives(self.params, self.q_e, self.K, x, v_ext)
        R = np.zeros_like(Y) if self.reference is None else self.reference(t)
        k0, k1, k2 = self.gains
        e = R - Y
        w = np.linalg.solve(M, R[:, 3] - Y[:, 3] + k2 * e[:, 2] + k1 * e[:, 1] + k0 * e[:, 0])
        return normal_form_torque(self.params, x, np.concatenate([w[:1], v_ext])), w

    def compiled_law(self, x, v_ext, t: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`law` in one compiled call (:meth:`torque`'s): ``(u, w)``, each (n - 1,)."""
        n, m = self.params.n_links, self.params.n_inputs
        if self._vector is None or self.params.base != "pivot":
            return self.law(x, v_ext, t)  # (which refuses a free chain)
        # Writable C copies: one signature of the kernel whatever the caller's arrays.
        x = np.array(x, dtype=np.float64)
        v_ext = np.array(v_ext, dtype=np.float64)
        R = self._no_reference
        if self.reference is not None:
            R = np.array(self.reference(t), dtype=np.float64)
        if x.shape != (2 * n,) or v_ext.shape != (m - 1,) or R.shape != (m, 4):
            raise ValueError(
                f"need x ({2 * n},), v_ext ({m - 1},) and references ({m}, 4); got "
                f"{x.shape}, {v_ext.shape}, {R.shape}"
            )
        u, w = np.empty(m), np.empty(m)
        Y, M = np.empty((m, 4)), np.empty((m, m))
        _cyclic_output_law(
            self._vector, self.q_e, self.K, self.gains, x, v_ext, R, _ROOTS, u, w, Y, M
        )
        return u, w

    def torque(self, x: np.ndarray, memory: np.ndarray) -> np.ndarray:
        m = self.params.n_inputs
        t, v_ext = memory[0], memory[1:m]
        u, w = self.compiled_law(x, v_ext, t)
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
