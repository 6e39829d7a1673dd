"""Throwing by unstable zero dynamics (Shoji, Sekiguchi & Sampei): output zeroing of the elbow.

The output ``y = theta2 - theta2d`` (eq. 16) has relative degree two:
``ddy = Lf^2 h + Lg Lf h u`` (18) with ``Lf^2 h`` the elbow acceleration at zero
torque and ``Lg Lf h = -d12 / det D``, the elbow's response to the shoulder
torque. The preliminary feedback (19) ``u = (v - Lf^2 h) / (Lg Lf h)`` and the PD
(28) ``v = -KP y - KD dy`` make ``ddy + KD dy + KP y = 0`` (29), with the paper's
KP = 200, KD = 30 (poles -10 and -20); what remains, the zero dynamics of
``theta1``, is unstable and accelerates the arm.

Paper's parameters to ours: p1 = theta1, p2 = theta3, p3 = theta2, p4 = theta4,
p5 = theta5 (both forms with the ball included).
"""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym.control.policy import Controller
from pendubot_gym.models import pendubot as pb
from pendubot_gym.models.pendubot import _mass_terms, accelerations
from pendubot_gym.sim import ballistic_flight

__all__ = ["KD", "KP", "OutputZeroing", "output_zeroing_torque"]

#: The paper's gains of the PD (28) on the output.
KP, KD = 200.0, 30.0


def output_zeroing_torque(
    params: pb.PendubotParams, x, theta2d: float, kp: float = KP, kd: float = KD
) -> float:
    """Torque of (19) with (28) for state ``x`` (4,) on the model ``params`` (unsaturated).

    Raises ValueError where the output has no relative degree two (d12 = 0).
    """
    q1, q2, dq1, dq2 = (float(v) for v in x)
    p = params.vector
    _, d12, d22 = _mass_terms(p[0], p[1], p[2], q2)
    d11 = p[0] + p[1] + 2.0 * p[2] * math.cos(q2)
    det = d11 * d22 - d12 * d12
    lglf = -d12 / det
    if abs(lglf) < 1e-12:
        raise ValueError(f"the elbow does not respond to the shoulder torque at q2 = {q2:.4f}")
    _, lf2 = accelerations(p, q1, q2, dq1, dq2, 0.0)
    y = pb.wrap_angle(q2 - theta2d)
    v = -kp * y - kd * dq2
    return float((v - lf2) / lglf)


class OutputZeroing(Controller):
    """The paper's controller (19) + (28), saturated at the torque limit, as a policy.

    Args:
        params: the nominal model with the ball (the controller keeps it after the
            release; the arm is then free of the task).
        theta2d: the held elbow angle (rad), the paper's -pi/2 by default.
        release: ``None`` (the env releases by its own rule) or ``"distance"`` /
            ``"height"``: the action then has a second entry that releases the ball
            when the predicted landing distance (or apex) of a ball let go now has
            passed its first maximum (:meth:`predicted_objective`).
        floor_y: the floor's height below joint 1 for the prediction.
    """

    memory_size = 3  # time, previous prediction, released

    def __init__(
        self,
        params: pb.PendubotParams,
        dt: float,
        torque_limit: float,
        theta2d: float = -math.pi / 2,
        release: str | None = None,
        floor_y: float | None = None,
        **kw,
    ):
        super().__init__(dt, torque_limit, **kw)
        if release not in (None, "distance", "height"):
            raise ValueError(f'release must be None, "distance" or "height", got {release!r}')
        self.params = params
        self.theta2d = float(theta2d)
        self.release = release
        self.floor_y = -(params.l1 + params.l2) if floor_y is None else float(floor_y)

    def initial_memory(self) -> np.ndarray:
        return np.array([0.0, -np.inf, 0.0])

    def torque(self, x, memory) -> float:
        return output_zeroing_torque(self.params, x, self.theta2d)

    def predicted_objective(self, x) -> float:
        """Landing x (or apex height) of a ball released now from the tip."""

        q = np.asarray(x[:2], dtype=np.float64)
        pos = pb.tip_position(self.params, q)
        vel = pb.tip_velocity(self.params, np.asarray(x, dtype=np.float64))
        if pos[1] < self.floor_y:
            return -np.inf
        f = ballistic_flight(pos, vel, self.params.g, self.floor_y)
        return f["landing_x"] if self.release == "distance" else f["apex_y"]

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        actions, memory = super().predict(observation, state, episode_start, deterministic)
        if self.release is None:
            return actions, memory
        obs = np.asarray(observation, dtype=np.float64).reshape(-1, np.shape(observation)[-1])
        out = np.zeros((obs.shape[0], 2), dtype=np.float32)
        out[:, 0] = actions.reshape(-1)
        for i in range(obs.shape[0]):
            x = self.state_from_obs(obs[i])
            j = self.predicted_objective(x)
            # Let go once the prediction has stopped growing (its first maximum),
            # while the tip moves forward and up (counter-clockwise about joint 1).
            # Being causal, this lets go one control step after the peak (1 ms).
            pos = pb.tip_position(self.params, x[:2])
            vel = pb.tip_velocity(self.params, x)
            forward = pos[0] * vel[1] - pos[1] * vel[0] > 0
            if memory[i, 2] == 0.0 and forward and j < memory[i, 1] and np.isfinite(memory[i, 1]):
                memory[i, 2] = 1.0
            out[i, 1] = 1.0 if memory[i, 2] == 1.0 else -1.0
            memory[i, 1] = j if forward else -np.inf
        single = np.ndim(observation) == 1
        return (out[0] if single else out), memory
