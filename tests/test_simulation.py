"""The RK4 simulator: energy conservation, the work-energy balance, and a fine ODE solution."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import Simulator


def energy_scale(p):
    """Energy above the hanging rest state at the top: 2 (theta4 + theta5) g."""
    return 2.0 * (p.theta4 + p.theta5) * p.g


@pytest.mark.parametrize("preset", ["block_spong", "realaigym", "shoji"])
def test_energy_drift_without_torque_below_1e6_over_10s(preset):
    # The default step of PendubotSwingUp-v0: 5 ms control period, 5 substeps of 1 ms.
    p = pb.PendubotParams.preset(preset)
    sim = Simulator(pb.state_derivative, p.vector, 0.005, 5, [0.2, 0.5, 4.0, -6.0])
    E0 = pb.total_energy(p, sim.x)
    X = sim.rollout(np.zeros(2000))
    drift = np.abs(pb.total_energy(p, X) - E0).max()
    assert np.abs(X[:, 3]).max() > 5.0  # a lively, chaotic motion
    assert drift / (E0 - pb.total_energy(p, [-np.pi / 2, 0, 0, 0])) < 1e-6
    assert drift / energy_scale(p) < 1e-6


def test_work_of_the_torque_equals_the_energy_change():
    # Zero-order hold: over a step the torque is constant, so its work is exactly
    # tau_k (q1[k+1] - q1[k]); the energy change must match it to integration accuracy.
    p = pb.PendubotParams.preset("block_spong")
    rng = np.random.default_rng(0)
    us = np.repeat(rng.uniform(-3, 3, 100), 20)  # 10 s of piecewise-constant torque
    sim = Simulator(pb.state_derivative, p.vector, 0.005, 5, [-np.pi / 2, 0, 0, 0])
    X = sim.rollout(us)
    work = np.cumsum(us * np.diff(X[:, 0]))
    dE = pb.total_energy(p, X[1:]) - pb.total_energy(p, X[0])
    assert np.abs(work).max() > 1.0
    assert np.abs(dE - work).max() < 1e-6 * max(energy_scale(p), np.abs(work).max())


def test_friction_dissipates_what_the_energy_balance_says():
    # With viscous and Coulomb friction, dE = work of tau - integral of
    # (b dq^2 + fc |dq|); the dissipation integral by the trapezoid rule on a fine grid.
    p = pb.PendubotParams.preset("realaigym").replace(b1=0.01, b2=0.005, fc1=0.02, fc2=0.01)
    sim = Simulator(pb.state_derivative, p.vector, 1e-4, 1, [0.0, 0.5, 3.0, -2.0])
    us = np.repeat(np.array([1.0, -2.0, 0.5, 0.0]), 5000)  # 2 s
    X = sim.rollout(us)
    work = np.sum(us * np.diff(X[:, 0]))
    dq = X[:, 2:]
    power = (
        p.b1 * dq[:, 0] ** 2
        + p.b2 * dq[:, 1] ** 2
        + p.fc1 * np.abs(dq[:, 0])
        + p.fc2 * np.abs(dq[:, 1])
    )
    dissipated = np.trapezoid(power, dx=1e-4)
    dE = pb.total_energy(p, X[-1]) - pb.total_energy(p, X[0])
    assert dissipated > 0.05
    assert dE == pytest.approx(work - dissipated, abs=2e-3 * dissipated)


def test_rk4_matches_a_fine_adaptive_ode_solution():
    p = pb.PendubotParams.preset("block_spong")
    x0 = np.array([-1.0, 0.5, 2.0, -3.0])
    u = 1.5
    sim = Simulator(pb.state_derivative, p.vector, 0.005, 5, x0)
    X = sim.rollout(np.full(400, u))  # 2 s
    ref = solve_ivp(
        lambda t, x: pb.dynamics(p, x, u), (0, 2.0), x0, rtol=1e-12, atol=1e-12, method="DOP853"
    )
    np.testing.assert_allclose(X[-1], ref.y[:, -1], atol=1e-6)


def test_simulator_rejects_bad_steps():
    p = pb.PendubotParams.preset("block_spong")
    with pytest.raises(ValueError, match="dt"):
        Simulator(pb.state_derivative, p.vector, 0.0, 5, np.zeros(4))
    with pytest.raises(ValueError, match="substeps"):
        Simulator(pb.state_derivative, p.vector, 0.005, 0, np.zeros(4))
