"""The throw study command: runs on a tiny grid and writes what it says."""

import csv
import json
import math

import pytest

from pendubot_gym.lab import throw_study


def test_single_throw_from_the_papers_start():
    r = throw_study.throw(-math.pi / 2, -0.59, "distance")
    assert r["released"] and not r["diverged"]
    assert 1.0 < r["value"] < 2.0 and r["max_abs_torque"] <= 20.0
    assert r["max_abs_y"] < throw_study.HELD  # the elbow is held until the release


def test_throw_study_command(tmp_path, capsys):
    assert (
        throw_study.main(
            ["--theta2d", "-2.0", "-1.2", "2", "--z0", "-0.8", "-0.4", "2", "--out", str(tmp_path)]
        )
        == 0
    )
    out = capsys.readouterr().out
    for name in ("throw_study.csv", "throw_study.png", "throw_study.json"):
        assert (tmp_path / name).stat().st_size > 100
        assert f"wrote {tmp_path}/{name}" in out
    data = json.loads((tmp_path / "throw_study.json").read_text())
    with open(tmp_path / "throw_study.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 2 * 2
    # The reported bests are the maxima of the table's rows, with and without the elbow held.
    dist = [r for r in rows if r["objective"] == "distance" and r["released"] == "True"]
    assert data["best"]["distance"]["value"] == pytest.approx(max(float(r["value"]) for r in dist))
    held = [float(r["value"]) for r in dist if float(r["max_abs_y"]) < throw_study.HELD]
    if held:
        assert data["best"]["distance, elbow held"]["value"] == pytest.approx(max(held))
    # Each throw in the table is the env's: re-run one and compare.
    r0 = rows[0]
    again = throw_study.throw(float(r0["theta2d"]), float(r0["z0"]), r0["objective"])
    assert again["value"] == pytest.approx(float(r0["value"]), nan_ok=True)
