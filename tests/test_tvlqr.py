"""Time-varying LQR and the optimised RealAIGym profile it tracks.

The step's linearisation is checked against the analytic one (eqs. 13, 14)
discretised exactly (matrix exponential), the Riccati recursion against scipy's
stationary solution, and the tracking by physics: from perturbed starts and on
heavier and lighter arms the tracked profile still swings up and is held, where
the same profile with only the LQR's feedback at its catch does not. The scores
are the protocol's, against the published best (0.682).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pendubot_gym import realaigym as ra
from pendubot_gym.control.balance import LQRBalance
from pendubot_gym.control.lqr import dlqr_gain, zoh_discretize
from pendubot_gym.control.tvlqr import (
    TRACKING_Q,
    TRACKING_R,
    TrajectoryLQR,
    model_step,
    step_jacobians,
    tvlqr_gains,
)
from pendubot_gym.models import pendubot as pb
from pendubot_gym.realaigym.profile import (
    KNOTS,
    profile_rollout,
    profile_scored,
    profile_tvlqr,
)

P = pb.as_params("realaigym")
PUBLISHED_BEST = 0.682


@pytest.mark.parametrize("dt", [0.002, 0.01])
def test_step_jacobians_match_the_exact_discretisation_at_the_top(dt):
    x_eq, u_eq = pb.equilibrium(P, math.pi / 2)
    A, B = step_jacobians(model_step(P, dt), x_eq, u_eq)
    Ad, Bd = zoh_discretize(*pb.linearize(P, x_eq, u_eq), dt)
    # RK4's local error is O(dt^5) times the dynamics' scale (|A| ~ 100 1/s^2 here).
    tol = 3e-7 if dt == 0.002 else 2e-4
    np.testing.assert_allclose(A, Ad, atol=tol)
    np.testing.assert_allclose(B, Bd, atol=tol)


def test_riccati_recursion_reaches_the_stationary_gain():
    x_eq, u_eq = pb.equilibrium(P, math.pi / 2)
    n = 3000  # 6 s at 2 ms: far longer than the closed loop's slowest mode
    X, U = np.tile(x_eq, (n + 1, 1)), np.full(n, u_eq)
    K = tvlqr_gains(model_step(P, 0.002), X, U, TRACKING_Q, TRACKING_R, np.zeros((4, 4)))
    A, B = zoh_discretize(*pb.linearize(P, x_eq, u_eq), 0.002)
    K_inf = dlqr_gain(A, B, TRACKING_Q, TRACKING_R).reshape(4)
    np.testing.assert_allclose(K[0], K_inf, rtol=1e-5)
    # With no terminal cost the last gain is zero: nothing left to correct.
    np.testing.assert_allclose(K[-1], 0.0, atol=1e-12)


def test_trajectory_lqr_rejects_bad_input():
    lqr = LQRBalance(P, math.pi / 2, 0.002, 6.0)
    X, U = np.zeros((5, 4)), np.zeros(4)
    with pytest.raises(ValueError, match="X \\(N \\+ 1, 4\\)"):
        TrajectoryLQR(P, 0.002, 6.0, X[:4], U, lqr)
    with pytest.raises(ValueError, match="catch_index"):
        TrajectoryLQR(P, 0.002, 6.0, X, U, lqr, catch_index=7)
    with pytest.raises(ValueError, match="control period"):
        TrajectoryLQR(P, 0.004, 6.0, X, U, lqr)
    with pytest.raises(ValueError, match="X \\(N \\+ 1, 4\\)"):
        tvlqr_gains(model_step(P, 0.002), X, np.zeros(5), TRACKING_Q, TRACKING_R, np.eye(4))


def test_profile_beats_the_published_best_on_the_protocol_and_its_tvlqr_scores_alike():
    nominal = profile_scored()["score"]
    assert nominal > PUBLISHED_BEST
    # The same trajectory through the protocol's env, its float32 observations and
    # the tracking law: the env's integrator is the rollout's, the feedback sees ~1e-7.
    tracked = ra.run_protocol(profile_tvlqr)
    assert tracked["score"] == pytest.approx(nominal, abs=1e-6)


def test_tvlqr_holds_the_swingup_where_the_catch_alone_does_not():
    rng = np.random.default_rng(3)
    starts = [np.array(ra.HANGING) + np.r_[rng.uniform(-0.1, 0.1, 2), 0, 0] for _ in range(6)]
    caught_only = [profile_scored(KNOTS, x0)["score"] for x0 in starts]
    tracked = [ra.run_protocol(profile_tvlqr, start=x0)["score"] for x0 in starts]
    assert min(tracked) > 0.65  # every swing-up held, near the nominal score
    assert min(caught_only) == 0.0  # open loop until the catch: some miss the basin
    for mass in (0.8, 1.2):  # the compare suite's mass+-20 on the protocol's arm
        assert profile_scored(plant={"mass": mass})["score"] == 0.0
        assert ra.run_protocol(profile_tvlqr, plant={"mass": mass})["score"] > 0.6


def test_profile_tvlqr_names_what_differs_from_the_protocol():
    import gymnasium as gym

    env = gym.make("PendubotSwingUp-v0", **dict(ra.ENV_KWARGS, torque_limit=5.0))
    with pytest.raises(ValueError, match="differs in torque_limit"):
        profile_tvlqr(env)
    env = gym.make("PendubotSwingUp-v0", **dict(ra.ENV_KWARGS, params="shoji", dt=0.01))
    with pytest.raises(ValueError, match="differs in params, dt"):
        profile_tvlqr(env)
    with pytest.raises(ValueError, match="knots must be 12"):
        profile_rollout(KNOTS[:5])
