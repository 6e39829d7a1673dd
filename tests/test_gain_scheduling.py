"""Balancing anywhere on the equilibrium manifold (Block & Spong Figure 7) and controllability."""

import math

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym  # noqa: F401
from pendubot_gym.analysis.controllability import (
    controllability_profile,
    uncontrollable_elbow_damping,
)
from pendubot_gym.control.balance import LQRBalance, SteppedBalance
from pendubot_gym.episodes import run_episode
from pendubot_gym.lab import figure7
from pendubot_gym.models import pendubot as pb

ID = "PendubotSwingUp-v0"


@pytest.mark.parametrize("deg", [-150.0, -120.0, -30.0, 30.0, 135.0])
def test_scheduled_lqr_holds_five_poses(deg):
    q1 = math.radians(deg)
    env = gym.make(ID, target=q1, max_episode_steps=600)
    base = env.unwrapped
    ctrl = LQRBalance(base.nominal_params, q1, base.dt, base.torque_limit)
    x0 = base.target_state + np.array([0.05, -0.05, 0.1, -0.1])
    ep = run_episode(ctrl, env, options={"state": x0})
    x_end = ep["info"]["state"]
    assert ep["is_success"]
    np.testing.assert_allclose(pb.wrap_angle(x_end[:2] - base.target_state[:2]), 0, atol=5e-3)
    # At rest the controller supplies exactly the holding torque theta4 g cos q1.
    assert ep["torques"][-1] == pytest.approx(base.target_torque, abs=1e-2)
    assert base.target_torque == pytest.approx(0.42126 * 9.81 * math.cos(q1))


def test_controllability_is_lost_at_q1_zero_and_pi():
    p = pb.PendubotParams.preset("block_spong")
    prof = controllability_profile(p, [0.0, math.pi, -math.pi, math.pi / 2, -math.pi / 2])
    assert np.all(np.isinf(prof["condition_number"][:3]))
    assert np.all(prof["pbh_distance"][:3] < 1e-12)
    assert np.all(prof["pbh_distance"][3:] > 0.2)
    # The distance to uncontrollability shrinks linearly as the pose approaches q1 = 0.
    d = controllability_profile(p, np.radians([10.0, 1.0, 0.1, -0.1, -1.0, -10.0]))["pbh_distance"]
    assert d[0] > d[1] > d[2] and d[5] > d[4] > d[3]
    assert d[1] / d[2] == pytest.approx(10.0, rel=0.05)


@pytest.mark.parametrize("preset", ["block_spong", "realaigym"])
def test_elbow_damping_makes_the_top_uncontrollable_at_theta3_lambda(preset):
    """The closed form of ``uncontrollable_elbow_damping`` against the PBH distance
    (singular values of [A - lambda I, B]) of the numerically linearised arm: zero at
    b2 = theta3 lambda, with lambda an eigenvalue of A, and clear of zero elsewhere."""
    p = pb.PendubotParams.preset(preset)
    b_star, lam = uncontrollable_elbow_damping(p)
    if preset == "block_spong":
        assert (round(b_star, 4), round(lam, 2)) == (0.0988, 4.82)

    def pbh(b2, b1=0.0):
        return controllability_profile(p.replace(b1=b1, b2=b2), math.pi / 2)["pbh_distance"][0]

    scale = pbh(0.0)
    assert pbh(b_star) < 1e-9 * max(1.0, scale) and pbh(b_star, b1=0.3 * b_star) < 1e-9
    assert min(pbh(0.5 * b_star), pbh(2.0 * b_star)) > 0.02 * scale
    x_eq, u_eq = pb.equilibrium(p.replace(b2=b_star), math.pi / 2)
    A, _ = pb.linearize(p.replace(b2=b_star), x_eq, u_eq)
    assert np.min(np.abs(np.linalg.eigvals(A) - lam)) < 1e-9 * lam


def test_figure7_steps_from_mid_hold_each_pose():
    r = figure7.run_direction("block_spong", -math.pi / 2 + math.radians(30), math.radians(5), 2.0)
    assert r["catch_time"] is not None and r["catch_time"] < 6.0
    assert [round(math.degrees(q)) for q in r["held"]] == [-90, -85, -80, -75, -70, -65, -60]
    assert np.abs(r["U"]).max() <= 10.0


def test_stepped_reference_schedule():
    p = pb.PendubotParams.preset("block_spong")
    b = SteppedBalance(p, -math.pi / 2, -math.pi / 2 - math.radians(12), 0.005, 10.0)
    assert b.n_steps == 2
    mem = np.array([0.0, 1.0, 1.0])  # caught at t = 1 s
    for t, expected in ((1.0, -90), (2.9, -90), (3.0, -95), (5.5, -100), (30.0, -100)):
        mem[0] = t
        assert math.degrees(b.reference(mem)) == pytest.approx(expected)
    assert b.reference(np.array([5.0, 0.0, 0.0])) == -math.pi / 2  # not balancing yet


def test_figure7_command_writes_its_files(tmp_path, capsys):
    assert figure7.main(["--max-deg", "10", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("figure7.png", "controllability.png", "figure7.json"):
        assert (tmp_path / name).stat().st_size > 1000
        assert f"wrote {tmp_path}/{name}" in out
    assert "held poses -90 to -80 deg (3 poses)" in out
