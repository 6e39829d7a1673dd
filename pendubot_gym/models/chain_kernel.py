"""Compiled kernels of the point-mass chains of :mod:`pendubot_gym.models.chains`.

The same mechanics as :func:`pendubot_gym.models.chains.dynamics` (the paper's
(2), ``D(q) ddq + C(q, dq) dq + G(q) = B u``), written element-wise for numba
(``register_jitable``) so that :func:`pendubot_gym.sim.rk4_integrator` compiles
:func:`state_derivative` into its RK4 loop, as it does the Pendubot's. The two
implementations serve different callers (this one a single state inside the
integrator, ``chains`` batches of states with numpy, for analysis); the tests
(``tests/test_chain_kernel.py``) keep them equal to round-off at random states,
parameters and torques. Besides the state derivative, the envs' per-step
quantities, compiled for Python callers: :func:`positions`,
:func:`center_of_mass` and :func:`momentum` (9).

Parameter vector ``p`` (float64, :func:`parameter_vector`, ``ChainParams.vector``),
for a chain of ``n`` links::

    p[0]                 n, the number of links (a whole number)
    p[1]                 base: 0 for a pivot, 1 for a free chain
    p[2]                 g (m/s^2)
    p[3]                 Ks, the spring to the world (N m/rad)
    p[4 : 4 + n]         lengths L_1..L_n (m)
    p[4 + n]             m_0, the base mass (kg; 0 on a pivot)
    p[5 + n : 5 + 2 n]   masses m_1..m_n (kg)

The kernels allocate nothing on the heap: their scratch is a fixed buffer on the
stack (:data:`MAX_DOF` bounds ``N``).

The kernels read the chain's shape (``n`` and its base) from ``p``, or take it as
their last two arguments, ``n`` and ``free`` (True for a free base). Given as
constants, as in the kernels that :func:`specialised` makes for the native batches
(whose chains share one shape), the shape is compiled in: the same operations in the
same order, so the same numbers bit for bit, but loops of known lengths, which LLVM
unrolls, the scratch in registers and the calls inlined (about twice as fast).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic, overload, register_jitable

__all__ = [
    "MAX_DOF",
    "SpecialisedChain",
    "center_of_mass",
    "momentum",
    "parameter_vector",
    "positions",
    "specialised",
    "state_derivative",
]

#: The most configuration coordinates ``N`` the kernels handle (their stack scratch).
MAX_DOF = 8
#: Scratch entries: the Jacobians (2 M N <= 2 N^2: M <= N), the velocity-product
#: accelerations (2 M), D (N^2) and the right-hand side (N).
_SCRATCH = MAX_DOF * (3 * MAX_DOF + 3)
#: Of which the kinematics (Jacobians and accelerations) alone.
_KINEMATICS = 2 * MAX_DOF * (MAX_DOF + 1)


def parameter_vector(params) -> np.ndarray:
    """The kernels' read-only float64 vector ``p`` (5 + 2 n,) of a ``ChainParams``.

    The layout is in the module docstring. ValueError if the chain has more than
    :data:`MAX_DOF` configuration coordinates.
    """
    if params.n_dof > MAX_DOF:
        raise ValueError(
            f"the compiled chain kernel handles at most {MAX_DOF} configuration "
            f"coordinates, got a chain with {params.n_dof}"
        )
    n = params.n_links
    p = np.empty(5 + 2 * n)
    p[0] = n
    p[1] = 1.0 if params.base == "free" else 0.0
    p[2] = params.g
    p[3] = params.spring
    p[4 : 4 + n] = params.lengths
    p[4 + n] = params.base_mass
    p[5 + n :] = params.masses
    p.setflags(write=False)
    return p


def _shaped(fn):
    """``register_jitable`` for a kernel whose last two arguments are the chain's shape
    ``(n, free)``: called from compiled code with both literal (constants, as
    :func:`specialised`'s kernels pass them), it is compiled with their values (one
    specialisation per shape) and inlined into its caller (LLVM's ``alwaysinline``);
    called otherwise, it is the general function (as ``register_jitable`` makes it)."""
    arity = len(inspect.signature(fn).parameters)

    @overload(fn, prefer_literal=True, strict=False, jit_options={"forceinline": True})
    def _literal_shape(*args, **kwargs):
        if len(args) == arity and all(isinstance(a, types.Literal) for a in args[-2:]):
            return fn
        return None

    return register_jitable(fn)


@intrinsic
def _stack_buffer(typingctx, size):
    """A pointer to ``size`` (a literal int) float64 on the stack of the calling function."""
    if not isinstance(size, types.IntegerLiteral):
        return None
    count = size.literal_value

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(types.float64), size=count)

    return types.CPointer(types.float64)(size), codegen


def _torque(u, j):  # pragma: no cover - replaced by the overload in compiled code
    raise NotImplementedError


@overload(_torque)
def _torque_overload(u, j):
    """The torque of joint ``j + 1``: ``u`` is a float (one torque, a two-link chain)
    or an array of the ``n - 1`` torques; numba compiles the matching branch."""
    if isinstance(u, types.Number):

        def scalar(u, j):  # pragma: no cover - compiled
            if j != 0:
                raise ValueError("a scalar torque needs a two-link chain")
            return u

        return scalar

    def vector(u, j):  # pragma: no cover - compiled
        return u[j]

    return vector


@_shaped
def _jacobians(x, p, jac, acc, n, free):  # pragma: no cover - compiled
    """Jacobians ``J_i = d r_i / d q`` of the point masses into ``jac`` (M, 2, N),
    flattened as ``jac[(2 i + c) N + j]``, and the velocity-product accelerations
    ``dJ_i/dt dq = sum_{j,l} d^2 r_i / dq_j dq_l dq_j dq_l`` into ``acc`` (M, 2),
    as ``acc[2 i + c]``, for the chain of ``n`` links, ``free`` its base (else a
    pivot). Returns ``(n, N, M, k)``, ``p[k + i]`` the mass of row ``i``.

    The kinematics of :func:`pendubot_gym.models.chains.jacobians`: link ``k`` at
    the absolute angle ``phi_k = q_0 + ... + q_k`` moves every mass beyond it, so
    ``J_ij = sum_{j <= k <= i} L_k e_k^perp`` and the acceleration is
    ``-sum_{k <= i} L_k (dphi_k)^2 e_k``. A free chain's base mass ``m_0`` (row 0)
    sits at the start of link 1, and every mass is taken relative to the centre of
    mass ``(x_c, y_c)``, the last two coordinates.
    """
    N = n + 2 if free else n
    M = n + 1 if free else n
    k0 = 4 + n if free else 5 + n
    first = M - n  # the row of the mass at the end of link 1
    for r in range(2 * M * N):
        jac[r] = 0.0
    for r in range(2 * M):
        acc[r] = 0.0
    phi = 0.0
    w = 0.0
    for k in range(n):
        phi += x[k]
        w += x[N + k]
        L = p[4 + k]
        c, s = math.cos(phi), math.sin(phi)
        i = first + k
        if k > 0:  # mass i moves with every link that moves mass i - 1 ...
            for r in range(2 * N):
                jac[2 * i * N + r] = jac[2 * (i - 1) * N + r]
            acc[2 * i] = acc[2 * i - 2]
            acc[2 * i + 1] = acc[2 * i - 1]
        for j in range(k + 1):  # ... and with link k, turned by each of q_0..q_k
            jac[2 * i * N + j] -= L * s
            jac[(2 * i + 1) * N + j] += L * c
        acc[2 * i] -= L * w * w * c
        acc[2 * i + 1] -= L * w * w * s
    if free:
        total = 0.0
        for i in range(M):
            total += p[k0 + i]
        for c in range(2):
            for j in range(n):  # centre the columns of q_0..q_{n-1}
                mean = 0.0
                for i in range(M):
                    mean += p[k0 + i] * jac[(2 * i + c) * N + j]
                mean /= total
                for i in range(M):
                    jac[(2 * i + c) * N + j] -= mean
            mean = 0.0
            for i in range(M):
                mean += p[k0 + i] * acc[2 * i + c]
            mean /= total
            for i in range(M):
                acc[2 * i + c] -= mean
                jac[(2 * i + c) * N + n + c] = 1.0  # d r_i / d (x_c, y_c)
    return n, N, M, k0


@_shaped
def state_derivative(x, u, p, out, n=None, free=None):  # pragma: no cover - compiled
    """Kernel form for the simulator: writes ``dx/dt = (dq, ddq)`` of the state ``x``
    (2 N,) into ``out`` (2 N,), the paper's (2) solved for ``ddq``.

    ``u``: the joint torques (N m), an array of at least ``n - 1`` (the first
    ``n - 1`` are read), or a float for a two-link chain. ``p``: the parameter
    vector (module docstring). The formulas of
    :func:`pendubot_gym.models.chains.dynamics` (``D = sum m_i J_i^T J_i``,
    ``C dq = sum m_i J_i^T (dJ_i/dt dq)``, ``G = g sum m_i J_{i,y} + Ks q_0 e_0``,
    ``B = [0; I_{n-1}; 0]``); the tests keep the two equal. ``D`` is solved by
    Cholesky (it is symmetric positive definite). ``n``, ``free``: the chain's shape
    (module docstring), None to read it from ``p``.
    """
    if n is None:  # (a branch numba prunes: the shape is read or given)
        n, free = int(p[0]), p[1] != 0.0
    buf = numba.carray(_stack_buffer(_SCRATCH), _SCRATCH)
    jac = buf[: 2 * MAX_DOF * MAX_DOF]
    acc = buf[2 * MAX_DOF * MAX_DOF : _KINEMATICS]
    D = buf[_KINEMATICS : MAX_DOF * (3 * MAX_DOF + 2)]
    rhs = buf[MAX_DOF * (3 * MAX_DOF + 2) : _SCRATCH]
    n, N, M, k0 = _jacobians(x, p, jac, acc, n, free)
    g = p[2]
    # The upper triangle of D, and rhs = B u - C dq - G.
    for j in range(N):
        r = 0.0
        for i in range(M):
            m = p[k0 + i]
            jx, jy = jac[2 * i * N + j], jac[(2 * i + 1) * N + j]
            r -= m * (jx * acc[2 * i] + jy * acc[2 * i + 1]) + g * m * jy
            for l in range(j, N):
                if i == 0:
                    D[j * N + l] = 0.0
                D[j * N + l] += m * (jx * jac[2 * i * N + l] + jy * jac[(2 * i + 1) * N + l])
        rhs[j] = r
    rhs[0] -= p[3] * x[0]
    for j in range(1, n):
        rhs[j] += _torque(u, j - 1)
    # Cholesky D = U^T U, U upper triangular in place of D's upper triangle ...
    for j in range(N):
        s = D[j * N + j]
        for k in range(j):
            s -= D[k * N + j] * D[k * N + j]
        d = math.sqrt(s)
        D[j * N + j] = d
        for i in range(j + 1, N):
            s = D[j * N + i]
            for k in range(j):
                s -= D[k * N + i] * D[k * N + j]
            D[j * N + i] = s / d
    # ... then U^T y = rhs and U ddq = y.
    for i in range(N):
        s = rhs[i]
        for k in range(i):
            s -= D[k * N + i] * rhs[k]
        rhs[i] = s / D[i * N + i]
    for i in range(N - 1, -1, -1):
        s = rhs[i]
        for k in range(i + 1, N):
            s -= D[i * N + k] * rhs[k]
        rhs[i] = s / D[i * N + i]
    for i in range(N):
        out[i] = x[N + i]
        out[N + i] = rhs[i]


@_shaped
def _positions(x, p, out, n=None, free=None):  # pragma: no cover - compiled
    """Positions of the point masses into ``out`` (M, 2) (m), from the state (or
    configuration) ``x``: :func:`pendubot_gym.models.chains.positions` (the test
    keeps the two equal). Pivot: ``m_1..m_n`` relative to the pivot; free:
    ``m_0..m_n`` in the world, about the centre of mass ``(x_c, y_c)``. ``n``,
    ``free``: the chain's shape, None to read it from ``p``."""
    if n is None:
        n, free = int(p[0]), p[1] != 0.0
    first = 1 if free else 0
    phi = 0.0
    px = 0.0
    py = 0.0
    if free:
        out[0, 0] = 0.0
        out[0, 1] = 0.0
    for k in range(n):
        phi += x[k]
        px += p[4 + k] * math.cos(phi)
        py += p[4 + k] * math.sin(phi)
        out[first + k, 0] = px
        out[first + k, 1] = py
    if free:
        total, cx, cy = 0.0, 0.0, 0.0
        for i in range(n + 1):
            m = p[4 + n + i]
            total += m
            cx += m * out[i, 0]
            cy += m * out[i, 1]
        cx = x[n] - cx / total
        cy = x[n + 1] - cy / total
        for i in range(n + 1):
            out[i, 0] += cx
            out[i, 1] += cy


@_shaped
def _momentum(x, p, n=None, free=None):  # pragma: no cover - compiled
    """The momentum conjugate to ``q_0``, ``sigma = sum_k d_{0,k} dq_k`` (9), of the
    state ``x`` (2 N,) (kg m^2/s): :func:`pendubot_gym.models.chains.momentum` (the
    test keeps the two equal). ``n``, ``free``: the chain's shape, None to read it
    from ``p``."""
    if n is None:
        n, free = int(p[0]), p[1] != 0.0
    buf = numba.carray(_stack_buffer(_KINEMATICS), _KINEMATICS)
    jac = buf[: 2 * MAX_DOF * MAX_DOF]
    acc = buf[2 * MAX_DOF * MAX_DOF :]
    n, N, M, k0 = _jacobians(x, p, jac, acc, n, free)
    sigma = 0.0
    for l in range(N):
        d = 0.0
        for i in range(M):
            d += p[k0 + i] * (
                jac[2 * i * N] * jac[2 * i * N + l]
                + jac[(2 * i + 1) * N] * jac[(2 * i + 1) * N + l]
            )
        sigma += d * x[N + l]
    return sigma


@_shaped
def _center_of_mass(x, p, n=None, free=None):  # pragma: no cover - compiled
    """Centre of mass ``(x, y)`` of all point masses (m), of the state (or
    configuration) ``x``: :func:`pendubot_gym.models.chains.center_of_mass` (the test
    keeps the two equal). A free chain's is its coordinates ``(x_c, y_c)``. ``n``,
    ``free``: the chain's shape, None to read it from ``p``."""
    if n is None:
        n, free = int(p[0]), p[1] != 0.0
    if free:
        return x[n], x[n + 1]
    phi, px, py, total, cx, cy = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(n):
        phi += x[k]
        px += p[4 + k] * math.cos(phi)
        py += p[4 + k] * math.sin(phi)
        m = p[5 + n + k]
        total += m
        cx += m * px
        cy += m * py
    return cx / total, cy / total


#: Compiled for Python callers (the envs' per-step quantities), on one state ``x``
#: and ``p = ChainParams.vector``: ``positions(x, p, out)`` into ``out`` (M, 2),
#: ``momentum(x, p) -> float`` and ``center_of_mass(x, p) -> (x, y)``.
positions = numba.njit(_positions)
momentum = numba.njit(_momentum)
center_of_mass = numba.njit(_center_of_mass)


class SpecialisedChain(NamedTuple):
    """The kernels of chains of one shape (:func:`specialised`)."""

    #: ``state_derivative(x, u, p, out)``, for :func:`pendubot_gym.sim.rk4_integrator`
    #: (a ``register_jitable`` function, as :func:`state_derivative`).
    state_derivative: Callable
    #: Compiled ``positions(x, p, out)``, ``momentum(x, p)`` and ``center_of_mass(x, p)``.
    positions: Callable
    momentum: Callable
    center_of_mass: Callable


@cache
def specialised(n_links: int, base: str) -> SpecialisedChain:
    """:func:`state_derivative`, :func:`positions`, :func:`momentum` and
    :func:`center_of_mass` of the chains of ``n_links`` links on ``base`` (``"pivot"``
    or ``"free"``) only, the shape compiled in (module docstring): the same numbers bit
    for bit, faster. ``p`` must be of such a chain (not checked). One set per shape
    (cached, compiled at its first call); ValueError for a shape the kernels do not
    handle."""
    if base not in ("pivot", "free"):
        raise ValueError(f'base must be "pivot" or "free", got {base!r}')
    n, free = int(n_links), base == "free"
    if n != n_links or n < 2 or (n + 2 if free else n) > MAX_DOF:
        raise ValueError(
            f"the compiled chain kernel handles chains of 2 or more links and at most "
            f"{MAX_DOF} configuration coordinates, got {n_links!r} links on a {base} base"
        )

    @register_jitable
    def derivative(x, u, p, out):  # pragma: no cover - compiled
        state_derivative(x, u, p, out, n, free)

    def positions_(x, p, out):  # pragma: no cover - compiled
        _positions(x, p, out, n, free)

    def momentum_(x, p):  # pragma: no cover - compiled
        return _momentum(x, p, n, free)

    def center_of_mass_(x, p):  # pragma: no cover - compiled
        return _center_of_mass(x, p, n, free)

    return SpecialisedChain(
        derivative, numba.njit(positions_), numba.njit(momentum_), numba.njit(center_of_mass_)
    )
