"""Switching between controllers: the paper's supervisor and a timed hand-over."""

from __future__ import annotations

import numpy as np

from pendubot_gym.control.balance import LQRBalance, LQRBasin
from pendubot_gym.control.policy import Controller

__all__ = [
    "BASIN_EXIT_WINDOWS",
    "BASIN_HORIZON",
    "PAPER_RULE",
    "BasinSwitch",
    "SwitchingController",
    "TimedHandover",
]

#: ``exit_windows`` value that gives the paper's memoryless switching rule.
PAPER_RULE = None
#: :class:`BasinSwitch`'s defaults: s of nominal rollout per prediction, and the
#: exit windows (rad) that bound the rollout and release the arm.
BASIN_HORIZON = 1.5
BASIN_EXIT_WINDOWS = (1.0, 1.6)


class SwitchingController(Controller):
    """Block & Spong's switch from swing-up to balancing ("Combining ... the controllers").

    *Catch*: balancing starts when |x1 - xr1| < ``q1_window`` (0.1 rad),
    |x3 - xr3| < ``q2_window`` (0.2 rad, wrapped) and the balancing output is
    within ``output_fraction`` (90 %) of the torque limit.

    ``exit_windows=None`` is the paper's rule as printed: the catch condition is
    evaluated at every step, so a balancing output beyond 90 % of the limit
    hands the arm back to the swing-up. With ``exit_windows=(e1, e2)`` (default
    (0.5, 0.8) rad) the supervisor stays in balancing mode after a catch until
    the angle errors leave those wider windows; on 100 noisy starts both rules
    balance the nominal arm, but the latched one is less sensitive to model
    errors and reaches the region earlier.

    Memory: (time, mode, catch time), mode 1 while balancing.
    """

    memory_size = 3

    def __init__(
        self,
        swingup: Controller,
        balance: LQRBalance,
        q1_window: float = 0.1,
        q2_window: float = 0.2,
        output_fraction: float = 0.9,
        exit_windows: tuple[float, float] | None = (0.5, 0.8),
    ):
        super().__init__(balance.dt, balance.torque_limit, balance.state_from_obs)
        if abs(swingup.dt - balance.dt) > 1e-12:
            raise ValueError("swing-up and balancing controllers must share one control period")
        self.swingup = swingup
        self.balance = balance
        self.q1_window = float(q1_window)
        self.q2_window = float(q2_window)
        self.output_limit = float(output_fraction) * self.torque_limit
        self.exit_windows = None if exit_windows is None else tuple(float(e) for e in exit_windows)

    @staticmethod
    def balancing(memory: np.ndarray) -> bool:
        """Whether the last output for ``memory`` (one row) was the balancing controller's."""
        return bool(memory[1] == 1.0)

    def balance_output(self, x: np.ndarray, memory: np.ndarray) -> float | None:
        """The balancing torque if the rule picks balancing at ``x``, else None.

        Updates the mode in ``memory`` (one row) as :meth:`torque` does; a caller
        with a swing-up of its own (e.g. a learned one) uses this for the catch.
        """
        e = self.balance.error(x, memory)
        if self.balancing(memory) and self.exit_windows is not None:
            if abs(e[0]) <= self.exit_windows[0] and abs(e[1]) <= self.exit_windows[1]:
                return self.balance.torque(x, memory)
            memory[1] = 0.0
        elif abs(e[0]) < self.q1_window and abs(e[1]) < self.q2_window:
            if not self.balancing(memory):
                memory[2] = memory[0]
                memory[1] = 1.0
            u = self.balance.torque(x, memory)
            if abs(u) < self.output_limit:
                return u
        memory[1] = 0.0
        return None

    def torque(self, x: np.ndarray, memory: np.ndarray) -> float:
        u = self.balance_output(x, memory)
        return self.swingup.torque(x, memory) if u is None else u


class BasinSwitch(SwitchingController):
    """Catch wherever the LQR is predicted to hold the arm, not only in the windows.

    The catch of :class:`SwitchingController` asks for |x1 - xr1| < 0.1 rad,
    |x3 - xr3| < 0.2 rad and an unsaturated output: a small part of the states
    from which the saturated LQR holds the top. Here balancing starts at any
    state within the exit windows from which :class:`~pendubot_gym.control.balance.LQRBasin`
    predicts, on the nominal model over ``horizon`` s, that the LQR holds (the
    division of the RealAIGym leaderboard's SAC + LQR entries, which switch on an
    estimate of the LQR's region of attraction). Once caught it balances until the
    errors leave the exit windows, as the latched rule does.

    Args:
        swingup, balance: as for :class:`SwitchingController` (``balance`` a
            fixed-gain :class:`LQRBalance`).
        horizon: s of nominal rollout per prediction.
        substeps: RK4 steps per control period of the env (the prediction's model).
        exit_windows: (e1, e2) rad, the release windows and the rollout's bounds;
            wider than the latched rule's (0.5, 0.8) by default: the prediction,
            not the windows, decides the catch, and on the RealAIGym arm the
            basin within (1.0, 1.6) is 1.6 times that within (0.5, 0.8).
    """

    def __init__(
        self,
        swingup: Controller,
        balance: LQRBalance,
        horizon: float = BASIN_HORIZON,
        substeps: int = 1,
        exit_windows: tuple[float, float] = BASIN_EXIT_WINDOWS,
    ):
        if exit_windows is None:
            raise ValueError("BasinSwitch latches: exit_windows must be a pair of angles (rad)")
        super().__init__(swingup, balance, exit_windows=exit_windows)
        self.holds = LQRBasin(balance, horizon, substeps, exit_windows)

    def balance_output(self, x: np.ndarray, memory: np.ndarray) -> float | None:
        e = self.balance.error(x, memory)
        inside = abs(e[0]) <= self.exit_windows[0] and abs(e[1]) <= self.exit_windows[1]
        if inside and not self.balancing(memory):
            if self.holds(x):
                memory[1], memory[2] = 1.0, memory[0]
        if inside and self.balancing(memory):
            return self.balance.torque(x, memory)
        memory[1] = 0.0
        return None


class TimedHandover(Controller):
    """``first`` until ``t_switch`` seconds into the episode, ``second`` afterwards."""

    memory_size = 2

    def __init__(self, first: Controller, second: Controller, t_switch: float):
        super().__init__(first.dt, first.torque_limit, first.state_from_obs)
        self.first, self.second, self.t_switch = first, second, float(t_switch)

    def torque(self, x: np.ndarray, memory: np.ndarray) -> float:
        ctrl = self.first if memory[0] < self.t_switch - 1e-12 else self.second
        return ctrl.torque(x, memory)
