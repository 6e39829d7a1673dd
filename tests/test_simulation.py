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


def _sign_model(x, u, p, out):
    """dx/dt with Coulomb friction as ``-fc sign(dq)`` inside the derivative (``pb.dynamics``)."""
    ddq1, ddq2 = pb.accelerations(p, x[0], x[1], x[2], x[3], u)
    out[0], out[1], out[2], out[3] = x[2], x[3], ddq1, ddq2


def _lqr_at_the_top(p, substeps, x0, sign_model=False, steps=800):
    """4 s of the top's LQR (Block & Spong's arm, 10 V) on ``p``: states (steps + 1, 4)
    and the torques applied (steps,)."""
    from pendubot_gym.control.balance import LQRBalance

    lqr = LQRBalance(pb.PendubotParams.preset("block_spong"), np.pi / 2, 0.005, 10.0)
    sim = Simulator(
        _sign_model if sign_model else pb.state_derivative, p.vector, 0.005, substeps, x0
    )
    X, U = [sim.x.copy()], []
    for _ in range(steps):
        U.append(float(np.clip(lqr.torque(sim.x.copy()), -10.0, 10.0)))
        X.append(sim.step(U[-1]).copy())
    return np.array(X), np.array(U)


@pytest.mark.parametrize(
    "fc, x0",
    [(0.3, [np.pi / 2 + 0.01, -0.01, 0.0, 0.0]), (0.05, [np.pi / 2 + 0.05, -0.02, 0.3, -0.5])],
)
def test_coulomb_friction_at_the_env_step_matches_a_fine_integration_of_the_sign_model(fc, x0):
    # The friction condition's Coulomb friction (3 % of 10 V on each joint) and a
    # smaller one, under the top's LQR, where the joints stick and slip. Reference:
    # the textbook ODE (-fc sign(dq) in the derivative) by RK4 at 2.5 us, where its
    # chattering about dq = 0 is 400 times finer than at the env's 1 ms. There the
    # same ODE is wrong by radians (at fc = 0.3 the arm whirls at 190 rad/s, the
    # reference comes to rest); the friction impulse is right to 1e-4 rad.
    p = pb.PendubotParams.preset("block_spong").replace(fc1=fc, fc2=fc)
    ref, _ = _lqr_at_the_top(p, 2000, x0, sign_model=True)
    ours, _ = _lqr_at_the_top(p, 5, x0)
    assert np.abs(ours - ref)[:, :2].max() < 2e-4
    assert np.abs(ref[-1, 2:]).max() < 1e-3  # friction has stopped the arm
    if fc == 0.3:
        sign_at_1ms, _ = _lqr_at_the_top(p, 5, x0, sign_model=True)
        assert np.abs(sign_at_1ms - ref)[:, :2].max() > 1.0


def test_coulomb_friction_does_no_positive_work_where_joints_stick():
    # Per control step the energy change minus the torque's work is the friction's
    # work: never positive (up to RK4's error), in the loop above at fc = 0.3.
    p = pb.PendubotParams.preset("block_spong").replace(fc1=0.3, fc2=0.3, b2=0.05)
    X, U = _lqr_at_the_top(p, 5, [np.pi / 2 + 0.1, -0.15, 0.5, -1.0])
    friction_work = np.diff(pb.total_energy(p, X)) - U * np.diff(X[:, 0])
    assert friction_work.min() < -1e-3 * energy_scale(p)  # it dissipates
    assert friction_work.max() < 1e-9 * energy_scale(p)


@pytest.mark.parametrize("margin, moves", [(1.05, False), (0.95, True)])
def test_stiction_holds_the_arm_at_rest_while_gravity_is_within_the_friction(margin, moves):
    # At rest at q, the joints need the torques G(q) to stay; with Coulomb friction
    # fc_i = margin |G_i(q)| and no torque they stay (at rest to rounding; the angles
    # creep by RK4's O(h^4) per step, 3e-8 rad in 1 s), or (margin < 1) slip.
    p0 = pb.PendubotParams.preset("block_spong")
    q = np.array([-np.pi / 2 + 0.3, 0.4])
    g1, g2 = np.abs(pb.gravity_vector(p0, q))
    p = p0.replace(fc1=1.05 * g1, fc2=margin * g2)
    sim = Simulator(pb.state_derivative, p.vector, 0.005, 5, [*q, 0.0, 0.0])
    X = sim.rollout(np.zeros(200))  # 1 s
    moved = np.abs(X[:, :2] - q).max()
    if moves:
        assert moved > 1e-3 and np.abs(X[:, 2]).max() < 1e-9  # only the elbow slips
    else:
        assert moved < 1e-7 and np.abs(X[:, 2:]).max() < 1e-15
