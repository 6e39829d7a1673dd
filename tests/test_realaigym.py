"""The RealAIGym v2 pendubot protocol: criteria and score on hand-computed examples."""

import csv
import math

import numpy as np
import pytest

from pendubot_gym import evaluate
from pendubot_gym import realaigym as rag
from pendubot_gym.models import pendubot as pb


def test_score_formula_by_hand():
    # Criteria chosen so that every tanh(pi c / n) is 0.5: score = 1 - 0.5 = 0.5.
    c = {k: rag.NORMALIZATION[k] * math.atanh(0.5) / math.pi for k in rag.CRITERIA}
    assert rag.score({**c, "success": 1.0}) == pytest.approx(0.5, abs=1e-12)
    assert rag.score({**c, "success": 0.0}) == 0.0
    # Zero cost everywhere scores 1; one criterion at tanh = 1 costs 1/5.
    zero = {k: 0.0 for k in rag.CRITERIA}
    assert rag.score({**zero, "success": 1.0}) == 1.0
    assert rag.score({**zero, "energy": 1e9, "success": 1.0}) == pytest.approx(0.8)
    # The published best entry's time and energy alone: 1.15 s and 7.67 J.
    one = {**zero, "swingup_time": 1.15, "energy": 7.67, "success": 1.0}
    expected = 1 - (math.tanh(math.pi * 1.15 / 20) + math.tanh(math.pi * 7.67 / 60)) / 5
    assert rag.score(one) == pytest.approx(expected)


def test_swingup_time_is_the_start_of_the_final_stretch():
    T = np.arange(10) * 0.1
    h = np.array([0, 1, 1, 0, 0, 1, 1, 1, 1, 1], dtype=float)
    assert rag.swingup_time(T, h, 0.5) == pytest.approx(0.5)
    h_fall = np.array([0, 1, 1, 1, 1, 1, 1, 1, 0, 0], dtype=float)
    assert rag.swingup_time(T, h_fall, 0.5) == pytest.approx(0.9)  # = T[-1]: no success


def test_criteria_on_a_tiny_trajectory_by_hand():
    # The arm straight up the whole time (tip at l1 + l2): success from the start.
    T = np.array([0.0, 0.5, 1.0])
    X = np.array([[np.pi, 0, 1.0, 2.0], [np.pi + 0.1, 0.2, 3.0, 0.0], [np.pi, 0, 0.0, 1.0]])
    U = np.array([[2.0, 0.0], [-1.0, 0.0], [4.0, 0.0]])
    c = rag.criteria(T, X, U)
    assert c["success"] == 1.0 and c["swingup_time"] == pytest.approx(0.5)  # loop starts at N-2
    assert c["energy"] == pytest.approx(abs(0.1 * 2.0) + abs(-0.1 * -1.0))
    assert c["torque_cost"] == pytest.approx(4.0 * 0.5 + 1.0 * 0.5)
    assert c["torque_smoothness"] == pytest.approx(np.std([-3.0, 5.0]))
    assert c["velocity_cost"] == pytest.approx((1 + 4) * 0.5 + 9 * 0.5)
    with pytest.raises(ValueError, match="N >= 3"):
        rag.criteria(T[:2], X[:2], U[:2])


def test_protocol_runs_the_reference_as_specified(tmp_path):
    out = rag.run_protocol(lambda env: __import__("pendubot_gym").reference_policy(env))
    T, X, U = out["T"], out["X"], out["U"]
    assert len(T) == 5001 and T[1] == pytest.approx(0.002) and T[-1] == pytest.approx(10.0)
    np.testing.assert_array_equal(X[0], [0, 0, 0, 0])  # exactly hanging, leaderboard convention
    assert np.abs(U[:, 0]).max() <= 6.0 and np.all(U[:, 1] == 0)
    # The final state is up: pos1 = pi (mod 2 pi), tip above 0.9 (l1 + l2).
    p = pb.PendubotParams.preset("realaigym")
    tip = pb.tip_position(p, X[-1, :2] - [np.pi / 2, 0])
    assert tip[1] > 0.9 * (p.l1 + p.l2)
    assert out["criteria"]["success"] == 1.0 and 0 < out["score"] < 1
    path = tmp_path / "traj.csv"
    rag.write_trajectory_csv(path, T, X, U)
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["time", "pos1", "pos2", "vel1", "vel2", "tau1", "tau2"]
    assert len(rows) == 5002
    # The criteria recomputed from the CSV alone agree with the run's.
    data = np.array(rows[1:], dtype=float)
    c = rag.criteria(data[:, 0], data[:, 1:5], data[:, 5:7])
    for k in rag.CRITERIA:
        assert c[k] == pytest.approx(out["criteria"][k], rel=1e-6)


def test_cli_protocol(tmp_path, capsys):
    path = tmp_path / "t.csv"
    assert (
        evaluate.main(
            [
                "--env",
                "PendubotSwingUp-v0",
                "--protocol",
                "realaigym-v2",
                "--policy",
                "reference",
                "--save-trajectory",
                str(path),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "RealAI score" in text and "TVLQR 0.526" in text and f"wrote {path}" in text
    assert path.exists()
