"""Zero dynamics of the throwing Pendubot (Shoji, Sekiguchi & Sampei, section IV).

Checked against the paper's printed numbers and formulas (Table I, eqs. 3-11, 53) and
against independent computations: the zero dynamics rebuilt from the full model as
"the arm with the torque that keeps the elbow still", direct integration with solve_ivp,
finite-difference Jacobians, and the comparison bounds of Theorem 1.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pendubot_gym.analysis import throw as zd
from pendubot_gym.analysis.published import Row
from pendubot_gym.models import pendubot as pb

WITH_BALL = pb.PendubotParams.preset("shoji")
NO_BALL = WITH_BALL.physical.without_ball().to_params()
HALF_PI = math.pi / 2
G = 9.81


def paper_p(mb):
    """p1..p5 from Table I by the paper's eqs. (7)-(11)."""
    m1, m2, l1, l2 = 1.0, 1.5, 0.2, 0.3
    lg1, lg2 = l1 / 2, l2 / 2
    J1, J2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    return (
        J1 + lg1**2 * m1 + l1**2 * (m2 + mb),
        l1 * (lg2 * m2 + l2 * mb),
        J2 + lg2**2 * m2 + l2**2 * mb,
        lg1 * m1 + l1 * (m2 + mb),
        lg2 * m2 + l2 * mb,
    )


def constrained_arm_rhs(params, theta2d):
    """The zero dynamics built from the full model only: the shoulder torque that keeps
    ddq2 = 0 at q2 = theta2d, dq2 = 0 (forward dynamics is affine in the torque)."""

    def rhs(t, s):
        x = np.array([s[0], theta2d, s[1], 0.0])
        a0 = pb.forward_dynamics(params, x, 0.0)
        a1 = pb.forward_dynamics(params, x, 1.0)
        u = -a0[1] / (a1[1] - a0[1])
        return [s[1], float(pb.forward_dynamics(params, x, u)[0])]

    return rhs


# -- the model and the paper's formulas ---------------------------------------------


@pytest.mark.parametrize("params,mb", [(WITH_BALL, 0.05), (NO_BALL, 0.0)])
def test_paper_model_is_ours(params, mb):
    # Eqs. (3)-(5) with (7)-(11) equal the package's mass matrix, Coriolis and gravity
    # terms, with p1 = theta1, p2 = theta3, p3 = theta2, p4 = theta4, p5 = theta5.
    p1, p2, p3, p4, p5 = paper_p(mb)
    assert (p1, p2, p3, p4, p5) == pytest.approx(
        (params.theta1, params.theta3, params.theta2, params.theta4, params.theta5), rel=1e-14
    )
    rng = np.random.default_rng(0)
    for x in rng.uniform(-7, 7, size=(20, 4)):
        t1, t2, d1, d2 = x
        M = [
            [p1 + p3 + 2 * p2 * math.cos(t2), p3 + p2 * math.cos(t2)],
            [p3 + p2 * math.cos(t2), p3],
        ]
        C = [
            [-p2 * d2 * math.sin(t2), -p2 * (d1 + d2) * math.sin(t2)],
            [p2 * d1 * math.sin(t2), 0.0],
        ]
        Gv = [G * p4 * math.cos(t1) + G * p5 * math.cos(t1 + t2), G * p5 * math.cos(t1 + t2)]
        np.testing.assert_allclose(pb.mass_matrix(params, x[:2]), M, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(pb.bias_vector(params, x), np.dot(C, [d1, d2]), atol=1e-12)
        np.testing.assert_allclose(pb.gravity_vector(params, x[:2]), Gv, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("theta2d", [-HALF_PI, -1.57, -0.7, 0.4, 2.5])
def test_coefficients_are_eqs_33_to_35(theta2d):
    p1, p2, p3, p4, p5 = paper_p(0.05)
    assert zd.alpha0(WITH_BALL, theta2d) == pytest.approx(p3 + p2 * math.cos(theta2d), rel=1e-13)
    assert zd.beta0(WITH_BALL, theta2d) == pytest.approx(p2 * math.sin(theta2d), rel=1e-13)
    z = np.linspace(-7, 7, 15)
    np.testing.assert_allclose(
        zd.gamma0(WITH_BALL, theta2d, z), p5 * G * np.cos(z + theta2d), rtol=1e-13, atol=1e-14
    )
    # (44) as a ratio, compared on tan (the branch is checked by the conservation tests).
    a, b = p3 + p2 * math.cos(theta2d), p2 * math.sin(theta2d)
    ratio = (a * math.sin(theta2d) + 2 * b * math.cos(theta2d)) / (
        a * math.cos(theta2d) - 2 * b * math.sin(theta2d)
    )
    assert math.tan(zd.psi(WITH_BALL, theta2d)) == pytest.approx(ratio, rel=1e-10)


@pytest.mark.parametrize("theta2d", [-HALF_PI, -1.0, 1.2])
def test_zero_dynamics_is_the_arm_with_the_elbow_held(theta2d):
    model = zd.zero_dynamics(WITH_BALL, theta2d)
    rhs = constrained_arm_rhs(WITH_BALL, theta2d)
    rng = np.random.default_rng(1)
    for z, dz in rng.uniform([-7, -15], [7, 15], size=(25, 2)):
        assert float(model.acceleration(z, dz)) == pytest.approx(rhs(0, [z, dz])[1], rel=1e-11)


# -- the first integral ---------------------------------------------------------------


def _level_variation(params, theta2d, z0, dz0, t_max, psi_shift=0.0):
    model = zd.zero_dynamics(params, theta2d)
    rhs = constrained_arm_rhs(params, theta2d)

    def too_fast(t, s):
        return 60.0 - abs(s[1])

    too_fast.terminal = True
    sol = solve_ivp(
        rhs, (0, t_max), [z0, dz0], method="DOP853", rtol=1e-12, atol=1e-12, events=too_fast
    )
    z, dz = sol.y
    k = model.k
    U = model.amplitude * np.sin(z + model.psi + psi_shift)
    level = (dz**2 + U) * np.exp(k * z)  # (43), written out
    # Relative to the size of its terms along the way.
    scale = np.max((dz**2 + np.abs(U)) * np.exp(k * z))
    return np.max(np.abs(level - level[0])) / scale, sol


def test_first_integral_conserved_along_the_zero_dynamics():
    rng = np.random.default_rng(2)
    cases = [(-HALF_PI, -0.59, 0.0), (-HALF_PI, -0.40, 0.0)]
    cases += [
        (float(rng.choice([-HALF_PI, -1.0, -2.2, 0.8, 2.0])), *rng.uniform([-6, -9], [6, 9]))
        for _ in range(10)
    ]
    for theta2d, z0, dz0 in cases:
        for params in (WITH_BALL, NO_BALL):
            var, sol = _level_variation(params, theta2d, z0, dz0, 3.0)
            assert var < 1e-8, (theta2d, z0, dz0, var)
            model = zd.zero_dynamics(params, theta2d)
            i0 = float(model.first_integral(z0, dz0))
            np.testing.assert_allclose(
                model.first_integral(sol.y[0], sol.y[1]), i0, rtol=1e-8, atol=1e-8 * abs(i0)
            )


def test_principal_value_of_eq44_is_not_a_first_integral():
    # The printed tan^-1 of (44), taken as the principal value, is psi + pi at
    # theta2d = -pi/2: the sine term changes sign and (43) is no longer conserved.
    a, b = WITH_BALL.theta2, -WITH_BALL.theta3
    principal = math.atan((-a) / (2 * b))
    assert principal == pytest.approx(zd.psi(WITH_BALL, -HALF_PI) + math.pi)
    var, _ = _level_variation(WITH_BALL, -HALF_PI, -0.40, 0.0, 2.0, psi_shift=math.pi)
    assert var > 0.1


def test_first_integral_conserved_along_the_closed_loop_on_the_manifold():
    # The full four-state arm under input-output linearisation with the PD (28)
    # (written here from the model: ddq2 is affine in u), started on y = dy = 0.
    theta2d = -HALF_PI
    model = zd.zero_dynamics(WITH_BALL, theta2d)

    def rhs(t, x):
        a0 = pb.forward_dynamics(WITH_BALL, x, 0.0)
        a1 = pb.forward_dynamics(WITH_BALL, x, 1.0)
        v = -200.0 * (x[1] - theta2d) - 30.0 * x[3]
        u = (v - a0[1]) / (a1[1] - a0[1])
        return np.concatenate([x[2:], pb.forward_dynamics(WITH_BALL, x, u)])

    for z0 in (-0.40, -0.59):
        sol = solve_ivp(
            rhs, (0, 0.35), [z0, theta2d, 0, 0], method="DOP853", rtol=1e-12, atol=1e-12
        )
        i = model.first_integral(sol.y[0], sol.y[2])
        scale = np.max((sol.y[2] ** 2 + model.amplitude) * np.exp(model.k * sol.y[0]))
        assert np.max(np.abs(i - i[0])) / scale < 1e-8
        assert np.max(np.abs(sol.y[1] - theta2d)) < 1e-9


# -- equilibria and representative points ------------------------------------------------


@pytest.mark.parametrize("theta2d", [-HALF_PI, -1.0, 0.9, 2.4])
def test_saddles_and_centres(theta2d):
    model = zd.zero_dynamics(WITH_BALL, theta2d)
    rhs = constrained_arm_rhs(WITH_BALL, theta2d)
    omega = math.sqrt(model.d_gamma / model.alpha)
    for n in (-2, -1, 0, 1, 2):
        for z, kind in ((zd.saddles(theta2d, n), "saddle"), (zd.centres(theta2d, n), "centre")):
            assert abs(rhs(0, [z, 0.0])[1]) < 1e-12 * omega**2
            h = 1e-6
            J = np.array(
                [
                    (np.subtract(rhs(0, [z + h, 0.0]), rhs(0, [z - h, 0.0]))) / (2 * h),
                    (np.subtract(rhs(0, [z, h]), rhs(0, [z, -h]))) / (2 * h),
                ]
            ).T
            ev = np.linalg.eigvals(J)
            if kind == "saddle":  # real, opposite signs: +- omega
                assert np.all(np.abs(ev.imag) < 1e-6)
                np.testing.assert_allclose(np.sort(ev.real), [-omega, omega], rtol=1e-6)
            else:  # purely imaginary: +- i omega
                assert np.all(np.abs(ev.real) < 1e-6)
                np.testing.assert_allclose(np.sort(ev.imag), [-omega, omega], rtol=1e-6)
    # Eqs. (50)-(51) with the paper's theta2d = -pi/2 (ERRATA): pi + 2 n pi and 2 n pi.
    assert zd.saddles(-HALF_PI, np.arange(-1, 2)) == pytest.approx([-math.pi, math.pi, 3 * math.pi])
    assert zd.centres(-HALF_PI, np.arange(-1, 2)) == pytest.approx([-2 * math.pi, 0, 2 * math.pi])


def test_representative_point_eq53():
    z_r = zd.representative_point(NO_BALL, -HALF_PI)
    assert round(z_r, 6) == -0.463978  # eq. (53), ball left out
    z_ball = zd.representative_point(WITH_BALL, -HALF_PI)
    assert z_ball == pytest.approx(-0.476, abs=1e-3)
    assert abs(z_ball - z_r) > 0.01
    # Periodic in n (eq. 53: + 2 n pi), and the default theta2d is the paper's.
    assert zd.representative_point(NO_BALL, -HALF_PI, n=1) == pytest.approx(z_r + 2 * math.pi)
    assert zd.representative_point(NO_BALL) == z_r


@pytest.mark.parametrize("params", [WITH_BALL, NO_BALL])
def test_representative_point_separates_escape_from_oscillation(params):
    # Independent of the first integral: just left of z_r the arm at rest escapes,
    # just right of it it swings back; both next to the separatrix loop.
    z_r = zd.representative_point(params, -HALF_PI)
    model = zd.zero_dynamics(params, -HALF_PI)
    left = model.integrate(z_r - 1e-4, 0.0, 10.0, speed_limit=1e3)
    right = model.integrate(z_r + 1e-4, 0.0, 10.0, speed_limit=1e3)
    assert left.escaped and not right.escaped
    assert right.z.max() < math.pi and right.z.min() >= z_r


def test_printed_eq52_is_not_the_level_condition():
    # ERRATA: (52) as printed (RHS with 1/2, principal-value psi) gives -0.4635, and
    # with the conserving psi -0.463813; the level condition gives -0.463978.
    from scipy.optimize import brentq

    model = zd.zero_dynamics(NO_BALL, -HALF_PI)
    a, b, k = model.alpha, model.beta, model.k
    zs = zd.saddles(-HALF_PI, 0)
    for psi_val, expected in ((model.psi + math.pi, -0.46348), (model.psi, -0.46381)):

        def eq52(z, psi_val=psi_val):
            return math.sin(z + psi_val) * math.exp(k * z) - a * math.exp(k * zs) / (
                2 * math.hypot(a, 2 * b)
            )

        root = brentq(eq52, -0.6, -0.3)
        assert root == pytest.approx(expected, abs=1e-5)
        assert abs(root - zd.representative_point(NO_BALL, -HALF_PI)) > 1e-4


@pytest.mark.parametrize("theta2d", [-HALF_PI, -1.1, -2.3])
def test_mirror_image_for_positive_beta(theta2d):
    # Mirroring the arm about the vertical (z -> pi - z, dz -> -dz, theta2d -> -theta2d)
    # maps the zero dynamics onto itself with beta(0) -> -beta(0) (Remarks 2 and 3).
    for n in (-1, 0, 1):
        assert math.pi - zd.representative_point(WITH_BALL, -theta2d, -n + 1) == pytest.approx(
            zd.representative_point(WITH_BALL, theta2d, n), abs=1e-12
        )
    rng = np.random.default_rng(3)
    for z0, dz0 in rng.uniform([-6, -9], [6, 9], size=(10, 2)):
        a = zd.classify(WITH_BALL, theta2d, z0, dz0)
        b = zd.classify(WITH_BALL, -theta2d, math.pi - z0, -dz0)
        assert a.kind == b.kind and a.direction == -b.direction
        assert a.escape_time == pytest.approx(b.escape_time, rel=1e-8)
        if a.kind == "periodic":
            assert a.period == pytest.approx(b.period, rel=1e-8)


# -- classification -----------------------------------------------------------------------


@pytest.mark.parametrize("theta2d", [-HALF_PI, -1.57])
@pytest.mark.parametrize("params", [WITH_BALL, NO_BALL])
def test_the_papers_two_cases(theta2d, params):
    # Section V: x0 = (-0.59, -1.57, 0, 0) explosive, (-0.40, -1.57, 0, 0) periodic.
    a = zd.classify(params, theta2d, -0.59, 0.0)
    b = zd.classify(params, theta2d, -0.40, 0.0)
    assert a.kind == "explosive" and a.direction == 1 and a.explosive
    assert b.kind == "periodic" and not b.explosive
    assert 0.3 < a.escape_time < 0.5 and 0.9 < b.period < 1.1
    assert not a.above_escape_bound  # Theorem 1 does not cover it; Theorem 2 does
    assert a.escape_speed_bound == pytest.approx(math.sqrt(G / 0.2), rel=1e-3)
    # The escape time against direct integration (the time left above 1e7 rad/s is
    # alpha / (|beta| 1e7) ~ 1e-7 s).
    tr = zd.integrate(params, theta2d, -0.59, 0.0, 2.0, speed_limit=1e7)
    assert tr.escaped and tr.t_escape == pytest.approx(a.escape_time, abs=1e-6)
    tr = zd.integrate(params, theta2d, -0.40, 0.0, b.period)
    assert (tr.z[-1], tr.dz[-1]) == pytest.approx((-0.40, 0.0), abs=1e-7)
    assert tr.z.min() == pytest.approx(b.turning_points[0], abs=1e-7)
    assert tr.z.max() == pytest.approx(b.turning_points[1], abs=1e-3)


def _random_starts(n, seed):
    """(theta2d, z0, dz0, classification) for n starts, none within 1e-3 of a separatrix."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        theta2d = float(rng.choice([-HALF_PI, -HALF_PI, -1.0, -2.2, 1.0, 2.0]))
        model = zd.zero_dynamics(WITH_BALL, theta2d)
        zc = model.centre(0)
        z0, dz0 = rng.uniform(zc - 2 * math.pi, zc + 2 * math.pi), rng.uniform(-10, 10)
        c = model.classify(z0, dz0)
        level = dz0**2 + float(model.potential(z0))
        sep = float(model.relative_level(c.saddle, 0.0, z0))
        if abs(level - sep) < 1e-3 * max(abs(sep), model.amplitude):
            continue
        out.append((theta2d, z0, dz0, c))
    return out


def test_classify_agrees_with_simulation():
    starts = _random_starts(60, seed=4)
    kinds = [c.kind for *_, c in starts]
    assert kinds.count("explosive") >= 15 and kinds.count("periodic") >= 15
    for theta2d, z0, dz0, c in starts:
        model = zd.zero_dynamics(WITH_BALL, theta2d)
        if c.kind == "explosive":
            tr = model.integrate(z0, dz0, c.escape_time + 0.5, speed_limit=1e6)
            assert tr.escaped, (theta2d, z0, dz0)
            assert np.sign(tr.dz[-1]) == c.direction == -np.sign(model.beta)
            # Beyond |dz| = V, ddz ~ -beta dz^2 / alpha: alpha / (|beta| V) s are left.
            tail = model.alpha / (abs(model.beta) * 1e6)
            assert tr.t_escape + tail == pytest.approx(c.escape_time, abs=1e-7, rel=1e-7)
        else:
            tr = model.integrate(z0, dz0, 40.0, speed_limit=1e5, rtol=1e-10, atol=1e-10)
            assert not tr.escaped, (theta2d, z0, dz0)
            lo, hi = c.turning_points
            assert lo - 1e-6 <= tr.z.min() and tr.z.max() <= hi + 1e-6
            assert np.max(np.abs(tr.dz)) < c.escape_speed_bound
            back = model.integrate(z0, dz0, c.period)
            assert (back.z[-1], back.dz[-1]) == pytest.approx((z0, dz0), abs=1e-6)


def test_escape_speed_bound_of_theorem_1():
    rng = np.random.default_rng(5)
    for _ in range(25):
        theta2d = float(rng.choice([-HALF_PI, -1.0, -2.2, 1.0, 2.0]))
        model = zd.zero_dynamics(WITH_BALL, theta2d)
        vs, s = model.escape_speed_bound, model.escape_direction
        assert vs == pytest.approx(math.sqrt(model.d_gamma / abs(model.beta)))
        z0 = rng.uniform(-2 * math.pi, 2 * math.pi)
        dz0 = float(rng.choice([-1, 1])) * vs * rng.uniform(1.001, 3.0)
        c = model.classify(z0, dz0)
        assert c.above_escape_bound and c.kind == "explosive" and c.direction == s
        tr = model.integrate(z0, dz0, c.escape_time + 0.5, speed_limit=1e5)
        assert tr.escaped
        # Once the speed towards the escape is above the bound it stays above and grows.
        toward = s * tr.dz
        above = np.nonzero(toward > vs)[0]
        first = above[0]
        assert np.all(toward[first:] > vs) and np.all(np.diff(toward[first:]) > 0)
        if s * dz0 > vs:  # the comparison bounds of the proof hold for the escape time
            lo, hi = c.escape_time_bounds
            assert lo <= c.escape_time <= hi and lo <= tr.t_escape <= hi
        else:
            assert all(math.isnan(b) for b in c.escape_time_bounds)


def test_periodic_states_are_slower_than_the_escape_speed():
    # Theorem 1 read backwards: the largest speed in the separatrix loop is below
    # sqrt(D_gamma / -beta(0)), and the bound is close (6.6 against 7.0 rad/s).
    model = zd.zero_dynamics(WITH_BALL, -HALF_PI)
    z = np.linspace(zd.representative_point(WITH_BALL), math.pi, 20001)
    top = math.sqrt(np.max(model.speed_on_level(z, math.pi, 0.0)))
    assert 0.9 * model.escape_speed_bound < top < model.escape_speed_bound
    assert zd.classify(WITH_BALL, -HALF_PI, 1.1, 0.99 * top).kind == "periodic"
    assert zd.classify(WITH_BALL, -HALF_PI, 1.1, 1.01 * top).kind == "explosive"


def test_edge_cases():
    model = zd.zero_dynamics(WITH_BALL, -HALF_PI)
    c = model.classify(0.0, 0.0)  # the centre: at rest, the small-oscillation period
    assert c.kind == "periodic" and c.period == pytest.approx(
        2 * math.pi / math.sqrt(model.d_gamma / model.alpha)
    )
    c = model.classify(math.pi, 0.0)  # the saddle: an equilibrium, on the separatrix
    assert c.kind == "periodic" and c.on_separatrix and c.period == math.inf
    # Next to it: falling off to the right escapes (in ln(1/eps) / omega, roughly), to the
    # left it swings round the loop; against direct integration.
    for eps in (1e-3, 1e-6):
        right, left = model.classify(math.pi + eps, 0.0), model.classify(math.pi - eps, 0.0)
        assert right.kind == "explosive" and left.kind == "periodic"
        tr = model.integrate(math.pi + eps, 0.0, right.escape_time + 1.0, speed_limit=1e6)
        tail = model.alpha / (abs(model.beta) * 1e6)
        assert tr.t_escape + tail == pytest.approx(right.escape_time, rel=1e-7)

        # Half a period: from the start (a turning point) to the far one, where dz = 0 again.
        def stops(t, s):
            return s[1]

        stops.terminal, stops.direction = True, 1.0
        sol = solve_ivp(
            model.rhs,
            (0, left.period),
            [math.pi - eps, 0.0],
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            events=stops,
        )
        assert sol.t_events[0][0] == pytest.approx(0.5 * left.period, rel=1e-7)
        assert sol.y[0, -1] == pytest.approx(left.turning_points[0], abs=1e-7)
    # Within rounding of the separatrix: bounded, with an infinite period.
    for z0 in (math.pi - 1e-12, zd.representative_point(WITH_BALL)):
        c = model.classify(z0, 0.0)
        assert c.on_separatrix and c.kind == "periodic" and c.period == math.inf
    # beta(0) = 0 (theta2d = 0): a pendulum; fast starts rotate, none explode.
    pend = zd.zero_dynamics(WITH_BALL, 0.0)
    assert pend.beta == 0 and pend.escape_speed_bound == math.inf
    assert pend.classify(0.0, 20.0).kind == "rotating"
    assert pend.classify(-HALF_PI, 1.0).kind == "periodic"


def test_bad_inputs_raise():
    with pytest.raises(ValueError):
        zd.classify(WITH_BALL, -HALF_PI, math.nan, 0.0)
    with pytest.raises(ValueError):
        zd.classify(WITH_BALL, -HALF_PI, 0.0, math.inf)
    with pytest.raises(ValueError):
        zd.classify(WITH_BALL, math.nan, 0.0, 0.0)
    with pytest.raises(ValueError):
        zd.classify(WITH_BALL, -HALF_PI, "0.1", 0.0)
    with pytest.raises(ValueError):
        zd.classify(3.0, -HALF_PI, 0.0, 0.0)
    with pytest.raises(ValueError):
        zd.representative_point("no_such_preset", -HALF_PI)
    with pytest.raises(ValueError):
        zd.representative_point(WITH_BALL, -HALF_PI, n=0.5)
    with pytest.raises(ValueError):
        zd.representative_point(WITH_BALL, -HALF_PI, n=True)
    with pytest.raises(ValueError):
        zd.representative_point(WITH_BALL, 0.0)  # beta(0) = 0: none
    with pytest.raises(ValueError):
        zd.zero_dynamics(NO_BALL, math.pi)  # alpha(0) = 0: Lemma 1 fails
    with pytest.raises(ValueError):
        zd.saddles(-HALF_PI, 0.5)
    with pytest.raises(ValueError):
        zd.integrate(WITH_BALL, -HALF_PI, 0.0, 0.0, -1.0)
    with pytest.raises(ValueError):
        zd.escape_time_bounds(WITH_BALL, -HALF_PI, math.nan)
    with pytest.raises(ValueError):
        zd.closed_loop_poles(WITH_BALL, -HALF_PI, x=[0.0, 1.0])


# -- reproduce rows and the command ------------------------------------------------------


def test_reproduce_rows():
    rows = zd.zero_dynamics_rows()
    assert all(isinstance(r, Row) for r in rows) and all(r.ok for r in rows)
    assert [r.published for r in rows] == [-0.463978, 1.0, 0.0, -10.0, -20.0]
    # The poles of the closed loop against the characteristic polynomial of (29).
    np.testing.assert_allclose(
        [r.ours for r in rows[3:]], np.sort(np.roots([1.0, 30.0, 200.0]).real)[::-1], atol=1e-7
    )


def test_phase_portrait_command(tmp_path, capsys):
    from pendubot_gym.lab.throw_portrait import main, parse_angle

    assert parse_angle("-pi/2") == -HALF_PI and parse_angle("3pi/4") == 0.75 * math.pi
    assert parse_angle("0.5*pi") == HALF_PI and parse_angle("-1.2") == -1.2
    out = tmp_path / "figs" / "portrait.png"
    assert main(["--out", str(out), "--theta2d=-pi/2", "--without-ball"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    assert f"wrote {out}" in text and "-0.463978" in text
    assert "start (-0.5900, 0.0000): explosive" in text
    assert "start (-0.4000, 0.0000): periodic" in text
    assert not [p for p in out.parent.iterdir() if p.name != "portrait.png"]  # no temp left
    with pytest.raises(SystemExit):
        main(["--out", str(out), "--theta2d", "nonsense"])
    with pytest.raises(SystemExit):
        main(["--out", str(out), "--zmin", "1", "--zmax", "0"])
