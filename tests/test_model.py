"""Pendubot model: parameters, kinematics, linearisation, against independent computations."""

import math

import numpy as np
import pytest

from pendubot_gym.models import pendubot as pb

P = pb.PendubotParams.preset


def test_presets_exist_and_have_limits():
    assert set(pb.PRESETS) >= {"block_spong", "block_spong_inch", "shoji", "realaigym"}
    assert P("block_spong").torque_limit == 10.0
    assert P("shoji").torque_limit == 20.0
    assert P("realaigym").torque_limit == 6.0


def test_realaigym_inertias_about_joints():
    # The benchmark gives I about the joints: theta1 = I1_joint + m2 l1^2, theta2 = I2_joint.
    p = P("realaigym")
    # (The preset carries the leaderboard's full-precision values; these are the design card's.)
    assert p.theta1 == pytest.approx(0.031887 + 0.6256 * 0.2**2, rel=1e-4)
    assert p.theta2 == pytest.approx(0.050870, rel=1e-4)
    assert p.theta4 * p.g == pytest.approx((0.5235 * 0.2 + 0.6256 * 0.2) * 9.81, rel=1e-4)


def test_block_spong_metre_and_inch_sets_agree_in_volts():
    m, i = P("block_spong"), P("block_spong_inch")
    # theta4 g (volts of holding torque) is the same up to 386 in/s^2 = 9.804 m/s^2.
    assert m.theta4 * m.g == pytest.approx(i.theta4 * i.g, rel=2e-3)
    assert m.theta4 == pytest.approx(i.theta4 / 0.0254, rel=2e-3)


@pytest.mark.parametrize(
    "field,value",
    [
        ("m1", 0.0),
        ("m2", -1.0),
        ("l1", 0.0),
        ("l2", -0.3),
        ("I1", 0.0),
        ("I2", -1e-3),
        ("lc1", 0.5),
        ("lc2", 0.31),
        ("mb", -0.1),
        ("b1", -1.0),
        ("m1", math.nan),
    ],
)
def test_invalid_physical_parameters_name_the_field(field, value):
    kw = dict(m1=1.0, m2=1.5, l1=0.2, l2=0.3, lc1=0.1, lc2=0.15, I1=0.01, I2=0.01)
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        pb.PhysicalParams(**kw)


@pytest.mark.parametrize(
    "field,value",
    [
        ("theta1", 0.0),
        ("theta2", -0.1),
        ("theta4", 0.0),
        ("theta5", math.inf),
        ("l1", 0.0),
        ("theta3", 0.05),
        ("torque_limit", 0.0),
        ("g", -9.81),
    ],
)
def test_invalid_five_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        P("block_spong").replace(**{field: value})


def test_unknown_preset_and_field():
    with pytest.raises(ValueError, match="unknown Pendubot preset"):
        P("nope")
    with pytest.raises(ValueError, match="unknown Pendubot parameter"):
        P("shoji").replace(mass=1.0)
    with pytest.raises(ValueError, match="physical"):
        P("block_spong").replace(m1=1.0)


def test_ball_adds_a_point_mass_at_the_tip():
    # The energy with the ball equals the energy without it plus that of a point
    # mass mb moving with the tip (tip velocity by finite differences of the tip position).
    p = P("shoji")
    light = p.physical.without_ball().to_params()
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-3, 3, (20, 2)), rng.normal(0, 2, (20, 2))], axis=1)
    h = 1e-6
    v_tip = (
        pb.tip_position(p, x[:, :2] + h * x[:, 2:]) - pb.tip_position(p, x[:, :2] - h * x[:, 2:])
    ) / (2 * h)
    y_tip = pb.tip_position(p, x[:, :2])[:, 1]
    mb = p.physical.mb
    expected = pb.total_energy(light, x) + 0.5 * mb * (v_tip**2).sum(-1) + mb * p.g * y_tip
    np.testing.assert_allclose(pb.total_energy(p, x), expected, rtol=1e-8, atol=1e-9)


def test_physical_replace_recomputes_thetas():
    p = P("shoji")
    heavier = p.replace(m2=2.0)
    assert heavier.theta5 == pytest.approx(2.0 * 0.15 + 0.05 * 0.3)
    assert heavier.physical.m2 == 2.0


def test_tip_velocity_is_the_derivative_of_tip_position():
    p = P("block_spong")
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-3, 3, (10, 2)), rng.normal(0, 3, (10, 2))], axis=1)
    h = 1e-6
    fd = (
        pb.tip_position(p, x[:, :2] + h * x[:, 2:]) - pb.tip_position(p, x[:, :2] - h * x[:, 2:])
    ) / (2 * h)
    np.testing.assert_allclose(pb.tip_velocity(p, x), fd, atol=1e-7)


def test_kinematics_of_known_poses():
    p = P("block_spong")
    np.testing.assert_allclose(pb.tip_position(p, [np.pi / 2, 0.0]), [0, p.l1 + p.l2], atol=1e-12)
    np.testing.assert_allclose(
        pb.tip_position(p, [-np.pi / 2, np.pi]), [0, -p.l1 + p.l2], atol=1e-12
    )
    np.testing.assert_allclose(pb.elbow_position(p, [0.0, 1.0]), [p.l1, 0], atol=1e-12)


def test_mass_matrix_symmetric_positive_definite_and_batched():
    p = P("realaigym")
    q = np.random.default_rng(3).uniform(-4, 4, (7, 3, 2))
    D = pb.mass_matrix(p, q)
    assert D.shape == (7, 3, 2, 2)
    np.testing.assert_array_equal(D, np.swapaxes(D, -1, -2))
    assert np.all(np.linalg.eigvalsh(D) > 0)
    assert pb.forward_dynamics(p, np.zeros((5, 4)), np.zeros(5)).shape == (5, 2)


def test_equations_of_motion_from_the_lagrangian():
    # D ddq + C dq + G = (tau, 0): C dq and G checked against derivatives of the
    # Lagrangian L = T - V by finite differences (Euler-Lagrange, independent of eq. 3).
    p = P("block_spong")
    rng = np.random.default_rng(4)
    h = 1e-5
    for _ in range(10):
        x = np.concatenate([rng.uniform(-3, 3, 2), rng.normal(0, 2, 2)])
        tau = rng.uniform(-5, 5)
        ddq = pb.forward_dynamics(p, x, tau)
        q, dq = x[:2], x[2:]

        def T(q_, dq_):
            return pb.kinetic_energy(p, np.concatenate([q_, dq_]))

        def dT_ddq(q_, dq_):
            return np.array(
                [(T(q_, dq_ + h * e) - T(q_, dq_ - h * e)) / (2 * h) for e in np.eye(2)]
            )

        # d/dt dT/d(dq) along the motion, by a central difference in time.
        ddt = (dT_ddq(q + h * dq, dq + h * ddq) - dT_ddq(q - h * dq, dq - h * ddq)) / (2 * h)
        dT_dq = np.array([(T(q + h * e, dq) - T(q - h * e, dq)) / (2 * h) for e in np.eye(2)])
        dV_dq = np.array(
            [
                (pb.potential_energy(p, q + h * e) - pb.potential_energy(p, q - h * e)) / (2 * h)
                for e in np.eye(2)
            ]
        )
        np.testing.assert_allclose(ddt - dT_dq + dV_dq, [tau, 0.0], atol=1e-4)


@pytest.mark.parametrize("preset", ["block_spong", "shoji", "realaigym"])
@pytest.mark.parametrize("q1", [np.pi / 2, -np.pi / 2, 0.4, -2.5, 3.0])
def test_equilibria_and_linearisation_by_finite_differences(preset, q1):
    p = P(preset).replace(b1=0.01, b2=0.002)
    x_eq, u_eq = pb.equilibrium(p, q1)
    assert abs(pb.wrap_angle(x_eq[0] + x_eq[1] - np.pi / 2)) < 1e-12  # link 2 vertical up
    assert u_eq == pytest.approx(p.theta4 * p.g * math.cos(q1))
    np.testing.assert_allclose(pb.dynamics(p, x_eq, u_eq), 0.0, atol=1e-12)
    A, B = pb.linearize(p, x_eq, u_eq)
    h = 1e-6
    A_fd = np.column_stack(
        [
            (pb.dynamics(p, x_eq + h * e, u_eq) - pb.dynamics(p, x_eq - h * e, u_eq)) / (2 * h)
            for e in np.eye(4)
        ]
    )
    B_fd = (pb.dynamics(p, x_eq, u_eq + h) - pb.dynamics(p, x_eq, u_eq - h)) / (2 * h)
    scale = max(1.0, np.abs(A).max())
    np.testing.assert_allclose(A, A_fd, atol=1e-8 * scale)
    np.testing.assert_allclose(B[:, 0], B_fd, atol=1e-8 * max(1.0, np.abs(B).max()))


def test_linearize_rejects_a_non_equilibrium():
    with pytest.raises(ValueError, match="not an equilibrium"):
        pb.linearize(P("block_spong"), [0.3, 0.0, 0.0, 0.0])


def test_wrap_angle_range():
    a = pb.wrap_angle(np.linspace(-20, 20, 1001))
    assert a.min() >= -np.pi and a.max() < np.pi
