"""Planar chains of point masses: the examples of Grizzle, Moog & Chevallereau (IV-B to IV-D).

A chain has ``n >= 2`` rigid, massless links of lengths ``L_1..L_n`` joined by
revolute joints, with a point mass ``m_i`` at the far end of link ``i``. The base
is either

* a frictionless, unactuated **pivot** at the origin (Fig. 1 of the paper); the
  configuration is ``q = (q_0, ..., q_{n-1})``, ``N = n``; or
* **free** (Fig. 2): the chain flies, with one more point mass ``m_0`` at the
  start of link 1; the configuration is ``q = (q_0, ..., q_{n-1}, x_c, y_c)``,
  ``N = n + 2``, with ``(x_c, y_c)`` the centre of mass.

Conventions (``docs/ERRATA.md``, under which the paper's numbers reproduce):
``q_0`` is the absolute angle of link 1 from the horizontal (counter-clockwise
positive), ``q_k`` (k >= 1) the angle of link ``k + 1`` relative to link ``k``;
``y`` is up. The state is ``x = (q, dq)`` (float64, shape ``(..., 2 N)``).
Joints ``q_1..q_{n-1}`` carry the torques ``u`` (shape ``(..., n - 1)``); ``q_0``
(and the centre of mass) are unactuated. Equations of motion, the paper's (2)::

    D(q) ddq + C(q, dq) dq + G(q) = B u,     B = [0; I_{n-1}; 0]

The mass matrix comes from the kinematics, ``D = sum_i m_i J_i^T J_i`` with
``J_i = d r_i / d q`` the Jacobian of mass ``i``; and since every body is a
particle, ``C(q, dq) dq = sum_i m_i J_i^T (dJ_i/dt dq)``, the projection of the
particles' velocity-dependent accelerations (equal to the Christoffel form of
``D``, which the tests check). The potential is
``V = g sum_i m_i y_i + Ks q_0^2 / 2``: gravity in a vertical plane (``g > 0``)
and/or a linear torsional spring between link 1 and the world with rest
position ``q_0 = 0`` (IV-B, horizontal plane, ``g = 0``). A free chain admits no
spring to the world.

Every function takes the :class:`ChainParams` first and works on arrays of any
leading shape. The simulators step the compiled kernel of the same equations,
:func:`pendubot_gym.models.chain_kernel.state_derivative` (on
:attr:`ChainParams.vector`); ``tests/test_chain_kernel.py`` keeps the two equal.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pendubot_gym.checks import known_fields, named
from pendubot_gym.models import chain_kernel

__all__ = [
    "PRESETS",
    "ChainParams",
    "as_chain_params",
    "bias_vector",
    "center_of_mass",
    "d00",
    "d01",
    "dynamics",
    "flip_two_link",
    "forward_dynamics",
    "gravity_vector",
    "input_matrix",
    "jacobians",
    "kinetic_energy",
    "lemma2_coefficients",
    "mass_matrix",
    "mass_matrix_and_gravity",
    "momentum",
    "p1",
    "lemma2_integral",
    "p1_closed_form",
    "p1_derivatives",
    "p1_inverse",
    "positions",
    "potential_energy",
    "potential_hessian",
    "scaled",
    "spring_two_link",
    "SPRING_TWO_LINK_EQUILIBRIUM",
    "three_link",
    "three_link_equilibrium",
    "total_energy",
    "velocities",
]


def _check_real(name: str, value: Any, *, allow_zero: bool) -> float:
    if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if allow_zero and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    if not allow_zero and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


def _check_sequence(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise ValueError(f"{name} must be a sequence of numbers, got {values!r}")
    return tuple(_check_real(f"{name}[{i}]", v, allow_zero=False) for i, v in enumerate(values))


@dataclass(frozen=True)
class ChainParams:
    """Parameters of a planar point-mass chain (SI units).

    Attributes:
        lengths: link lengths ``(L_1, ..., L_n)`` (m), ``n >= 2``.
        masses: point masses ``(m_1, ..., m_n)`` at the far ends of the links (kg).
        base: ``"pivot"`` (unactuated pin at the origin) or ``"free"`` (flying).
        base_mass: the point mass ``m_0`` at the start of link 1 (kg); required
            (> 0) for a free chain, and must be 0 on a pivot (it would not move).
        g: gravitational acceleration (m/s^2); 0 in a horizontal plane.
        spring: stiffness ``Ks`` (N m/rad) of a linear spring between link 1 and
            the world, rest position ``q_0 = 0``; pivot chains only.
        torque_limit: actuator limit of each joint (N m), for environments.
        name: preset name, or ``"custom"``.

    Derived: ``n_links = n``, ``n_dof = N``, ``n_inputs = n - 1``,
    :attr:`point_masses` (all masses in the order of :func:`positions`) and
    :attr:`total_mass`.
    """

    lengths: tuple[float, ...]
    masses: tuple[float, ...]
    base: str = "pivot"
    base_mass: float = 0.0
    g: float = 9.81
    spring: float = 0.0
    torque_limit: float = math.inf
    name: str = "custom"

    def __post_init__(self) -> None:
        lengths = _check_sequence("lengths", self.lengths)
        masses = _check_sequence("masses", self.masses)
        if len(lengths) < 2:
            raise ValueError(f"lengths must hold at least 2 links, got {len(lengths)}")
        if len(masses) != len(lengths):
            raise ValueError(
                f"masses must hold one mass per link ({len(lengths)}), got {len(masses)}"
            )
        if self.base not in ("pivot", "free"):
            raise ValueError(f"base must be 'pivot' or 'free', got {self.base!r}")
        base_mass = _check_real("base_mass", self.base_mass, allow_zero=True)
        if self.base == "free" and base_mass <= 0:
            raise ValueError(f"base_mass must be > 0 for a free chain, got {self.base_mass!r}")
        if self.base == "pivot" and base_mass != 0:
            raise ValueError(f"base_mass must be 0 on a pivot, got {self.base_mass!r}")
        g = _check_real("g", self.g, allow_zero=True)
        spring = _check_real("spring", self.spring, allow_zero=True)
        if self.base == "free" and spring != 0:
            raise ValueError(f"spring must be 0 for a free chain, got {self.spring!r}")
        limit = self.torque_limit
        real = isinstance(limit, (int, float, np.floating, np.integer)) and not isinstance(
            limit, bool
        )
        if not (real and limit > 0):
            raise ValueError(f"torque_limit must be a number > 0 (inf for none), got {limit!r}")
        for name, value in (
            ("lengths", lengths),
            ("masses", masses),
            ("base_mass", base_mass),
            ("g", g),
            ("spring", spring),
            ("torque_limit", float(self.torque_limit)),
        ):
            object.__setattr__(self, name, value)
        pm = np.array(((base_mass,) if self.base == "free" else ()) + masses)
        pm.setflags(write=False)
        object.__setattr__(self, "_point_masses", pm)
        L = np.array(lengths)
        L.setflags(write=False)
        object.__setattr__(self, "_lengths", L)
        small = self.n_dof <= chain_kernel.MAX_DOF
        object.__setattr__(self, "_vector", chain_kernel.parameter_vector(self) if small else None)

    @property
    def n_links(self) -> int:
        """Number of links ``n``."""
        return len(self.lengths)

    @property
    def n_dof(self) -> int:
        """Number of configuration coordinates ``N`` (``n``, or ``n + 2`` if free)."""
        return self.n_links + (2 if self.base == "free" else 0)

    @property
    def n_inputs(self) -> int:
        """Number of actuated joints, ``n - 1`` (``q_1..q_{n-1}``)."""
        return self.n_links - 1

    @property
    def point_masses(self) -> np.ndarray:
        """Read-only array of the masses in the order of :func:`positions` (kg)."""
        return self._point_masses  # type: ignore[attr-defined]

    @property
    def vector(self) -> np.ndarray:
        """Read-only float64 ``(n, base, g, Ks, L_1..L_n, m_0, m_1..m_n)`` (5 + 2 n,) for
        the compiled kernels (:mod:`pendubot_gym.models.chain_kernel` has the layout);
        ValueError for a chain of more than ``chain_kernel.MAX_DOF`` coordinates."""
        if self._vector is None:  # type: ignore[attr-defined]
            chain_kernel.parameter_vector(self)  # raises
        return self._vector  # type: ignore[attr-defined]

    @property
    def total_mass(self) -> float:
        """Sum of all point masses (kg)."""
        return float(self.point_masses.sum())

    @classmethod
    def preset(cls, name: str) -> ChainParams:
        """One of :data:`PRESETS` by name."""
        return named(PRESETS, name, "chain preset")

    def replace(self, **changes: Any) -> ChainParams:
        """A copy with some fields changed (validated again)."""
        known_fields(changes, {f.name for f in dataclasses.fields(self)}, "chain parameter")
        return dataclasses.replace(self, **changes)


def spring_two_link(
    lengths=(0.5, 0.75), masses=(7.0, 7.0), spring: float = 5.0, **kwargs: Any
) -> ChainParams:
    """IV-B: two links on a pivot in a horizontal plane (``g = 0``) with a spring Ks.

    Defaults are the paper's B.3: ``Ks = 5`` N m/rad, ``L = (0.5, 0.75)`` m,
    ``m = (7, 7)`` kg. The equilibrium of interest is
    :data:`SPRING_TWO_LINK_EQUILIBRIUM`.
    """
    kwargs.setdefault("name", "spring_two_link")
    kwargs.setdefault("g", 0.0)
    return ChainParams(lengths=lengths, masses=masses, spring=spring, base="pivot", **kwargs)


def three_link(lengths=(0.4, 0.4, 0.3), masses=(6.4, 13.6, 12.0), **kwargs: Any) -> ChainParams:
    """IV-C: three links on a pivot in a vertical plane, two actuated joints (Table I).

    ``L = (0.4, 0.4, 0.3)`` m, ``m = (6.4, 13.6, 12.0)`` kg, ``g = 9.81`` m/s^2
    (RABBIT with the legs held together). See :func:`three_link_equilibrium`.
    """
    kwargs.setdefault("name", "three_link")
    kwargs.setdefault("g", 9.81)
    return ChainParams(lengths=lengths, masses=masses, base="pivot", **kwargs)


def flip_two_link(
    lengths=(1.0, 1.0), masses=(2.0, 1.0), base_mass: float = 1.0, **kwargs: Any
) -> ChainParams:
    """IV-D: a free-flying two-link body of three point masses, under gravity (D.5).

    ``m_0 = 1`` (start of link 1), ``m_1 = 2`` (the joint), ``m_2 = 1`` (kg);
    ``L_1 = L_2 = 1`` m; ``q = (q_0, q_1, x_c, y_c)`` with ``q_0`` the angle of the
    bar m0-m1, ``q_1`` the shape and ``(x_c, y_c)`` the centre of mass.
    """
    kwargs.setdefault("name", "flip_two_link")
    kwargs.setdefault("g", 9.81)
    return ChainParams(lengths=lengths, masses=masses, base="free", base_mass=base_mass, **kwargs)


def scaled(params: ChainParams, mass: float = 1.0, length: float = 1.0) -> ChainParams:
    """The chain with every point mass ``mass`` times and every link ``length`` times as
    large (a perturbed plant; the spring, gravity and limit stay)."""
    for name, v in (("mass", mass), ("length", length)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} scale must be a positive number, got {v!r}")
    return params.replace(
        masses=tuple(m * mass for m in params.masses),
        base_mass=params.base_mass * mass,
        lengths=tuple(L * length for L in params.lengths),
    )


#: IV-B equilibrium ``q^e = (q_0, q_1) = (0, -pi/4)`` (B.3).
SPRING_TWO_LINK_EQUILIBRIUM = np.array([0.0, -np.pi / 4])
SPRING_TWO_LINK_EQUILIBRIUM.setflags(write=False)

#: Named parameter sets: ``spring_two_link`` (IV-B), ``three_link`` (IV-C),
#: ``flip_two_link`` (IV-D). SI units, no torque limit.
PRESETS: dict[str, ChainParams] = {
    "spring_two_link": spring_two_link(),
    "three_link": three_link(),
    "flip_two_link": flip_two_link(),
}


def as_chain_params(params: ChainParams | str | dict | None, default: str) -> ChainParams:
    """Accept a preset name, a :class:`ChainParams`, or a dict of overrides on ``default``."""
    if params is None:
        return ChainParams.preset(default)
    if isinstance(params, ChainParams):
        return params
    if isinstance(params, str):
        return ChainParams.preset(params)
    if isinstance(params, dict):
        return ChainParams.preset(default).replace(**params)
    raise ValueError(
        "params must be a preset name, a ChainParams or a dict of overrides, "
        f"got {type(params).__name__}"
    )


# --------------------------------------------------------------------------
# Kinematics. q has shape (..., N); M = number of point masses.
# --------------------------------------------------------------------------


def _as_float(a) -> np.ndarray:
    """``a`` as a float64 array, or complex128 if it is complex (the Taylor
    coefficients of :mod:`pendubot_gym.control.jets` evaluate the model at complex
    points)."""
    a = np.asarray(a)
    return a.astype(np.complex128 if np.iscomplexobj(a) else np.float64, copy=False)


def _split_q(params: ChainParams, q) -> np.ndarray:
    q = _as_float(q)
    N = params.n_dof
    if q.ndim == 0 or q.shape[-1] not in (N, 2 * N):
        raise ValueError(
            f"configuration must have last dimension {N} (or a state, {2 * N}), got shape {q.shape}"
        )
    return q[..., :N]


def _split_state(params: ChainParams, x) -> tuple[np.ndarray, np.ndarray]:
    x = _as_float(x)
    N = params.n_dof
    if x.ndim == 0 or x.shape[-1] != 2 * N:
        raise ValueError(f"state must have last dimension {2 * N}, got shape {x.shape}")
    return x[..., :N], x[..., N:]


@functools.cache
def _masks(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Which links move which mass: ``d pos_i / d q_j = sum_{j <= k <= i} L_k e_k^perp``
    (mask (i, j, k)), and the second derivative over ``(j, l)`` is
    ``-sum_{max(j, l) <= k <= i} L_k e_k`` (mask (i, j, l, k))."""
    idx = np.arange(n)
    mask = (idx[None, None, :] >= idx[None, :, None]) & (idx[None, None, :] <= idx[:, None, None])
    jl = np.maximum(idx[:, None], idx[None, :])
    mask3 = (idx[None, None, None, :] >= jl[None, :, :, None]) & (
        idx[None, None, None, :] <= idx[:, None, None, None]
    )
    return mask.astype(float), mask3.astype(float)


def _kinematics(params: ChainParams, q, order: int):
    """Positions (..., M, 2), and if ``order >= 1`` Jacobians (..., M, 2, N), and if
    ``order >= 2`` second derivatives d^2 r / dq_j dq_l, (..., M, 2, N, N)."""
    q = _split_q(params, q)
    n = params.n_links
    L = params._lengths  # type: ignore[attr-defined]
    phi = np.cumsum(q[..., :n], axis=-1)  # absolute link angles
    e = np.stack([np.cos(phi), np.sin(phi)], -1)  # (..., n, 2)
    le = L[:, None] * e
    pos = np.cumsum(le, axis=-2)  # end of link i = mass i, (..., n, 2)
    out = []
    if order >= 1:
        lep = np.stack([-le[..., 1], le[..., 0]], -1)
        jac = np.einsum("ijk,...kc->...icj", _masks(n)[0], lep)
    if order >= 2:
        hess = -np.einsum("ijlk,...kc->...icjl", _masks(n)[1], le)
    if params.base == "free":
        # The base mass sits at the start of link 1; everything is then taken
        # relative to the centre of mass and shifted to (x_c, y_c).
        m = params.point_masses

        def centred(a, axis):
            a = np.concatenate([np.zeros_like(np.take(a, [0], axis=axis)), a], axis=axis)
            mean = np.moveaxis(a, axis, -1) @ m / m.sum()
            return a - np.expand_dims(mean, axis)

        pos = centred(pos, -2) + q[..., None, n : n + 2]
        out.append(pos)
        if order >= 1:
            jac = centred(jac, -3)
            eye = np.broadcast_to(np.eye(2), jac.shape[:-1] + (2,))
            out.append(np.concatenate([jac, eye], -1))
        if order >= 2:
            hess = centred(hess, -4)
            full = np.zeros(hess.shape[:-2] + (n + 2, n + 2), dtype=hess.dtype)
            full[..., :n, :n] = hess
            out.append(full)
    else:
        out.append(pos)
        if order >= 1:
            out.append(jac)
        if order >= 2:
            out.append(hess)
    return out[0] if order == 0 else tuple(out)


def positions(params: ChainParams, q) -> np.ndarray:
    """Positions of the point masses, shape (..., M, 2) (m; x right, y up).

    Pivot: masses ``m_1..m_n`` relative to the pivot (M = n). Free: ``m_0..m_n``
    in the world frame (M = n + 1). ``q`` is (..., N) or a state (..., 2 N).
    """
    return _kinematics(params, q, 0)


def jacobians(params: ChainParams, q) -> np.ndarray:
    """Jacobians ``J_i = d r_i / d q`` of the point masses, shape (..., M, 2, N)."""
    return _kinematics(params, q, 1)[1]


def velocities(params: ChainParams, x) -> np.ndarray:
    """Velocities of the point masses, shape (..., M, 2) (m/s), for states (..., 2 N)."""
    q, dq = _split_state(params, x)
    return np.einsum("...mcj,...j->...mc", jacobians(params, q), dq)


def center_of_mass(params: ChainParams, q) -> np.ndarray:
    """Centre of mass of all point masses, shape (..., 2) (m)."""
    return np.einsum("m,...mc->...c", params.point_masses, positions(params, q)) / params.total_mass


# --------------------------------------------------------------------------
# Dynamics.
# --------------------------------------------------------------------------


def mass_matrix(params: ChainParams, q) -> np.ndarray:
    """Mass matrix ``D(q) = sum_i m_i J_i^T J_i``, shape (..., N, N) (kg m^2, kg m, kg).

    Independent of ``q_0`` (the cyclic variable) and of the centre of mass; for a
    free chain it is block diagonal, ``diag(Dbar(q), M, M)`` (the paper's (3)).
    """
    return _mass_from_jacobians(params, jacobians(params, q))


def _mass_from_jacobians(params: ChainParams, jac) -> np.ndarray:
    return np.einsum("m,...mci,...mcj->...ij", params.point_masses, jac, jac)


def mass_matrix_and_gravity(params: ChainParams, q) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mass_matrix` and :func:`gravity_vector` from one pass of the kinematics."""
    q = _split_q(params, q)
    jac = jacobians(params, q)
    return _mass_from_jacobians(params, jac), _gravity_from_jacobians(params, q, jac)


def bias_vector(params: ChainParams, x) -> np.ndarray:
    """Coriolis and centrifugal terms ``C(q, dq) dq``, shape (..., N) (N m).

    ``sum_i m_i J_i^T (sum_{j,l} d^2 r_i / dq_j dq_l dq_j dq_l)``; equal to
    ``sum_{j,l} Gamma_{kjl} dq_j dq_l`` with the Christoffel symbols of ``D``.
    """
    q, dq = _split_state(params, x)
    _, jac, hess = _kinematics(params, q, 2)
    acc = np.einsum("...mcjl,...j,...l->...mc", hess, dq, dq)
    return np.einsum("m,...mci,...mc->...i", params.point_masses, jac, acc)


def gravity_vector(params: ChainParams, q) -> np.ndarray:
    """``G(q) = dV/dq``, shape (..., N), for ``V = g sum m_i y_i + Ks q_0^2 / 2``.

    ``G_0 = -dV/dq_0`` in the paper's (14) is ``-gravity_vector(...)[..., 0]``.
    """
    q = _split_q(params, q)
    return _gravity_from_jacobians(params, q, jacobians(params, q))


def _gravity_from_jacobians(params: ChainParams, q, jac) -> np.ndarray:
    G = params.g * np.einsum("m,...mj->...j", params.point_masses, jac[..., 1, :])
    if params.spring:
        G = G.copy()
        G[..., 0] += params.spring * q[..., 0]
    return G


def potential_hessian(params: ChainParams, q) -> np.ndarray:
    """``d^2 V / dq dq``, shape (..., N, N), for ``V = g sum m_i y_i + Ks q_0^2 / 2``.

    From the second derivatives of the kinematics; enters (20) and (22) of the
    paper (the decoupling coefficient at an equilibrium).
    """
    q = _split_q(params, q)
    hess = _kinematics(params, q, 2)[2]
    H = params.g * np.einsum("m,...mjl->...jl", params.point_masses, hess[..., 1, :, :])
    if params.spring:
        H = H.copy()
        H[..., 0, 0] += params.spring
    return H


def input_matrix(params: ChainParams) -> np.ndarray:
    """``B``, shape (N, n - 1): the torques act on ``q_1..q_{n-1}`` (the paper's (2))."""
    B = np.zeros((params.n_dof, params.n_inputs))
    B[1 : params.n_links, :] = np.eye(params.n_inputs)
    return B


def _torques(params: ChainParams, u, batch_shape) -> np.ndarray:
    k = params.n_inputs
    if u is None:
        return np.zeros(batch_shape + (k,))
    u = np.asarray(u, dtype=np.float64)
    if u.ndim == 0 and k == 1:
        u = u[None]
    if u.ndim == 0 or u.shape[-1] != k:
        raise ValueError(f"torques must have last dimension {k}, got shape {u.shape}")
    return u


def forward_dynamics(params: ChainParams, x, u=None) -> np.ndarray:
    """Accelerations ``ddq = D^-1 (B u - C dq - G)``, shape (..., N).

    ``x`` is (..., 2 N); ``u`` the joint torques (..., n - 1) (N m), a scalar when
    ``n = 2``, or None for zero.
    """
    q, dq = _split_state(params, x)
    u = _torques(params, u, q.shape[:-1])
    rhs = u @ input_matrix(params).T - bias_vector(params, x) - gravity_vector(params, q)
    D = mass_matrix(params, q)
    rhs = np.broadcast_to(rhs, D.shape[:-1])
    return np.linalg.solve(D, rhs[..., None])[..., 0]


def dynamics(params: ChainParams, x, u=None) -> np.ndarray:
    """State derivative ``dx/dt = (dq, ddq)``, shape (..., 2 N), of the paper's (2).

    The batch form; the simulators use the compiled single-state kernel
    :func:`pendubot_gym.models.chain_kernel.state_derivative` of the same
    formulas, which ``tests/test_chain_kernel.py`` keeps equal to this one.
    """
    x = np.asarray(x, dtype=np.float64)
    ddq = forward_dynamics(params, x, u)
    return np.concatenate([np.broadcast_to(x[..., params.n_dof :], ddq.shape), ddq], -1)


def kinetic_energy(params: ChainParams, x) -> np.ndarray:
    """``K = 0.5 dq^T D(q) dq`` = ``0.5 sum m_i |v_i|^2``, shape (...) (J)."""
    v = velocities(params, x)
    return 0.5 * np.einsum("m,...mc,...mc->...", params.point_masses, v, v)


def potential_energy(params: ChainParams, q) -> np.ndarray:
    """``V = g sum m_i y_i + Ks q_0^2 / 2``, shape (...) (J); zero with the chain horizontal."""
    q = _split_q(params, q)
    y = positions(params, q)[..., 1]
    return params.g * np.einsum("m,...m->...", params.point_masses, y) + 0.5 * params.spring * (
        q[..., 0] ** 2
    )


def total_energy(params: ChainParams, x) -> np.ndarray:
    """Kinetic plus potential energy, shape (...) (J)."""
    return kinetic_energy(params, x) + potential_energy(params, x)


def momentum(params: ChainParams, x) -> np.ndarray:
    """Generalised momentum conjugate to ``q_0``, ``sigma = sum_k d_{0,k} dq_k`` (9), shape (...).

    The angular momentum (kg m^2/s) about the pivot, or, for a free chain, about
    the centre of mass. ``d sigma / dt = -dV/dq_0`` (10).
    """
    q, dq = _split_state(params, x)
    return np.einsum("...k,...k->...", mass_matrix(params, q)[..., 0, :], dq)


def d00(params: ChainParams, q) -> np.ndarray:
    """``d_{0,0}(q)``, shape (...) (kg m^2): the inertia about the pivot / centre of mass."""
    return mass_matrix(params, q)[..., 0, 0]


def d01(params: ChainParams, q) -> np.ndarray:
    """``d_{0,1}(q)``, shape (...) (kg m^2)."""
    return mass_matrix(params, q)[..., 0, 1]


# --------------------------------------------------------------------------
# The paper's p1 (12).
# --------------------------------------------------------------------------


def _with_q1(params: ChainParams, q, q1) -> np.ndarray:
    q = _split_q(params, q)
    q1 = _as_float(q1)
    shape = np.broadcast_shapes(q.shape, q1.shape + (params.n_dof,))
    out = np.array(np.broadcast_to(q, shape), dtype=np.result_type(q, q1))
    out[..., 1] = q1
    return out


def _star(params: ChainParams, q, q_star) -> tuple[np.ndarray, np.ndarray]:
    if q_star is None:
        return np.zeros(()), np.zeros(())
    q_star = np.asarray(q_star, dtype=np.float64)
    if q_star.ndim == 0 or q_star.shape[-1] < 2:
        raise ValueError(f"q_star must hold at least (q0*, q1*), got shape {q_star.shape}")
    return q_star[..., 0], q_star[..., 1]


def p1(params: ChainParams, q, q_star=None, nodes: int = 64) -> np.ndarray:
    """``p_1 = q_0 - q_0^* + int_{q_1^*}^{q_1} d01/d00 (tau, q_2, ..., q_{N-1}) dtau`` (12).

    By Gauss-Legendre quadrature with ``nodes`` points, shape (...). The
    integrand holds ``q_2, ...`` at their *current* values; only ``q_0^*`` and
    ``q_1^*`` of ``q_star`` (default 0, as in Lemma 2) enter. With
    ``q^* = q^e`` it vanishes at the equilibrium (the paper's footnote 3).
    """
    q = _split_q(params, q)
    q0s, q1s = _star(params, q, q_star)
    t, w = np.polynomial.legendre.leggauss(int(nodes))
    q1 = q[..., 1]
    half = 0.5 * (q1 - q1s)
    tau = (0.5 * (q1 + q1s))[..., None] + half[..., None] * t  # (..., K)
    D = mass_matrix(params, _with_q1(params, q[..., None, :], tau))
    integral = half * np.einsum("...k,k->...", D[..., 0, 1] / D[..., 0, 0], w)
    return q[..., 0] - q0s + integral


def lemma2_coefficients(params: ChainParams, q) -> dict[str, np.ndarray]:
    """The ``a_ij(q_2, ..., q_{N-1})`` of Lemma 2 (35), each of shape (...).

    ``d00 = a00 + a01 cos q1 + a02 sin q1``, ``d01 = a10 + a11 cos q1 + a12 sin q1``;
    exact for every point-mass chain, read off ``D`` at ``q1 = 0, pi/2, pi``.
    """
    q = _split_q(params, q)
    D = mass_matrix(
        params,
        _with_q1(
            params, q[None], np.array([0.0, np.pi / 2, np.pi]).reshape((3,) + (1,) * (q.ndim - 1))
        ),
    )
    out = {}
    for row, col in (("0", 0), ("1", 1)):
        f0, f1, f2 = D[0, ..., 0, col], D[1, ..., 0, col], D[2, ..., 0, col]
        mean = 0.5 * (f0 + f2)
        out[f"a{row}0"] = mean
        out[f"a{row}1"] = 0.5 * (f0 - f2)
        out[f"a{row}2"] = f1 - mean
    return out


def lemma2_integral(coefficients, q1, q1_star=0.0) -> np.ndarray:
    """``int_{q1*}^{q1} (a10 + a11 cos t + a12 sin t) / (a00 + a01 cos t + a02 sin t) dt``.

    Lemma 2 (36) with Remark 7, corrected, for ``-pi < q1, q1* < pi`` and
    ``a00 > sqrt(a01^2 + a02^2)``. ``coefficients`` maps ``"a00"..."a12"`` to
    arrays broadcastable with ``q1``. With ``x = tan(t / 2)``,
    ``c1 = a01 a11 + a02 a12``, ``c2 = a01^2 + a02^2``,
    ``c3 = sqrt(a00^2 - a01^2 - a02^2)``, the antiderivative is::

        F(t) = c1/c2 t + 2 (a10 - a00 c1/c2) / c3 arctan(((a00 - a01) x + a02) / c3)
               + (a02 a11 - a01 a12) / c2 ln(a00 (1 + x^2) + a01 (1 - x^2) + 2 a02 x)
               - (a02 a11 - a01 a12) / c2 ln(1 + x^2)

    The last coefficient is ERRATA item 5's correction of (37); the two
    logarithms together are ``ln d00(t)``. (For every point-mass chain
    ``a01 = 2 a11`` and ``a02 = 2 a12``, so that term vanishes there.)
    """
    a00, a01, a02, a10, a11, a12 = (
        _as_float(coefficients[k]) for k in ("a00", "a01", "a02", "a10", "a11", "a12")
    )
    c1 = a01 * a11 + a02 * a12
    c2 = a01**2 + a02**2
    c3 = np.sqrt(a00**2 - c2)
    beta = (a02 * a11 - a01 * a12) / c2

    def F(angle):
        x = np.tan(0.5 * _as_float(angle))
        return (
            c1 / c2 * angle
            + 2.0 * (a10 - a00 * c1 / c2) / c3 * np.arctan(((a00 - a01) * x + a02) / c3)
            + beta * np.log(a00 * (1 + x**2) + a01 * (1 - x**2) + 2 * a02 * x)
            - beta * np.log(1 + x**2)
        )

    return F(q1) - F(q1_star)


def p1_closed_form(params: ChainParams, q, q_star=None) -> np.ndarray:
    """``p_1`` (12) in closed form, Lemma 2 with Remark 7 (corrected), shape (...).

    ``p1 = q0 - q0* + lemma2_integral(lemma2_coefficients(q), q1, q1*)``; valid
    for ``-pi < q_1, q_1^* < pi`` (use :func:`p1` elsewhere). For
    ``a02 = a12 = 0`` (IV-B, IV-D) this is (41).
    """
    q = _split_q(params, q)
    q0s, q1s = _star(params, q, q_star)
    a = lemma2_coefficients(params, q)
    return q[..., 0] - q0s + lemma2_integral(a, q[..., 1], q1s)


def p1_derivatives(params: ChainParams, x) -> tuple[np.ndarray, np.ndarray]:
    """``(dp1/dt, d^2p1/dt^2)`` of a two-link chain, (55) and (56) (sign corrected), shape (...).

    ``dp1 = sigma / d00(q1)``; ``ddp1 = sigma a01 sin(q1) dq1 / d00^2`` (ERRATA 6:
    the middle expression of (56) needs a minus sign, the final one is right).
    """
    _two_link_coefficients(params)
    q, dq = _split_state(params, x)
    a = lemma2_coefficients(params, q)
    sigma, dd = momentum(params, x), d00(params, q)
    return sigma / dd, sigma * a["a01"] * np.sin(q[..., 1]) * dq[..., 1] / dd**2


def _two_link_coefficients(params: ChainParams) -> dict[str, float]:
    if params.n_links != 2:
        raise ValueError(f"needs a two-link chain (n_links = 2), got {params.n_links}")
    N = params.n_dof
    a = lemma2_coefficients(params, np.zeros(N))
    return {k: float(v) for k, v in a.items()}


def p1_inverse(params: ChainParams, p1_value, dp1, ddp1, sigma, q1_sign=1.0, q_star=None):
    """``(q0, q1, dq1)`` from ``(p1, dp1, ddp1)`` and ``sigma``, two-link chains, (60)-(62).

    ``q1 = +-arccos((sigma / dp1 - a00) / a01)`` (60), the sign ``q1_sign`` picking
    the configuration class; ``q0 = p1 + q0* - int_{q1*}^{q1} d01/d00`` (61, with
    ERRATA item 7's ``a00 - a01``); ``dq1 = ddp1 d00^2 / (sigma a01 sin q1)`` (62),
    undefined (nan or inf) at the folded / unfolded extremes ``sin q1 = 0``.
    Raises ValueError where (60) has no solution.
    """
    a = _two_link_coefficients(params)
    sigma = np.asarray(sigma, dtype=np.float64)
    c = (sigma / np.asarray(dp1, dtype=np.float64) - a["a00"]) / a["a01"]
    if np.any(np.abs(c) > 1 + 1e-12):
        raise ValueError("dp1 is outside [sigma / (a00 - a01), sigma / (a00 + a01)]: no q1 (60)")
    q1 = np.sign(q1_sign) * np.arccos(np.clip(c, -1.0, 1.0))
    q0s, q1s = _star(params, None, q_star)
    q0 = np.asarray(p1_value, dtype=np.float64) + q0s - lemma2_integral(a, q1, q1s)
    d = a["a00"] + a["a01"] * np.cos(q1)
    with np.errstate(divide="ignore", invalid="ignore"):
        dq1 = np.asarray(ddp1, dtype=np.float64) * d**2 / (sigma * a["a01"] * np.sin(q1))
    return q0, q1, dq1


# --------------------------------------------------------------------------
# Equilibria of the examples.
# --------------------------------------------------------------------------


def three_link_equilibrium(
    params: ChainParams, q0: float = np.pi / 3, torso_angle: float = np.pi / 3
) -> tuple[np.ndarray, np.ndarray]:
    """The IV-C equilibrium: ``dV/dq_0 = 0`` with ``q_0`` and ``q_0 + q_1 + q_2`` given (C.2).

    ``dV/dq_0 = g sum m_i x_i``: the centre of mass above the pivot. With link 1
    at ``q0`` and link 3 at ``torso_angle`` (absolute), the angle of link 2
    solves ``A cos q0 + B cos(q0 + q1) + C cos(torso_angle) = 0`` with
    ``A = (m1 + m2 + m3) L1``, ``B = (m2 + m3) L2``, ``C = m3 L3``; the root with
    link 2 pointing upwards (``sin(q0 + q1) > 0``) is taken. Returns
    ``(q_e (3,), u_e (2,))``, ``u_e = G_{1,2}(q_e)`` the holding torques.
    The defaults give the paper's ``q^e = (1.0472, 1.4522, -1.4522)``.
    """
    if params.base != "pivot" or params.n_links != 3:
        raise ValueError("three_link_equilibrium needs a three-link chain on a pivot")
    (L1, L2, L3), (m1, m2, m3) = params.lengths, params.masses
    c = -((m1 + m2 + m3) * L1 * math.cos(q0) + m3 * L3 * math.cos(torso_angle)) / ((m2 + m3) * L2)
    if abs(c) > 1:
        raise ValueError(f"no equilibrium with q0 = {q0} and torso_angle = {torso_angle}")
    phi2 = math.acos(c)
    qe = np.array([q0, phi2 - q0, torso_angle - phi2])
    return qe, gravity_vector(params, qe)[1:]
