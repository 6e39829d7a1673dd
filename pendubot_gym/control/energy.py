"""Energy-based swing-up of the Pendubot (Fantoni, Lozano & Spong, IEEE TAC 45(4), 2000).

The Lyapunov function

    V = kE/2 (E - E*)^2 + kD/2 dq1^2 + kP/2 (q1 - q1*)^2

with E the total energy (dE/dt = tau dq1 without friction) and E* the energy of
the target equilibrium (link 1 at q1*, link 2 up, at rest) has

    dV/dt = dq1 [kE (E - E*) tau + kD ddq1 + kP (q1 - q1*)].

Choosing tau so that the bracket equals -kV dq1, with ddq1 from the dynamics
ddq1 = (d22 (tau - h1 - phi1) + d12 (h2 + phi2)) / det D, gives

    tau = (-kV dq1 - kP (q1 - q1*) + kD (d22 (h1 + phi1) - d12 (h2 + phi2)) / det D)
          / (kE (E - E*) + kD d22 / det D),

so dV/dt = -kV dq1^2 <= 0: the arm is driven to the set where link 1 rests at
q1* and the energy equals E*, i.e. link 2 swings on the homoclinic orbit of
the upright position, which passes through the catch region of the balancing
controller. The denominator stays positive when kD / kE > (E* - E_min) theta1
(E_min the hanging energy), since d22 / det D >= 1 / theta1.
"""

from __future__ import annotations

import math

from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models.pendubot import _bias_terms, _gravity_terms, _mass_terms

__all__ = ["EnergySwingUp"]


class EnergySwingUp(Controller):
    """Fantoni-Lozano-Spong energy swing-up towards the equilibrium with link 1 at ``q1_target``.

    Gains are given relative to the model so that one set fits arms of any size:
    ``kD = kd_ratio * kE * (E* - E_min) * theta1`` (``kd_ratio`` > 1 keeps the
    law well defined everywhere) and kP, kV as given, with kE = 1.
    """

    def __init__(self, params: pb.PendubotParams, dt: float, torque_limit: float,
                 q1_target: float = math.pi / 2, kP: float = 1.0, kV: float = 0.5,
                 kd_ratio: float = 1.2, **kw):
        super().__init__(dt, torque_limit, **kw)
        self.params = params
        self.x_target, _ = pb.equilibrium(params, q1_target)
        self.E_target = float(pb.total_energy(params, self.x_target))
        E_min = -(params.theta4 + params.theta5) * params.g
        self.kE = 1.0
        self.kD = kd_ratio * self.kE * (self.E_target - E_min) * params.theta1
        self.kP, self.kV = float(kP), float(kV)

    def torque(self, x, memory=None) -> float:
        p = self.params
        q1, q2, dq1, dq2 = float(x[0]), float(x[1]), float(x[2]), float(x[3])
        d11, d12, d22 = _mass_terms(p.theta1, p.theta2, p.theta3, q2)
        h1, h2 = _bias_terms(p.theta3, q2, dq1, dq2)
        phi1, phi2 = _gravity_terms(p.theta4, p.theta5, p.g, q1, q2)
        det = d11 * d22 - d12 * d12
        E = 0.5 * (d11 * dq1 * dq1 + 2.0 * d12 * dq1 * dq2 + d22 * dq2 * dq2) + \
            p.g * (p.theta4 * math.sin(q1) + p.theta5 * math.sin(q1 + q2))
        e1 = (q1 - self.x_target[0] + math.pi) % (2 * math.pi) - math.pi
        num = -self.kV * dq1 - self.kP * e1 + self.kD * (d22 * (h1 + phi1) - d12 * (h2 + phi2)) / det
        den = self.kE * (E - self.E_target) + self.kD * d22 / det
        return float(num / den)
