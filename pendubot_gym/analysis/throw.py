"""Zero dynamics of the throwing Pendubot (Shoji, Sekiguchi & Sampei, section IV).

With the elbow held at ``theta2 = theta2d`` (output zeroing, ``y = 0``, eq. 16), what
remains of the Pendubot is the second-order zero dynamics of ``z = theta1`` (eqs. 32, 37)::

    alpha(0) ddz + beta(0) dz^2 + gamma(0, z) = 0

    alpha(0)    = p3 + p2 cos theta2d               (22), (33)   torque unit s^2
    beta(0)     = p2 sin theta2d                    (23), (34)   torque unit s^2
    gamma(0, z) = p5 g cos(z + theta2d)             (24), (35)   torque unit

It is the unactuated second row of the equations of motion with ``ddq2 = dq2 = 0``,
and the three coefficients are read off the package's model
(:mod:`pendubot_gym.models.pendubot`): ``alpha(0) = D21(theta2d)``, ``beta(0)`` is the
``dq1^2`` coefficient of the second entry of ``C(q, dq) dq`` and ``gamma(0, z) = G2``.
Friction does not enter: on the manifold joint 2 is at rest and joint 1's friction is
compensated by the torque.

The paper's parameters (7)-(11) are ours (:class:`~pendubot_gym.models.pendubot.PendubotParams`,
the ball included) as ``p1 = theta1, p2 = theta3, p3 = theta2, p4 = theta4, p5 = theta5``
(the paper's ``M11 = p1 + p3 + 2 p2 cos theta2`` is our ``theta1 + theta2 + 2 theta3 cos q2``).

First integral (43), (48): with ``k = 2 beta(0) / alpha(0)`` (1/rad), the substitution
``w = dz^2 / 2`` (45)-(47) makes the equation linear in ``w`` and gives::

    I(z, dz) = (dz^2 + U(z)) exp(k z),    U(z) = 2 p5 g sin(z + psi) / sqrt(alpha^2 + 4 beta^2)

    psi = theta2d + atan(2 beta(0) / alpha(0))                                  (44)

(rad^2/s^2, constant along every solution). Eq. (44) prints ``psi`` as the arctangent of
a ratio; its principal value is off by pi wherever ``cos(psi) < 0``, as at the paper's
``theta2d = -pi/2`` (it flips the sign of ``U``, and (43) is then not conserved). The
branch above, with ``alpha > 0``, is the one that makes (43) a first integral.

Equilibria (49)-(51): ``gamma(0, z) = 0``; saddles ``z_s(n) = pi/2 + 2 n pi - theta2d``
(link 2 pointing up), centres ``z_c(n) = -pi/2 + 2 n pi - theta2d`` (link 2 down). At rest
the level is ``F(z) = I(z, 0) = U(z) exp(k z)``, maximal at the saddles and minimal at
the centres; for ``beta(0) < 0`` the saddle levels fall with ``n`` (``exp(k z)``, ``k < 0``).
A start is explosive (escapes to ``+inf`` in finite time) iff its level is above that
of the first saddle at or to the right of it, and periodic (oscillates about a centre)
if below (Theorem 2). For ``beta(0) > 0`` everything is mirrored (escape to ``-inf``,
Remarks 2 and 3). For ``beta(0) = 0`` (``theta2d = 0`` or ``pi``) the zero dynamics is a
pendulum: starts above the saddle level rotate (unbounded, in infinite time).

The representative point ``z_r(n)`` (the triangle of Fig. 2) is where the separatrix
through the saddle that bounds the well of the centre ``z_c(n)`` on the side of the
escape meets ``dz = 0`` again: ``I(z_r, 0) = I(z_s, 0)`` (see :func:`representative_point`;
the printed (52) is not that condition, see ``ERRATA.md``). With ``beta(0) < 0`` it lies
in ``(z_s(n - 1), z_c(n))``; starts at rest in ``[z_s(n - 1), z_r(n))`` are explosive,
those in ``(z_r(n), z_s(n))`` periodic. (Eq. (58) prints the first interval as
``[z_s(n), z_r(n)]``; the saddle below ``z_r(n)`` is ``z_s(n - 1)``.)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from pendubot_gym.analysis.published import Row
from pendubot_gym.control.throw import output_zeroing_torque
from pendubot_gym.models import pendubot as pb

__all__ = [
    "PAPER_STARTS",
    "SHOJI",
    "ZeroDynamics",
    "ZeroDynamicsClass",
    "ZeroDynamicsTrajectory",
    "alpha0",
    "beta0",
    "centres",
    "classify",
    "closed_loop_poles",
    "escape_speed_bound",
    "escape_time_bounds",
    "first_integral",
    "gamma0",
    "integrate",
    "psi",
    "representative_point",
    "saddles",
    "zero_dynamics",
    "zero_dynamics_rows",
]

SHOJI = "Shoji et al."

_log = logging.getLogger(__name__)

_TWO_PI = 2.0 * math.pi
_MAX_EXP = 700.0  # exp() arguments are clipped here (exp(700) ~ 1e304)
_MAX_SADDLES = 100_000  # how far the search for a turning point walks, in saddles


def _real(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _integer(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _exp(x: float) -> float:
    return math.exp(min(x, _MAX_EXP))


def _quad(f, a, b, points=None, limit=400) -> float:
    """:func:`scipy.integrate.quad` at relative tolerance 1e-11; a poor convergence (which
    happens only for starts within ~1e-8 of a saddle or of a separatrix, where the time
    itself is ill-conditioned) is logged rather than warned."""
    y, err, *rest = quad(
        f, a, b, points=points, epsabs=0.0, epsrel=1e-11, limit=limit, full_output=1
    )
    if len(rest) > 1 and err > 1e-7 * abs(y):
        _log.warning("transit-time quadrature: %g +- %g s (%s)", y, err, rest[1].split("\n")[0])
    return float(y)


def saddles(theta2d: float, n=0):
    """Saddles ``z_s(n) = pi/2 + 2 n pi - theta2d`` of the zero dynamics (rad), eq. (50).

    ``n`` is an integer or an integer array (any shape); link 2 points straight up there.
    They do not depend on the parameters (as long as ``alpha(0) > 0``).
    """
    theta2d = _real("theta2d", theta2d)
    n_arr = np.asarray(n)
    if n_arr.dtype.kind not in "iu":
        raise ValueError(f"n must be an integer or an integer array, got {n!r}")
    z = math.pi / 2 + _TWO_PI * n_arr - theta2d
    return float(z) if z.ndim == 0 else z


def centres(theta2d: float, n=0):
    """Centres ``z_c(n) = -pi/2 + 2 n pi - theta2d`` of the zero dynamics (rad), eq. (51).

    ``n`` is an integer or an integer array (any shape); link 2 hangs straight down there.
    """
    z = np.asarray(saddles(theta2d, n)) - math.pi
    return float(z) if z.ndim == 0 else z


@dataclass(frozen=True)
class ZeroDynamicsClass:
    """What :func:`classify` finds for one start ``(z0, dz0)`` of the zero dynamics.

    Attributes:
        kind: ``"explosive"`` (escapes to ``direction * inf`` in finite time, Theorems 1
            and 2), ``"periodic"`` (stays between two turning points) or, for
            ``beta(0) = 0`` only, ``"rotating"``. A start on the separatrix level to
            rounding (``on_separatrix``) is reported as ``"periodic"`` with an infinite
            period: it is an equilibrium or tends to a saddle, and stays bounded.
        z0, dz0: the start (rad, rad/s).
        first_integral: ``I(z0, dz0)``, eq. (43) (rad^2/s^2; ``inf`` if it overflows).
        separatrix_level: ``I(z_s, 0)`` of the deciding saddle ``saddle`` (rad^2/s^2).
        saddle: the first saddle at or beyond ``z0`` in the escape direction (rad).
        escape_speed_bound: ``sqrt(D_gamma / |beta(0)|)`` of Theorem 1 (rad/s); a start
            with ``|dz0|`` above it is explosive (``inf`` for ``beta(0) = 0``).
        above_escape_bound: ``|dz0| > escape_speed_bound``.
        direction: ``+1`` or ``-1``, where an explosive (or rotating) motion goes; 0 if
            periodic.
        escape_time: time to reach infinity (s), ``inf`` unless explosive. Computed as
            ``int dz / dz(z)`` along the level set, ``dz(z)^2 = I0 exp(-k z) - U(z)``,
            from ``z0`` (via the turning point, if the start moves away first) to
            infinity, by quadrature (relative accuracy about 1e-9).
        escape_time_bounds: for ``direction * dz0 > escape_speed_bound``, the bounds
            ``(T_lo, T_hi)`` on ``escape_time`` from the comparison of Theorem 1's proof,
            ``(|beta| dz^2 - D_gamma) / alpha <= ddz <= (|beta| dz^2 + D_gamma) / alpha``
            (s); ``(nan, nan)`` otherwise.
        turning_points: ``(z_min, z_max)`` the motion reaches (rad); ``z_min`` (or
            ``z_max``) is ``z0`` if the motion starts towards the escape, and the far
            side is ``direction * inf``.
        period: period of the oscillation (s) if periodic (``inf`` on the separatrix),
            ``nan`` otherwise.
        on_separatrix: the level equals the separatrix level to rounding (1e-12).
    """

    kind: str
    z0: float
    dz0: float
    first_integral: float
    separatrix_level: float
    saddle: float
    escape_speed_bound: float
    above_escape_bound: bool
    direction: int
    escape_time: float
    escape_time_bounds: tuple[float, float]
    turning_points: tuple[float, float]
    period: float
    on_separatrix: bool

    @property
    def explosive(self) -> bool:
        return self.kind == "explosive"


@dataclass(frozen=True)
class ZeroDynamicsTrajectory:
    """A numerically integrated solution of (37) (:func:`integrate`).

    Attributes:
        t: times (s), shape (N,).
        z, dz: ``theta1`` (rad) and ``dtheta1`` (rad/s), shape (N,).
        escaped: whether ``|dz|`` crossed ``speed_limit`` before ``t_max``.
        t_escape: when it did (s), else ``nan``.
    """

    t: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    escaped: bool
    t_escape: float


@dataclass(frozen=True)
class ZeroDynamics:
    """The zero dynamics (37) for one parameter set and elbow angle.

    Build with :func:`zero_dynamics`. Attributes:
        alpha: ``alpha(0)`` (33), > 0 (Lemma 1) (torque unit s^2, kg m^2 in SI).
        beta: ``beta(0)`` (34) (torque unit s^2).
        d_gamma: ``D_gamma = p5 g``, the bound of ``|gamma(0, z)|`` (Lemma 2) (torque unit).
        theta2d: the held elbow angle (rad).
    """

    alpha: float
    beta: float
    d_gamma: float
    theta2d: float

    # -- coefficients ----------------------------------------------------------------

    @property
    def k(self) -> float:
        """``2 beta(0) / alpha(0)`` (1/rad), the exponent of the first integral (43)."""
        return 2.0 * self.beta / self.alpha

    @property
    def psi(self) -> float:
        """``psi`` of (44) (rad), on the branch that makes (43) a first integral."""
        return self.theta2d + math.atan(self.k)

    @property
    def amplitude(self) -> float:
        """``2 p5 g / sqrt(alpha^2 + 4 beta^2)`` (rad^2/s^2), the amplitude of ``U(z)``."""
        return 2.0 * self.d_gamma / math.hypot(self.alpha, 2.0 * self.beta)

    @property
    def escape_direction(self) -> int:
        """``+1`` for ``beta(0) < 0`` (Theorem 1), ``-1`` for ``beta(0) > 0`` (Remark 2), else 0."""
        return 1 if self.beta < 0 else (-1 if self.beta > 0 else 0)

    @property
    def escape_speed_bound(self) -> float:
        """``sqrt(D_gamma / |beta(0)|)`` (rad/s), Theorem 1 (``inf`` for ``beta(0) = 0``)."""
        return math.inf if self.beta == 0 else math.sqrt(self.d_gamma / abs(self.beta))

    @property
    def natural_frequency(self) -> float:
        """``sqrt(p5 g / alpha(0))`` (rad/s): the centres' frequency and the saddles' rate."""
        return math.sqrt(self.d_gamma / self.alpha)

    def gamma(self, z):
        """``gamma(0, z) = p5 g cos(z + theta2d)`` (35), torque unit, any shape."""
        return self.d_gamma * np.cos(np.asarray(z, dtype=np.float64) + self.theta2d)

    def acceleration(self, z, dz):
        """``ddz = -(beta(0) dz^2 + gamma(0, z)) / alpha(0)`` (31), (37) (rad/s^2), any shape."""
        dz = np.asarray(dz, dtype=np.float64)
        return -(self.beta * dz**2 + self.gamma(z)) / self.alpha

    def rhs(self, t, s):
        """``d/dt (z, dz)`` for :func:`scipy.integrate.solve_ivp`; ``s`` has shape (2, ...)."""
        return np.array([s[1], self.acceleration(s[0], s[1])])

    def potential(self, z):
        """``U(z) = 2 p5 g sin(z + psi) / sqrt(alpha^2 + 4 beta^2)`` (rad^2/s^2), any shape."""
        return self.amplitude * np.sin(np.asarray(z, dtype=np.float64) + self.psi)

    def first_integral(self, z, dz):
        """``I(z, dz) = (dz^2 + U(z)) exp(k z)`` (43) (rad^2/s^2), any (broadcast) shape.

        Twice the left side of (48). Overflows to ``inf`` for ``|k z| > ~700``; compare
        levels with :meth:`relative_level` instead.
        """
        z = np.asarray(z, dtype=np.float64)
        dz = np.asarray(dz, dtype=np.float64)
        with np.errstate(over="ignore"):
            return (dz**2 + self.potential(z)) * np.exp(self.k * z)

    def relative_level(self, z, dz, z_ref: float):
        """``I(z, dz) exp(-k z_ref)`` (rad^2/s^2): the level (43) scaled to stay finite."""
        z = np.asarray(z, dtype=np.float64)
        dz = np.asarray(dz, dtype=np.float64)
        return (dz**2 + self.potential(z)) * np.exp(np.minimum(self.k * (z - z_ref), _MAX_EXP))

    def speed_on_level(self, z, z0: float, dz0: float):
        """``dz(z)^2 = I0 exp(-k z) - U(z)`` (rad^2/s^2) on the level of ``(z0, dz0)``.

        Negative where the level does not reach ``z``; any shape of ``z``.
        """
        z = np.asarray(z, dtype=np.float64)
        level = dz0**2 + float(self.potential(z0))
        return level * np.exp(np.minimum(self.k * (z0 - z), _MAX_EXP)) - self.potential(z)

    # -- equilibria and separatrices -----------------------------------------------

    def saddle(self, n=0):
        """Saddle ``z_s(n)`` (rad), eq. (50); ``n`` an integer or integer array."""
        return saddles(self.theta2d, n)

    def centre(self, n=0):
        """Centre ``z_c(n)`` (rad), eq. (51); ``n`` an integer or integer array."""
        return centres(self.theta2d, n)

    def representative_point(self, n: int = 0) -> float:
        """Representative point ``z_r(n)`` (rad): ``I(z_r, 0) = I(z_s, 0)``, the other end
        of the separatrix loop about the centre ``z_c(n)`` (Fig. 2, triangle; eq. 53).

        For ``beta(0) < 0`` the loop is bounded by the saddle ``z_s(n)`` and ``z_r(n)``
        lies in ``(z_s(n - 1), z_c(n))``; for ``beta(0) > 0`` the saddle is ``z_s(n - 1)``
        and ``z_r(n)`` lies in ``(z_c(n), z_s(n))``. Root of ``I(z, 0) - I(z_s, 0)`` by
        Brent's method on that bracket (absolute accuracy ~1e-14 rad). Raises
        ValueError for ``beta(0) = 0`` (both saddles of a well are on one level: there
        the separatrices join saddle to saddle).
        """
        n = _integer("n", n)
        if self.beta == 0:
            raise ValueError(
                "beta(0) = 0 (theta2d = 0 or pi): the zero dynamics is a pendulum whose "
                "separatrices join saddle to saddle; there is no representative point"
            )
        zc = self.centre(n)
        if self.beta < 0:
            zs, lo, hi = self.saddle(n), self.saddle(n - 1), zc
        else:
            zs, lo, hi = self.saddle(n - 1), zc, self.saddle(n)
        level = float(self.potential(zs))

        def h(z: float) -> float:
            return float(self.relative_level(z, 0.0, zs)) - level

        return float(brentq(h, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))

    # -- classification --------------------------------------------------------------

    def _first_saddle(self, z0: float, direction: int) -> float:
        """The first saddle at or beyond ``z0`` in ``direction`` (+1: right, -1: left)."""
        s0 = self.saddle(0)
        m = (z0 - s0) / _TWO_PI
        n = math.ceil(m) if direction > 0 else math.floor(m)
        # z0 on a saddle up to rounding counts as on it.
        back = n - direction
        if abs(s0 + _TWO_PI * back - z0) <= 1e-12 * max(1.0, abs(z0)):
            n = back
        return s0 + _TWO_PI * n

    def _turning_point(self, z0: float, dz0: float, direction: int) -> float:
        """Where the level of ``(z0, dz0)`` first meets ``dz = 0`` from ``z0`` in
        ``direction``; ``direction * inf`` if it never does; ``z0`` itself if ``dz0 = 0``
        and the motion at rest goes the other way (or ``z0`` is an equilibrium)."""
        level = dz0**2 + float(self.potential(z0))
        zs = self._first_saddle(z0, direction)
        if abs(zs - z0) <= 1e-12 * max(1.0, abs(z0)):  # starting on a saddle
            if dz0 == 0.0:
                return z0
            zs += direction * _TWO_PI
        start = z0

        def h(z: float) -> float:
            return float(self.relative_level(z, 0.0, z0)) - level

        for _ in range(_MAX_SADDLES):
            if h(zs) > 0.0:  # a barrier: the root lies between the centre and the saddle
                zc = zs - direction * math.pi
                a = start if direction * (start - zc) > 0 else zc
                if h(a) >= 0.0:
                    return a
                return float(brentq(h, a, zs, xtol=1e-15, rtol=4 * np.finfo(float).eps))
            if self.escape_direction in (direction, 0):
                return direction * math.inf  # the saddles ahead are only lower (or equal)
            start, zs = zs, zs + direction * _TWO_PI
        raise ValueError(f"no turning point within {_MAX_SADDLES} saddles of z0 = {z0}")

    def _integrand(self, z0: float, dz0: float):
        level = dz0**2 + float(self.potential(z0))
        k, amp, psi = self.k, self.amplitude, self.psi

        def g2(z: float) -> float:  # dz(z)^2 on the level
            return level * _exp(k * (z0 - z)) - amp * math.sin(z + psi)

        def dg2(z: float) -> float:
            return -k * level * _exp(k * (z0 - z)) - amp * math.cos(z + psi)

        def g2_from(zt: float, delta: float) -> float:
            # dz^2 at zt + delta minus dz^2 at zt, without cancellation for small delta.
            e = level * _exp(k * (z0 - zt)) * math.expm1(-k * delta)
            return e - 2.0 * amp * math.cos(zt + psi + 0.5 * delta) * math.sin(0.5 * delta)

        return g2, dg2, g2_from

    def _transit_time(self, z0, dz0, za, zb, turn_a, turn_b) -> float:
        """``int_za^zb |dz| / dz(z)`` (s) on the level of ``(z0, dz0)``, finite ``za``,
        ``zb``; ends that are turning points are integrated with ``z = z_t +- v^2``, and
        the saddles in between (where the motion is slowest) are break points."""
        if za == zb:
            return 0.0
        g2, dg2, g2_from = self._integrand(z0, dz0)
        d = 1.0 if zb > za else -1.0
        mid = 0.5 * (za + zb)
        lo, hi = min(za, zb), max(za, zb)
        s0 = self.saddle(0)
        n0, n1 = math.ceil((lo - s0) / _TWO_PI), math.floor((hi - s0) / _TWO_PI)
        inner = [s0 + _TWO_PI * n for n in range(n0, min(n1, n0 + 1000) + 1)]
        inner = [z for z in inner if lo < z < hi]
        total = 0.0
        for end, turning, sgn in ((za, turn_a, d), (zb, turn_b, -d)):
            length = abs(mid - end)
            pts = [abs(z - end) for z in inner if 0.0 < sgn * (z - end) < length]
            if turning:
                slope = abs(dg2(end))
                if slope == 0.0:
                    return math.inf  # a turning point on a saddle: it is never reached

                def f(v, end=end, sgn=sgn, slope=slope):
                    val = g2_from(end, sgn * v * v)  # dz^2 is 0 at the turning point
                    if val <= 0.0:
                        val = slope * v * v
                    return 2.0 * v / math.sqrt(val) if v > 0.0 else 2.0 / math.sqrt(slope)

                pv = [math.sqrt(u) for u in pts] or None
                total += _quad(f, 0.0, math.sqrt(length), points=pv)
            else:
                total += _quad(
                    lambda u, end=end, sgn=sgn: 1.0 / math.sqrt(max(g2(end + sgn * u), 1e-300)),
                    0.0,
                    length,
                    points=pts or None,
                )
        return total

    def _time_to_infinity(self, z0, dz0, z_start, turning, direction) -> float:
        """``int dz / |dz(z)|`` (s) from ``z_start`` to ``direction * inf`` on the level of
        ``(z0, dz0)`` (which must not have a turning point on the way)."""
        g2, _, _ = self._integrand(z0, dz0)
        zs = self._first_saddle(z_start, direction)
        u_s = abs(zs - z_start)
        if turning and u_s == 0.0:  # at rest on a saddle: an equilibrium
            return math.inf
        # [z_start, z_start + u1]: the start (turning point or not); [u1, u2]: the first
        # saddle ahead, where the motion is slowest; beyond: the run-off to infinity.
        u1 = min(0.5, 0.5 * u_s) if u_s > 0.0 else 0.5
        u2 = u_s + _TWO_PI
        near = z_start + direction * u1
        total = self._transit_time(z0, dz0, z_start, near, turning, False)
        pts = [u_s] if u1 < u_s < u2 else None
        total += _quad(
            lambda u: 1.0 / math.sqrt(max(g2(z_start + direction * u), 1e-300)), u1, u2, pts
        )
        total += _quad(
            lambda u: 1.0 / math.sqrt(max(g2(z_start + direction * u), 1e-300)), u2, math.inf
        )
        return total

    def escape_time_bounds(self, dz0: float) -> tuple[float, float]:
        """Bounds ``(T_lo, T_hi)`` (s) on the escape time from a start with speed ``dz0``
        (rad/s) towards the escape, ``escape_direction * dz0 > v* = escape_speed_bound``.

        From Theorem 1's comparison (38)-(40), ``(|beta| v^2 - D_gamma) / alpha <= dv/dt
        <= (|beta| v^2 + D_gamma) / alpha`` with ``v = |dz|``, integrated over ``v`` from
        ``|dz0|`` to infinity::

            T_lo = alpha / (|beta| v*) (pi/2 - atan(|dz0| / v*))
            T_hi = alpha / (2 |beta| v*) ln((|dz0| + v*) / (|dz0| - v*))

        ``(nan, nan)`` if the speed is not above the bound (or ``beta(0) = 0``).
        """
        dz0 = _real("dz0", dz0)
        vs = self.escape_speed_bound
        v = self.escape_direction * dz0
        if self.beta == 0 or not v > vs:
            return (math.nan, math.nan)
        c = self.alpha / (abs(self.beta) * vs)
        return (c * (0.5 * math.pi - math.atan(v / vs)), 0.5 * c * math.log((v + vs) / (v - vs)))

    def classify(self, z0: float, dz0: float) -> ZeroDynamicsClass:
        """Explosive or periodic, from the level sets (Theorem 2); see :func:`classify`."""
        z0 = _real("z0", z0)
        dz0 = _real("dz0", dz0)
        s = self.escape_direction or (1 if dz0 >= 0 else -1)
        zs = self._first_saddle(z0, s)
        level = dz0**2 + float(self.potential(z0))  # I(z0, dz0) exp(-k z0)
        sep = float(self.relative_level(zs, 0.0, z0))  # I(z_s, 0) exp(-k z0)
        scale = max(abs(level), abs(sep), self.amplitude)
        on_sep = abs(level - sep) <= 1e-12 * scale
        with np.errstate(over="ignore"):
            i0 = float(self.first_integral(z0, dz0))
            i_sep = float(self.first_integral(zs, 0.0))
        vs = self.escape_speed_bound
        common = dict(
            z0=z0,
            dz0=dz0,
            first_integral=i0,
            separatrix_level=i_sep,
            saddle=zs,
            escape_speed_bound=vs,
            above_escape_bound=bool(abs(dz0) > vs),
            on_separatrix=bool(on_sep),
        )
        if level <= sep or on_sep:
            if on_sep:  # bounded by the saddle itself on one side (both for a pendulum)
                far = self._turning_point(z0, dz0, -s) if self.beta != 0 else None
                if self.beta == 0:
                    lo, hi = self._first_saddle(z0, -1), self._first_saddle(z0, +1)
                else:
                    lo, hi = min(far, zs), max(far, zs)
                period = math.inf
            else:
                lo = self._turning_point(z0, dz0, -1)
                hi = self._turning_point(z0, dz0, +1)
                if hi - lo <= 1e-9:  # at (or next to) a centre: the linear period
                    period = _TWO_PI / self.natural_frequency
                else:
                    period = 2.0 * self._transit_time(z0, dz0, lo, hi, True, True)
            return ZeroDynamicsClass(
                kind="periodic",
                direction=0,
                escape_time=math.inf,
                escape_time_bounds=(math.nan, math.nan),
                turning_points=(lo, hi),
                period=period,
                **common,
            )
        if self.beta == 0:
            return ZeroDynamicsClass(
                kind="rotating",
                direction=s,
                escape_time=math.inf,
                escape_time_bounds=(math.nan, math.nan),
                turning_points=(-math.inf, math.inf),
                period=math.nan,
                **common,
            )
        # Explosive. Which way does it start? At rest, the way the acceleration points.
        moving = dz0 if dz0 != 0.0 else float(self.acceleration(z0, 0.0))
        if moving * s > 0:
            t_esc = self._time_to_infinity(z0, dz0, z0, dz0 == 0.0, s)
            back = z0
        else:
            back = self._turning_point(z0, dz0, -s)
            t_esc = self._transit_time(z0, dz0, z0, back, dz0 == 0.0, True)
            t_esc += self._time_to_infinity(z0, dz0, back, True, s)
        ends = (back, math.inf) if s > 0 else (-math.inf, back)
        return ZeroDynamicsClass(
            kind="explosive",
            direction=s,
            escape_time=t_esc,
            escape_time_bounds=self.escape_time_bounds(dz0),
            turning_points=ends,
            period=math.nan,
            **common,
        )

    # -- simulation -----------------------------------------------------------------

    def integrate(
        self,
        z0: float,
        dz0: float,
        t_max: float,
        *,
        speed_limit: float = 1e4,
        rtol: float = 1e-11,
        atol: float = 1e-12,
        max_step: float = math.inf,
        t_eval=None,
    ) -> ZeroDynamicsTrajectory:
        """Integrate (37) from ``(z0, dz0)`` for ``t_max`` s with :func:`scipy.integrate.solve_ivp`
        (DOP853), stopping when ``|dz|`` reaches ``speed_limit`` (rad/s).

        Independent of the first integral; the estimate of the escape time it gives
        undershoots by about ``alpha / (|beta| speed_limit)`` s (the time left at that speed).
        """
        z0, dz0, t_max = _real("z0", z0), _real("dz0", dz0), _real("t_max", t_max)
        if not t_max > 0:
            raise ValueError(f"t_max must be > 0, got {t_max}")
        if not speed_limit > abs(dz0):
            raise ValueError(f"speed_limit ({speed_limit}) must exceed |dz0| ({abs(dz0)})")

        def fast(t, s):
            return (s[1], float(self.acceleration(s[0], s[1])))

        def too_fast(t, s):
            return speed_limit - abs(s[1])

        too_fast.terminal = True
        sol = solve_ivp(
            fast,
            (0.0, t_max),
            [z0, dz0],
            method="DOP853",
            rtol=rtol,
            atol=atol,
            max_step=max_step,
            events=too_fast,
            t_eval=t_eval,
        )
        if sol.status == -1:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        escaped = sol.status == 1
        return ZeroDynamicsTrajectory(
            t=sol.t,
            z=sol.y[0],
            dz=sol.y[1],
            escaped=bool(escaped),
            t_escape=float(sol.t_events[0][0]) if escaped else math.nan,
        )


def _as_params(params) -> pb.PendubotParams:
    if isinstance(params, str):
        return pb.PendubotParams.preset(params)
    if not isinstance(params, pb.PendubotParams):
        raise ValueError(
            f"params must be a PendubotParams or a preset name, got {type(params).__name__}"
        )
    return params


def zero_dynamics(params, theta2d: float = -math.pi / 2) -> ZeroDynamics:
    """The zero dynamics (37) of the Pendubot ``params`` (or a preset name) with the elbow
    held at ``theta2d`` (rad).

    The coefficients come from the model: ``alpha(0) = D21(theta2d)`` (33),
    ``beta(0)`` the ``dq1^2`` coefficient of ``(C(q, dq) dq)_2`` at ``dq2 = 0`` (34), and
    ``D_gamma = max |gamma(0, z)| = G2`` at ``theta1 + theta2d = 0`` (link 2 horizontal) (35).
    Raises ValueError for a non-finite ``theta2d`` or where ``alpha(0) <= 0`` (Lemma 1: the
    elbow then cannot be held by the shoulder torque).
    """
    p = _as_params(params)
    theta2d = _real("theta2d", theta2d)
    alpha = float(pb.mass_matrix(p, np.array([0.0, theta2d]))[1, 0])
    beta = float(pb.bias_vector(p, np.array([0.0, theta2d, 1.0, 0.0]))[1])
    d_gamma = float(pb.gravity_vector(p, np.array([-theta2d, theta2d]))[1])
    if not alpha > 1e-12 * (p.theta1 + p.theta2):
        raise ValueError(
            f"alpha(0) = p3 + p2 cos(theta2d) = {alpha:.3g} is not positive at theta2d = "
            f"{theta2d}: Lemma 1 fails, the zero dynamics (37) is singular there"
        )
    return ZeroDynamics(alpha=alpha, beta=beta, d_gamma=d_gamma, theta2d=theta2d)


def alpha0(params, theta2d: float) -> float:
    """``alpha(0) = p3 + p2 cos theta2d`` (22), (33) (torque unit s^2; kg m^2 in SI)."""
    return zero_dynamics(params, theta2d).alpha


def beta0(params, theta2d: float) -> float:
    """``beta(0) = p2 sin theta2d`` (23), (34) (torque unit s^2; kg m^2 in SI)."""
    return zero_dynamics(params, theta2d).beta


def gamma0(params, theta2d: float, z):
    """``gamma(0, z) = p5 g cos(z + theta2d)`` (24), (35) (torque unit), shape of ``z`` (rad)."""
    return zero_dynamics(params, theta2d).gamma(z)


def psi(params, theta2d: float) -> float:
    """``psi = theta2d + atan(2 beta(0) / alpha(0))`` (44) (rad), the branch for which (43)
    is a first integral (the principal value of the printed arctangent may be off by pi)."""
    return zero_dynamics(params, theta2d).psi


def first_integral(params, theta2d: float, z, dz):
    """``I(z, dz)`` of (43) (rad^2/s^2) for ``z`` (rad) and ``dz`` (rad/s) of any broadcast
    shape; constant along every solution of the zero dynamics (37)."""
    return zero_dynamics(params, theta2d).first_integral(z, dz)


def escape_speed_bound(params, theta2d: float) -> float:
    """Theorem 1's ``sqrt(D_gamma / -beta(0))`` (rad/s): starts faster than it are explosive.

    For ``beta(0) > 0``, ``sqrt(D_gamma / beta(0))`` (Remark 2); ``inf`` for ``beta(0) = 0``.
    At ``theta2d = -pi/2`` it is ``sqrt(g / l1)`` whatever the masses.
    """
    return zero_dynamics(params, theta2d).escape_speed_bound


def escape_time_bounds(params, theta2d: float, dz0: float) -> tuple[float, float]:
    """Bounds on the escape time (s) for starts faster than the escape-speed bound, from
    the comparison in the proof of Theorem 1; see :meth:`ZeroDynamics.escape_time_bounds`."""
    return zero_dynamics(params, theta2d).escape_time_bounds(dz0)


def representative_point(params, theta2d: float = -math.pi / 2, n: int = 0) -> float:
    """Representative point ``z_r(n)`` (rad) from ``I(z_r, 0) = I(z_s, 0)`` (43), Fig. 2.

    With Table I and ``theta2d = -pi/2`` it is -0.463978 (eq. 53) when the ball is left
    out and -0.476480 with it. See :meth:`ZeroDynamics.representative_point`.
    """
    return zero_dynamics(params, theta2d).representative_point(n)


def classify(params, theta2d: float, z0: float, dz0: float) -> ZeroDynamicsClass:
    """Classify the start ``(z0, dz0)`` (rad, rad/s) of the zero dynamics (37), Theorem 2.

    The start is explosive iff its level ``I(z0, dz0)`` (43) is above ``I(z_s, 0)`` of
    the first saddle ``z_s`` at or beyond ``z0`` in the escape direction (to the right for
    ``beta(0) < 0``): the saddles further on are only lower, so nothing stops it, while
    behind it the saddles rise without bound and turn it round. Otherwise it oscillates
    between two turning points about a centre. The result also carries Theorem 1's
    escape-speed bound, the escape time (quadrature along the level set) and, for the
    periodic case, the period; see :class:`ZeroDynamicsClass`. Raises ValueError for
    non-finite inputs or where ``alpha(0) <= 0``.
    """
    return zero_dynamics(params, theta2d).classify(z0, dz0)


def integrate(params, theta2d: float, z0: float, dz0: float, t_max: float, **kwargs):
    """Integrate the zero dynamics (37) numerically; see :meth:`ZeroDynamics.integrate`."""
    return zero_dynamics(params, theta2d).integrate(z0, dz0, t_max, **kwargs)


def closed_loop_poles(params="shoji", theta2d: float = -math.pi / 2, x=None) -> np.ndarray:
    """Poles of the output ``y = theta2 - theta2d`` under the paper's controller, shape (2,).

    The Jacobian of ``(y, dy) -> (dy, ddy)`` of the full model
    (:func:`pendubot_gym.models.pendubot.forward_dynamics`) driven by
    :func:`pendubot_gym.control.throw.output_zeroing_torque` (the feedback (19) with the
    PD (28), at the controller's gains, the paper's KP = 200 and KD = 30), by central
    differences at the state ``x`` (4,) on the manifold (default: the paper's start
    ``(-0.59, theta2d, 0, 0)``), and its eigenvalues (1/s), sorted by decreasing real
    part. Eq. (29) says ``s^2 + KD s + KP``: -10 and -20.
    """
    p = _as_params(params)
    theta2d = _real("theta2d", theta2d)
    x = np.array([-0.59, theta2d, 0.0, 0.0]) if x is None else np.asarray(x, dtype=np.float64)
    if x.shape != (4,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be a finite state of shape (4,), got {x!r}")

    def ddy(xx):
        u = output_zeroing_torque(p, xx, theta2d)
        return float(pb.forward_dynamics(p, xx, u)[1])

    h = 1e-3  # ddy is linear in (y, dy) under (19) + (28): no truncation error
    jac = np.zeros((2, 2))
    jac[0, 1] = 1.0
    for j, idx in enumerate((1, 3)):  # y is theta2 - theta2d, dy is dtheta2 (26)
        e = np.zeros(4)
        e[idx] = h
        jac[1, j] = (ddy(x + e) - ddy(x - e)) / (2 * h)
    poles = np.linalg.eigvals(jac)
    poles = poles.real if np.all(np.abs(poles.imag) < 1e-9) else poles
    return np.sort(poles)[::-1]


#: The paper's two simulated starts (section V-A, V-B): z0 = theta1(0), dz0 = 0.
PAPER_STARTS = {"V-A": (-0.59, 0.0, "explosive"), "V-B": (-0.40, 0.0, "periodic")}


def zero_dynamics_rows() -> list:
    """Rows for :func:`pendubot_gym.reproduce.reproduction_table`.

    * eq. (53): the representative point -0.463978 at ``theta2d = -pi/2``, Table I with
      the ball left out (as the paper computed it, see ERRATA), 6 decimals;
    * sections V-A and V-B: the two starts ``theta1 = -0.59`` and ``-0.40`` at rest,
      ``theta2d = -pi/2``, Table I with the ball: 1 = explosive, 0 = periodic;
    * eqs. (29)-(30): the two poles of ``y`` in closed loop (:func:`closed_loop_poles`),
      -10 and -20, 6 decimals.
    """

    with_ball = pb.PendubotParams.preset("shoji")
    no_ball = with_ball.physical.without_ball().to_params(name="shoji_no_ball")
    theta2d = -math.pi / 2
    rows = [
        Row(
            SHOJI,
            "eq. (53), m_b = 0",
            "z_r [rad]",
            -0.463978,
            representative_point(no_ball, theta2d, 0),
            6,
        )
    ]
    zd = zero_dynamics(with_ball, theta2d)
    for where, (z0, dz0, kind) in PAPER_STARTS.items():
        rows.append(
            Row(
                SHOJI,
                f"{where}, theta1(0) = {z0:.2f}",
                "explosive (1/0)",
                1.0 if kind == "explosive" else 0.0,
                1.0 if zd.classify(z0, dz0).explosive else 0.0,
                0,
            )
        )
    poles = closed_loop_poles(with_ball, theta2d)
    for i, published in enumerate((-10.0, -20.0)):
        rows.append(
            Row(
                SHOJI,
                "(29), KP=200, KD=30",
                f"pole {i + 1} of y",
                published,
                float(poles[i]),
                6,
            )
        )
    return rows
