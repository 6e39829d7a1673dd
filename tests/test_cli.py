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


SHORT = '{"episode_time": 0.1}'  # episodes of 0.1 s: quick even where a check would be missed


def _cli_error(args, capsys) -> str:
    """Run the evaluate CLI in-process; assert it stops with argparse's exit code 2
    and return its stderr."""
    with pytest.raises(SystemExit) as e:
        evaluate.main(args)
    assert e.value.code == 2
    return capsys.readouterr().err


@pytest.fixture
def repo_root_in_tmp(tmp_path, monkeypatch):
    """The suite's default folders (``<ROOT>/baselines/...``) moved into tmp_path, so a
    test of the defaults never writes into the tracked baselines/."""
    monkeypatch.setenv("PENDUBOT_GYM_BASELINES", str(tmp_path / "baselines"))
    return tmp_path


def test_suite_rejects_a_missing_models_folder_before_running(tmp_path, repo_root_in_tmp, capsys):
    missing = tmp_path / "nonexistent"
    args = ["--env", "PendubotSwingUp-v0", "--suite", "compare", "--episodes", "1"]
    args += ["--models", str(missing), "--env-kwargs", SHORT]
    err = _cli_error(args, capsys)
    assert f"--models {missing}: no such folder" in err
    assert not list(tmp_path.rglob("*.md")) and not list(tmp_path.rglob("*.json"))


def test_suite_writes_into_out_or_baselines_and_says_where(tmp_path, repo_root_in_tmp, capsys):
    models = tmp_path / "models"
    models.mkdir()
    args = ["--env", "PendubotThrow-v0", "--suite", "compare", "--episodes", "1"]
    args += ["--models", str(models), "--env-kwargs", SHORT]
    for out, argv in [
        (tmp_path / "res", [*args, "--out", str(tmp_path / "res")]),
        (tmp_path / "baselines", args),  # the default: <ROOT>/baselines
    ]:
        assert evaluate.main(argv) == 0
        lines = capsys.readouterr().out.strip().splitlines()
        wrote = [out / "results.json", out / "RESULTS.md"]
        if (out / "PendubotThrow-v0.png").exists():
            wrote.append(out / "PendubotThrow-v0.png")
        assert lines[-len(wrote) :] == [f"wrote {p}" for p in wrote]
        assert json.loads((out / "results.json").read_text())["PendubotThrow-v0"]["env_kwargs"]
    with pytest.raises(SystemExit):
        evaluate.main(["--help"])
    assert "RESULTS.md" in capsys.readouterr().out  # --help says where the suite writes


@pytest.mark.parametrize(
    "env_id,kwargs,given",
    [
        ("TwoLinkFlip-v0", "{}", "this env is TwoLinkFlip-v0"),
        ("PendubotSwingUp-v0", '{"target": "mid", "episode_time": 0.1}', "q1 = -1.571 rad"),
    ],
)
def test_reference_fast_names_the_env_it_needs(env_id, kwargs, given, capsys):
    args = ["--env", env_id, "--policy", "reference-fast", "--episodes", "1"]
    err = _cli_error([*args, "--env-kwargs", kwargs], capsys)
    assert f"--policy reference-fast on {env_id}" in err
    assert 'PendubotSwingUp-v0 with target "top"' in err and given in err


@pytest.mark.parametrize(
    "extra,msg",
    [
        (["--env-kwargs", '{"targt": "mid"}'], "unexpected keyword argument 'targt'"),
        (["--env-kwargs", '{"target": "side"}'], "got 'side'"),
        (
            ["--protocol", "realaigym-v2", "--env-kwargs", '{"target": "mid"}'],
            "--env-kwargs cannot be combined with --protocol realaigym-v2",
        ),
    ],
)
def test_bad_env_kwargs_are_cli_errors(extra, msg, capsys):
    err = _cli_error(["--env", "PendubotSwingUp-v0", "--episodes", "1", *extra], capsys)
    assert msg in err
    if "--protocol" not in extra:
        assert f"error: --env-kwargs {extra[1]}: " in err


def test_policy_scratch_evaluates_the_agent_shipped_for_the_env(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    models = Path(__file__).resolve().parents[1] / "baselines" / "models"
    meta_path = models / "PendubotThrow-v0" / "scratch.json"
    if not meta_path.exists():
        pytest.skip("no scratch agent shipped for PendubotThrow-v0")
    meta = json.loads(meta_path.read_text())
    out = tmp_path / "r.json"
    args = ["--env", "PendubotThrow-v0", "--policy", "scratch", "--episodes", "2"]
    assert evaluate.main([*args, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    label = f"PendubotThrow-v0 ({meta['algo'].upper()} scratch)"  # the row of --all
    row = next(line for line in text.splitlines() if line.startswith(label))
    assert row.split()[3:5] == ["scratch", "2"]
    res = json.loads(out.read_text())["results"][0]
    assert res["label"] == label and res["env_kwargs"] == meta["env_kwargs"]
    assert len(res["episodes"]) == 2


def test_policy_scratch_without_a_shipped_agent_is_an_error(tmp_path, capsys):
    args = ["--env", "PendubotSwingUp-v0", "--policy", "residual", "--episodes", "1"]
    err = _cli_error([*args, "--models", str(tmp_path)], capsys)
    assert "no agent 'residual' is shipped for PendubotSwingUp-v0" in err
    assert str(tmp_path / "PendubotSwingUp-v0" / "residual") in err
    err = _cli_error([*args, "--env-kwargs", '{"target": "mid"}'], capsys)
    assert "--policy residual runs on the env kwargs it was trained with" in err


def test_all_evaluates_the_agents_in_models(tmp_path, monkeypatch, capsys):
    """``--all --models DIR`` runs the agents shipped in DIR (not baselines/models)."""
    pytest.importorskip("stable_baselines3")
    shipped = Path(__file__).resolve().parents[1] / "baselines" / "models" / "PendubotThrow-v0"
    if not (shipped / "scratch.zip").exists():
        pytest.skip("no scratch agent shipped for PendubotThrow-v0")
    monkeypatch.setattr(pendubot_gym, "ENV_IDS", ("PendubotThrow-v0",))
    one, empty = tmp_path / "one", tmp_path / "empty"
    (one / "PendubotThrow-v0").mkdir(parents=True)
    empty.mkdir()
    for suffix in (".zip", ".json"):
        (one / "PendubotThrow-v0" / f"scratch{suffix}").write_bytes(
            (shipped / f"scratch{suffix}").read_bytes()
        )
    labels = {}
    for models in (one, empty):
        args = ["--all", "--episodes", "1", "--no-gif", "--models", str(models)]
        assert evaluate.main([*args, "--out", str(tmp_path / models.name / "out")]) == 0
        data = json.loads((tmp_path / models.name / "out" / "results.json").read_text())
        labels[models.name] = [r["label"] for r in data["results"]]
    references = ["PendubotThrow-v0 (paper release)", "PendubotThrow-v0 (analytic release)"]
    assert labels["empty"] == references  # baselines/models' agents are not run
    algo = json.loads((shipped / "scratch.json").read_text())["algo"].upper()
    assert labels["one"] == [*references, f"PendubotThrow-v0 ({algo} scratch)"]
    # No RealAIGym agent in either folder: no protocol section.
    assert "RealAIGym pendubot v2 protocol" not in capsys.readouterr().out


def test_all_refuses_env_kwargs(capsys):
    err = _cli_error(["--all", "--env-kwargs", '{"target": "mid"}'], capsys)
    assert "--env-kwargs needs --env ID" in err


def test_protocol_without_the_shipped_agent_is_an_error(tmp_path, capsys):
    args = ["--env", "PendubotSwingUp-v0", "--protocol", "realaigym-v2", "--policy", "scratch"]
    err = _cli_error([*args, "--models", str(tmp_path)], capsys)
    assert "no agent 'scratch' for the protocol" in err
    assert str(tmp_path / "realaigym" / "scratch") in err
