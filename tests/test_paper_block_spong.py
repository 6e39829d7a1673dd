"""Block & Spong's printed linear models and LQRD gains, recomputed."""

import numpy as np
import pytest

from pendubot_gym.control.balance import BALANCE_Q, BALANCE_R, balance_gain
from pendubot_gym.control.lqr import dlqr_gain, lqr_gain, lqrd_gain, zoh_discretize
from pendubot_gym.models import pendubot as pb
from pendubot_gym.reproduce import reproduction_table

P = pb.PAPER_ORDER  # ours -> the paper's [q1, dq1, q2, dq2]

# As printed ("Balancing control").
A_TOP = [[0, 1, 0, 0], [51.9265, 0, -13.9704, 0], [0, 0, 0, 1], [-52.8402, 0, 68.4210, 0]]
B_TOP = [0, 15.9549, 0, -29.3596]
A_MID = [[0, 1, 0, 0], [-51.9265, 0, 13.9704, 0], [0, 0, 0, 1], [51.0128, 0, 40.4801, 0]]
B_MID = [0, 15.9549, 0, -2.5502]
K_TOP = [-32.68, -7.14, -32.76, -4.88]
K_MID = [10.96, 1.44, 19.28, 2.81]


def paper_model(preset, q1):
    p = pb.PendubotParams.preset(preset)
    x, u = pb.equilibrium(p, q1)
    A, B = pb.linearize(p, x, u)
    return A[np.ix_(P, P)], B[P, 0]


@pytest.mark.parametrize("q1,A_pub,B_pub", [(np.pi / 2, A_TOP, B_TOP), (-np.pi / 2, A_MID, B_MID)])
def test_linear_models_to_four_decimals(q1, A_pub, B_pub):
    A, B = paper_model("block_spong_inch", q1)
    np.testing.assert_array_equal(np.round(A, 4), A_pub)
    np.testing.assert_array_equal(np.round(B, 4), B_pub)


def test_per_metre_set_differs_by_the_gravity_rounding():
    # ERRATA: with g = 9.81 the entries are 9.81 / 9.804 larger, about 0.06 %.
    A, _ = paper_model("block_spong", np.pi / 2)
    assert A[1, 0] == pytest.approx(51.9265 * 9.81 / (386 * 0.0254), rel=2e-4)
    assert A[1, 0] / 51.9265 - 1 == pytest.approx(6e-4, abs=1e-4)


@pytest.mark.parametrize("q1,K_pub", [(np.pi / 2, K_TOP), (-np.pi / 2, K_MID)])
def test_lqrd_gains_to_two_decimals(q1, K_pub):
    K = balance_gain(pb.PendubotParams.preset("block_spong_inch"), q1, dt=0.005)
    np.testing.assert_array_equal(np.round(K[P], 2), K_pub)


def test_reproduce_table_all_ok():
    rows = reproduction_table()
    assert len([r for r in rows if r.paper.startswith("Block")]) == 2 * (4 + 2 + 4)
    assert all(r.ok for r in rows if not r.known_wrong), [r for r in rows if not r.ok]
    # Rows of known misprints (ERRATA.md) must indeed not reproduce.
    assert all(not r.ok for r in rows if r.known_wrong)


def test_lqr_gains_stabilise_and_lqrd_tends_to_lqr():
    A, B = paper_model("block_spong_inch", np.pi / 2)
    B = B.reshape(4, 1)
    Q, R = np.diag([1.0, 0, 1, 0]), np.eye(1)
    K = lqr_gain(A, B, Q, R)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)
    Ad, Bd = zoh_discretize(A, B, 0.005)
    Kd = dlqr_gain(Ad, Bd, Q, R)
    assert np.all(np.abs(np.linalg.eigvals(Ad - Bd @ Kd)) < 1)
    # lqrd tends to the continuous gain as the sample period shrinks.
    np.testing.assert_allclose(lqrd_gain(A, B, Q, R, 1e-5), K, rtol=1e-3)


def test_zoh_discretisation_against_integration():
    from scipy.integrate import solve_ivp

    A, B = paper_model("block_spong", -np.pi / 2)
    B = B.reshape(4, 1)
    Ad, Bd = zoh_discretize(A, B, 0.05)
    x0 = np.array([0.1, -0.2, 0.3, 0.05])
    sol = solve_ivp(lambda t, x: A @ x + B[:, 0] * 0.7, (0, 0.05), x0, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Ad @ x0 + Bd[:, 0] * 0.7, sol.y[:, -1], atol=1e-9)


def test_balance_gain_uses_the_papers_weights():
    assert np.array_equal(BALANCE_Q[np.ix_(P, P)], np.diag([1.0, 0, 1, 0]))
    assert BALANCE_R.shape == (1, 1)
