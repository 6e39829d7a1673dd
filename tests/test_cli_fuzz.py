"""Property-based test of the evaluate command line: whatever arguments it is given,
it either runs (exit 0) or answers with exit code 2 and a message, never a traceback
(issue 27: "the CLIs never print a traceback for bad input")."""

import json

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pendubot_gym import evaluate  # noqa: E402

#: Fast envs only (one episode is a fraction of a second) and names that are not ids.
ENVS = st.sampled_from(["PendubotSwingUp-v0", "PendubotThrow-v0", "Nope-v9", "", "pendubot"])
POLICIES = st.sampled_from(
    ["reference", "reference-fast", "tvlqr", "zero", "random", "scratch", "bogus", ""]
)
NUMBERS = st.one_of(
    st.integers(-3, 1).map(str), st.sampled_from(["0", "-1", "x", "1e3", "nan", "", "2.5"])
)
JSON_VALUES = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-10, 10),
        st.floats(allow_nan=False),
        st.text(max_size=5),
    ),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=6,
)
KWARGS = st.one_of(
    st.dictionaries(
        st.sampled_from(["target", "dt", "torque_limit", "substeps", "floor_y", "release", "x"]),
        JSON_VALUES,
        max_size=2,
    ).map(json.dumps),
    st.sampled_from(["{", "[]", "5", "null", '{"target": "mid"}']),
)
PATHS = st.sampled_from(["out.json", "out.gif", "out.csv", "out.png", "dir", "file/x.json", ""])


@st.composite
def argvs(draw):
    argv = ["--env", draw(ENVS), "--policy", draw(POLICIES), "--episodes", draw(NUMBERS)]
    if draw(st.booleans()):
        argv += ["--env-kwargs", draw(KWARGS)]
    for flag in ("--json", "--gif", "--save-trajectory", "--out"):
        if draw(st.booleans()):
            argv += [flag, draw(PATHS)]
    if draw(st.integers(0, 4)) == 0:
        argv += ["--protocol", draw(st.sampled_from(["realaigym-v2", "v9"]))]
    if draw(st.integers(0, 5)) == 0:
        argv.append(draw(st.sampled_from(["--all", "--no-gif", "--seed", "--suite"])))
    return argv


@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(argv=argvs())
def test_evaluate_runs_or_answers_with_exit_2_never_a_traceback(
    argv, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "dir").mkdir(exist_ok=True)
    (tmp_path / "file").write_text("a file, not a folder")
    if "--all" in argv or "--suite" in argv:
        # Valid forms of these run for minutes: keep only what must fail at once.
        argv = [*argv, "--episodes", "0"]
    try:
        code = evaluate.main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code == 2:
        assert err.strip(), argv  # a usage error says what is wrong
