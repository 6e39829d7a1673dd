"""The Pendubot: a two-link planar arm actuated at the shoulder only.

Conventions (Block & Spong; DESIGN.md):

* ``q1`` is the absolute angle of link 1 from the horizontal, counter-clockwise
  positive; ``q2`` is the angle of link 2 relative to link 1. Hanging is
  ``(-pi/2, 0)``, the top position ``(pi/2, 0)``, the mid position ``(-pi/2, pi)``.
* The state is ``x = (q1, q2, dq1, dq2)`` (float64). The papers print
  ``[q1, dq1, q2, dq2]``; :data:`PAPER_ORDER` converts at the edge.
* Equations of motion, Block & Spong eq. (1) with (3)::

      D(q) ddq + C(q, dq) dq + G(q) = (tau, 0) + tau_friction

  in the five-parameter form (2)::

      theta1 = m1 lc1^2 + m2 l1^2 + I1      theta4 = m1 lc1 + m2 l1
      theta2 = m2 lc2^2 + I2                theta5 = m2 lc2
      theta3 = m2 l1 lc2

  Friction (not in the paper, off in every preset) is viscous plus Coulomb,
  ``tau_friction_i = -b_i dq_i - fc_i sign(dq_i)``; the simulator applies the
  Coulomb part as an impulse with stiction (:func:`coulomb_impulse`).

Every formula exists once, in the ``_*_entries`` helpers below (of the joint
angles' sines and cosines) and :func:`_accelerations_of` (eq. 4). They are written
element-wise so that the same code runs on numpy arrays of any leading shape (the
public, batch-friendly functions, with numpy's sin and cos: ``_*_terms``,
:func:`accelerations`) and is compiled by numba inside the simulator's RK4 kernel
(:mod:`pendubot_gym.sim`; :func:`state_derivative` and :func:`coulomb_impulse`, with
the sin and cos of :mod:`pendubot_gym.models.trig`, plain arithmetic that the native
vector env vectorises over its envs with the same bits).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba.extending import register_jitable

from pendubot_gym.checks import known_fields, named
from pendubot_gym.models import trig

__all__ = [
    "PAPER_ORDER",
    "PRESETS",
    "PendubotParams",
    "PhysicalParams",
    "accelerations",
    "bias_vector",
    "coulomb_impulse",
    "equilibrium",
    "forward_dynamics",
    "gravity_vector",
    "holding_torque",
    "kernel_accelerations",
    "kinetic_energy",
    "linearize",
    "mass_matrix",
    "potential_energy",
    "state_derivative",
    "tip_position",
    "tip_mass_terms",
    "tip_velocity",
    "with_tip_mass",
    "elbow_position",
    "total_energy",
    "wrap_angle",
    "state_error",
    "scaled",
]

#: Index permutation from our state order (q1, q2, dq1, dq2) to the papers'
#: order [q1, dq1, q2, dq2]: ``x_paper = x[PAPER_ORDER]``.
PAPER_ORDER = np.array([0, 2, 1, 3])


def wrap_angle(a):
    """Wrap angles (rad, any shape) to the interval [-pi, pi); a float stays a float
    (the controllers' per-step path), anything else becomes an array."""
    if isinstance(a, float):
        return (a + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def state_error(x, x_ref) -> np.ndarray:
    """``x - x_ref`` for states (4,) ``(q1, q2, dq1, dq2)``, the angles wrapped to
    [-pi, pi): the error a linear controller about ``x_ref`` acts on (float64)."""
    e = np.asarray(x, np.float64) - np.asarray(x_ref, np.float64)
    e[:2] = wrap_angle(e[:2])
    return e


def _check_finite_positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    if not isinstance(value, (int, float, np.floating, np.integer)) or isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if allow_zero and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    if not allow_zero and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def _check_limit(value) -> None:
    """A torque limit: a real number > 0 (not a bool), ``inf`` for none."""
    real = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    if not (real and value > 0):
        raise ValueError(f"torque_limit must be a number > 0 (inf for none), got {value!r}")


@dataclass(frozen=True)
class PhysicalParams:
    """Physical parameters of a Pendubot (SI units unless a preset says otherwise).

    Attributes:
        m1, m2: link masses (kg).
        l1, l2: link lengths, joint to joint and joint to tip (m).
        lc1, lc2: distance from each link's joint to its centre of mass (m).
        I1, I2: moments of inertia of the links about their centres of mass (kg m^2).
        mb: mass of a ball held at the tip of link 2 (kg), a point mass.
        g: gravitational acceleration (m/s^2).
        b1, b2: viscous friction of joints 1 and 2 (N m s/rad).
        fc1, fc2: Coulomb friction of joints 1 and 2 (N m).
        torque_limit: actuator limit of joint 1 (N m).
    """

    m1: float
    m2: float
    l1: float
    l2: float
    lc1: float
    lc2: float
    I1: float
    I2: float
    mb: float = 0.0
    g: float = 9.81
    b1: float = 0.0
    b2: float = 0.0
    fc1: float = 0.0
    fc2: float = 0.0
    torque_limit: float = math.inf

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2"):
            _check_finite_positive(name, getattr(self, name))
        for name in ("mb", "g", "b1", "b2", "fc1", "fc2"):
            _check_finite_positive(name, getattr(self, name), allow_zero=True)
        if self.lc1 > self.l1:
            raise ValueError(f"lc1 ({self.lc1}) must not exceed l1 ({self.l1})")
        if self.lc2 > self.l2:
            raise ValueError(f"lc2 ({self.lc2}) must not exceed l2 ({self.l2})")
        _check_limit(self.torque_limit)

    def to_params(self, name: str = "custom", units: str = "SI") -> PendubotParams:
        """The five-parameter form (Block & Spong eq. 2), the ball included.

        The ball is a point mass ``mb`` at distance ``l2`` from joint 2, so it adds
        ``mb l1^2`` to theta1, ``mb l2^2`` to theta2, ``mb l1 l2`` to theta3,
        ``mb l1`` to theta4 and ``mb l2`` to theta5.
        """
        m1, m2, l1, l2, lc1, lc2 = self.m1, self.m2, self.l1, self.l2, self.lc1, self.lc2
        b1, b2, b3, b4, b5 = tip_mass_terms(self.mb, l1, l2)
        return PendubotParams(
            theta1=m1 * lc1**2 + m2 * l1**2 + self.I1 + b1,
            theta2=m2 * lc2**2 + self.I2 + b2,
            theta3=m2 * lc2 * l1 + b3,
            theta4=m1 * lc1 + m2 * l1 + b4,
            theta5=m2 * lc2 + b5,
            l1=l1,
            l2=l2,
            g=self.g,
            b1=self.b1,
            b2=self.b2,
            fc1=self.fc1,
            fc2=self.fc2,
            torque_limit=self.torque_limit,
            name=name,
            units=units,
            physical=self,
        )

    def without_ball(self) -> PhysicalParams:
        """The same arm with the ball released (``mb = 0``)."""
        return dataclasses.replace(self, mb=0.0)


@dataclass(frozen=True)
class PendubotParams:
    """Pendubot parameters in the five-parameter form of Block & Spong (eq. 2).

    Attributes:
        theta1..theta5: grouped inertial parameters; theta1..theta3 in
            [torque unit] s^2, theta4 and theta5 in [torque unit] s^2 / [length unit].
        l1, l2: link lengths (length unit), used by the kinematics only.
        g: gravitational acceleration ([length unit] / s^2).
        b1, b2, fc1, fc2: viscous ([torque unit] s/rad) and Coulomb ([torque unit])
            friction of joints 1 and 2.
        torque_limit: actuator limit of joint 1 ([torque unit]).
        name: preset name, or ``"custom"``.
        units: ``"SI"`` (N m, m), or a description of a preset's units
            (``"V, m"``: the Block & Spong amplifier voltage, 1 V = 0.4807 N m).
        torque_unit_nm, length_unit_m: the torque unit in N m and the length
            unit in m (1 for SI; 0.4807 and 0.0254 for ``"block_spong_inch"``).
        physical: the :class:`PhysicalParams` these were built from, if any.

    Build from a preset with :meth:`preset`, from physical parameters with
    :meth:`from_physical`, and change a field with :meth:`replace`.
    """

    theta1: float
    theta2: float
    theta3: float
    theta4: float
    theta5: float
    l1: float
    l2: float
    g: float = 9.81
    b1: float = 0.0
    b2: float = 0.0
    fc1: float = 0.0
    fc2: float = 0.0
    torque_limit: float = math.inf
    name: str = "custom"
    units: str = "SI"
    torque_unit_nm: float = 1.0
    length_unit_m: float = 1.0
    physical: PhysicalParams | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("theta1", "theta2", "theta3", "theta4", "theta5", "l1", "l2"):
            _check_finite_positive(name, getattr(self, name))
        for name in ("g", "b1", "b2", "fc1", "fc2"):
            _check_finite_positive(name, getattr(self, name), allow_zero=True)
        for name in ("torque_unit_nm", "length_unit_m"):
            _check_finite_positive(name, getattr(self, name))
        _check_limit(self.torque_limit)
        # D(q) is positive definite for every q2 iff theta1 theta2 > theta3^2
        # (its determinant is theta1 theta2 - theta3^2 cos^2 q2).
        if self.theta1 * self.theta2 <= self.theta3**2:
            raise ValueError(
                f"theta3 ({self.theta3}) makes the mass matrix singular: "
                f"need theta1*theta2 > theta3**2 ({self.theta1 * self.theta2} <= {self.theta3**2})"
            )
        vec = np.array(
            [
                self.theta1,
                self.theta2,
                self.theta3,
                self.theta4,
                self.theta5,
                self.g,
                self.b1,
                self.b2,
                self.fc1,
                self.fc2,
            ],
            dtype=np.float64,
        )
        vec.setflags(write=False)
        object.__setattr__(self, "_vector", vec)

    @property
    def vector(self) -> np.ndarray:
        """Read-only (10,) array ``(theta1..theta5, g, b1, b2, fc1, fc2)`` for kernels."""
        return self._vector  # type: ignore[attr-defined]

    @classmethod
    def from_physical(
        cls, name: str = "custom", units: str = "SI", **kwargs: Any
    ) -> PendubotParams:
        """Build from the physical parameters of :class:`PhysicalParams` (keyword args)."""
        return PhysicalParams(**kwargs).to_params(name=name, units=units)

    @classmethod
    def preset(cls, name: str) -> PendubotParams:
        """One of :data:`PRESETS` by name."""
        return named(PRESETS, name, "Pendubot preset")

    def replace(self, **changes: Any) -> PendubotParams:
        """A copy with some fields changed (validated again).

        If the parameters came from physical ones, physical fields (``m1``,
        ``mb``, ...) may be changed too and theta1..theta5 are recomputed.
        """
        own = {f.name for f in dataclasses.fields(self)} - {"physical"}
        phys = {f.name for f in dataclasses.fields(PhysicalParams)}
        known_fields(changes, own | phys, "Pendubot parameter")
        if self.physical is not None and set(changes) <= phys:
            return dataclasses.replace(self.physical, **changes).to_params(
                name=self.name, units=self.units
            )
        if set(changes) - own:
            raise ValueError(
                f"{sorted(set(changes) - own)} are physical parameters, but {self.name!r} "
                "is given in the five-parameter form only"
            )
        if not set(changes) <= {"name", "units"}:
            changes = {**changes, "physical": None}
        return dataclasses.replace(self, **changes)

    def with_limit(self, torque_limit: float) -> PendubotParams:
        """A copy with another torque limit."""
        return self.replace(torque_limit=torque_limit)


def scaled(
    params: PendubotParams, mass: float = 1.0, length: float = 1.0, friction=(0.0, 0.0)
) -> PendubotParams:
    """The arm with every mass ``mass`` times and every length ``length`` times as large,
    and ``friction = (b, fc)`` viscous and Coulomb friction added on both joints.

    A uniform change of the hardware (inertias scale with mass length^2):
    theta1..theta3 scale by ``mass length^2``, theta4 and theta5 by ``mass
    length``, l1 and l2 by ``length``; the torque limit stays. Used to perturb a
    plant while its controller keeps the nominal model.
    """
    for name, v in (("mass", mass), ("length", length)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} scale must be a positive number, got {v!r}")
    i2, i1 = mass * length**2, mass * length
    b, fc = friction
    return params.replace(
        b1=params.b1 + b,
        b2=params.b2 + b,
        fc1=params.fc1 + fc,
        fc2=params.fc2 + fc,
        theta1=params.theta1 * i2,
        theta2=params.theta2 * i2,
        theta3=params.theta3 * i2,
        theta4=params.theta4 * i1,
        theta5=params.theta5 * i1,
        l1=params.l1 * length,
        l2=params.l2 * length,
    )


#: N m per volt of the Block & Spong amplifier input: 1.2 A/V x 0.4006 N m/A.
VOLT_NM = 1.2 * 0.4006


def tip_mass_terms(m: float, l1: float, l2: float) -> tuple[float, float, float, float, float]:
    """What a point mass ``m`` (kg) at the tip of link 2 adds to theta1..theta5 (SI).

    Its position is l1 e1 + l2 e12, so it adds m l1^2, m l2^2, m l1 l2 to the
    inertial terms and m l1, m l2 to the gravity terms (Block & Spong eq. 2).
    """
    return m * l1**2, m * l2**2, m * l1 * l2, m * l1, m * l2


def with_tip_mass(params: PendubotParams, m: float) -> PendubotParams:
    """The arm with an extra point mass ``m`` (kg) at the tip of link 2, in the preset's units.

    Works for five-parameter presets too (``block_spong``: volts), through
    ``torque_unit_nm`` and ``length_unit_m``; for physical parameters it adds to the ball.
    """
    _check_finite_positive("m", m, allow_zero=True)
    if params.physical is not None:
        return params.replace(mb=params.physical.mb + m)
    tu, lu = params.torque_unit_nm, params.length_unit_m
    a1, a2, a3, a4, a5 = tip_mass_terms(m, params.l1 * lu, params.l2 * lu)
    return params.replace(
        theta1=params.theta1 + a1 / tu,
        theta2=params.theta2 + a2 / tu,
        theta3=params.theta3 + a3 / tu,
        # theta4 g and theta5 g are torques: theta4 [tu s^2 / length unit] = kg m lu / tu.
        theta4=params.theta4 + a4 * lu / tu,
        theta5=params.theta5 + a5 * lu / tu,
    )


def _realaigym() -> PendubotParams:
    # The leaderboard's full-precision values (they round to the design card's
    # m = (0.5235, 0.6256), r2 = 0.2557, I = (0.031887, 0.050870)).
    m1, m2, l1, l2, r1, r2 = (
        0.5234602302310271,
        0.6255677234174437,
        0.2,
        0.3,
        0.2,
        0.25569305436052964,
    )
    I1_joint, I2_joint = 0.031887199591513114, 0.05086984812807257
    # The benchmark gives inertias about the joints; ours are about the centres of mass.
    return PendubotParams.from_physical(
        name="realaigym",
        m1=m1,
        m2=m2,
        l1=l1,
        l2=l2,
        lc1=r1,
        lc2=r2,
        I1=I1_joint - m1 * r1**2,
        I2=I2_joint - m2 * r2**2,
        g=9.81,
        torque_limit=6.0,
    )


#: Named parameter sets. ``block_spong``: identified set of Block & Spong
#: (theta4, theta5 per metre, g = 9.81 m/s^2), torque in volts of the amplifier
#: input, limit 10 V (the DAC); links 8 in and 14 in. ``block_spong_inch``: the
#: same per inch with g = 386 in/s^2 (lengths in inches), which reproduces the
#: printed linear models. ``shoji``: Table I of Shoji, Sekiguchi & Sampei, with
#: the 0.05 kg ball at the tip, limit 20 N m. ``realaigym``: the RealAIGym
#: pendubot (design C.1, model 1.0), limit 6 N m, no friction.
PRESETS: dict[str, PendubotParams] = {
    "block_spong": PendubotParams(
        theta1=0.0799,
        theta2=0.0244,
        theta3=0.0205,
        theta4=0.42126,
        theta5=0.10630,
        l1=0.2032,
        l2=0.3556,
        g=9.81,
        torque_limit=10.0,
        name="block_spong",
        units="V, m",
        torque_unit_nm=VOLT_NM,
    ),
    "block_spong_inch": PendubotParams(
        theta1=0.0799,
        theta2=0.0244,
        theta3=0.0205,
        theta4=0.0107,
        theta5=0.0027,
        l1=8.0,
        l2=14.0,
        g=386.0,
        torque_limit=10.0,
        name="block_spong_inch",
        units="V, in",
        torque_unit_nm=VOLT_NM,
        length_unit_m=0.0254,
    ),
    "shoji": PendubotParams.from_physical(
        name="shoji",
        m1=1.0,
        m2=1.5,
        l1=0.2,
        l2=0.3,
        lc1=0.1,
        lc2=0.15,
        I1=1.0 * 0.2**2 / 12,
        I2=1.5 * 0.3**2 / 12,
        mb=0.05,
        g=9.81,
        torque_limit=20.0,
    ),
    "realaigym": _realaigym(),
}


def as_params(
    params: PendubotParams | str | dict | None, default: str = "block_spong"
) -> PendubotParams:
    """Accept a preset name, a :class:`PendubotParams`, or a dict of overrides on ``default``."""
    if params is None:
        return PendubotParams.preset(default)
    if isinstance(params, PendubotParams):
        return params
    if isinstance(params, str):
        return PendubotParams.preset(params)
    if isinstance(params, dict):
        return PendubotParams.preset(default).replace(**params)
    raise ValueError(
        "params must be a preset name, a PendubotParams or a dict of overrides, "
        f"got {type(params).__name__}"
    )


# --------------------------------------------------------------------------
# The formulas, element-wise (numpy arrays of any shape, or numba scalars).
# --------------------------------------------------------------------------


@register_jitable
def _mass_entries(t1, t2, t3, c2):
    """Entries d11, d12 (= d21), d22 of D(q), Block & Spong eq. (3), of ``c2 = cos q2``."""
    return t1 + t2 + 2.0 * t3 * c2, t2 + t3 * c2, t2 + 0.0 * c2


@register_jitable
def _bias_entries(t3, s2, dq1, dq2):
    """Entries of C(q, dq) dq, Block & Spong eq. (3), of ``s2 = sin q2``."""
    h = t3 * s2
    return -h * (2.0 * dq1 * dq2 + dq2 * dq2), h * dq1 * dq1


@register_jitable
def _gravity_entries(t4, t5, g, c1, c12):
    """Entries of G(q), Block & Spong eq. (3), of ``c1 = cos q1``, ``c12 = cos(q1 + q2)``."""
    phi2 = t5 * g * c12
    return t4 * g * c1 + phi2, phi2


@register_jitable
def _mass_terms(t1, t2, t3, q2):
    """Entries d11, d12 (= d21), d22 of D(q), Block & Spong eq. (3)."""
    return _mass_entries(t1, t2, t3, np.cos(q2))


@register_jitable
def _bias_terms(t3, q2, dq1, dq2):
    """Entries of C(q, dq) dq, Block & Spong eq. (3)."""
    return _bias_entries(t3, np.sin(q2), dq1, dq2)


@register_jitable
def _gravity_terms(t4, t5, g, q1, q2):
    """Entries of G(q), Block & Spong eq. (3)."""
    return _gravity_entries(t4, t5, g, np.cos(q1), np.cos(q1 + q2))


@register_jitable
def _friction_terms(b1, b2, fc1, fc2, dq1, dq2):
    """Joint friction torques (viscous plus Coulomb), acting against the motion."""
    return -b1 * dq1 - fc1 * np.sign(dq1), -b2 * dq2 - fc2 * np.sign(dq2)


@register_jitable
def _accelerations_of(p, c1, c2, s2, c12, dq1, dq2, tau, fc1, fc2):
    """Joint accelerations of eq. (4) from ``c1 = cos q1``, ``c2 = cos q2``, ``s2 = sin q2``
    and ``c12 = cos(q1 + q2)``, with Coulomb friction ``fc1``, ``fc2`` (torque unit).

    ``p`` is :attr:`PendubotParams.vector` or any sequence of its 10 numbers; the
    rest are scalars or arrays of one shape. The one implementation of eq. (4): the
    numpy functions give it numpy's sin and cos, the simulator's kernel
    :func:`state_derivative` and the native vector env (:mod:`pendubot_gym.vector`)
    those of :mod:`pendubot_gym.models.trig`, so that they vectorise.
    """
    d11, d12, d22 = _mass_entries(p[0], p[1], p[2], c2)
    h1, h2 = _bias_entries(p[2], s2, dq1, dq2)
    phi1, phi2 = _gravity_entries(p[3], p[4], p[5], c1, c12)
    f1, f2 = _friction_terms(p[6], p[7], fc1, fc2, dq1, dq2)
    r1 = tau + f1 - h1 - phi1
    r2 = f2 - h2 - phi2
    det = d11 * d22 - d12 * d12
    return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det


@register_jitable
def _accelerations(p, q1, q2, dq1, dq2, tau, fc1, fc2):
    """Joint accelerations of eq. (4) with Coulomb friction ``fc1``, ``fc2`` (torque unit)."""
    return _accelerations_of(
        p, np.cos(q1), np.cos(q2), np.sin(q2), np.cos(q1 + q2), dq1, dq2, tau, fc1, fc2
    )


@register_jitable
def accelerations(p, q1, q2, dq1, dq2, tau):
    """Joint accelerations (ddq1, ddq2) from eq. (4): D^-1 (tau + tau_f - C dq - G).

    ``p`` is :attr:`PendubotParams.vector`; the other arguments are scalars or
    arrays of one shape (rad, rad/s, torque unit). Coulomb friction enters as
    ``-fc sign(dq)``: the ODE away from rest (the simulator treats it as an
    impulse, :func:`coulomb_impulse`). numpy's sin and cos (libm's compiled).
    """
    return _accelerations(p, q1, q2, dq1, dq2, tau, p[8], p[9])


@register_jitable
def kernel_accelerations(p, c1, c2, s2, c12, dq1, dq2, u):
    """The simulator's joint accelerations (ddq1, ddq2) (rad/s^2) of eq. (4), without
    Coulomb friction (its impulse, :func:`coulomb_impulse`), from ``c1 = cos q1``,
    ``c2 = cos q2``, ``s2 = sin q2`` and ``c12 = cos(q1 + q2)`` of
    :mod:`pendubot_gym.models.trig`, the velocities ``dq1``, ``dq2`` (rad/s) and the
    torque ``u`` (torque unit); ``p`` the 10 numbers of :attr:`PendubotParams.vector`.
    :func:`state_derivative` computes them so, and so does the native vector env, for
    whole vectors of envs at once (the branch-free
    :func:`~pendubot_gym.models.trig.sincos_reduced`): the same bits."""
    return _accelerations_of(p, c1, c2, s2, c12, dq1, dq2, u, 0.0, 0.0)


@register_jitable
def state_derivative(x, u, p, out):
    """Kernel form for the simulator: writes dx/dt of state ``x`` (4,) into ``out`` (4,).

    Eq. (4) with the sines and cosines of :mod:`pendubot_gym.models.trig` (within 1
    ulp, pure float64 arithmetic: the native vector env computes the same bits
    vectorised, :func:`kernel_accelerations`), without Coulomb friction, which the
    simulator applies after each RK4 step as an impulse (:func:`coulomb_impulse`,
    the kernel's ``impulse`` attribute, which :func:`pendubot_gym.sim.rk4_integrator`
    calls): ``-fc sign(dq)`` in an explicit integrator chatters about dq = 0 and,
    once ``fc h / D`` exceeds the speed it stops, pumps energy into the arm.
    """
    s2, c2 = trig.sincos(x[1])
    c1, c12 = trig.cos(x[0]), trig.cos(x[0] + x[1])
    ddq1, ddq2 = kernel_accelerations(p, c1, c2, s2, c12, x[2], x[3], u)
    out[0] = x[2]
    out[1] = x[3]
    out[2] = ddq1
    out[3] = ddq2


@register_jitable
def _box_qp_value(w11, w12, w22, a, b):
    """Kinetic energy ``(a, b) W (a, b) / 2`` of momenta (a, b), W = D^-1."""
    return 0.5 * (w11 * a * a + 2.0 * w12 * a * b + w22 * b * b)


@register_jitable
def coulomb_impulse(x, p, h):
    """Coulomb friction over one integration step of ``h`` s, at the velocity level.

    Applied to the state ``x`` (4,) in place after a step of the dynamics
    without it (:func:`state_derivative`): the joint friction impulses
    ``P = (P1, P2)``, ``|P_i| <= fc_i h``, are those that leave the least kinetic
    energy (the principle of maximal dissipation), ``dq+ = dq + D^-1 P``. Their
    optimality conditions are Coulomb's law: a joint that moves on feels
    ``-fc_i h sign(dq_i+)``, a joint that stops is held by whatever impulse up to
    ``fc_i h`` holds it (stiction), so friction never adds energy and a joint
    held at rest stays exactly at rest. The impulse acts uniformly over the step:
    the angles move by ``h / 2`` times the velocity change. No friction: no-op.
    D(q) of eq. (3) with :mod:`pendubot_gym.models.trig`'s cos, as the dynamics.
    """
    c1, c2 = p[8] * h, p[9] * h
    if c1 == 0.0 and c2 == 0.0:
        return
    d11, d12, d22 = _mass_entries(p[0], p[1], p[2], trig.cos(x[1]))
    det = d11 * d22 - d12 * d12
    w11, w12, w22 = d22 / det, -d12 / det, d11 / det
    m1 = d11 * x[2] + d12 * x[3]
    m2 = d12 * x[2] + d22 * x[3]
    if abs(m1) <= c1 and abs(m2) <= c2:
        p1, p2 = -m1, -m2  # friction stops both joints
    else:  # the minimum lies on an edge of the box
        p1, p2, best = 0.0, 0.0, np.inf
        for side in (-1.0, 1.0):
            a1 = side * c1  # joint 1 at its bound, joint 2 free within its own
            a2 = min(max(-m2 - w12 * (m1 + a1) / w22, -c2), c2)
            v = _box_qp_value(w11, w12, w22, m1 + a1, m2 + a2)
            if v < best:
                p1, p2, best = a1, a2, v
            b2 = side * c2
            b1 = min(max(-m1 - w12 * (m2 + b2) / w11, -c1), c1)
            v = _box_qp_value(w11, w12, w22, m1 + b1, m2 + b2)
            if v < best:
                p1, p2, best = b1, b2, v
    dv1 = w11 * p1 + w12 * p2
    dv2 = w12 * p1 + w22 * p2
    x[0] += 0.5 * h * dv1
    x[1] += 0.5 * h * dv2
    x[2] += dv1
    x[3] += dv2


#: Every simulator of the model applies the friction impulse (pendubot_gym.sim).
state_derivative.impulse = coulomb_impulse


# --------------------------------------------------------------------------
# Public, batch-friendly API. x has shape (..., 4), q (..., 2), u (...).
# --------------------------------------------------------------------------


def _split_state(x):
    x = np.asarray(x, dtype=np.float64)
    if x.shape[-1] != 4:
        raise ValueError(f"Pendubot state must have last dimension 4, got shape {x.shape}")
    return x[..., 0], x[..., 1], x[..., 2], x[..., 3]


def _split_q(q):
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1] not in (2, 4):
        raise ValueError(f"Pendubot configuration must have last dimension 2 (or 4), got {q.shape}")
    return q[..., 0], q[..., 1]


def mass_matrix(params: PendubotParams, q) -> np.ndarray:
    """Mass matrix D(q), shape (..., 2, 2), eq. (3). ``q`` is (..., 2) or a state (..., 4)."""
    q1, q2 = _split_q(q)
    d11, d12, d22 = _mass_terms(params.theta1, params.theta2, params.theta3, q2)
    return np.stack([np.stack([d11, d12], -1), np.stack([d12, d22], -1)], -2)


def bias_vector(params: PendubotParams, x) -> np.ndarray:
    """Coriolis and centrifugal torques C(q, dq) dq, shape (..., 2), eq. (3)."""
    q1, q2, dq1, dq2 = _split_state(x)
    return np.stack(_bias_terms(params.theta3, q2, dq1, dq2), -1)


def gravity_vector(params: PendubotParams, q) -> np.ndarray:
    """Gravity torques G(q), shape (..., 2), eq. (3)."""
    q1, q2 = _split_q(q)
    return np.stack(_gravity_terms(params.theta4, params.theta5, params.g, q1, q2), -1)


def friction_torque(params: PendubotParams, x) -> np.ndarray:
    """Friction torques at the joints, shape (..., 2) (zero in every preset)."""
    q1, q2, dq1, dq2 = _split_state(x)
    return np.stack(_friction_terms(params.b1, params.b2, params.fc1, params.fc2, dq1, dq2), -1)


def forward_dynamics(params: PendubotParams, x, u) -> np.ndarray:
    """Joint accelerations ddq, shape (..., 2), for states (..., 4) and torques (...)."""
    q1, q2, dq1, dq2 = _split_state(x)
    u = np.asarray(u, dtype=np.float64)
    return np.stack(accelerations(params.vector, q1, q2, dq1, dq2, u), -1)


def dynamics(params: PendubotParams, x, u) -> np.ndarray:
    """State derivative dx/dt, shape (..., 4)."""
    x = np.asarray(x, dtype=np.float64)
    return np.concatenate([x[..., 2:], forward_dynamics(params, x, u)], -1)


def kinetic_energy(params: PendubotParams, x) -> np.ndarray:
    """Kinetic energy 0.5 dq^T D(q) dq, shape (...), eq. (5)."""
    q1, q2, dq1, dq2 = _split_state(x)
    d11, d12, d22 = _mass_terms(params.theta1, params.theta2, params.theta3, q2)
    return 0.5 * (d11 * dq1**2 + 2.0 * d12 * dq1 * dq2 + d22 * dq2**2)


def potential_energy(params: PendubotParams, q) -> np.ndarray:
    """Potential energy theta4 g sin q1 + theta5 g sin(q1 + q2), shape (...), eq. (6).

    Zero when both links are horizontal; ``-(theta4 + theta5) g`` hanging.
    """
    q1, q2 = _split_q(q)
    return params.g * (params.theta4 * np.sin(q1) + params.theta5 * np.sin(q1 + q2))


def total_energy(params: PendubotParams, x) -> np.ndarray:
    """Kinetic plus potential energy, shape (...)."""
    return kinetic_energy(params, x) + potential_energy(params, x)


def elbow_position(params: PendubotParams, q) -> np.ndarray:
    """Position of joint 2 relative to joint 1, shape (..., 2), (x right, y up)."""
    q1, _ = _split_q(q)
    return params.l1 * np.stack([np.cos(q1), np.sin(q1)], -1)


def tip_position(params: PendubotParams, q) -> np.ndarray:
    """Position of the tip of link 2 relative to joint 1, shape (..., 2)."""
    q1, q2 = _split_q(q)
    return elbow_position(params, q) + params.l2 * np.stack([np.cos(q1 + q2), np.sin(q1 + q2)], -1)


def tip_velocity(params: PendubotParams, x) -> np.ndarray:
    """Velocity of the tip of link 2, shape (..., 2)."""
    q1, q2, dq1, dq2 = _split_state(x)
    w12 = dq1 + dq2
    vx = -params.l1 * np.sin(q1) * dq1 - params.l2 * np.sin(q1 + q2) * w12
    vy = params.l1 * np.cos(q1) * dq1 + params.l2 * np.cos(q1 + q2) * w12
    return np.stack([vx, vy], -1)


def holding_torque(params: PendubotParams, q1) -> np.ndarray:
    """Torque that holds an equilibrium with link 1 at ``q1``: theta4 g cos q1."""
    return params.theta4 * params.g * np.cos(np.asarray(q1, dtype=np.float64))


def equilibrium(params: PendubotParams, q1: float) -> tuple[np.ndarray, float]:
    """The equilibrium with link 1 at ``q1`` and link 2 vertical up.

    Returns ``(x_eq, u_eq)``: the state (4,) with ``q2 = wrap(pi/2 - q1)`` and
    the holding torque ``u_eq = theta4 g cos q1`` (Block & Spong, balancing control).
    """
    q1 = float(q1)
    if not math.isfinite(q1):
        raise ValueError(f"q1 must be finite, got {q1!r}")
    q2 = float(wrap_angle(np.pi / 2 - q1))
    return np.array([q1, q2, 0.0, 0.0]), float(holding_torque(params, q1))


def linearize(params: PendubotParams, x_eq, u_eq: float | None = None, *, tol: float = 1e-9):
    """Linear model (A (4, 4), B (4, 1)) of dx/dt at an equilibrium (eqs. 13, 14).

    At rest the Coriolis terms vanish to first order, so
    ``A = [[0, I], [-D^-1 dG/dq, -D^-1 diag(b)]]`` and ``B = [0; D^-1 e1]``, in
    our state order (use :data:`PAPER_ORDER` for the paper's). Coulomb friction
    is not differentiable at rest and is left out. Raises ValueError if
    ``(x_eq, u_eq)`` is not an equilibrium (``u_eq`` defaults to the holding torque).
    """
    x_eq = np.asarray(x_eq, dtype=np.float64).reshape(4)
    q1, q2 = x_eq[0], x_eq[1]
    if u_eq is None:
        u_eq = float(holding_torque(params, q1))
    residual = np.abs(dynamics(params, x_eq, u_eq)).max()
    if residual > tol * max(1.0, params.theta4 * params.g):
        raise ValueError(f"({x_eq}, {u_eq}) is not an equilibrium (|dx/dt| = {residual:.3g})")
    D = mass_matrix(params, x_eq[:2])
    Dinv = np.linalg.inv(D)
    g = params.g
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    dG = -g * np.array(
        [
            [params.theta4 * s1 + params.theta5 * s12, params.theta5 * s12],
            [params.theta5 * s12, params.theta5 * s12],
        ]
    )
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Dinv @ dG
    A[2:, 2:] = -Dinv @ np.diag([params.b1, params.b2])
    B = np.zeros((4, 1))
    B[2:, 0] = Dinv[:, 0]
    return A, B
