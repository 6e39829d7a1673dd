"""The analytic model against an independent rigid-body model built in pymunk.

pymunk (Chipmunk2D) knows nothing of our equations: it gets bodies with mass,
centre of mass and inertia, pin joints and gravity, and its constraint solver
finds the accelerations. One small step from a given state measures them.
"""

import math

import numpy as np
import pymunk
import pytest

from pendubot_gym.models import pendubot as pb

DT = 1e-6


def pymunk_accelerations(phys: pb.PhysicalParams, x, tau: float) -> np.ndarray:
    """(ddq1, ddq2) of the arm described by ``phys`` (with ball) at state x under torque tau."""
    q1, q2, dq1, dq2 = x
    space = pymunk.Space()
    space.gravity = (0.0, -phys.g)
    space.iterations = 200
    e1 = np.array([math.cos(q1), math.sin(q1)])
    n1 = np.array([-math.sin(q1), math.cos(q1)])
    e12 = np.array([math.cos(q1 + q2), math.sin(q1 + q2)])
    n12 = np.array([-math.sin(q1 + q2), math.cos(q1 + q2)])
    w2 = dq1 + dq2

    link1 = pymunk.Body(phys.m1, phys.I1)
    link1.position = tuple(phys.lc1 * e1)
    link1.angle = q1
    link1.velocity = tuple(dq1 * phys.lc1 * n1)
    link1.angular_velocity = dq1

    elbow = phys.l1 * e1
    v_elbow = dq1 * phys.l1 * n1
    link2 = pymunk.Body(phys.m2, phys.I2)
    link2.position = tuple(elbow + phys.lc2 * e12)
    link2.angle = q1 + q2
    link2.velocity = tuple(v_elbow + w2 * phys.lc2 * n12)
    link2.angular_velocity = w2
    bodies = [link1, link2]
    joints = [
        pymunk.PivotJoint(space.static_body, link1, (0.0, 0.0), (-phys.lc1, 0.0)),
        pymunk.PivotJoint(link1, link2, (phys.l1 - phys.lc1, 0.0), (-phys.lc2, 0.0)),
    ]
    if phys.mb > 0:
        ball = pymunk.Body(phys.mb, 1e-9)  # a point mass on a frictionless pin
        ball.position = tuple(elbow + phys.l2 * e12)
        ball.velocity = tuple(v_elbow + w2 * phys.l2 * n12)
        ball.angular_velocity = w2
        bodies.append(ball)
        joints.append(pymunk.PivotJoint(link2, ball, (phys.l2 - phys.lc2, 0.0), (0.0, 0.0)))
    space.add(*bodies, *joints)
    link1.torque = tau
    space.step(DT)
    a1 = (link1.angular_velocity - dq1) / DT
    a12 = (link2.angular_velocity - w2) / DT
    return np.array([a1, a12 - a1])


@pytest.mark.parametrize("preset", ["shoji", "realaigym"])
def test_accelerations_match_pymunk(preset):
    params = pb.PendubotParams.preset(preset)
    phys = params.physical
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(100):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.normal(0.0, 3.0, 2)])
        tau = rng.uniform(-params.torque_limit, params.torque_limit)
        ours = pb.forward_dynamics(params, x, tau)
        ref = pymunk_accelerations(phys, x, tau)
        rel = np.linalg.norm(ours - ref) / np.linalg.norm(ref)
        worst = max(worst, rel)
    assert worst < 1e-3, worst


def test_ball_changes_the_dynamics_as_pymunk_says():
    # Without the ball the pymunk arm and ours must differ from the with-ball ones
    # in the same way: the ball's mass is not a no-op in either model.
    params = pb.PendubotParams.preset("shoji")
    light = params.physical.without_ball().to_params()
    x = np.array([0.3, -1.0, 2.0, -1.0])
    ours = pb.forward_dynamics(params, x, 5.0) - pb.forward_dynamics(light, x, 5.0)
    ref = pymunk_accelerations(params.physical, x, 5.0) - pymunk_accelerations(
        params.physical.without_ball(), x, 5.0
    )
    assert np.linalg.norm(ours) > 0.1
    np.testing.assert_allclose(ours, ref, rtol=1e-2, atol=1e-3)
