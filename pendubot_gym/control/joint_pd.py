"""PD position control of joint 1 with link 2 free (NTUA lab exercise, sections 3.1 and 3.2).

The lab drives joint 1 alone to a fixed angle ``q1d`` with a "local" PD law and
leaves link 2 to swing freely (it is unactuated)::

    JointPD:          u = Kp wrap(q1d - q1) - Kv dq1
    JointPDGravity:   u = Kp wrap(q1d - q1) - Kv dq1 + G1(q)

``G1(q) = theta4 g cos q1 + theta5 g cos(q1 + q2)`` is the gravity torque on
joint 1 (Block & Spong eq. 3), taken from
:func:`pendubot_gym.models.pendubot.gravity_vector` of the *compensation model*
``gravity_params``. Which model that is decides what the compensation removes:
with the plant's own parameters the steady-state error of the step is zero;
with the nominal parameters of an arm that carries an unmodelled extra mass,
the part of the gravity torque due to that mass is left, and so is a smaller
steady-state error. The velocity term acts on the measured ``dq1`` (velocity
feedback, no derivative kick at the step); with the env's ``sensor="encoder"``
that is the finite-difference estimate, as on the real rig.

At rest with link 2 hanging (``cos(q1 + q2) = 0``), plain PD stops where
``Kp e = theta4 g cos(q1d - e)``: the steady-state error ``e = q1d - q1`` of the
lab's question 3.1 (b). Torques are in the model's unit (volts for the
``block_spong`` preset) and saturated to the torque limit by
:class:`~pendubot_gym.control.policy.Controller`.
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb

__all__ = ["JointPD", "JointPDGravity"]


def _check_gain(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return v


class JointPD(Controller):
    """PD position control of joint 1, link 2 free: ``u = Kp wrap(q1d - q1) - Kv dq1``.

    Args:
        kp: proportional gain ([torque unit] / rad; V/rad for ``block_spong``), >= 0.
        kv: velocity gain ([torque unit] s / rad), >= 0.
        q1d: target angle of link 1 (rad, the model's convention: from the
            horizontal, hanging is -pi/2).
        dt, torque_limit, state_from_obs: as :class:`Controller`.

    The law is memoryless; ``memory`` holds only the time since the episode
    started (kept by the base class). Use :meth:`from_env` to take the control
    period and torque limit from an env.
    """

    def __init__(self, kp: float, kv: float, q1d: float, dt: float, torque_limit: float, **kw):
        super().__init__(dt, torque_limit, **kw)
        self.kp = _check_gain("kp", kp)
        self.kv = _check_gain("kv", kv)
        q1d = float(q1d)
        if not math.isfinite(q1d):
            raise ValueError(f"q1d must be a finite angle in rad, got {q1d!r}")
        self.q1d = q1d

    @classmethod
    def from_env(cls, env, kp: float, kv: float, q1d: float, **kw):
        """Built with the env's control period and torque limit (and, for
        :class:`JointPDGravity`, its nominal parameters unless ``gravity_params`` is given)."""
        base = env.unwrapped
        if issubclass(cls, JointPDGravity) and "gravity_params" not in kw:
            kw["gravity_params"] = base.nominal_params
        return cls(kp, kv, q1d, dt=base.dt, torque_limit=base.torque_limit, **kw)

    def pd_torque(self, x: np.ndarray) -> float:
        """The PD part ``Kp wrap(q1d - q1) - Kv dq1`` for a state (4,)."""
        e = float(pb.wrap_angle(self.q1d - x[0]))
        return self.kp * e - self.kv * float(x[2])

    def torque(self, x: np.ndarray, memory: np.ndarray | None = None) -> float:
        return self.pd_torque(x)


class JointPDGravity(JointPD):
    """PD plus active gravity compensation: ``u = Kp wrap(q1d - q1) - Kv dq1 + G1(q)``.

    Args:
        gravity_params: the compensation model, a :class:`PendubotParams` (or a
            preset name / dict, as ``gym.make``); ``G1`` is entry 0 of its
            :func:`~pendubot_gym.models.pendubot.gravity_vector` at the measured
            ``(q1, q2)``. Pass the plant's parameters for exact compensation, the
            nominal ones to model an unmodelled load. :meth:`from_env` uses the
            env's ``nominal_params`` (which equal the plant's in
            ``PendubotSwingUp-v0``).
        The other arguments as :class:`JointPD`.
    """

    def __init__(
        self,
        kp: float,
        kv: float,
        q1d: float,
        dt: float,
        torque_limit: float,
        gravity_params: pb.PendubotParams | str | dict,
        **kw,
    ):
        super().__init__(kp, kv, q1d, dt, torque_limit, **kw)
        if gravity_params is None:
            raise ValueError("gravity_params (the compensation model) is required")
        self.gravity_params = pb.as_params(gravity_params)

    def gravity_torque(self, x: np.ndarray) -> float:
        """``G1(q)`` of the compensation model at the state's configuration."""
        return float(pb.gravity_vector(self.gravity_params, x[:2])[0])

    def torque(self, x: np.ndarray, memory: np.ndarray | None = None) -> float:
        return self.pd_torque(x) + self.gravity_torque(x)
