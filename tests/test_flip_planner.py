"""The IV-D flip planner of Grizzle, Moog & Chevallereau (pendubot_gym.control.flip).

Checked against the paper's printed flight times, against quantities computed here
from the chain model (chains.p1 by quadrature, chains.d00, chains.momentum,
chains.forward_dynamics), against finite differences, against (62)/(63), and by
flying the plans in simulation (scipy DOP853 on chains.dynamics).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pendubot_gym.control import flip
from pendubot_gym.models import chains as ch
from pendubot_gym.models import flight

P = ch.PRESETS["flip_two_link"]
CASES = {"D5": False, "D6": True}  # through_singularity
TARGET_Q = np.array([-0.5, -np.pi / 4])


def independent_liftoff(q0, q1, dq0, dq1):
    """m0 on the ground at the origin and at rest, from the kinematics (as in
    tests/test_chain_models.py)."""
    q = np.array([q0, q1, 0.0, 0.0])
    q[2:] = -ch.positions(P, q)[0]
    x = np.concatenate([q, [dq0, dq1, 0.0, 0.0]])
    x[6:] = -ch.jacobians(P, q)[0][:, :2] @ x[4:6]
    return x


@pytest.fixture(scope="module")
def plans():
    out = {}
    for case, sing in CASES.items():
        x0 = independent_liftoff(*flight.LIFTOFF[case])
        out[case] = flip.plan_flip(P, x0, through_singularity=sing)
    return out


def d1(f, t, h):
    """Fourth-order central first derivative."""
    return (f(t - 2 * h) - 8 * f(t - h) + 8 * f(t + h) - f(t + 2 * h)) / (12 * h)


def d2(f, t, h):
    return (-f(t - 2 * h) + 16 * f(t - h) - 30 * f(t) + 16 * f(t + h) - f(t + 2 * h)) / (12 * h * h)


def d3(f, t, h):
    return (
        f(t - 3 * h)
        - 8 * f(t - 2 * h)
        + 13 * f(t - h)
        - 13 * f(t + h)
        + 8 * f(t + 2 * h)
        - f(t + 3 * h)
    ) / (8 * h**3)


def fly(control, x0, t0, t1, window=None, touchdown=False, rtol=1e-11, atol=1e-12):
    """Integrate chains.dynamics with ``u = control(t, x)`` from t0 to t1 (DOP853).

    The run is split at the edges of ``window`` (a, b) (the tracker switches law there)
    with ``max_step = 1e-3`` inside. With ``touchdown`` it stops when m2 reaches the
    ground (after 0.05 s). Returns (t_end, x_end, ts, xs).
    """

    def f(t, x):
        return ch.dynamics(P, x, control(t, x))

    def ground(t, x):
        return ch.positions(P, x)[2, 1] if t > 0.05 else 1.0

    ground.terminal, ground.direction = True, -1
    cuts = [t0, t1]
    if window is not None:
        cuts += [c for c in window if t0 < c < t1]
    cuts = sorted(cuts)
    x, ts, xs = np.array(x0, dtype=float), [], []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        inside = window is not None and window[0] <= a and b <= window[1]
        sol = solve_ivp(
            f,
            (a, b),
            x,
            method="DOP853",
            rtol=rtol,
            atol=atol,
            max_step=1e-3 if inside else np.inf,
            events=ground if touchdown else None,
        )
        assert sol.success, sol.message
        ts.append(sol.t)
        xs.append(sol.y.T)
        x = sol.y[:, -1]
        if touchdown and sol.status == 1:
            break
    return float(ts[-1][-1]), x, np.concatenate(ts), np.concatenate(xs)


def window_of(tracker):
    plan = tracker.plan
    if plan.ts is None:
        return None
    return (plan.ts - tracker.singular_margin, plan.ts + tracker.singular_margin)


def landing_error(x):
    """(|q0 - q0T|, |q1 - q1T|, |dq1|) at touchdown."""
    return np.abs(np.r_[x[:2] - TARGET_Q, x[5]])


# --- 1. flight time -------------------------------------------------------------


@pytest.mark.parametrize("case, T_paper", [("D5", 0.5173), ("D6", 0.7062)])
def test_flight_time_reproduces_the_paper(case, T_paper):
    x = flight.liftoff_state(P, *flight.LIFTOFF[case])
    np.testing.assert_allclose(x, independent_liftoff(*flight.LIFTOFF[case]), atol=1e-14)
    np.testing.assert_allclose(ch.velocities(P, x)[0], 0.0, atol=1e-14)
    np.testing.assert_allclose(ch.positions(P, x)[0], 0.0, atol=1e-14)
    T = flight.flight_time(P, x, TARGET_Q)
    assert round(T, 4) == T_paper, T
    # At T the ballistic centre of mass puts m2 (target configuration) on the ground.
    yc = x[3] + x[7] * T - 0.5 * P.g * T * T
    q = np.array([*TARGET_Q, x[2] + x[6] * T, yc])
    assert abs(ch.positions(P, q)[2, 1]) < 1e-12
    assert T > -x[7] / -P.g  # the later root (after the apex)


# --- 2. boundary conditions and the band of D.4 ---------------------------------


@pytest.mark.parametrize("case", list(CASES))
def test_plan_meets_its_boundary_conditions(plans, case):
    plan = plans[case]
    x0 = independent_liftoff(*flight.LIFTOFF[case])
    sigma = float(ch.momentum(P, x0))
    assert sigma < 0 and plan.sigma == pytest.approx(sigma, rel=1e-14)
    assert len(plan.coefficients) == (8 if CASES[case] else 6)
    # Lift-off: p1 by quadrature (12), dp1 = sigma / d00 (55), ddp1 = 0 (dq1 = 0 in (56)).
    p1_0 = float(ch.p1(P, x0[:4]))
    d00_0 = float(ch.d00(P, x0[:4]))
    # Touchdown: dq0 from the conserved sigma with dq1 = 0.
    qT = np.array([*TARGET_Q, 0.0, 0.0])
    d00_T = float(ch.d00(P, qT))
    xT = np.concatenate([qT, [sigma / d00_T, 0.0, 0.0, 0.0]])
    assert float(ch.momentum(P, xT)) == pytest.approx(sigma, rel=1e-14)
    expected0 = (p1_0, sigma / d00_0, 0.0)
    expectedT = (float(ch.p1(P, qT)), sigma / d00_T, 0.0)
    # ... and the same from the closed form and (55)-(56) of the model.
    np.testing.assert_allclose(
        expected0, (ch.p1_closed_form(P, x0[:4]), *ch.p1_derivatives(P, x0)), atol=1e-12
    )
    np.testing.assert_allclose(
        expectedT, (ch.p1_closed_form(P, qT), *ch.p1_derivatives(P, xT)), atol=1e-12
    )
    np.testing.assert_allclose(plan.reference(0.0)[:3], expected0, atol=1e-11)
    np.testing.assert_allclose(plan.reference(plan.T)[:3], expectedT, atol=1e-10)
    # The band of (60): sigma / d00 between the unfolded (q1 = 0) and folded (pi) shapes.
    top = sigma / float(ch.d00(P, np.zeros(4)))
    bottom = sigma / float(ch.d00(P, [0.0, np.pi, 0.0, 0.0]))
    np.testing.assert_allclose(plan.band(), (bottom, top), rtol=1e-14)
    t = np.linspace(0.0, plan.T, 5001)
    dp1 = plan.reference(t)[1]
    assert np.all(dp1 >= bottom) and np.all(dp1 <= top + 1e-12)
    if CASES[case]:
        assert plan.ts == pytest.approx(plan.T / 2, rel=1e-15)
        _, dp1s, ddp1s, _ = plan.reference(plan.ts)
        assert dp1s == pytest.approx(top, rel=1e-12)
        assert abs(ddp1s) < 1e-10
        assert dp1[np.abs(t - plan.ts) > 1e-3].max() < top - 1e-7  # touches only at ts
    else:
        assert plan.ts is None
        assert dp1.max() < top - 1e-3


# --- 3. the planned shape (60)-(63) ---------------------------------------------


@pytest.mark.parametrize("case", list(CASES))
def test_shape_reference_inverts_55_and_is_smooth(plans, case):
    plan = plans[case]
    x0 = independent_liftoff(*flight.LIFTOFF[case])
    t = np.linspace(0.0, plan.T, 801)
    if plan.ts is not None:
        t = np.sort(np.r_[t, plan.ts, plan.ts + 1e-7, plan.ts - 1e-5])
    q1, dq1, ddq1 = plan.shape_reference(t)
    _, dp1, ddp1, _ = plan.reference(t)
    assert np.all(np.isfinite(q1) & np.isfinite(dq1) & np.isfinite(ddq1))
    # (55): d00(q1_ref) = sigma / dp1_ref.
    q = np.zeros((t.size, 4))
    q[:, 1] = q1
    np.testing.assert_allclose(ch.d00(P, q), plan.sigma / dp1, rtol=0, atol=1e-10)
    # Ends: the lift-off and the target shapes, at rest.
    np.testing.assert_allclose(plan.shape_reference(0.0)[:2], (x0[1], 0.0), atol=1e-9)
    np.testing.assert_allclose(plan.shape_reference(plan.T)[:2], (TARGET_Q[1], 0.0), atol=1e-9)
    # Derivatives against finite differences of the planned shape.
    checks = [0.03 * plan.T, 0.3 * plan.T, 0.77 * plan.T]
    if plan.ts is not None:
        checks += [plan.ts - 1e-3, plan.ts, plan.ts + 1e-4]
    for tc in checks:
        q1c, dq1c, ddq1c = plan.shape_reference(tc)
        h = 1e-4
        assert dq1c == pytest.approx(d1(lambda s: plan.shape_reference(s)[0], tc, h), abs=1e-8)
        assert ddq1c == pytest.approx(d1(lambda s: plan.shape_reference(s)[1], tc, h), abs=1e-8)
    a = ch.lemma2_coefficients(P, np.zeros(4))
    a00, a01 = float(a["a00"]), float(a["a01"])
    d00 = a00 + a01 * np.cos(q1)
    far = np.abs(np.sin(q1)) > 0.1
    # (62) where it is defined.
    dq1_62 = ddp1[far] * d00[far] ** 2 / (plan.sigma * a01 * np.sin(q1[far]))
    np.testing.assert_allclose(dq1[far], dq1_62, rtol=1e-9, atol=1e-9)
    # The planned state has p1 (41) = p1_ref: q0 from (61) is right.
    for tc in checks:
        xr, _ = plan.body_reference(tc)
        assert float(ch.p1(P, xr[:4])) == pytest.approx(plan.reference(tc)[0], abs=1e-11)
        assert float(ch.momentum(P, xr)) == pytest.approx(plan.sigma, rel=1e-12)
    if plan.ts is None:
        assert np.all(q1 < 0)  # one configuration class
    else:
        q1s, dq1s, _ = plan.shape_reference(plan.ts)
        assert abs(q1s) < 1e-12
        assert np.all(q1[t < plan.ts] > 0) and np.all(q1[t > plan.ts] < 0)
        # (63) at q1 = 0: dq1^2 = dddp1 d00^3 / (sigma a01 (2 a01 + a00 - a01)).
        dddp1s = plan.reference(plan.ts)[3]
        expected = dddp1s * (a00 + a01) ** 3 / (plan.sigma * a01 * (a01 + a00))
        assert dq1s**2 == pytest.approx(expected, rel=1e-9)
        assert dq1s < 0  # q1 goes from + to -


# --- 4. the terms of (57)-(58) along a trajectory -------------------------------


def test_57_58_against_finite_differences_of_p1():
    x0 = flight.liftoff_state(P, *flight.LIFTOFF["D6"])
    tracker = flip.FlipTracker(flip.plan_flip(P, x0, through_singularity=True))

    def u(t):
        return 3.0 * np.sin(7.0 * t) + 1.0  # an arbitrary torque (N m)

    sol = solve_ivp(
        lambda t, x: ch.dynamics(P, x, u(t)),
        (0.0, 0.45),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-13,
        dense_output=True,
    )

    def p1(t):
        return float(ch.p1(P, sol.sol(t)[:4]))  # by quadrature, independent of (41)

    h = 3e-3
    for t in (0.05, 0.15, 0.25, 0.35, 0.4):
        x = sol.sol(t)
        p1_, dp1, ddp1, n, m11 = tracker._output_terms(x)
        ddq1 = ch.forward_dynamics(P, x, u(t))[1]
        assert p1_ == pytest.approx(p1(t), abs=1e-12)
        assert dp1 == pytest.approx(d1(p1, t, h), abs=1e-7)
        assert ddp1 == pytest.approx(d2(p1, t, h), abs=1e-6)
        assert n + m11 * ddq1 == pytest.approx(d3(p1, t, h), abs=3e-5)
        # The linearising input really has relative degree three: M11 != 0 here.
        assert abs(m11) > 0.1


# --- 5. the Spong normal form (75) ----------------------------------------------


def test_spong_torque_gives_the_commanded_shape_acceleration():
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = np.concatenate([rng.uniform(-np.pi, np.pi, 4), rng.normal(0.0, 3.0, 4)])
        v = float(rng.normal(0.0, 20.0))
        u = flip.spong_torque(P, x, v)
        ddq = ch.forward_dynamics(P, x, u)
        assert ddq[1] == pytest.approx(v, abs=1e-10)
        np.testing.assert_allclose(ddq[2:], [0.0, -P.g], atol=1e-12)  # ballistic COM
        # sigma is conserved whatever the torque: d00 ddq0 + d01 ddq1 + F0 = 0.
        D = ch.mass_matrix(P, x[:4])
        F0 = ch.bias_vector(P, x)[0]
        assert D[0, 0] * ddq[0] + D[0, 1] * ddq[1] + F0 == pytest.approx(0.0, abs=1e-10)


# --- 6. the nominal flights -----------------------------------------------------


@pytest.fixture(scope="module")
def closed_loop_flights(plans):
    out = {}
    for case, plan in plans.items():
        tracker = flip.FlipTracker(plan)
        out[case] = (tracker, *fly(tracker.torque, plan.x_liftoff, 0.0, plan.T, window_of(tracker)))
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_closed_loop_lands_on_the_target(closed_loop_flights, case):
    tracker, t_end, x, ts, xs = closed_loop_flights[case]
    plan = tracker.plan
    assert t_end == plan.T
    err = landing_error(x)
    assert np.all(err < 1e-6), err
    assert abs(ch.positions(P, x)[2, 1]) < 1e-6  # m2 on the ground at T
    # sigma (the angular momentum about the centre of mass) stays constant.
    np.testing.assert_allclose(ch.momentum(P, xs), plan.sigma, rtol=0, atol=1e-9)
    # On the nominal model the feedback reduces to the feed-forward torque.
    for k in np.linspace(0, len(ts) - 1, 15).astype(int):
        assert tracker.torque(ts[k], xs[k]) == pytest.approx(
            tracker.open_loop_torque(ts[k]), abs=1e-5
        )
    if plan.ts is not None:
        assert xs[:, 1].max() > 0.5 and xs[:, 1].min() < -0.5  # q1 changes sign
        assert np.all(xs[ts < plan.ts - 1e-3, 1] > 0) and np.all(xs[ts > plan.ts + 1e-3, 1] < 0)
    else:
        assert np.all(xs[:, 1] < 0)


def test_open_loop_torque_flies_the_d5_plan_on_the_nominal_model(plans):
    plan = plans["D5"]
    tracker = flip.FlipTracker(plan)
    _, x, _, _ = fly(lambda t, x: tracker.open_loop_torque(t), plan.x_liftoff, 0.0, plan.T)
    assert np.all(landing_error(x) < 1e-4), landing_error(x)
    assert abs(ch.positions(P, x)[2, 1]) < 1e-4


# --- 7. perturbed lift-off and a mid-flight disturbance -------------------------


def test_replanning_and_feedback_correct_a_perturbed_flight(plans):
    q0, q1, dq0, dq1 = flight.LIFTOFF["D5"]
    nominal = flip.FlipTracker(plans["D5"])
    x_pert = flight.liftoff_state(P, q0, q1 + 0.05, dq0 + 0.3, dq1)
    assert np.all(np.abs(ch.velocities(P, x_pert)[0]) < 1e-14)
    # The nominal feed-forward from the perturbed lift-off misses.
    _, x, _, _ = fly(
        lambda t, x: nominal.open_loop_torque(t), x_pert, 0.0, 2 * nominal.plan.T, touchdown=True
    )
    assert landing_error(x)[:2].max() > 0.05, landing_error(x)
    # Re-planned from the measured lift-off and tracked: lands, at the new T.
    replanned = flip.FlipTracker(flip.plan_flip(P, x_pert))
    T = replanned.plan.T
    assert abs(T - nominal.plan.T) > 0.01
    t_end, x, _, _ = fly(replanned.torque, x_pert, 0.0, 2 * T, touchdown=True)
    assert t_end == pytest.approx(T, abs=1e-6)
    assert landing_error(x)[:2].max() < 0.01, landing_error(x)
    # A momentum-conserving kick of the shape at 0.2 s (an internal impulse: dq1 += 0.5
    # rad/s, dq0 -= d01/d00 * 0.5): the feedback corrects it, the feed-forward does not.
    for control, ok in (
        (lambda t, x: replanned.open_loop_torque(t), False),
        (replanned.torque, True),
    ):
        _, x02, _, _ = fly(control, x_pert, 0.0, 0.2)
        x02 = x02.copy()
        D = ch.mass_matrix(P, x02[:4])
        x02[5] += 0.5
        x02[4] -= D[0, 1] / D[0, 0] * 0.5
        assert float(ch.momentum(P, x02)) == pytest.approx(replanned.plan.sigma, abs=1e-10)
        _, x, _, _ = fly(control, x02, 0.2, 2 * T, touchdown=True)
        miss = landing_error(x)[:2].max()
        assert (miss < 0.01) if ok else (miss > 0.05), (ok, landing_error(x))


def test_replanned_singular_flip_lands_from_a_perturbed_liftoff():
    q0, q1, dq0, dq1 = flight.LIFTOFF["D6"]
    x_pert = flight.liftoff_state(P, q0, q1 + 0.05, dq0 + 0.3, dq1)
    tracker = flip.FlipTracker(flip.plan_flip(P, x_pert, through_singularity=True))
    T = tracker.plan.T
    t_end, x, _, xs = fly(tracker.torque, x_pert, 0.0, 2 * T, window_of(tracker), touchdown=True)
    assert t_end == pytest.approx(T, abs=1e-6)
    assert np.all(landing_error(x) < 1e-6), landing_error(x)
    assert xs[:, 1].max() > 0.5 and xs[:, 1].min() < -0.5


# --- 8. bad input ---------------------------------------------------------------


def test_bad_input_is_a_clear_value_error(plans):
    x0 = flight.liftoff_state(P, *flight.LIFTOFF["D5"])
    with pytest.raises(ValueError, match="free-flying two-link"):
        flip.plan_flip(ch.PRESETS["spring_two_link"], x0[:4])
    three = ch.ChainParams(
        lengths=(1.0, 1.0, 1.0), masses=(1.0, 1.0, 1.0), base="free", base_mass=1.0
    )
    with pytest.raises(ValueError, match="free-flying two-link"):
        flip.plan_flip(three, np.zeros(10))
    with pytest.raises(ValueError, match="ChainParams"):
        flip.plan_flip("flip_two_link", x0)
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        flip.plan_flip(P, x0[:4])
    with pytest.raises(ValueError, match="finite"):
        flip.plan_flip(P, np.r_[x0[:7], np.nan])
    with pytest.raises(ValueError, match="target"):
        flip.plan_flip(P, x0, target=(-0.5, -np.pi / 4))
    # Too little rotation: |dp1| would have to drop below |sigma| / (a00 + a01).
    with pytest.raises(ValueError, match="infeasible plan.*band"):
        flip.plan_flip(P, x0, target=(1.0, -np.pi / 4, 0.0))
    # Lift-off and target in different configuration classes without the singular plan,
    # and the same class with it.
    x6 = flight.liftoff_state(P, *flight.LIFTOFF["D6"])
    with pytest.raises(ValueError, match="through_singularity=True"):
        flip.plan_flip(P, x6)
    with pytest.raises(ValueError, match="different configuration classes"):
        flip.plan_flip(P, x0, through_singularity=True)
    with pytest.raises(ValueError, match="strictly inside a configuration class"):
        flip.plan_flip(P, x0, target=(-0.5, 0.0, 0.0))
    # Too slow a take-off: the centre of mass never rises to the touchdown height.
    slow = flight.liftoff_state(P, 3 * np.pi / 4, -np.pi / 4, -0.5, 0.0)
    with pytest.raises(ValueError, match="no touchdown"):
        flight.flight_time(P, slow, TARGET_Q)
    with pytest.raises(ValueError, match="no touchdown"):
        flip.plan_flip(P, slow)
    with pytest.raises(ValueError, match="g > 0"):
        flip.plan_flip(P.replace(g=0.0), x0)
    with pytest.raises(ValueError, match="stable"):
        flip.FlipTracker(plans["D5"], gains=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="negative real parts"):
        flip.FlipTracker(plans["D5"], poles=(-1.0, 2.0, -3.0))
    # The default gains are the documented triple pole at -20 1/s.
    assert flip.FlipTracker(plans["D5"]).gains == pytest.approx((8000.0, 1200.0, 60.0))
    assert math.isclose(flip.FlipTracker(plans["D5"]).shape_gains[1], 80.0)
