"""The paper's switching supervisor from swing-up to balancing control."""

from __future__ import annotations

import numpy as np

from pendubot_gym.control.balance import LQRBalance
from pendubot_gym.control.policy import Controller

__all__ = ["SwitchingController"]


class SwitchingController(Controller):
    """Block & Spong's switch ("Combining and implementing the controllers").

    Balancing control is used when |x1 - xr1| < ``q1_window`` (0.1 rad),
    |x3 - xr3| < ``q2_window`` (0.2 rad, wrapped) and the balancing output is
    within ``output_fraction`` (90 %) of the torque limit; the swing-up control
    otherwise. With ``latch=True`` the supervisor stays in balancing mode once
    it has switched (unless the state leaves the windows again); with
    ``latch=False`` the output condition is checked at every step, as printed.

    Memory: (time, mode) with mode 1 while balancing.
    """

    memory_size = 2

    def __init__(self, swingup: Controller, balance: LQRBalance, q1_window: float = 0.1,
                 q2_window: float = 0.2, output_fraction: float = 0.9, latch: bool = False):
        super().__init__(balance.dt, balance.torque_limit, balance.state_from_obs)
        if abs(swingup.dt - balance.dt) > 1e-12:
            raise ValueError("swing-up and balancing controllers must share one control period")
        self.swingup = swingup
        self.balance = balance
        self.q1_window = float(q1_window)
        self.q2_window = float(q2_window)
        self.output_limit = float(output_fraction) * self.torque_limit
        self.latch = bool(latch)

    def torque(self, x: np.ndarray, memory: np.ndarray) -> float:
        e = self.balance.error(x)
        if abs(e[0]) < self.q1_window and abs(e[1]) < self.q2_window:
            u = self.balance.torque(x)
            if (self.latch and memory[1] == 1.0) or abs(u) < self.output_limit:
                memory[1] = 1.0
                return u
        memory[1] = 0.0
        return self.swingup.torque(x, memory)
