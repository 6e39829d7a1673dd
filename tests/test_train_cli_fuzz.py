"""Property-based test of the training command lines (``python -m train``, its
``ship`` and ``distill``): whatever arguments and configuration files they are
given, they train (exit 0), answer with exit code 2 and one line, or exit 1 with
one line for a file system error, never a traceback (issue 27: "the CLIs never
print a traceback for bad input").

Every generated training command starts from settings that make a valid run a
second's work (64 steps, a 16-unit network, episodes of 0.3 s); the generated
arguments come after them and override them where they name the same key."""

from __future__ import annotations

import itertools
import json

import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from train.__main__ import main  # noqa: E402

CHEAP = ["--timesteps", "64", "--no-progress", "--hp", "eval_episodes=1"]
CHEAP += ["policy_kwargs={net_arch: [16]}", "env_kwargs={dt: 0.01, episode_time: 0.3}"]
#: For SAC and TD3 (their n_steps would be n-step returns), and for PPO.
OFF_POLICY = ["learning_starts=16", "batch_size=16", "buffer_size=256"]
ON_POLICY = ["n_steps=32", "batch_size=16"]
#: A value for each kind of key: good ones, out of range, of the wrong type, not YAML.
VALUES = st.sampled_from(
    [
        "0",
        "1",
        "-1",
        "2.5",
        "1e-3",
        "1e9",
        "nan",
        "inf",
        "true",
        "maybe",
        "null",
        "[]",
        "[1, 2]",
        "{}",
        "{foo: 1}",
        "{dt: 0.01}",
        "{",
        "[1",
        "'a",
        ": x",
        "",
    ]
)
KEYS = st.sampled_from(
    [
        "eval_freq",
        "checkpoint_freq",
        "eval_episodes",
        "normalize",
        "n_envs",
        "learning_rate",
        "gamma",
        "tau",
        "batch_size",
        "condition",
        "env_kwargs",
        "policy_kwargs",
        "residual_scale",
        "top_bonus",
        "random_starts",
        "select_by",
        "init_model",
        "action_noise",
        "foo",
        "",
    ]
)
HP = st.one_of(
    st.tuples(KEYS, VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"),
    st.tuples(KEYS, VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"),
    st.tuples(KEYS, VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"),
    st.sampled_from(["novalue", "=1", "==", "n_timesteps"]),
)
NUMBERS = st.sampled_from(["0", "-1", "1", "2", "x", "1.5", ""])
YAMLS = st.sampled_from(
    [
        "",
        "- 1\n",
        "default: {learning_rate: 1.0e-3}\n",
        "default: 5\n",
        "default: {env_kwargs: 5}\n",
        "PendubotSwingUp-v0: {eval_freq: 0}\n",
        "default: {gamma: 2}\n",
        "{\n",
        "default: {foo: 1}\n",
    ]
)
FOLDERS = st.sampled_from(["new", "run", "file", "empty", "deep/new"])
_EXAMPLE = itertools.count()


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A folder with one finished tiny SAC run (``run``), a file, an empty folder."""
    root = tmp_path_factory.mktemp("fuzz")
    base = ["--env", "PendubotSwingUp-v0", "--algo", "sac", *CHEAP, *OFF_POLICY]
    assert main([*base, "--out", str(root / "run")]) == 0
    (root / "file").write_text("a file, not a folder")
    (root / "empty").mkdir()
    return root


@st.composite
def train_argvs(draw):
    env = draw(st.sampled_from(["PendubotSwingUp-v0"] * 4 + ["Nope-v9", ""]))
    algo = draw(st.sampled_from(["sac", "td3", "ppo"] * 2 + ["dqn", ""]))
    argv = ["--env", env, "--algo", algo, *CHEAP, *(ON_POLICY if algo == "ppo" else OFF_POLICY)]
    argv += draw(st.lists(HP, min_size=0, max_size=2))
    for flag in ("--timesteps", "--n-envs", "--seed"):
        if draw(st.integers(0, 5)) == 0:
            argv += [flag, draw(NUMBERS)]
    if draw(st.integers(0, 5)) == 0:
        argv += ["--condition", draw(st.sampled_from(["nominal", "randomized", "bogus", ""]))]
    if draw(st.booleans()):
        argv.append("--residual")
    if draw(st.integers(0, 3)) == 0:
        argv.append("--resume")
    yaml_text = draw(YAMLS) if draw(st.integers(0, 3)) == 0 else None
    return argv, draw(FOLDERS), yaml_text


def _code_and_err(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def _check(argv, code, err) -> None:
    last = err.strip().splitlines()[-1] if err.strip() else ""
    hypothesis.event(f"exit {code}: {last[:60]}")  # --hypothesis-show-statistics
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code:  # what is wrong, in one line
        lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("WARNING")]
        assert lines and lines[-1].startswith("python -m train") and "error" in lines[-1], (
            argv,
            err,
        )


_SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@settings(max_examples=120, **_SETTINGS)
@given(case=train_argvs())
def test_train_runs_or_answers_in_one_line_never_a_traceback(case, made, tmp_path, capsys):
    argv, folder, yaml_text = case
    if folder in ("run", "file"):
        out = made / folder
    else:  # a folder of this example's own (hypothesis shares tmp_path)
        out = tmp_path / f"{next(_EXAMPLE)}" / folder
        if folder == "empty":
            out.mkdir(parents=True)
    argv = [*argv, "--out", str(out)]
    if yaml_text is not None:
        (tmp_path / "hp.yml").write_text(yaml_text)
        argv += ["--config", str(tmp_path / "hp.yml")]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)
    if folder == "run":  # the finished run is a run still: nothing of it lost
        assert json.loads((made / "run" / "summary.json").read_text())["num_timesteps"] >= 64


@st.composite
def ship_argvs(draw, root):
    folder = draw(st.sampled_from(["run", "file", "empty", "none"]))
    argv = ["ship", str(root / folder)]
    if draw(st.integers(0, 5)):
        argv += ["--name", draw(st.sampled_from(["scratch", "residual", "x"]))]
    if draw(st.booleans()):
        model = draw(st.sampled_from(["best", "final", "other", "run/checkpoint/model.zip"]))
        argv += ["--model", str(root / model) if "/" in model else model]
    if draw(st.booleans()):
        argv += ["--steps", draw(NUMBERS)]
    if draw(st.booleans()):
        argv += ["--task", draw(st.sampled_from(["swingup", "", "a/b"]))]
    if draw(st.booleans()):
        argv.append("--replace")
    return argv


@settings(max_examples=60, **_SETTINGS)
@given(data=st.data())
def test_ship_ships_or_answers_in_one_line_never_a_traceback(data, made, tmp_path, capsys):
    argv = data.draw(ship_argvs(made))
    # Never the source tree's models folder: a models folder of its own, or under a file.
    models = data.draw(st.sampled_from([tmp_path / "models", made / "file" / "models"]))
    argv += ["--models", str(models)]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)


@settings(max_examples=40, **_SETTINGS)
@given(data=st.data())
def test_distill_answers_bad_input_in_one_line_never_a_traceback(data, made, capsys):
    folder = data.draw(st.sampled_from(["run", "file", "empty", "none"]))
    argv = ["distill", str(made / folder)]
    counts = {k: data.draw(NUMBERS) for k in ("--history", "--iterations", "--episodes")}
    if folder == "run":  # a valid command runs DAgger for minutes: one count is bad
        bad = data.draw(st.sampled_from(sorted(counts)))
        counts[bad] = data.draw(st.sampled_from(["0", "-1", "x", ""]))
    for flag, value in counts.items():
        argv += [flag, value]
    if data.draw(st.booleans()):
        argv += ["--out", str(made / "distilled")]
    code, err = _code_and_err(argv, capsys)
    assert code == 2, (argv, code, err)
    _check(argv, code, err)


def test_distill_with_a_history_of_one_is_a_usage_error(made, capsys):
    """Found by the test above in CI (a run folder and --history 1): the
    ObservationHistory's ValueError was a traceback after the teacher was loaded."""
    argv = ["distill", str(made / "run"), "--history", "1", "--iterations", "1"]
    code, err = _code_and_err(argv, capsys)
    assert code == 2 and "--history must be >= 2" in err.splitlines()[-1], err
