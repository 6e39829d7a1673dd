"""Nothing lost (issue 27): a run killed at any moment resumes to the run it would
have been; one writer per run folder; a run that fails before its first checkpoint
never blocks the next command; bad input is one line and exit code 2.

The killed runs are forked from this process (stable-baselines3 and torch are
imported once), each running ``python -m train``'s ``main`` in the child."""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import random
import signal
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from train.__main__ import main  # noqa: E402
from train.checkpoints import CHECKPOINTS, latest_checkpoint  # noqa: E402

ENV = "PendubotSwingUp-v0"
# Episodes of 50 steps (the swing-up never terminates early), 2 envs: every episode
# of both envs ends at a run step that is a multiple of 100, checkpoints every 200,
# so a resumed run's Monitor rows can match an uninterrupted run's one for one.
ARGS = [
    "--env",
    ENV,
    "--algo",
    "sac",
    "--timesteps",
    "1200",
    "--no-progress",
    "--hp",
    "n_envs=2",
    "learning_starts=100",
    "batch_size=32",
    "buffer_size=4000",
    "checkpoint_freq=200",
    "eval_freq=300",
    "eval_episodes=1",
    "normalize=true",
    "env_kwargs={dt: 0.01, episode_time: 0.5}",
    "policy_kwargs={net_arch: [16]}",
]


# --- running the CLI in a forked child ----------------------------------------------
@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """One short run in this process first: the children forked after it inherit
    what its first steps compile and load (about 2 s each otherwise)."""
    out = tmp_path_factory.mktemp("warm") / "run"
    assert main([*ARGS[:4], "--timesteps", "64", *ARGS[6:], "--out", str(out)]) == 0


def _install_fault(fault: tuple[str, int]) -> None:
    """In the child: die (``os._exit(9)``, as a kill: no cleanup) at the ``nth``
    checkpoint this process writes, at the place ``what`` names: inside the write of
    that file (half of it on disk), after every file but before the switch
    (``"switch"``), or after the switch but before the link (``"link"``); or at the
    ``nth`` evaluation, once its row is in ``evaluations.json`` but before the best
    model is chosen and saved (``"evaluations.json"``)."""
    from train import checkpoints, run

    what, nth = fault
    seen = {"n": 0}

    def due(hit: bool) -> bool:
        if hit:
            seen["n"] += 1
        return hit and seen["n"] == nth

    write_file, fsync_dir, point_link = (
        checkpoints._write_file,
        checkpoints._fsync_dir,
        checkpoints._point_link,
    )

    def faulty_write(path, write):
        if due(Path(path).name == what):
            write(path)
            os.truncate(path, os.path.getsize(path) // 2)
            os._exit(9)
        write_file(path, write)

    def faulty_fsync(folder):
        if due(what == "switch" and Path(folder).name.startswith(".partial")):
            os._exit(9)
        fsync_dir(folder)

    def faulty_link(run_dir, folder):
        if due(what == "link"):
            os._exit(9)
        point_link(run_dir, folder)

    write_json = run.write_json_atomic
    evaluated = {"n": 0}

    def faulty_json(path, data):
        write_json(path, data)
        if what == "evaluations.json" and Path(path).name == what:
            evaluated["n"] += 1
            if evaluated["n"] == nth:
                os._exit(9)

    run.write_json_atomic = faulty_json
    checkpoints._write_file = faulty_write
    checkpoints._fsync_dir = faulty_fsync
    checkpoints._point_link = faulty_link


def _fork_cli(out: Path, argv: list[str], fault=None, log: Path | None = None) -> int:
    """Fork a child that runs ``main(argv + --out out)`` (with ``--resume`` once the
    folder holds a run) and exits with its code; returns the child's pid."""
    pid = os.fork()
    if pid:
        return pid
    code = 70
    try:
        import torch

        torch.set_num_threads(1)
        fd = os.open(log or os.devnull, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        if fault is not None:
            _install_fault(fault)
        resume = ["--resume"] if (out / "config.yml").exists() else []
        code = main([*argv, "--out", str(out), *resume])
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 71
    finally:
        os._exit(code)


def _wait(pid: int, kill_after: float | None = None) -> int:
    """The child's exit code (-signal if killed), SIGKILLed after ``kill_after`` s."""
    start = time.monotonic()
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if kill_after is not None and time.monotonic() - start > kill_after:
            os.kill(pid, signal.SIGKILL)
            kill_after = None
        time.sleep(0.01)


def _done(pid: int) -> bool:
    """Whether the child has exited (then reaped)."""
    return os.waitpid(pid, os.WNOHANG)[0] != 0


def _step(out: Path) -> int:
    """The step of the run's latest complete checkpoint."""
    return json.loads((latest_checkpoint(out) / "state.json").read_text())["num_timesteps"]


# --- what a finished run holds --------------------------------------------------------
def _weights(path: Path) -> str:
    """A digest of every tensor of a model file (the policy's and the optimizers')."""
    from stable_baselines3.common.save_util import load_from_zip_file

    _, params, _ = load_from_zip_file(path)
    h = hashlib.sha256()
    for name in sorted(params):
        for key, value in sorted(_tensors(params[name])):
            h.update(f"{name}.{key}".encode())
            h.update(value.numpy().tobytes())
    return h.hexdigest()


def _tensors(tree, prefix=""):
    """The (key, tensor) leaves of a state dict (optimizers' nest lists and dicts)."""
    import torch

    if isinstance(tree, torch.Tensor):
        yield prefix, tree
    elif isinstance(tree, dict):
        for k, v in tree.items():
            yield from _tensors(v, f"{prefix}/{k}")
    elif isinstance(tree, (list, tuple)):
        for i, v in enumerate(tree):
            yield from _tensors(v, f"{prefix}/{i}")


def _outcome(out: Path) -> dict:
    """What must not depend on interruptions: the step counts, the buffer and its
    contents, the evaluations (the live timeline, every value but the wall-clock
    time), each env's Monitor timeline with its returns, and the final and best
    models' weights."""
    from stable_baselines3.common.save_util import load_from_zip_file

    ckpt = latest_checkpoint(out)
    state = json.loads((ckpt / "state.json").read_text())
    data, _, _ = load_from_zip_file(ckpt / "model.zip")
    buffer = None
    if (ckpt / "replay_buffer.pkl").exists():
        with open(ckpt / "replay_buffer.pkl", "rb") as f:
            b = pickle.load(f)
        content = hashlib.sha256(b.observations.tobytes() + b.actions.tobytes()).hexdigest()
        buffer = (b.size(), b.pos, b.full, content)
    summary = json.loads((out / "summary.json").read_text())
    rows = json.loads((out / "evaluations.json").read_text())
    monitor = {}
    for path in sorted((out / "monitor").glob("*.monitor.csv")):
        lines = path.read_text().splitlines()[2:]
        monitor[path.name] = [tuple(r.split(",")[i] for i in (0, 1, 3)) for r in lines]
    return {
        "summary_steps": summary["num_timesteps"],
        "stopped": summary["stopped"],
        "state_steps": state["num_timesteps"],
        "model_steps": data["num_timesteps"],
        "updates": data["_n_updates"],
        "buffer": buffer,
        "evaluations": [
            {k: v for k, v in r.items() if k != "wall_time_s"}
            for r in rows
            if not r.get("superseded")
        ],
        "monitor": monitor,
        "final_weights": _weights(out / "final_model.zip"),
        "best_weights": _weights(out / "best_model.zip"),
    }


def _leftovers(out: Path) -> list[str]:
    """Partial checkpoints, temporary files, more than one checkpoint, a wrong link."""
    bad = [str(p) for p in out.rglob("*.tmp")]
    bad += [p.name for p in (out / CHECKPOINTS).iterdir() if not p.name.isdigit()]
    if len(list((out / CHECKPOINTS).iterdir())) != 1:
        bad.append("several checkpoints")
    if (out / "checkpoint").resolve() != latest_checkpoint(out).resolve():
        bad.append("the link is not the latest checkpoint")
    return bad


def test_a_run_killed_at_any_moment_resumes_to_the_uninterrupted_run(warm, tmp_path):
    """Killed inside each checkpoint file's write, between the files and the switch,
    between the switch and the link, between an evaluation's row and its best
    model, and at 8 seeded random moments (some before the
    first checkpoint, some before config.yml), resumed each time: the final step
    count, model, buffer, evaluation steps and Monitor timelines are those of the
    uninterrupted run, and no partial file is left."""
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    log = tmp_path / "children.log"
    reference = _fork_cli(straight, ARGS, log=log)  # runs alongside the killed one
    faults = [
        ("model.zip", 1),
        ("vecnormalize.pkl", 2),
        ("replay_buffer.pkl", 1),
        ("state.json", 2),
        ("switch", 1),
        ("evaluations.json", 1),
        ("link", 2),
        ("evaluations.json", 1),
    ]
    codes = [_wait(_fork_cli(killed, ARGS, fault, log)) for fault in faults]
    assert codes == [9] * len(faults), log.read_text()[-3000:]
    rng = random.Random(27)
    for _ in range(8):
        code = _wait(_fork_cli(killed, ARGS, log=log), kill_after=rng.uniform(0.0, 2.0))
        assert code in (0, -signal.SIGKILL), log.read_text()[-3000:]
        if code == 0:  # finished before the kill: start the run again
            break
    else:
        assert _wait(_fork_cli(killed, ARGS, log=log)) == 0, log.read_text()[-3000:]
    assert _wait(reference) == 0, log.read_text()[-3000:]
    expected = _outcome(straight)
    assert expected["summary_steps"] == 1200 and expected["buffer"][0] == 600
    assert [r["num_timesteps"] for r in expected["evaluations"]] == [0, 300, 600, 900, 1200]
    assert _outcome(killed) == expected
    assert _leftovers(killed) == []


# TD3 with Gaussian action noise and PPO, one env step in 5 a checkpoint's: episodes
# of 50 steps are in progress at every checkpoint (128 run steps of 2 envs apart).
# One native batch (train.native), its state pickled whole, with the shipped start and
# reward shaping (td3, ppo) or without (ppo-batch); a DummyVecEnv of single envs, a
# condition per env (ppo-dummy).
MID_EPISODE = {
    "td3": ["learning_starts=100", "batch_size=32", "buffer_size=4000", "action_noise=0.1"],
    "ppo": ["n_steps=64", "batch_size=32", "n_epochs=2"],
    "ppo-batch": ["n_steps=64", "batch_size=32", "n_epochs=2", "random_starts=0"]
    + ["target_starts=0", "balance_first=0", "top_bonus=0"],
    "ppo-dummy": ["n_steps=64", "batch_size=32", "n_epochs=2", "condition=[nominal, mass+20]"],
}


@pytest.mark.parametrize("algo", sorted(MID_EPISODE))
def test_killed_mid_episode_the_resumed_run_ends_with_the_uninterrupted_weights(
    warm, tmp_path, algo
):
    """TD3 and PPO, one torch thread, killed once each of 3 checkpoints taken
    mid-episode is written, resumed each time: the final and best weights, the
    buffer, the evaluations and the Monitor returns are the uninterrupted run's, bit
    for bit (the checkpoint keeps the random generators and the envs' episodes in
    progress, :mod:`train.live_state`)."""
    argv = ["--env", ENV, "--algo", algo.split("-")[0], "--timesteps", "768", "--no-progress"]
    argv.append("--hp")
    argv += ["n_envs=2", "checkpoint_freq=128", "eval_freq=256", "eval_episodes=1"]
    argv += ["normalize=true", "env_kwargs={dt: 0.01, episode_time: 0.5}"]
    argv += ["policy_kwargs={net_arch: [16]}", *MID_EPISODE[algo]]
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    log = tmp_path / "children.log"
    reference = _fork_cli(straight, argv, log=log)
    for step in (128, 384, 640):
        pid = _fork_cli(killed, argv, log=log)
        while latest_checkpoint(killed) is None or _step(killed) < step:
            assert not _done(pid), log.read_text()[-3000:]  # it was to be killed first
            time.sleep(0.005)
        os.kill(pid, signal.SIGKILL)
        assert _wait(pid) == -signal.SIGKILL, log.read_text()[-3000:]
        assert _step(killed) >= step
    assert _wait(_fork_cli(killed, argv, log=log)) == 0, log.read_text()[-3000:]
    assert _wait(reference) == 0, log.read_text()[-3000:]
    expected = _outcome(straight)
    assert expected["summary_steps"] == 768
    assert [r["num_timesteps"] for r in expected["evaluations"]] == [0, 256, 512, 768]
    assert _outcome(killed) == expected
    batch = (killed / "monitor" / "batch.monitor.csv").exists()
    assert batch == (not algo.endswith("-dummy"))


# --- the lock -------------------------------------------------------------------------
def _config(**over):
    from train.config import load_config

    hp = {
        "n_timesteps": 96,
        "learning_starts": 32,
        "batch_size": 16,
        "buffer_size": 500,
        "eval_freq": 10**9,
        "checkpoint_freq": 10**9,
        "eval_episodes": 1,
        "env_kwargs": {"dt": 0.01, "episode_time": 0.3},
        "policy_kwargs": {"net_arch": [8]},
    }
    return load_config(ENV, "sac", overrides=dict(hp, **over))


def test_a_second_writer_is_refused_and_a_killed_runs_lock_dies_with_it(tmp_path):
    from train.lock import RunLock
    from train.run import Run

    out = tmp_path / "run"
    out.mkdir()
    with RunLock(out):  # another run holds the folder
        with pytest.raises(ValueError, match=r"is in use by another run \(process \d+\)"):
            Run(out, ENV, "sac", config=_config()).train(progress=False)
    assert not (out / "config.yml").exists() and not (out / "monitor").exists()
    # A process killed while it holds the lock does not block the folder.
    pid = os.fork()
    if pid == 0:
        try:
            RunLock(out).acquire()
            time.sleep(60)
        finally:
            os._exit(0)
    time.sleep(0.3)
    with pytest.raises(ValueError, match=f"process {pid}"):
        RunLock(out).acquire()
    os.kill(pid, signal.SIGKILL)
    assert _wait(pid) == -signal.SIGKILL
    summary = Run(out, ENV, "sac", config=_config()).train(progress=False)
    assert summary["num_timesteps"] == 96


def test_two_runs_into_one_folder_one_is_refused_with_one_line(warm, tmp_path, capsys):
    """Two CLI runs at once into one --out: the second exits 2 with one line, the
    first finishes its run alone."""
    out = tmp_path / "run"
    argv = [*ARGS[:4], "--timesteps", "400", *ARGS[6:], "--out", str(out)]
    first = _fork_cli(out, argv[:-2], log=tmp_path / "first.log")
    deadline = time.monotonic() + 60
    while not (out / ".lock").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and "is in use by another run" in err
    assert _wait(first) == 0, (tmp_path / "first.log").read_text()[-2000:]
    assert json.loads((out / "summary.json").read_text())["num_timesteps"] == 400


# --- failures before the first checkpoint ---------------------------------------------
def test_a_full_disk_at_the_first_checkpoint_leaves_a_run_that_starts_again(tmp_path, monkeypatch):
    import errno

    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from train.run import Run

    out = tmp_path / "run"
    real = OffPolicyAlgorithm.save_replay_buffer

    def full(self, path):  # half the buffer on disk, then the disk is full
        real(self, path)
        os.truncate(path, os.path.getsize(path) // 2)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(OffPolicyAlgorithm, "save_replay_buffer", full)
    with pytest.raises(OSError, match="No space left"):
        Run(out, ENV, "sac", config=_config()).train(progress=False)
    assert (out / "config.yml").exists() and latest_checkpoint(out) is None
    assert not list(out.rglob("*.tmp")) and not list(out.rglob(".partial*"))
    monkeypatch.setattr(OffPolicyAlgorithm, "save_replay_buffer", real)
    # The same command again: a new run (not "holds a run already").
    assert Run(out, ENV, "sac", config=_config()).train(progress=False)["num_timesteps"] == 96
    rows = json.loads((out / "evaluations.json").read_text())
    assert [r["num_timesteps"] for r in rows] == [0, 96]
    # A full disk at a later checkpoint keeps the earlier one, whole.
    monkeypatch.setattr(OffPolicyAlgorithm, "save_replay_buffer", full)
    with pytest.raises(OSError):
        Run(out, ENV, "sac", config=_config(n_timesteps=192)).train(resume=True, progress=False)
    monkeypatch.setattr(OffPolicyAlgorithm, "save_replay_buffer", real)
    assert json.loads((latest_checkpoint(out) / "state.json").read_text())["num_timesteps"] == 96
    summary = Run(out, ENV, "sac", config=_config(n_timesteps=192)).train(
        resume=True, progress=False
    )
    assert summary["num_timesteps"] == 192


def test_a_run_killed_before_its_first_checkpoint_starts_again(warm, tmp_path):
    """SIGKILLed once its config.yml is written, before its first checkpoint: the
    command again (with --resume, as the folder holds a run) trains the whole run."""
    out = tmp_path / "run"
    log = tmp_path / "log"
    pid = _fork_cli(out, ARGS, log=log)
    deadline = time.monotonic() + 60
    while not (out / "config.yml").exists() and time.monotonic() < deadline:
        time.sleep(0.002)
    os.kill(pid, signal.SIGKILL)
    assert _wait(pid) == -signal.SIGKILL
    assert (out / "config.yml").exists() and latest_checkpoint(out) is None
    assert _wait(_fork_cli(out, ARGS, log=log)) == 0, log.read_text()[-2000:]
    ok = _outcome(out)
    assert ok["summary_steps"] == 1200 and ok["buffer"][0] == 600
    assert [r["num_timesteps"] for r in ok["evaluations"]] == [0, 300, 600, 900, 1200]


def test_an_algorithm_value_stable_baselines3_would_train_to_nan_on_is_refused(tmp_path):
    from train.config import load_config

    with pytest.raises(ValueError, match=r"tau must be a number in \(0, 1\], got -1"):
        load_config(ENV, "sac", overrides={"tau": -1})


# --- bad input: exit code 2 and one line ----------------------------------------------
def _cli_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_bad_input_is_one_line_and_exit_code_2(tmp_path, capsys):
    base = ["--env", ENV, "--algo", "sac", "--no-progress"]
    out = tmp_path / "none"
    err = _cli_error(capsys, [*base, "--out", str(out), "--resume"])
    assert "holds no run to resume; start it without --resume" in err
    assert not out.exists()  # nor does it make the folder
    empty = tmp_path / "empty.yml"
    empty.write_text("")
    err = _cli_error(capsys, [*base, "--config", str(empty), "--out", str(tmp_path / "e")])
    assert "empty.yml is empty" in err
    (tmp_path / "list.yml").write_text("- 1\n")
    assert "must map section names" in _cli_error(
        capsys, [*base, "--config", str(tmp_path / "list.yml")]
    )
    (tmp_path / "five.yml").write_text("default: {env_kwargs: 5}\n")
    err = _cli_error(capsys, [*base, "--config", str(tmp_path / "five.yml")])
    assert "env_kwargs must be a mapping" in err
    (tmp_path / "foo.yml").write_text("default: {env_kwargs: {foo: 1}}\n")
    err = _cli_error(
        capsys, [*base, "--config", str(tmp_path / "foo.yml"), "--out", str(tmp_path / "foo")]
    )
    assert "env_kwargs {'foo': 1} do not fit PendubotSwingUp-v0" in err and "foo" in err
    assert not (tmp_path / "foo" / "config.yml").exists()


def test_a_truncated_replay_buffer_is_a_clear_error(tmp_path, capsys):
    from train.run import Run

    out = tmp_path / "run"
    Run(out, ENV, "sac", config=_config()).train(progress=False)
    buffer = latest_checkpoint(out) / "replay_buffer.pkl"
    os.truncate(buffer, buffer.stat().st_size // 2)
    argv = ["--env", ENV, "--algo", "sac", "--no-progress", "--out", str(out), "--resume"]
    argv += ["--hp", "n_timesteps=192", "learning_starts=32", "batch_size=16"]
    argv += ["buffer_size=500", "eval_episodes=1", "policy_kwargs={net_arch: [8]}"]
    argv += ["env_kwargs={dt: 0.01, episode_time: 0.3}"]
    err = _cli_error(capsys, argv)
    assert "replay_buffer.pkl has" in err and "truncated" in err


def test_a_monitor_row_cut_by_a_kill_is_dropped_on_resume(tmp_path):
    """A kill inside the Monitor's write of a row leaves half a line; the resume
    drops it (not appending the next row to it) and moves the rows after the
    checkpoint as for any resume."""
    from train.monitor import supersede_episodes

    log = tmp_path / "env0.monitor.csv"
    header = '#{"t_start": 1.0, "env_id": "x"}\nr,l,t,run_step\n'
    log.write_text(header + "1.0,50,0.1,100\n2.0,50,0.2,200\n3.0,50,0.3,300\n4.5,5")
    supersede_episodes(tmp_path, 200)
    assert log.read_text() == header + "1.0,50,0.1,100\n2.0,50,0.2,200\n"
    lost = (tmp_path / "env0.superseded.csv").read_text()
    assert lost == "r,l,t,run_step\n3.0,50,0.3,300\n"
    log.write_text(header + "1.0,50,0.1,100\n2.0,5")  # nothing after the checkpoint
    supersede_episodes(tmp_path, 200)
    assert log.read_text() == header + "1.0,50,0.1,100\n"


def test_a_resume_of_another_kind_of_run_and_an_out_that_is_a_file_are_refused(tmp_path, capsys):
    """Found by tests/test_train_cli_fuzz.py: a resume with another --residual or
    --seed fed the folder's model to other envs (a ValueError over several lines
    from stable-baselines3); an --out that is a file was a FileExistsError, exit 1."""
    from train.run import Run

    out = tmp_path / "run"
    Run(out, ENV, "sac", config=_config()).train(progress=False)
    hp = ["--hp", "learning_starts=32", "batch_size=16", "buffer_size=500", "eval_episodes=1"]
    hp += ["policy_kwargs={net_arch: [8]}", "env_kwargs={dt: 0.01, episode_time: 0.3}"]
    base = ["--env", ENV, "--algo", "sac", "--no-progress", "--timesteps", "192", *hp]
    err = _cli_error(capsys, [*base, "--residual", "--out", str(out), "--resume"])
    assert "holds a run of residual False, not residual True" in err
    err = _cli_error(capsys, [*base, "--seed", "3", "--out", str(out), "--resume"])
    assert "holds a run of seed 0, not seed 3" in err
    assert json.loads((out / "summary.json").read_text())["num_timesteps"] == 96
    (tmp_path / "file").write_text("x")
    err = _cli_error(capsys, [*base, "--out", str(tmp_path / "file")])
    assert "is a file, not a run folder" in err
    err = _cli_error(capsys, [*base, "env_kwargs={dt: 0.01", "--out", str(tmp_path / "b")])
    assert "the value is not YAML" in err


@pytest.mark.parametrize("algo", ["sac", "ppo", "ppo-shaped"])
def test_a_run_on_the_native_batch_is_the_run_on_dummy_vec_env(tmp_path, monkeypatch, algo):
    """Issue 28: with several training envs and nothing per env, a run trains on one
    native batch (train.native); its final weights, evaluations and Monitor episodes
    are those of the same run on a DummyVecEnv of single envs, bit for bit; with the
    shipped swing-up's start and reward shaping too (ppo-shaped)."""
    from train import run as run_module
    from train.config import load_config
    from train.run import Run

    over = {"n_envs": 3, "n_timesteps": 240, "eval_freq": 120, "normalize": True}
    over |= {"eval_episodes": 1, "checkpoint_freq": 10**9, "random_starts": 0.0}
    over |= {"target_starts": 0.0, "balance_first": 0, "top_bonus": 0.0}
    over |= {"env_kwargs": {"dt": 0.01, "episode_time": 0.3}, "policy_kwargs": {"net_arch": [8]}}
    if algo == "ppo-shaped":
        algo = "ppo"
        over |= {"random_starts": 0.3, "target_starts": 0.4, "balance_first": 90}
        over |= {"top_bonus": 1.0}
    if algo == "ppo":
        over |= {"n_steps": 40, "batch_size": 40, "n_epochs": 2}
    else:
        over |= {"learning_starts": 32, "batch_size": 16, "buffer_size": 500}
    config = load_config(ENV, algo, overrides=over)
    native = Run(tmp_path / "native", ENV, algo, config=config)
    native.train(progress=False)
    assert (tmp_path / "native" / "monitor" / "batch.monitor.csv").exists()
    monkeypatch.setattr(run_module, "native_blocker", lambda *a: "forced off by the test")
    Run(tmp_path / "dummy", ENV, algo, config=config).train(progress=False)
    assert not (tmp_path / "dummy" / "monitor" / "batch.monitor.csv").exists()

    def episodes(out):
        rows = []
        for path in sorted((out / "monitor").glob("*.monitor.csv")):
            rows += [
                tuple(r.split(",")[i] for i in (0, 1, 3)) for r in path.read_text().splitlines()[2:]
            ]  # noqa: E501
        return sorted(rows, key=lambda r: (int(r[2]), r))

    a, b = _outcome(tmp_path / "native"), _outcome(tmp_path / "dummy")
    assert sorted(episodes(tmp_path / "native")) == sorted(episodes(tmp_path / "dummy"))
    a.pop("monitor"), b.pop("monitor")
    assert a == b
