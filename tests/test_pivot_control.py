"""The relative-degree-three outputs of Grizzle, Moog & Chevallereau (IV-B, IV-C).

Checked against finite differences along simulated motions (DOP853), against
the Lie derivatives of IV-B derived by hand here (the printed (42)-(43) are
wrong, ERRATA item 1), against (22) from the potential's Hessian, and by the
closed loops from the paper's starts (their convergence, torques and the rate
of the zero dynamics (23)).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import pendubot_gym
from pendubot_gym.analysis.pivot import decoupling_coefficient
from pendubot_gym.control.jets import TimeJets
from pendubot_gym.control.pivot import normal_form_torque, output_derivatives
from pendubot_gym.episodes import run_episode
from pendubot_gym.models import chains as ch

B = ch.PRESETS["spring_two_link"]
C = ch.PRESETS["three_link"]
QB = np.array(ch.SPRING_TWO_LINK_EQUILIBRIUM)
QC = ch.three_link_equilibrium(C)[0]


def test_jets_give_taylor_coefficients_and_picard_solves_odes():
    jets = TimeJets(order=3, points=24)
    r = 0.1
    # exp(c0 + c1 t): coefficients e^c0 c1^n / n!
    values = np.exp(jets.evaluate([0.3, 2.0, 0.0, 0.0], r))
    expected = math.exp(0.3) * np.array([2.0**n / math.factorial(n) for n in range(4)])
    np.testing.assert_allclose(jets.coefficients(values, r), expected, rtol=1e-11)
    # dx/dt = -x^2, x(0) = 2: x = 2 / (1 + 2 t), coefficients 2 (-2)^n
    x = np.array([2.0, 0.0, 0.0, 0.0])
    for _ in range(3):
        x = jets.integral(2.0, -(jets.evaluate(x, r) ** 2), r)
    np.testing.assert_allclose(x, [2.0, -4.0, 8.0, -16.0], rtol=1e-10)
    np.testing.assert_allclose(jets.derivatives(x), [2.0, -4.0, 16.0, -96.0], rtol=1e-10)


def _output(params, q_e, K, x):
    """y_1 = K (p_1 - p_1^e) + sigma straight from the model (12), (9)."""
    return K * float(ch.p1(params, x, q_star=q_e)) + float(ch.momentum(params, x))


def _fd(f, t, h):
    """First three derivatives of f at t by five-point central differences."""
    f0, fp, fm, fp2, fm2 = f(t), f(t + h), f(t - h), f(t + 2 * h), f(t - 2 * h)
    return (
        (-fp2 + 8 * fp - 8 * fm + fm2) / (12 * h),
        (-fp2 + 16 * fp - 30 * f0 + 16 * fm - fm2) / (12 * h**2),
        (fp2 - 2 * fp + 2 * fm - fm2) / (2 * h**3),
    )


def test_spring_two_link_output_derivatives_against_finite_differences():
    K = 4.0
    x0 = np.array([np.pi / 4, np.pi / 4, 0.3, -0.5])
    u = lambda t: 1.5 * np.sin(3 * t)  # noqa: E731
    sol = solve_ivp(
        lambda t, x: ch.dynamics(B, x, u(t)),
        (0, 2),
        x0,
        "DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    for t in (0.4, 1.0, 1.6):
        x = sol.sol(t)
        Y, M = output_derivatives(B, QB, K, x)
        d1, d2, d3 = _fd(lambda s: _output(B, QB, K, sol.sol(s)), t, 2e-3)
        v = ch.forward_dynamics(B, x, u(t))[1]  # the actual ddq1 = v = w
        assert abs(Y[0, 0] - _output(B, QB, K, x)) < 1e-10
        assert abs(Y[0, 1] - d1) < 1e-6 * (1 + abs(d1))
        assert abs(Y[0, 2] - d2) < 1e-5 * (1 + abs(d2))
        assert abs(Y[0, 3] + M[0, 0] * v - d3) < 1e-3 * (1 + abs(d3))


def _iv_b_by_hand(x, K, Ks=5.0):
    """(42)-(43) rederived: dy, ddy, M, N with G0 = -Ks q0 (39), d00 = a00 + a01 cos q1."""
    a = {k: float(v) for k, v in ch.lemma2_coefficients(B, x[:2]).items()}
    q0, q1, dq0, dq1 = x
    d00 = a["a00"] + a["a01"] * math.cos(q1)
    d01 = a["a10"] + a["a11"] * math.cos(q1)
    d00p, d00pp = -a["a01"] * math.sin(q1), -a["a01"] * math.cos(q1)
    d01p = -a["a11"] * math.sin(q1)
    s = d00 * dq0 + d01 * dq1
    dy = K * s / d00 - Ks * q0
    ddy = K * (-Ks * q0 / d00 - s * d00p * dq1 / d00**2) - Ks * (s - d01 * dq1) / d00
    M = -K * s * d00p / d00**2 + Ks * d01 / d00
    N = K * (
        -Ks * dq0 / d00
        + 2 * Ks * q0 * d00p * dq1 / d00**2
        + 2 * s * (d00p * dq1) ** 2 / d00**3
        - s * d00pp * dq1**2 / d00**2
    ) + Ks * (Ks * q0 / d00 + d01p * dq1**2 / d00 + (s - d01 * dq1) * d00p * dq1 / d00**2)
    return dy, ddy, M, N


def test_spring_two_link_matches_the_hand_derivation_not_the_print():
    K = 4.0
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)])
        Y, M = output_derivatives(B, QB, K, x)
        dy, ddy, m, n = _iv_b_by_hand(x, K)
        np.testing.assert_allclose(
            [Y[0, 1], Y[0, 2], M[0, 0], Y[0, 3]], [dy, ddy, m, n], rtol=1e-9, atol=1e-9
        )
        # The printed (42) has +Ks q0 in dy and -Ks d01/d00 in M: wrong (ERRATA item 1).
        s = float(ch.momentum(B, x))
        printed_dy = K * s / float(ch.d00(B, x)) + 5.0 * x[0]
        assert abs(printed_dy - Y[0, 1]) > 1e-3


def test_three_link_outputs_with_the_dynamic_extension_against_finite_differences():
    K = 5.0
    w = lambda t: np.array([2 * np.sin(2 * t), 3 * np.cos(3 * t)])  # noqa: E731

    def f(t, z):  # the plant in the normal form (75) with the extension (48)
        x, v2 = z[:6], z[6]
        u = normal_form_torque(C, x, np.array([w(t)[0], v2]))
        return np.r_[ch.dynamics(C, x, u), w(t)[1]]

    z0 = np.array([1.1, 1.42, -1.80, 0.1, -0.2, 0.3, 0.5])
    sol = solve_ivp(f, (0, 1.5), z0, "DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    for t in (0.5, 1.0):
        z = sol.sol(t)
        Y, M = output_derivatives(C, QC, K, z[:6], z[6:])
        d1, d2, d3 = _fd(lambda s: _output(C, QC, K, sol.sol(s)[:6]), t, 2e-3)
        assert abs(Y[0, 1] - d1) < 1e-6 * (1 + abs(d1))
        assert abs(Y[0, 2] - d2) < 1e-5 * (1 + abs(d2))
        assert abs(Y[0, 3] + M[0] @ w(t) - d3) < 1e-3 * (1 + abs(d3))
        # y_2 = q_2 - q_2^e: derivatives (dq2, v2) and y_2^(3) = w_2.
        np.testing.assert_allclose(Y[1], [z[2] - QC[2], z[5], z[6], 0.0], atol=1e-12)
        np.testing.assert_allclose(M[1], [0.0, 1.0], atol=1e-12)
        # M[0, 1] = K beta_2 (21): beta_2 = dp1/dq2-part of (13), by differences of p1.
        h = 1e-6
        beta2 = (
            float(ch.p1(C, z[:6] + h * np.eye(6)[2], q_star=QC))
            - float(ch.p1(C, z[:6] - h * np.eye(6)[2], q_star=QC))
        ) / (2 * h) - float(ch.mass_matrix(C, z[:3])[0, 2] / ch.d00(C, z[:3]))
        assert abs(M[0, 1] - K * beta2) < 1e-7


@pytest.mark.parametrize("K", [1.0, 5.0])
def test_three_link_decoupling_at_the_equilibrium_is_22(K):
    _, M = output_derivatives(C, QC, K, np.r_[QC, 0, 0, 0], [0.0])
    assert abs(M[0, 0] - decoupling_coefficient(C, QC)) < 1e-9
    assert round(M[0, 0], 2) == -11.73  # the printed -2.35 is this / 5 (ERRATA item 3)


@pytest.mark.parametrize("params", [B, C, ch.PRESETS["flip_two_link"]], ids=lambda p: p.name)
def test_normal_form_torque_gives_the_commanded_accelerations(params):
    rng = np.random.default_rng(2)
    n = params.n_links
    for _ in range(4):
        x = rng.normal(size=2 * params.n_dof)
        v = rng.normal(size=params.n_inputs)
        u = normal_form_torque(params, x, v)
        np.testing.assert_allclose(ch.forward_dynamics(params, x, u)[1:n], v, atol=1e-10)


def _closed_loop(env_id, **kw):
    env = gym.make(env_id, **kw)
    x0 = env.unwrapped.start
    ep = run_episode(pendubot_gym.reference_policy(env), env, options={"state": x0})
    return env.unwrapped, ep


def test_spring_two_link_closed_loop_from_the_paper_start():
    env, ep = _closed_loop("SpringAcrobotBalance-v0")
    x = ep["info"]["state"]
    assert np.abs(x[:2] - QB).max() < 1e-3 and np.abs(x[2:]).max() < 1e-3
    assert ep["is_success"] and not ep["diverged"]
    peak = np.abs(ep["torques"]).max()
    assert 2.5 < peak < env.torque_limit  # ERRATA: "peak |u| about 3 N m"
    # The zero dynamics (23): once the outputs have converged, p1 decays at K / d00(q^e).
    S, dt = ep["states"], env.dt
    i, j = int(15 / dt), int(30 / dt)
    p = ch.p1(B, S[[i, j]], q_star=QB)
    rate = math.log(abs(p[0] / p[1])) / (15.0)
    assert abs(rate - 4.0 / float(ch.d00(B, QB))) < 0.05 * rate


@pytest.mark.slow
def test_three_link_closed_loop_from_the_paper_start():
    env, ep = _closed_loop("ThreeLinkBalance-v0")
    x = ep["info"]["state"]
    assert np.abs(x[:3] - QC).max() < 1e-3 and np.abs(x[3:]).max() < 1e-3
    assert ep["is_success"]
    peak = np.abs(ep["torques"]).max(axis=0)
    assert np.all(peak < env.torque_limit)
    # The paper's large transient: the body swings far before it settles.
    assert np.ptp(ep["states"][:, 0]) > 1.0


@pytest.mark.slow
def test_three_link_knee_bends_track_the_hip_and_then_hold():
    env, ep = _closed_loop("ThreeLinkBalance-v0", task="knee_bends")
    S, dt = ep["states"], env.dt
    t = np.arange(len(S)) * dt
    window = (t > 20) & (t < 40)
    ref = np.array([env.reference(s)[1, 0] for s in t[window]])
    err = S[window, 2] - QC[2] - ref
    assert np.sqrt(np.mean(err**2)) < 0.01  # the hip follows its reference
    assert np.ptp(S[window, 1]) > 0.2  # and the knee bends
    # the centre of mass stays over the pivot
    assert np.abs(ch.center_of_mass(C, S[window])[:, 0]).max() < 0.05
    assert ep["is_success"]  # at rest at q^e after the 40 s of holding
