"""A flip in ballistic flight planned in the flat output ``p_1`` (Grizzle, Moog, Chevallereau IV-D).

The body is the free two-link chain of :func:`pendubot_gym.models.chains.flip_two_link`:
three point masses ``m_0, m_1, m_2``, state ``x = (q0, q1, xc, yc, dq0, dq1, dxc, dyc)``
(shape (8,), rad, m, rad/s, m/s), one torque ``u`` (N m) on the shape ``q1``. In flight
the centre of mass ``(xc, yc)`` is ballistic and the angular momentum about it,
``sigma = d00(q1) dq0 + d01(q1) dq1`` (9), is constant; what is left, (54), is
controlled through the flat output of Theorem 2, the closed form (41)::

    p1 = q0 + int_0^q1 d01/d00                     (q* = 0, chains.p1_closed_form)
    dp1 = sigma / d00(q1)                                                     (55)
    ddp1 = sigma a01 sin(q1) dq1 / d00^2                                      (56)
    dddp1 = N(q1, dq1) + M11(q1) v,                 ddq1 = v                  (57)
    N = sigma a01 (2 a01 + a00 cos q1 - a01 cos^2 q1) dq1^2 / d00^3
    M11 = sigma a01 sin(q1) / d00^2                                           (58)

with ``d00 = a00 + a01 cos q1`` (53). (56) and (58) are taken with the sign of their
final expressions, ERRATA item 6. ``v`` becomes a torque through the Spong normal form
(75), :func:`spong_torque`.

Plan (D.2-D.6): the flight time ``T`` follows from the lift-off state and the
touchdown configuration (:func:`flight_time`); ``p1, dp1, ddp1`` at ``t = 0`` come
from the lift-off state, at ``t = T`` from the target ``(q0, q1, dq1)`` with ``dq0``
fixed by the conserved ``sigma``; a quintic in ``t`` joins them (D.5). To change the
configuration class (the sign of ``q1``, D.4) the plan is a 7th-order polynomial that
also passes the singularity ``q1 = 0`` (links aligned, ``M11 = 0``) at ``ts = T / 2``:
``dp1(ts) = sigma / (a00 + a01)`` and ``ddp1(ts) = 0`` (D.6). The inverse map (60)-(62)
gives the planned shape; it is evaluated in the well-conditioned form of
:meth:`FlipPlan.shape_reference`, smooth through ``ts``.

Track (:class:`FlipTracker`): outside a window around ``ts`` the error of ``p1`` is
given linear third-order dynamics, ``w = dddp1_ref - k2 e'' - k1 e' - k0 e``,
``v = (w - N) / M11``; inside the window, where ``M11`` vanishes, the shape follows the
planned ``q1_ref(t)`` by a collocated PD (``p1`` is then open loop, as the paper
proposes for the whole singular flight).

Defaults: the error of ``p1`` has a triple pole at -20 1/s (``k0, k1, k2 = 8000, 1200,
60``; the flight lasts 0.5-0.7 s, so ``|pole| T ~ 10-14`` and a transient dies out); the
shape PD in the window has a double pole at -40 1/s (``kp, kd = 1600, 80``); the window
is ``|t - ts| < 0.03`` s, where ``|q1_ref| <~ 0.25`` rad on the paper's D.6.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.polynomial import polynomial as npoly

from pendubot_gym.control.pivot import normal_form_torque
from pendubot_gym.control.policy import Controller, mid_step_hold
from pendubot_gym.models import chains
from pendubot_gym.models.flight import (
    TARGET,
    check_flip_chain,
    flight_time,
    flip_coefficients,
    flip_state,
)

__all__ = [
    "DEFAULT_POLES",
    "DEFAULT_SHAPE_POLES",
    "DEFAULT_SINGULAR_MARGIN",
    "FlipPlan",
    "FlipReference",
    "FlipTracker",
    "plan_flip",
    "spong_torque",
]

#: Poles (1/s) of the third-order error dynamics of ``p1`` in :class:`FlipTracker`.
DEFAULT_POLES: tuple[float, float, float] = (-20.0, -20.0, -20.0)
#: Poles (1/s) of the shape PD used in the singular window.
DEFAULT_SHAPE_POLES: tuple[float, float] = (-40.0, -40.0)
#: Half-width (s) of the window around ``ts`` where :class:`FlipTracker` tracks the shape.
DEFAULT_SINGULAR_MARGIN: float = 0.03

_log = logging.getLogger(__name__)

# Below this |sin q1| the tracker never divides by M11 (a guard off the planned path).
_SIN_FLOOR = 1e-3
# Grid of the point-wise check of D.4.
_GRID = 4001


# --------------------------------------------------------------------------
# Checks and small helpers.
# --------------------------------------------------------------------------


def _class_sign(q1: float, what: str) -> float:
    """The configuration class (D.4), ``sign(q1)``, of a shape strictly inside one."""
    if not (0.0 < abs(q1) < math.pi) or abs(math.sin(q1)) < 1e-9:
        raise ValueError(
            f"the {what} shape q1 = {q1!r} must lie strictly inside a configuration class, "
            "0 < |q1| < pi (q1 = 0 and |q1| = pi are the singularities of (58))"
        )
    return math.copysign(1.0, q1)


def _scalar_or_array(a: np.ndarray):
    return float(a) if np.ndim(a) == 0 else a


# --------------------------------------------------------------------------
# The plan.
# --------------------------------------------------------------------------


def _fit_polynomial(T: float, conditions: list[tuple[float, int, float]]) -> np.ndarray:
    """Coefficients (powers of ``t``, increasing) of the polynomial of degree
    ``len(conditions) - 1`` with ``d^j p / dt^j (t_i) = value_i``; solved in ``tau = t / T``."""
    n = len(conditions)
    A = np.zeros((n, n))
    b = np.zeros(n)
    k = np.arange(n)
    for row, (t, j, value) in enumerate(conditions):
        tau = t / T
        fall = np.array([math.perm(int(kk), j) for kk in k], dtype=np.float64)
        powers = np.where(k >= j, tau ** np.maximum(k - j, 0), 0.0)
        A[row] = fall * powers
        b[row] = value * T**j
    c_tau = np.linalg.solve(A, b)
    return c_tau / T**k


@dataclass(frozen=True, eq=False)
class FlipPlan:
    """A planned flight: ``p1_ref(t)``, a polynomial on ``[0, T]``, and its shape.

    Attributes:
        params: the free two-link chain.
        sigma: angular momentum about the centre of mass (kg m^2/s), from the lift-off.
        T: flight time (s), :func:`flight_time`.
        ts: time (s) of the passage through ``q1 = 0`` (``T / 2``, D.6), or None (D.5).
        coefficients: ``p1_ref(t) = sum_k c_k t^k``, shape (6,) or (8,) (rad s^-k).
        target: touchdown ``(q0, q1, dq1)`` (rad, rad/s).
        q1_signs: configuration classes ``(sign q1(0), sign q1(T))`` (D.4).
        x_liftoff: the lift-off state (8,).

    The shape (60) is evaluated as ``sin(q1/2)^2 = (1 - c)/2 = n(t) / (2 a01 dp1(t))``
    with ``c = (sigma / dp1 - a00) / a01`` and ``n = (a00 + a01) dp1 - sigma``, a
    polynomial. With ``ts``, ``n`` has a double root at ``ts`` and is divided exactly by
    ``(t - ts)^2``, so that ``sin(q1/2) = s0 (t - ts) sqrt(h(t))``, ``h = (n / (t -
    ts)^2) / (2 a01 dp1) > 0``: smooth, and ``q1`` changes sign at ``ts``; without,
    ``sin(q1/2) = s0 sqrt(h)``, ``h = n / (2 a01 dp1)``. ``s0 = +-1`` follows from the
    lift-off class. ``dq1, ddq1`` are exact derivatives of that expression.
    """

    params: chains.ChainParams
    sigma: float
    T: float
    ts: float | None
    coefficients: np.ndarray
    target: tuple[float, float, float]
    q1_signs: tuple[float, float]
    x_liftoff: np.ndarray
    _a: dict = field(init=False, repr=False)
    _derivs: tuple = field(init=False, repr=False)
    _shape: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        a = flip_coefficients(self.params)
        c = np.array(self.coefficients, dtype=np.float64)
        c.setflags(write=False)
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "_a", a)
        derivs = tuple(npoly.polyder(c, m) if m else c for m in range(5))
        object.__setattr__(self, "_derivs", derivs)
        dp1 = derivs[1]
        num = npoly.polysub((a["a00"] + a["a01"]) * dp1, [self.sigma])
        if self.ts is None:
            g = num
            s0 = self.q1_signs[0]
        else:
            ts = float(self.ts)
            g, rem = npoly.polydiv(num, [ts * ts, -2.0 * ts, 1.0])
            grid = np.linspace(0.0, self.T, 65)
            scale = np.max(np.abs(npoly.polyval(grid, num)))
            if np.max(np.abs(npoly.polyval(grid, rem))) > 1e-9 * scale:
                raise ValueError(
                    "the plan does not pass the singularity at ts: "
                    "(a00 + a01) dp1 - sigma has no double root there"
                )
            # sin(q1(0)/2) = s0 (0 - ts) sqrt(h(0)) has the sign of q1(0).
            s0 = -self.q1_signs[0]
        g = np.atleast_1d(g)
        shape = (g, npoly.polyder(g, 1), npoly.polyder(g, 2), s0)
        object.__setattr__(self, "_shape", shape)

    @property
    def degree(self) -> int:
        """Degree of ``p1_ref`` (5 for D.5, 7 for D.6)."""
        return len(self.coefficients) - 1

    def _clip(self, t) -> np.ndarray:
        return np.clip(np.asarray(t, dtype=np.float64), 0.0, self.T)

    def reference(self, t):
        """``(p1, dp1, ddp1, dddp1)`` of the plan at ``t`` (s), clipped to ``[0, T]``.

        Units rad, rad/s, rad/s^2, rad/s^3; each of the shape of ``t``.
        """
        tt = self._clip(t)
        return tuple(_scalar_or_array(npoly.polyval(tt, d)) for d in self._derivs[:4])

    def _h(self, tt):
        """``h, dh, ddh`` and the factor ``f = t - ts`` (or 1) and ``df`` at ``tt``."""
        g, g1, g2, _ = self._shape
        k = 2.0 * self._a["a01"]
        P, P1, P2 = (npoly.polyval(tt, d) for d in self._derivs[1:4])
        G, G1, G2 = (npoly.polyval(tt, d) for d in (g, g1, g2))
        h = G / (k * P)
        num1 = G1 * P - G * P1
        h1 = num1 / (k * P * P)
        h2 = ((G2 * P - G * P2) * P - 2.0 * P1 * num1) / (k * P**3)
        if self.ts is None:
            f, f1 = np.ones_like(tt), np.zeros_like(tt)
        else:
            f, f1 = tt - self.ts, np.ones_like(tt)
        return h, h1, h2, f, f1

    def shape_reference(self, t):
        """Planned shape ``(q1, dq1, ddq1)`` (rad, rad/s, rad/s^2) at ``t`` (s), from (60).

        ``t`` is clipped to ``[0, T]``; each output has the shape of ``t``. Smooth and
        finite through ``ts`` (see the class docstring); (62) and (63) are its
        derivative away from and at ``ts``.
        """
        tt = self._clip(t)
        s0 = self._shape[3]
        h, h1, h2, f, f1 = self._h(tt)
        r = np.sqrt(h)
        r1 = h1 / (2.0 * r)
        r2 = (h2 - 2.0 * r1 * r1) / (2.0 * r)
        S = s0 * f * r
        S1 = s0 * (f1 * r + f * r1)
        S2 = s0 * (2.0 * f1 * r1 + f * r2)
        C = np.sqrt(1.0 - S * S)
        q1 = 2.0 * np.arcsin(S)
        dq1 = 2.0 * S1 / C
        ddq1 = 2.0 * S2 / C + 2.0 * S * S1 * S1 / C**3
        return _scalar_or_array(q1), _scalar_or_array(dq1), _scalar_or_array(ddq1)

    def body_reference(self, t) -> np.ndarray:
        """Planned state (8,) at a scalar ``t`` (s) and ``ddq1`` (rad/s^2): ``(x_ref, ddq1_ref)``.

        ``q1, dq1, ddq1`` from :meth:`shape_reference`; ``q0 = p1 - int_0^q1 d01/d00``
        (61, with ERRATA item 7's ``a00 - a01``); ``dq0 = (sigma - d01 dq1) / d00``
        (54); the centre of mass on its ballistic path from the lift-off.
        """
        tt = float(self._clip(t))
        p1 = float(npoly.polyval(tt, self._derivs[0]))
        q1, dq1, ddq1 = self.shape_reference(tt)
        a = self._a
        q0 = p1 - float(chains.lemma2_integral(a, q1))
        dq0 = (self.sigma - (a["a10"] + a["a11"] * math.cos(q1)) * dq1) / (
            a["a00"] + a["a01"] * math.cos(q1)
        )
        x0 = self.x_liftoff
        g = self.params.g
        xc, yc = x0[2] + x0[6] * tt, x0[3] + x0[7] * tt - 0.5 * g * tt * tt
        x = np.array([q0, q1, xc, yc, dq0, dq1, x0[6], x0[7] - g * tt])
        return x, ddq1

    def band(self) -> tuple[float, float]:
        """The admissible ``dp1`` (rad/s) of (60), ``[sigma / (a00 - a01), sigma / (a00 + a01)]``,
        sorted."""
        a = self._a
        lo, hi = self.sigma / (a["a00"] - a["a01"]), self.sigma / (a["a00"] + a["a01"])
        return (min(lo, hi), max(lo, hi))


def plan_flip(
    params,
    x_liftoff,
    target=TARGET,
    through_singularity: bool = False,
    start_at_rest: bool = False,
) -> FlipPlan:
    """Plan the flight from ``x_liftoff`` (8,) to the touchdown ``target = (q0, q1, dq1)``.

    ``T`` from :func:`flight_time`; ``p1, dp1, ddp1`` at 0 from (41), (55), (56) at the
    lift-off state, at ``T`` from the target with ``dq0 = (sigma - d01 dq1) / d00``.
    Without ``through_singularity`` the quintic of D.5 (lift-off and target in the same
    configuration class); with it, the 7th-order polynomial of D.6 that also has
    ``dp1(T/2) = sigma / (a00 + a01)``, ``ddp1(T/2) = 0`` (classes must differ).

    ``start_at_rest=True`` adds ``dddp1(0) = N(x_liftoff)`` of (57), i.e. ``ddq1(0) =
    0``: the joint starts without acceleration, one degree more. Not in the paper; the
    printed D.6 plan starts with 86 N m, which accelerates ``m0`` into the ground
    (-37 m/s^2 vertically) at lift-off, so a flight that leaves the ground needs it.
    (Zero acceleration at touchdown as well would push ``m0`` down early in the flight.)

    Raises ValueError for a chain that is not a free two-link one, a state of the wrong
    shape, shapes on a singularity, classes that do not fit ``through_singularity``, no
    touchdown, or a plan whose ``dp1`` leaves the band of D.4 on a grid of 4001 points
    (then no shape realises it).
    """
    a = flip_coefficients(params)
    x = flip_state(x_liftoff, "x_liftoff")
    try:
        q0T, q1T, dq1T = (float(v) for v in target)
    except (TypeError, ValueError):
        raise ValueError(f"target must be (q0, q1, dq1), got {target!r}") from None
    if not all(math.isfinite(v) for v in (q0T, q1T, dq1T)):
        raise ValueError(f"target must be finite, got {target!r}")
    sign0 = _class_sign(float(x[1]), "lift-off")
    signT = _class_sign(q1T, "target")
    if through_singularity and sign0 == signT:
        raise ValueError(
            "through_singularity=True needs lift-off and target in different configuration "
            f"classes (sign q1), got q1 = {x[1]:.4f} and {q1T:.4f}"
        )
    if not through_singularity and sign0 != signT:
        raise ValueError(
            "lift-off and target are in different configuration classes "
            f"(q1 = {x[1]:.4f}, {q1T:.4f}): plan with through_singularity=True (D.6)"
        )
    sigma = float(chains.momentum(params, x))
    if abs(sigma) < 1e-9:
        raise ValueError("sigma = 0: without angular momentum p1 cannot change (55)")
    T = flight_time(params, x, (q0T, q1T))

    p10 = float(chains.p1_closed_form(params, x[:4]))
    dp10, ddp10 = (float(v) for v in chains.p1_derivatives(params, x))
    d00T = a["a00"] + a["a01"] * math.cos(q1T)
    d01T = a["a10"] + a["a11"] * math.cos(q1T)
    xT = np.array([q0T, q1T, 0.0, 0.0, (sigma - d01T * dq1T) / d00T, dq1T, 0.0, 0.0])
    p1T = float(chains.p1_closed_form(params, xT[:4]))
    dp1T, ddp1T = (float(v) for v in chains.p1_derivatives(params, xT))
    conditions = [(0.0, 0, p10), (0.0, 1, dp10), (0.0, 2, ddp10)]
    conditions += [(T, 0, p1T), (T, 1, dp1T), (T, 2, ddp1T)]
    ts = None
    if through_singularity:
        ts = 0.5 * T
        conditions += [(ts, 1, sigma / (a["a00"] + a["a01"])), (ts, 2, 0.0)]
    if start_at_rest:
        conditions.append((0.0, 3, _n_term(a, sigma, float(x[1]), float(x[5]))))
    coefficients = _fit_polynomial(T, conditions)
    plan = FlipPlan(
        params=params,
        sigma=sigma,
        T=T,
        ts=ts,
        coefficients=coefficients,
        target=(q0T, q1T, dq1T),
        q1_signs=(sign0, signT),
        x_liftoff=x.copy(),
    )
    _check_band(plan)
    return plan


def _n_term(a: dict, sigma: float, q1: float, dq1: float) -> float:
    """``N`` of (57): ``dddp1 = N + M11 ddq1`` (rad/s^3)."""
    c = math.cos(q1)
    d = a["a00"] + a["a01"] * c
    return sigma * a["a01"] * (2 * a["a01"] + a["a00"] * c - a["a01"] * c * c) * dq1**2 / d**3


def _check_band(plan: FlipPlan) -> None:
    """The point-wise constraint of D.4 on a grid; ValueError where it fails."""
    t = np.linspace(0.0, plan.T, _GRID)
    dp1 = plan.reference(t)[1]
    lo, hi = plan.band()
    tol = 1e-12 * max(abs(lo), abs(hi))
    bad = (dp1 < lo - tol) | (dp1 > hi + tol)
    h, _, _, f, _ = plan._h(t)
    s2 = f * f * h  # sin(q1/2)^2
    # Strictly inside the band (one class) except at ts.
    bad |= ~(h > 0) | ~(s2 < 1)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"infeasible plan: dp1 = {dp1[i]:.5f} rad/s at t = {t[i]:.4f} s leaves the band "
            f"[{lo:.5f}, {hi:.5f}] of (60) (D.4)"
            + ("" if plan.ts is None else " or touches it away from ts")
            + "; no shape q1 realises it (choose another target or flight)"
        )


# --------------------------------------------------------------------------
# Torque.
# --------------------------------------------------------------------------


def spong_torque(params, x, v) -> float:
    """Torque ``u`` (N m) that gives ``ddq1 = v`` (rad/s^2) at state ``x`` (8,): (73)-(75).

    :func:`pendubot_gym.control.pivot.normal_form_torque` on the body coordinates
    ``(q0, q1)`` (the centre of mass decouples, the mass matrix is block diagonal (3),
    gravity does not act on ``q0, q1``): ``u = Dbar v + Fbar`` (74).
    """
    check_flip_chain(params)
    return float(normal_form_torque(params, flip_state(x), [float(v)])[0])


def _gains_from_poles(poles, order: int) -> np.ndarray:
    poles = np.atleast_1d(np.asarray(poles, dtype=np.complex128))
    if poles.size == 1:
        poles = np.repeat(poles, order)
    if poles.shape != (order,) or not np.all(poles.real < 0):
        raise ValueError(f"need {order} poles with negative real parts, got {poles}")
    coeffs = np.poly(poles)  # [1, ..., k0]
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ValueError(f"complex poles must come in conjugate pairs, got {poles}")
    return coeffs.real[1:][::-1]  # (k0, k1, ...)


class FlipTracker:
    """Closed-loop tracking of a :class:`FlipPlan` through the linearising output ``p1``.

    Args:
        plan: the plan to track.
        gains: ``(k0, k1, k2)`` of ``e''' + k2 e'' + k1 e' + k0 e = 0`` for the error
            ``e = p1 - p1_ref``; default from ``poles``.
        singular_margin: half-width (s) of the window ``|t - ts| < singular_margin``
            where the shape PD replaces the division by ``M11`` (D.6 only).
        poles: alternative to ``gains``: three poles (1/s), or one for a triple pole;
            default :data:`DEFAULT_POLES`.
        shape_gains: ``(kp, kd)`` of the shape PD; default from
            :data:`DEFAULT_SHAPE_POLES`.

    Away from the window (57)-(59) are inverted: ``v = (w - N) / M11`` with
    ``w = dddp1_ref + k2 (ddp1_ref - ddp1) + k1 (dp1_ref - dp1) + k0 (p1_ref - p1)``;
    in the window, ``v = ddq1_ref + kd (dq1_ref - dq1) + kp (q1_ref - q1)``. Also where
    ``|sin q1| < 1e-3`` off the plan (a guard; never on a tracked plan). The torque is
    ``u = spong_torque(x, v)``; the measured ``sigma`` enters ``p1``'s derivatives.
    """

    def __init__(
        self,
        plan: FlipPlan,
        gains=None,
        singular_margin: float = DEFAULT_SINGULAR_MARGIN,
        *,
        poles=None,
        shape_gains=None,
    ) -> None:
        if not isinstance(plan, FlipPlan):
            raise ValueError(f"plan must be a FlipPlan, got {type(plan).__name__}")
        if gains is not None and poles is not None:
            raise ValueError("give gains or poles, not both")
        if gains is None:
            k = _gains_from_poles(DEFAULT_POLES if poles is None else poles, 3)
        else:
            k = np.asarray(gains, dtype=np.float64)
            if k.shape != (3,) or not np.all(np.isfinite(k)):
                raise ValueError(f"gains must be (k0, k1, k2), got {gains!r}")
            if not (np.all(k > 0) and k[2] * k[1] > k[0]):
                raise ValueError(f"gains {tuple(k)} do not give stable error dynamics")
        if shape_gains is None:
            kp, kd = _gains_from_poles(DEFAULT_SHAPE_POLES, 2)
        else:
            kp, kd = (float(v) for v in shape_gains)
            if not (kp > 0 and kd > 0):
                raise ValueError(f"shape_gains (kp, kd) must be > 0, got {shape_gains!r}")
        margin = float(singular_margin)
        if not margin >= 0:
            raise ValueError(f"singular_margin must be >= 0 s, got {singular_margin!r}")
        self.plan = plan
        self.gains = tuple(float(v) for v in k)
        self.shape_gains = (float(kp), float(kd))
        self.singular_margin = margin

    def in_singular_window(self, t: float) -> bool:
        """Whether ``t`` (s) lies in the window around ``ts`` (always False for D.5)."""
        ts = self.plan.ts
        return ts is not None and abs(float(t) - ts) < self.singular_margin

    def _output_terms(self, x) -> tuple[float, float, float, float, float]:
        """``(p1, dp1, ddp1, N, M11)`` at state ``x``: (41), (55), (56), (57), (58)."""
        a = self.plan._a
        q1, dq1 = float(x[1]), float(x[5])
        # (41) = chains.p1_closed_form with the a_ij cached; sigma measured (9).
        p1 = float(x[0]) + float(chains.lemma2_integral(a, q1))
        sigma = float(chains.momentum(self.plan.params, x))
        c, s = math.cos(q1), math.sin(q1)
        d = a["a00"] + a["a01"] * c
        dp1 = sigma / d
        ddp1 = sigma * a["a01"] * s * dq1 / d**2
        n = _n_term(a, sigma, q1, dq1)
        m11 = sigma * a["a01"] * s / d**2
        return p1, dp1, ddp1, n, m11

    def shape_control(self, t: float, x) -> float:
        """``v`` (rad/s^2) of the collocated PD on the planned shape at ``t`` (s)."""
        q1r, dq1r, ddq1r = self.plan.shape_reference(float(t))
        kp, kd = self.shape_gains
        return ddq1r + kd * (dq1r - float(x[5])) + kp * (q1r - float(x[1]))

    def control(self, t: float, x) -> float:
        """``v = ddq1`` (rad/s^2) commanded at time ``t`` (s) and state ``x`` (8,)."""
        x = flip_state(x)
        if self.in_singular_window(t) or abs(math.sin(x[1])) < _SIN_FLOOR:
            return self.shape_control(t, x)
        p1, dp1, ddp1, n, m11 = self._output_terms(x)
        r0, r1, r2, r3 = self.plan.reference(float(t))
        k0, k1, k2 = self.gains
        w = r3 + k2 * (r2 - ddp1) + k1 * (r1 - dp1) + k0 * (r0 - p1)
        return (w - n) / m11

    def torque(self, t: float, x) -> float:
        """Joint torque ``u`` (N m) at time ``t`` (s), state ``x`` (8,): (75) of :meth:`control`."""
        return spong_torque(self.plan.params, x, self.control(t, x))

    def open_loop_torque(self, t: float) -> float:
        """Feed-forward torque (N m) of the plan at ``t`` (s): (75) along the planned state.

        ``u_ff(t) = spong_torque(x_ref(t), ddq1_ref(t))`` with :meth:`FlipPlan.body_reference`;
        equal to (57)-(59) with ``w = dddp1_ref`` where ``M11 != 0`` and finite through ``ts``.
        No feedback: on the nominal model it flies the plan.
        """
        x_ref, ddq1 = self.plan.body_reference(t)
        return spong_torque(self.plan.params, x_ref, ddq1)


def _flip_state_from_obs(obs) -> np.ndarray:
    """State (8,) from a TwoLinkFlip-v0 observation ``(q0, q1, dq0, dq1, yc, dyc, t)``;
    the horizontal position and speed of the centre of mass (irrelevant) are set to 0."""
    q0, q1, dq0, dq1, yc, dyc = (float(v) for v in obs[:6])
    return np.array([q0, q1, 0.0, yc, dq0, dq1, 0.0, dyc])


class FlipReference(Controller):
    """The paper's flip as a policy for TwoLinkFlip-v0 (the ``predict`` contract).

    At the first step of an episode the flight is planned (:func:`plan_flip`) from the
    observed lift-off state, or with ``replan=False`` from the env's nominal lift-off
    ``nominal_liftoff`` (what a robot that does not measure its lift-off would do),
    optionally with ``start_at_rest`` (see :func:`plan_flip`);
    every step then applies :meth:`FlipTracker.torque` (``feedback=True``) or the
    plan's feed-forward :meth:`FlipTracker.open_loop_torque` (the paper's open loop).

    The env holds each torque over its step. With ``hold_compensation`` (default)
    the held torque stands for the middle of the step: the closed-loop torque is
    extrapolated, ``u = u_k + (u_k - u_{k-1}) / 2``, and the open loop is read
    at ``t + dt / 2``.

    Memory row: ``[t, x_liftoff (8), u_{k-1}, 1 if u_{k-1} is set]``; plans are
    cached by lift-off state.
    """

    memory_size = 11

    def __init__(
        self,
        params: chains.ChainParams,
        dt: float,
        torque_limit: float,
        target=TARGET,
        through_singularity: bool = False,
        start_at_rest: bool = False,
        nominal_liftoff=None,
        feedback: bool = True,
        replan: bool = True,
        hold_compensation: bool = True,
        **tracker_kwargs,
    ) -> None:
        super().__init__(dt, torque_limit, _flip_state_from_obs)
        check_flip_chain(params)
        if not replan and nominal_liftoff is None:
            raise ValueError("replan=False needs the nominal_liftoff state (8,)")
        self.params = params
        self.target = tuple(float(v) for v in target)
        self.through_singularity = bool(through_singularity)
        self.start_at_rest = bool(start_at_rest)
        self.nominal_liftoff = None if nominal_liftoff is None else flip_state(nominal_liftoff)
        self.feedback = bool(feedback)
        self.replan = bool(replan)
        self.hold_compensation = bool(hold_compensation)
        self._tracker_kwargs = tracker_kwargs
        self._trackers: dict[tuple[float, ...], FlipTracker] = {}

    def tracker(self, x_liftoff) -> FlipTracker:
        """The tracker of the plan from lift-off state ``x_liftoff`` (8,) (cached)."""
        key = tuple(float(v) for v in x_liftoff)
        if key not in self._trackers:
            if len(self._trackers) > 256:
                self._trackers.clear()
            try:
                plan = plan_flip(
                    self.params,
                    np.array(key),
                    self.target,
                    self.through_singularity,
                    self.start_at_rest,
                )
            except ValueError as e:
                if self.nominal_liftoff is None or np.array_equal(key, self.nominal_liftoff):
                    raise
                # No feasible plan from this lift-off: track the nominal one instead.
                _log.warning("no flip plan from the measured lift-off (%s); using the nominal", e)
                self._trackers[key] = self.tracker(self.nominal_liftoff)
                return self._trackers[key]
            self._trackers[key] = FlipTracker(plan, **self._tracker_kwargs)
        return self._trackers[key]

    def torque(self, x: np.ndarray, memory: np.ndarray) -> float:
        t = float(memory[0])
        if t < 0.5 * self.dt:  # the first step: plan
            memory[1:9] = x if self.replan else self.nominal_liftoff
            memory[10] = 0.0
        tracker = self.tracker(memory[1:9])
        half = 0.5 * self.dt if self.hold_compensation else 0.0
        if not self.feedback:
            return tracker.open_loop_torque(min(t + half, tracker.plan.T))
        u = tracker.torque(t, x)
        return mid_step_hold(u, memory, 9) if self.hold_compensation else u
