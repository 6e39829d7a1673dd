"""Trajectory CSV in and out: the leaderboard's published simulation v2 runs, read by
``read_trajectory_csv`` and scored by the package's criteria, give the published
criteria and scores; what ``write_trajectory_csv`` writes reads back; bad files are
clear errors."""

import csv
import gzip
from pathlib import Path

import numpy as np
import pytest

from pendubot_gym import realaigym as ra
from pendubot_gym.metrics import realaigym_step_cost
from pendubot_gym.realaigym import __main__ as cli

DATA = Path(__file__).resolve().parent / "data" / "realaigym_v2"
RUNS = sorted(p.name.removesuffix(".csv.gz") for p in DATA.glob("*.csv.gz"))
#: The published scores.csv's columns, in the order of the criteria.
PUBLISHED = ("success", *ra.CRITERIA, "score")


def published(name: str) -> dict[str, float]:
    with open(DATA / f"{name}.scores.csv", newline="") as f:
        rows = list(csv.reader(f))
    return dict(zip(PUBLISHED, map(float, rows[1]), strict=True))


def test_the_five_published_runs_are_vendored():
    assert RUNS == ["ar_eapo", "evolsac", "history_sac", "ilqr_tvlqr_lqr", "mcpilco"]


@pytest.mark.parametrize("name", RUNS)
def test_a_published_run_rescores_to_its_published_criteria_and_score(name):
    T, X, U = ra.read_trajectory_csv(DATA / f"{name}.csv.gz")
    assert X.shape == (len(T), 4) and U.shape == (len(T), 2)
    c = ra.criteria(T, X, U)
    want = published(name)
    for key in ("success", *ra.CRITERIA):
        assert c[key] == pytest.approx(want[key], rel=1e-9, abs=1e-12), key
    assert ra.score(c) == pytest.approx(want["score"], rel=1e-9)


def test_the_best_published_score_is_history_sac_0682():
    best = max(RUNS, key=lambda n: published(n)["score"])
    assert best == "history_sac"
    assert (
        round(published(best)["score"], 3) == ra.PUBLISHED_SCORES[next(iter(ra.PUBLISHED_SCORES))]
    )


def test_what_is_written_reads_back(tmp_path):
    rng = np.random.default_rng(0)
    T = 0.002 * np.arange(50)
    X, U = rng.normal(size=(50, 4)), rng.normal(size=(50, 2))
    ra.write_trajectory_csv(tmp_path / "run.csv", T, X, U)
    T2, X2, U2 = ra.read_trajectory_csv(tmp_path / "run.csv")
    np.testing.assert_allclose(T2, T, atol=5e-7)  # the writer keeps microseconds
    np.testing.assert_allclose(X2, X, rtol=1e-11)  # and 12 significant digits
    np.testing.assert_allclose(U2, U, rtol=1e-11)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_bad_files_are_errors_naming_the_problem(tmp_path):
    head = "time,pos1,pos2,vel1,vel2,tau1,tau2\n"
    row = "{t},0,0,0,0,0,0\n"
    with pytest.raises(ValueError, match="empty file"):
        ra.read_trajectory_csv(_write(tmp_path / "a.csv", ""))
    with pytest.raises(ValueError, match="no column tau2 or tau_con2"):
        ra.read_trajectory_csv(_write(tmp_path / "b.csv", "time,pos1,pos2,vel1,vel2,tau1\n"))
    with pytest.raises(ValueError, match="at least 3"):
        ra.read_trajectory_csv(_write(tmp_path / "c.csv", head + row.format(t=0)))
    rows = "".join(row.format(t=t) for t in (0, 1, 1))
    with pytest.raises(ValueError, match="do not increase"):
        ra.read_trajectory_csv(_write(tmp_path / "d.csv", head + rows))
    rows = row.format(t=0) + "1,nan,0,0,0,0,0\n" + row.format(t=2)
    with pytest.raises(ValueError, match="line 3 holds a value that is not finite"):
        ra.read_trajectory_csv(_write(tmp_path / "e.csv", head + rows))
    rows = row.format(t=0) + "1,x,0,0,0,0,0\n" + row.format(t=2)
    with pytest.raises(ValueError, match="not 7 numbers"):
        ra.read_trajectory_csv(_write(tmp_path / "f.csv", head + rows))


def test_the_score_command_reads_gzip_and_writes_json(tmp_path, capsys):
    src = DATA / "history_sac.csv.gz"
    plain = tmp_path / "history_sac.csv"
    plain.write_bytes(gzip.decompress(src.read_bytes()))
    assert cli.main(["score", str(src), str(plain), "--json", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert out.count("0.6824") == 2 and "wrote" in out
    with pytest.raises(SystemExit) as e:
        cli.main(["score", str(tmp_path / "missing.csv")])
    assert e.value.code == 2


@pytest.mark.parametrize("name", ["history_sac", "ilqr_tvlqr_lqr"])
def test_step_costs_sum_to_the_criteria_of_a_published_run(name):
    # realaigym_step_cost (the TorqueRate reward's, one step at a time) against the
    # vectorised criteria, on a published run with a shoulder torque only.
    T, X, U = ra.read_trajectory_csv(DATA / f"{name}.csv.gz")
    assert not np.any(U[:, 1])
    c = ra.criteria(T, X, U)
    n = ra.NORMALIZATION
    want = sum(c[k] / n[k] for k in ("energy", "torque_cost", "velocity_cost"))
    dt = np.diff(T)
    got = sum(realaigym_step_cost(X[k], X[k + 1], U[k, 0], dt[k]) for k in range(len(T) - 1))
    assert got == pytest.approx(want, rel=1e-12)
