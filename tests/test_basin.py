"""The LQR's basin as a catch: ``LQRBasin`` against a finer, independent integration,
and ``BasinSwitch`` catching where Block & Spong's windows do not."""

from __future__ import annotations

import math

import numpy as np

from pendubot_gym import realaigym as ra
from pendubot_gym.control.balance import LQRBalance, LQRBasin
from pendubot_gym.control.supervisor import BasinSwitch
from pendubot_gym.models import pendubot as pb

PARAMS = pb.as_params("realaigym")
BALANCE = LQRBalance(PARAMS, math.pi / 2, ra.DT, 6.0)
SPAN = np.array([0.4, 0.8, 3.0, 6.0])  # rad, rad, rad/s, rad/s around the top


def _holds_fine(x0, horizon=1.5, windows=(0.5, 0.8), sub=10):
    """The same question for many states at once (N, 4): the saturated LQR held
    over each 2 ms period, the arm integrated by RK4 at 0.2 ms in plain numpy."""
    x = np.array(x0, dtype=np.float64)
    ok = np.ones(len(x), bool)
    h = ra.DT / sub

    def err(x):
        e = x - BALANCE.x_eq
        e[:, :2] = (e[:, :2] + math.pi) % (2 * math.pi) - math.pi
        return e

    for _ in range(round(horizon / ra.DT) + 1):
        e = err(x)
        ok &= (np.abs(e[:, 0]) <= windows[0]) & (np.abs(e[:, 1]) <= windows[1])
        u = np.clip(BALANCE.u_eq - e @ BALANCE.K, -6.0, 6.0)
        for _ in range(sub):
            k1 = pb.dynamics(PARAMS, x, u)
            k2 = pb.dynamics(PARAMS, x + h / 2 * k1, u)
            k3 = pb.dynamics(PARAMS, x + h / 2 * k2, u)
            k4 = pb.dynamics(PARAMS, x + h * k3, u)
            x = np.where(ok[:, None], x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), x)
    e = err(x)
    return ok & (np.abs(e[:, :2]).max(1) < 0.01) & (np.abs(e[:, 2:]).max(1) < 0.1)


def test_lqr_basin_agrees_with_a_finer_integration_and_is_far_larger_than_the_windows():
    rng = np.random.default_rng(5)
    X = BALANCE.x_eq + rng.uniform(-1, 1, (400, 4)) * SPAN
    holds = LQRBasin(BALANCE)
    fast = np.array([holds(x) for x in X])
    fine = _holds_fine(X)
    assert 0.04 < fine.mean() < 0.5  # both answers are common in this box
    assert np.mean(fast == fine) >= 0.995
    # Block & Spong's catch windows (0.1, 0.2 rad, output < 90 % of the limit)
    # hold a far smaller part of the same box.
    e = X - BALANCE.x_eq
    u = BALANCE.u_eq - e @ BALANCE.K
    windows = (np.abs(e[:, 0]) < 0.1) & (np.abs(e[:, 1]) < 0.2) & (np.abs(u) < 5.4)
    assert fine.sum() > 3 * (windows & fine).sum()


def test_basin_switch_catches_outside_the_windows_and_holds_the_top():
    from pendubot_gym.control.reference import reference_policy

    x0 = np.array([math.pi / 2 + 0.3, -0.4, 0.0, 0.0])  # |e1| 0.3 > the 0.1 window
    assert LQRBasin(BALANCE)(x0)
    env = ra.make_protocol_env()
    ref = reference_policy(env, swingup="energy_fast")
    basin = BasinSwitch(ref.swingup, ref.balance)
    memory = np.zeros(3)
    assert ref.balance_output(x0.copy(), np.zeros(3)) is None  # the windows' rule: no catch
    obs, info = env.reset(options={"state": x0})
    for _ in range(1500):  # 3 s
        u = basin.torque(info["state"].copy(), memory)
        assert basin.balancing(memory)  # caught at the first step, never released
        obs, _, _, _, info = env.step(np.array([u / 6.0], np.float32))
        memory[0] += ra.DT
    assert np.abs(info["state"] - BALANCE.x_eq).max() < 1e-3
