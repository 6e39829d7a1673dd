"""The command-line tools run, write what they say, and reject bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import pendubot_gym
from pendubot_gym import evaluate, reproduce


def test_evaluate_env_writes_json_and_gif(tmp_path, capsys):
    out = tmp_path / "r.json"
    gif = tmp_path / "a.gif"
    assert (
        evaluate.main(
            [
                "--env",
                "PendubotSwingUp-v0",
                "--episodes",
                "2",
                "--seed",
                "3",
                "--json",
                str(out),
                "--gif",
                str(gif),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "PendubotSwingUp-v0" in text and f"wrote {out}" in text and f"wrote {gif}" in text
    data = json.loads(out.read_text())
    res = data["results"][0]
    assert res["env_id"] == "PendubotSwingUp-v0" and res["policy"] == "reference"
    assert [e["seed"] for e in res["episodes"]] == [3, 4]
    for key in (
        "success_rate",
        "success_ci95",
        "swingup_time",
        "max_abs_torque",
        "energy",
        "torque_cost",
        "torque_smoothness",
        "velocity_cost",
    ):
        assert key in res["summary"]
    assert set(res["summary"]["energy"]) >= {"mean", "median"}
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_evaluate_all_writes_demo_outputs(tmp_path, capsys):
    assert evaluate.main(["--all", "--episodes", "1", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    data = json.loads((tmp_path / "results.json").read_text())
    labels = [r["label"] for r in data["results"]]
    # The shipped agents follow the references, one row each (from baselines/models/).
    models = Path(__file__).resolve().parents[1] / "baselines" / "models"
    agents = []
    for env_id in pendubot_gym.ENV_IDS:
        for name in ("scratch", "residual"):
            meta = models / env_id / f"{name}.json"
            if meta.exists():
                agents.append(f"{env_id} ({json.loads(meta.read_text())['algo'].upper()} {name})")
    assert labels[10:] == agents
    if (models / "realaigym").exists():
        assert "RealAIGym pendubot v2 protocol" in text
    assert labels[:10] == [
        "PendubotSwingUp-v0 (top)",
        "PendubotSwingUp-v0 (mid)",
        "PendubotThrow-v0 (paper release)",
        "PendubotThrow-v0 (analytic release)",
        "SpringAcrobotBalance-v0 (default)",
        "ThreeLinkBalance-v0 (balance)",
        "ThreeLinkBalance-v0 (knee bends)",
        "TwoLinkFlip-v0 (D.5)",
        "TwoLinkFlip-v0 (D.6)",
        "TwoLinkFlip-v0 (D.5 perturbed)",
    ]
    for name in (
        "PendubotSwingUp-v0-top",
        "PendubotSwingUp-v0-mid",
        "PendubotThrow-v0-paper-release",
        "PendubotThrow-v0-analytic-release",
        "SpringAcrobotBalance-v0-default",
        "ThreeLinkBalance-v0-balance",
        "ThreeLinkBalance-v0-knee-bends",
        "TwoLinkFlip-v0-D.5",
        "TwoLinkFlip-v0-D.6",
        "TwoLinkFlip-v0-D.5-perturbed",
    ):
        assert (tmp_path / f"{name}.gif").exists()
    throw = data["results"][3]["summary"]
    assert throw["landing_x"]["mean"] > 1.0 and throw["success_rate"] == 1.0
    # Every reference of the cyclic-variable systems succeeds in its demo episode.
    assert all(r["summary"]["success_rate"] == 1.0 for r in data["results"][4:10])
    assert "success" in text


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--env", "Nope-v0"], "unknown env id"),
        (["--env", "PendubotSwingUp-v0", "--episodes", "0"], "--episodes"),
        (["--env", "PendubotSwingUp-v0", "--env-kwargs", "{bad"], "JSON"),
        ([], "either --env"),
        (["--env", "PendubotSwingUp-v0", "--policy", "magic"], "invalid choice"),
        (["--env", "PendubotSwingUp-v0", "--policy", "tvlqr"], "differs in params"),
    ],
)
def test_evaluate_rejects_bad_input(args, msg):
    proc = subprocess.run(
        [sys.executable, "-m", "pendubot_gym.evaluate", *args], capture_output=True, text=True
    )
    assert proc.returncode != 0
    assert msg in proc.stderr


def test_reproduce_prints_and_writes(tmp_path, capsys):
    out = tmp_path / "rep.json"
    assert reproduce.main(["--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "32 of 34 published numbers reproduced" in text
    rows = json.loads(out.read_text())
    assert all(r["as_expected"] for r in rows)
    # The two misprints of Grizzle et al. (ERRATA items 2 and 3) are reported as such.
    wrong = {(r["where"], r["quantity"]) for r in rows if not r["ok"]}
    assert wrong == {("IV-B, B.3", "d00(q^e)"), ("IV-C, (22)", "M11(q^e)")}
    assert "known misprint" in text
    assert {r["quantity"] for r in rows} >= {"K_top[q1]", "K_mid[dq2]", "B[dq1']", "z_r [rad]"}
