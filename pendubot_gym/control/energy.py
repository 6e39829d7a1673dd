"""Energy-based swing-up of the Pendubot, after Fantoni, Lozano & Spong (IEEE TAC 45(4), 2000).

Write the first row of the dynamics as ``ddq1 = f(x) + b(q) u`` with
``b = d22 / det D >= 1 / theta1`` and ``f = (d12 (h2 + phi2) - d22 (h1 + phi1)) / det D``
(``h`` the Coriolis terms, ``phi`` gravity). With ``E`` the total energy
(``dE/dt = u dq1`` without friction), ``E*`` the energy of the target
equilibrium (link 1 at q1*, link 2 up, at rest) and the Lyapunov function

    V = kD * integral_0^(E - E*) psi(s) ds + kD/2 dq1^2 + kP/2 (q1 - q1*)^2,

the law

    u = -(wd dq1 + wp (q1 - q1*) + f) / (psi(E - E*) + b),    wd = kV/kD, wp = kP/kD,

gives ``dV/dt = -kV dq1^2 <= 0``: link 1 comes to rest at q1* while the energy
goes to E*, so link 2 swings on the homoclinic orbit of the upright position
and passes through the catch region of the balancing controller.

With ``psi(s) = (kE / kD) s`` this is the law of Fantoni et al. We saturate it
from below, ``psi(s) = max(lam s, -beta / theta1)`` with ``beta < 1``: the
denominator then stays above ``(1 - beta) / theta1`` for every state (no
condition on kD / kE is needed), far below the target energy the law is an
amplified collocated PD on q1 that pumps energy at full torque, and near the
target energy it is the original law with a high energy weight (without the
saturation the law converges too slowly for a 10 s episode; the rates are in the
documentation's controllers page).

Gains scale with the model: ``w0 = sqrt(E_top / theta1)`` with
``E_top = (theta4 + theta5) g`` (the energy of the top position above
horizontal links), ``wd = wd_ratio w0``, ``wp = wp_ratio w0^2``,
``lam = lam_ratio / (theta1 E_top)``.
"""

from __future__ import annotations

import math

from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models.pendubot import _bias_terms, _gravity_terms, _mass_terms

__all__ = ["FAST_GAINS", "MID_GAINS", "TOP_GAINS", "EnergySwingUp"]

#: (wd_ratio, wp_ratio, lam_ratio, beta) tuned for the top on the Block & Spong model.
TOP_GAINS = (0.75, 0.309, 41.35, 0.70)
#: The same for the mid position, used after the paper's PFL trajectory.
MID_GAINS = (2.485, 1.235, 41.35, 0.85)
#: A faster, stiffer set for the top, used with the swing-up torque capped at half
#: the limit for the RealAIGym protocol (``swingup="energy_fast"``).
FAST_GAINS = (1.25, 2.0, 40.0, 0.85)


class EnergySwingUp(Controller):
    """Saturated energy law towards the equilibrium with link 1 at ``q1_target``.

    Args:
        params: the nominal model.
        q1_target: q1 of the target equilibrium (link 2 up).
        gains: ``(wd_ratio, wp_ratio, lam_ratio, beta)``, see the module docstring.
        max_torque: cap of the swing-up torque (default: the torque limit).
    """

    def __init__(
        self,
        params: pb.PendubotParams,
        dt: float,
        torque_limit: float,
        q1_target: float = math.pi / 2,
        gains: tuple = TOP_GAINS,
        max_torque: float | None = None,
        **kw,
    ):
        super().__init__(dt, torque_limit, **kw)
        self.max_torque = self.torque_limit if max_torque is None else float(max_torque)
        wd_ratio, wp_ratio, lam_ratio, beta = (float(g) for g in gains)
        if not 0 <= beta < 1:
            raise ValueError(f"beta must lie in [0, 1), got {beta}")
        self.params = params
        self.x_target, _ = pb.equilibrium(params, q1_target)
        self.E_target = float(pb.total_energy(params, self.x_target))
        E_top = (params.theta4 + params.theta5) * params.g
        w0 = math.sqrt(E_top / params.theta1)
        self.wd = wd_ratio * w0
        self.wp = wp_ratio * w0**2
        self.lam = lam_ratio / (params.theta1 * E_top)
        self.psi_min = -beta / params.theta1

    def torque(self, x, memory=None) -> float:
        p = self.params
        q1, q2, dq1, dq2 = float(x[0]), float(x[1]), float(x[2]), float(x[3])
        d11, d12, d22 = _mass_terms(p.theta1, p.theta2, p.theta3, q2)
        h1, h2 = _bias_terms(p.theta3, q2, dq1, dq2)
        phi1, phi2 = _gravity_terms(p.theta4, p.theta5, p.g, q1, q2)
        det = d11 * d22 - d12 * d12
        f = (d12 * (h2 + phi2) - d22 * (h1 + phi1)) / det
        b = d22 / det
        E = float(pb.total_energy(p, x))
        psi = max(self.lam * (E - self.E_target), self.psi_min)
        e1 = pb.wrap_angle(q1 - self.x_target[0])
        u = -(self.wd * dq1 + self.wp * e1 + f) / (psi + b)
        return float(min(max(u, -self.max_torque), self.max_torque))
