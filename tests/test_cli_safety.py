"""Nothing lost: the evaluate CLI checks every output path and every agent before the
work starts (exit code 2, one line naming the argument), and writes what it can."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

import pendubot_gym
from pendubot_gym import evaluate, realaigym
from pendubot_gym.agents import load_agent
from pendubot_gym.io import check_writable

MODELS = Path(__file__).resolve().parents[1] / "baselines" / "models"
SHORT = '{"episode_time": 0.1}'
SWINGUP = ["--env", "PendubotSwingUp-v0", "--episodes", "1"]


def _cli_error(args, capsys) -> str:
    with pytest.raises(SystemExit) as e:
        evaluate.main(args)
    assert e.value.code == 2
    return capsys.readouterr().err


@pytest.fixture
def no_work(monkeypatch):
    """Any episode, comparison or protocol run fails the test: the error must come first."""

    def work(*args, **kwargs):
        raise AssertionError("the work started before the outputs were checked")

    for target, name in [
        (evaluate, "evaluate_policy"),
        (evaluate, "run_episode"),
        (evaluate, "compare"),
        (realaigym, "run_protocol"),
        (realaigym, "score_agent"),
    ]:
        monkeypatch.setattr(target, name, work)


def test_check_writable_refuses_what_cannot_be_written(tmp_path):
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    (tmp_path / "d.json").mkdir()
    assert check_writable(tmp_path / "new" / "r.json", ".json") == tmp_path / "new" / "r.json"
    assert check_writable(tmp_path / "R.JSON", ".json")  # the suffix in any case
    for path, suffix, msg in [
        (tmp_path / "r.txt", ".json", "must end in .json"),
        (tmp_path / "a.png", ".gif", "must end in .gif"),
        (tmp_path / "d.json", ".json", "is a folder"),
        (a_file / "r.json", ".json", "which is a file, not a folder"),
        (a_file / "sub" / "r.json", ".json", "which is a file, not a folder"),
        (Path("/proc/r.json"), ".json", "virtual file system"),
        (Path("/proc/self/r.json"), ".json", "virtual file system"),
        (Path("/dev/null"), None, "not a regular file"),
    ]:
        with pytest.raises(ValueError, match=msg):
            check_writable(path, suffix)
    assert not list(tmp_path.rglob("*.tmp")) and not (tmp_path / "new").exists()


def _bad_outputs(tmp_path: Path) -> list[tuple[list[str], str]]:
    a_file = tmp_path / "f.txt"
    a_file.write_text("x")
    (tmp_path / "d.json").mkdir()
    bad_results = tmp_path / "bad"
    bad_results.mkdir()
    (bad_results / "results.json").write_text("{not json")
    protocol = ["--env", "PendubotSwingUp-v0", "--protocol", "realaigym-v2"]
    suite = ["--env", "PendubotThrow-v0", "--suite", "compare", "--episodes", "1"]
    return [
        ([*SWINGUP, "--json", str(a_file / "r.json")], "--json: "),
        ([*SWINGUP, "--json", str(tmp_path / "d.json")], "--json: "),
        ([*SWINGUP, "--json", "/proc/r.json"], "--json: "),
        ([*SWINGUP, "--json", str(tmp_path / "r.txt")], "--json: "),
        ([*SWINGUP, "--gif", str(tmp_path / "a.png")], "--gif: "),
        ([*SWINGUP, "--gif", str(a_file / "a.gif")], "--gif: "),
        ([*SWINGUP, "--gif", "/proc/a.gif", "--json", str(tmp_path / "r.json")], "--gif: "),
        ([*protocol, "--save-trajectory", str(tmp_path / "t.txt")], "--save-trajectory: "),
        ([*protocol, "--save-trajectory", str(a_file / "t.csv")], "--save-trajectory: "),
        ([*protocol, "--json", str(tmp_path / "d.json")], "--json: "),
        (["--all", "--episodes", "1", "--out", str(a_file)], "--out: "),
        (["--all", "--episodes", "1", "--no-gif", "--out", "/proc/demo"], "--out: "),
        ([*suite, "--out", str(a_file)], "--out: "),
        ([*suite, "--out", str(bad_results)], "cannot be read"),
        # Combinations whose output would be silently not written:
        (["--all", "--gif", str(tmp_path / "a.gif")], "--gif records one controller"),
        ([*protocol, "--gif", str(tmp_path / "a.gif")], "--gif records one controller"),
        ([*suite, "--json", str(tmp_path / "r.json")], "--json: --suite compare writes"),
        ([*SWINGUP, "--out", str(tmp_path / "o")], "--out is the folder of --all"),
    ]


def test_bad_outputs_are_usage_errors_before_the_work(tmp_path, no_work, monkeypatch, capsys):
    monkeypatch.setenv("PENDUBOT_GYM_BASELINES", str(tmp_path / "baselines"))
    for args, msg in _bad_outputs(tmp_path):
        before = sorted(tmp_path.rglob("*"))
        err = _cli_error(args, capsys)
        assert msg in err, (args, err)
        assert len(err.strip().splitlines()[-1]) < 300  # one line
        assert sorted(tmp_path.rglob("*")) == before, args  # nothing written, no .tmp


def test_a_gif_needs_pillow_before_the_work(tmp_path, no_work, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "PIL", None)
    err = _cli_error([*SWINGUP, "--gif", str(tmp_path / "a.gif")], capsys)
    assert "--gif: recording a GIF needs Pillow" in err and "pendubot_gym[render]" in err
    err = _cli_error(["--all", "--out", str(tmp_path)], capsys)
    assert "--no-gif" in err
    assert not list(tmp_path.iterdir())


def test_the_json_is_written_when_a_gif_fails(tmp_path, monkeypatch, capsys):
    """A GIF that fails at the end (what no check foresees, e.g. a full disk) loses
    nothing else: the JSON is written and named, the failure is one stderr line, exit 1."""

    def full_disk(frames, path, fps):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(evaluate, "write_gif", full_disk)
    out, gif = tmp_path / "r.json", tmp_path / "a.gif"
    args = [*SWINGUP, "--env-kwargs", SHORT, "--json", str(out), "--gif", str(gif)]
    assert evaluate.main(args) == 1
    captured = capsys.readouterr()
    assert json.loads(out.read_text())["results"][0]["env_id"] == "PendubotSwingUp-v0"
    assert f"wrote {out}" in captured.out and f"wrote {gif}" not in captured.out
    assert f"error: could not write {gif}: " in captured.err and "No space left" in captured.err
    assert not gif.exists()


def test_protocol_writes_the_json_when_the_trajectory_fails(tmp_path, monkeypatch, capsys):
    def full_disk(*args):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(realaigym, "write_trajectory_csv", full_disk)
    out, csv = tmp_path / "r.json", tmp_path / "t.csv"
    args = ["--env", "PendubotSwingUp-v0", "--protocol", "realaigym-v2", "--policy", "zero"]
    assert evaluate.main([*args, "--json", str(out), "--save-trajectory", str(csv)]) == 1
    captured = capsys.readouterr()
    assert json.loads(out.read_text())["policy"] == "zero"
    assert f"error: could not write {csv}" in captured.err


def _ship(models: Path, folder: str, name: str, source: Path, **meta_changes) -> Path:
    """Copy the agent ``source`` (a .zip beside its .json) to ``models/folder/name``."""
    folder = models / folder
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(source.with_suffix(".zip"), folder / f"{name}.zip")
    meta = json.loads(source.with_suffix(".json").read_text())
    meta.update(meta_changes)
    (folder / f"{name}.json").write_text(json.dumps(meta))
    return folder / f"{name}.zip"


def _shipped(path: str) -> Path:
    pytest.importorskip("stable_baselines3")
    source = MODELS / path
    if not source.with_suffix(".zip").exists():
        pytest.skip(f"no agent {path} shipped")
    return source


def test_a_wrongly_tagged_model_is_a_usage_error(tmp_path, no_work, capsys):
    ppo = _shipped("PendubotThrow-v0/scratch")
    algo = json.loads(ppo.with_suffix(".json").read_text())["algo"]
    wrong = "sac" if algo != "sac" else "td3"
    zip_path = _ship(tmp_path, "PendubotThrow-v0", "scratch", ppo, algo=wrong)
    with pytest.raises(ValueError, match=f"holds a {algo.upper()} model but scratch.json"):
        load_agent(tmp_path, "PendubotThrow-v0", "scratch")
    args = ["--env", "PendubotThrow-v0", "--policy", "scratch", "--models", str(tmp_path)]
    err = _cli_error(args, capsys)
    assert str(zip_path) in err and f"'algo': {wrong!r}" in err and f"set 'algo' to {algo!r}" in err
    # --all and --suite compare check every agent before they start.
    common = ["--episodes", "1", "--models", str(tmp_path), "--out", str(tmp_path / "o")]
    assert str(zip_path) in _cli_error(["--all", "--no-gif", *common], capsys)
    suite = ["--env", "PendubotThrow-v0", "--suite", "compare", *common]
    assert str(zip_path) in _cli_error(suite, capsys)
    assert not (tmp_path / "o").exists()


def test_a_model_of_another_env_is_a_usage_error(tmp_path, no_work, capsys):
    other = _shipped("PendubotSwingUp-v0/scratch")
    zip_path = _ship(tmp_path, "PendubotThrow-v0", "scratch", other, env_id=None)
    with pytest.raises(ValueError, match="observation space has shape"):
        load_agent(tmp_path, "PendubotThrow-v0", "scratch")
    args = ["--env", "PendubotThrow-v0", "--policy", "scratch", "--models", str(tmp_path)]
    err = _cli_error(args, capsys)
    assert str(zip_path) in err and "trained on another env" in err
    # Its .json naming another env id than the folder's is the same mismatch.
    _ship(tmp_path, "PendubotThrow-v0", "scratch", other, env_id="PendubotSwingUp-v0")
    with pytest.raises(ValueError, match="was trained on PendubotSwingUp-v0"):
        load_agent(tmp_path, "PendubotThrow-v0", "scratch")
    # And the RealAIGym protocol's agents: a model with another agent's .json ...
    scratch, residual = _shipped("realaigym/scratch"), _shipped("realaigym/residual")
    _ship(tmp_path, "realaigym", "scratch", scratch)
    shutil.copy(residual.with_suffix(".json"), tmp_path / "realaigym" / "scratch.json")
    protocol = ["--env", "PendubotSwingUp-v0", "--protocol", "realaigym-v2", "--policy", "scratch"]
    protocol += ["--models", str(tmp_path)]
    assert "observation space has shape" in _cli_error(protocol, capsys)
    # ... or one that does not act through TorqueRate.
    _ship(tmp_path, "realaigym", "scratch", other)
    assert "score_agent needs a TorqueRate agent" in _cli_error(protocol, capsys)


def test_an_unreadable_model_or_metadata_is_a_usage_error(tmp_path, no_work, capsys):
    source = _shipped("PendubotThrow-v0/scratch")
    _ship(tmp_path, "PendubotThrow-v0", "scratch", source)
    meta = tmp_path / "PendubotThrow-v0" / "scratch.json"
    meta.write_text("{not json")
    with pytest.raises(ValueError, match="scratch.json is not valid JSON"):
        load_agent(tmp_path, "PendubotThrow-v0", "scratch")
    meta.write_text(source.with_suffix(".json").read_text())
    (tmp_path / "PendubotThrow-v0" / "scratch.zip").write_text("not a zip")
    with pytest.raises(ValueError, match="scratch.zip is not a stable-baselines3 model"):
        load_agent(tmp_path, "PendubotThrow-v0", "scratch")
    args = ["--env", "PendubotThrow-v0", "--policy", "scratch", "--models", str(tmp_path)]
    assert "is not a stable-baselines3 model" in _cli_error(args, capsys)


def test_the_shipped_agents_load_as_before():
    pytest.importorskip("stable_baselines3")
    for zip_path in sorted(MODELS.glob("*/*.zip")):
        model, meta = load_agent(MODELS, zip_path.parent.name, zip_path.stem)
        assert model.observation_space.shape and meta["algo"]
    assert pendubot_gym.ENV_IDS
