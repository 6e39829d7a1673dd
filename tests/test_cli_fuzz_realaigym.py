"""Property-based test of ``python -m pendubot_gym.realaigym`` (its ``conditions``,
``profile`` and ``score``): whatever arguments and trajectory files it is given, it
runs (exit 0), answers with exit code 2 and one line, or exits 1 with one line for a
file system error, never a traceback (issue 27: "the CLIs never print a traceback for
bad input").

``conditions`` and ``profile`` run for minutes when their arguments are good: every
generated command of theirs holds at least one bad argument, and must be refused at
once. ``score`` is fast: its commands are good or bad, and read files that are good,
missing, empty, truncated or not CSV at all."""

from __future__ import annotations

import gzip
import itertools

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pendubot_gym.realaigym import protocol as ra  # noqa: E402
from pendubot_gym.realaigym.__main__ import main  # noqa: E402
from pendubot_gym.realaigym.scoring import MODELS_TASK  # noqa: E402

PROG = "python -m pendubot_gym.realaigym"
_SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def values(good, bad, either=()):
    """(value, is_bad) pairs of an argument: ``good`` ones (False), ``bad`` ones (True)
    and ones ``either`` way (None: no exit code is asserted)."""
    pairs = [(v, False) for v in good] + [(v, True) for v in bad]
    return st.sampled_from(pairs + [(v, None) for v in either])


def badness(flags) -> bool | None:
    """True if one value is bad, else None if one may be either, else False."""
    flags = list(flags)
    return True if True in flags else None if None in flags else False


#: Counts: good, out of range, of the wrong type, empty.
BAD_NUMBERS = ["0", "-1", "1e9", "nan", "inf", "x", "1.5", ""]
COUNTS = values(["1", "2"], BAD_NUMBERS)
SEEDS = values(["0", "7"], ["-1", "x", "1.5", "nan", ""])
#: JSON outputs: fine, a folder, under a file, of the wrong suffix, empty.
OUTS = values(["out.json", "new/out.json"], ["dir", "file/x.json", "out.csv", ""])
#: --models: an empty folder (no agents: fine), missing, a file, under a file, and
#: folders whose agent does not load (its JSON missing a key, empty, cut short; its zip junk).
MODELS = values(["dir"], ["missing", "file", "file/models", "noalgo", "empty", "cut", "junk"])
#: Options that do not exist, a value without its option, an option without its value.
JUNK = st.sampled_from(["--bogus", "-x", "extra", "--out"])
_EXAMPLE = itertools.count()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Trajectory files: good (plain, gzip, the leaderboard's column names), and bad."""
    root = tmp_path_factory.mktemp("fuzz_realaigym")
    n = 40
    T = ra.DT * np.arange(n)
    X = np.column_stack([np.linspace(0, 3, n), np.zeros(n), np.ones(n), np.zeros(n)])
    U = np.column_stack([np.sin(T), np.zeros(n)])
    ra.write_trajectory_csv(root / "good.csv", T, X, U)
    good = (root / "good.csv").read_text()
    (root / "good.csv.gz").write_bytes(gzip.compress(good.encode()))
    columns = "pos1,pos2,vel1,vel2,tau1,tau2"
    leaderboard = good.replace(columns, "pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2")
    (root / "leaderboard.csv").write_text(leaderboard)
    (root / "empty.csv").write_text("")
    (root / "header.csv").write_text(good.splitlines()[0] + "\n")
    (root / "truncated.csv").write_text(good[: good.rindex(",", 0, len(good) // 2)])
    (root / "truncated.csv.gz").write_bytes((root / "good.csv.gz").read_bytes()[:60])
    gz = bytearray((root / "good.csv.gz").read_bytes())
    gz[20:40] = bytes(20)  # a corrupt deflate stream
    (root / "corrupt.csv.gz").write_bytes(gz)
    (root / "notgzip.csv.gz").write_text(good)
    (root / "binary.csv").write_bytes(bytes(range(256)) * 4)
    (root / "json.csv").write_text('{"time": [0, 1, 2]}\n')
    (root / "nan.csv").write_text(good.replace("\n0.004000,", "\n0.004000,nan,", 1))
    (root / "backwards.csv").write_text(good.replace("0.004000,", "0.000000,", 1))
    # Finite numbers whose squares and products are not: criteria that overflow.
    huge = "".join(f"{t},1e308,1e308,1e308,1e308,1e308,1e308\n" for t in range(5))
    (root / "huge.csv").write_text(good.splitlines()[0] + "\n" + huge)
    (root / "dir").mkdir()
    (root / "file").write_text("a file, not a folder")
    for name, meta in (("noalgo", "{}"), ("empty", ""), ("cut", '{"algo": "s'), ("junk", None)):
        agent = root / name / MODELS_TASK
        agent.mkdir(parents=True)
        (agent / "scratch.zip").write_bytes(b"PK not a zip")
        (agent / "scratch.json").write_text('{"algo": "sac"}' if meta is None else meta)
    return root


GOOD_CSV = ["good.csv", "good.csv.gz", "leaderboard.csv"]
BAD_CSV = ["missing.csv", "empty.csv", "header.csv", "truncated.csv", "truncated.csv.gz"]
BAD_CSV += [
    "corrupt.csv.gz",
    "notgzip.csv.gz",
    "binary.csv",
    "json.csv",
    "nan.csv",
    "backwards.csv",
]
BAD_CSV += ["dir", "file/x.csv", ""]
#: Finite numbers whose criteria overflow: scored, or refused, but never a traceback.
ODD_CSV = ["huge.csv"]


def _code_and_err(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def _check(argv, code, err) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("WARNING")]
    if hypothesis.currently_in_test_context():  # --hypothesis-show-statistics
        hypothesis.event(f"exit {code}: {lines[-1][:60] if lines else ''}")
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code:  # what is wrong, in one line naming the program
        assert lines and lines[-1].startswith(PROG) and "error" in lines[-1], (argv, err)


def _path(root, name: str, output: bool = False) -> str:
    """``name`` under ``root`` (the shared inputs, folder and file), or, for an output
    to a new place, under a folder of this example's own (hypothesis shares ``root``)."""
    if not name:
        return ""
    if output and name != "dir" and not name.startswith("file"):
        return str(root / f"e{next(_EXAMPLE)}" / name)
    return str(root / name)


COMMANDS = ["conditions", "profile", "score", "Score", "bogus", "", "-h", "--help"]


@settings(max_examples=30, **_SETTINGS)
@given(name=st.sampled_from(COMMANDS), help_=st.booleans())
def test_the_dispatcher_answers_every_command_name(name, help_, capsys):
    # conditions and profile without arguments run for minutes: only their --help.
    argv = [name, "--help"] if help_ or name in ("conditions", "profile") else [name]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)
    if name not in ("conditions", "profile", "score", "-h", "--help"):
        assert code == 2, (argv, code, err)


def rarely(draw) -> bool:
    """True about one time in eight."""
    return draw(st.sampled_from([False] * 7 + [True]))


@st.composite
def score_argvs(draw, root):
    """Arguments of ``score`` and whether one of them is bad (None: either way)."""
    good, bad = values(GOOD_CSV, []), values([], BAD_CSV, ODD_CSV)
    names = draw(st.lists(st.one_of(good, good, bad), min_size=1, max_size=3))
    argv = ["score", *(_path(root, n) for n, _ in names)]
    flags = [b for _, b in names]
    if rarely(draw):
        argv = argv[:1]  # no file
        flags = [True]
    if draw(st.booleans()):
        out, b = draw(st.one_of(OUTS.filter(lambda v: not v[1]), OUTS))
        argv += ["--json", _path(root, out, output=True)]
        flags.append(b)
    if rarely(draw):
        argv.append(draw(st.sampled_from(["--bogus", "--json"])))
        flags.append(True)
    return argv, badness(flags)


@settings(max_examples=150, **_SETTINGS)
@given(data=st.data())
def test_score_scores_or_answers_in_one_line_never_a_traceback(data, files, capsys):
    argv, bad = data.draw(score_argvs(files))
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)
    if bad is not None:
        assert (code != 0) == bad, (argv, code, err)


@st.composite
def bad_argvs(draw, root, command, options):
    """Arguments of ``command`` (``options``: flag -> values()) of which at least one is
    bad: a good command runs for minutes."""
    chosen = {flag: draw(v) for flag, v in options.items() if draw(st.booleans())}
    if badness(b for _, b in chosen.values()) is not True:
        flag = draw(st.sampled_from(sorted(options)))
        chosen[flag] = draw(options[flag].filter(lambda vb: vb[1]))
    argv = [command]
    for flag, (value, _) in chosen.items():
        if flag in ("--models", "--out"):
            value = _path(root, value, output=flag == "--out")
        argv += [flag, value]
    if draw(st.integers(0, 4)) == 0:
        argv.insert(draw(st.integers(1, len(argv))), draw(JUNK))
    return argv


@settings(max_examples=60, **_SETTINGS)
@given(data=st.data())
def test_conditions_refuses_bad_arguments_at_once(data, files, monkeypatch, capsys):
    monkeypatch.setenv("PENDUBOT_GYM_BASELINES", str(files / "baselines"))  # never the tree's
    options = {"--episodes": COUNTS, "--seed": SEEDS, "--models": MODELS, "--out": OUTS}
    argv = data.draw(bad_argvs(files, "conditions", options))
    code, err = _code_and_err(argv, capsys)
    assert code == 2, (argv, code, err)
    _check(argv, code, err)


@settings(max_examples=20, **_SETTINGS)
@given(data=st.data())
def test_profile_refuses_bad_arguments_at_once(data, files, capsys):
    argv = data.draw(bad_argvs(files, "profile", {"--draws": COUNTS}))
    code, err = _code_and_err(argv, capsys)
    assert code == 2, (argv, code, err)
    _check(argv, code, err)


#: Inputs the generated tests found to end in a traceback, in a wrong exit code or in
#: a silent run; (argv, exit code), ``@name`` the path ``name`` under the module's folder.
FOUND = {
    "unknown command": (["bogus"], 2),
    "gzip cut short": (["score", "@truncated.csv.gz"], 2),
    "gzip corrupt": (["score", "@corrupt.csv.gz"], 2),
    "criteria overflow": (["score", "@huge.csv"], 2),
    "json output a folder": (["score", "@good.csv", "--json", "@dir"], 2),
    "json output under a file": (["score", "@good.csv", "--json", "@file/x.json"], 2),
    "negative seed": (["conditions", "--seed", "-1", "--out", "@new.json"], 2),
    "conditions output a folder": (["conditions", "--episodes", "1", "--out", "@dir"], 2),
    "conditions models missing": (["conditions", "--models", "@missing", "--out", "@n.json"], 2),
    "conditions agent not JSON": (["conditions", "--models", "@cut", "--out", "@n.json"], 2),
    "no draws": (["profile", "--draws", "0"], 2),
    "negative draws": (["profile", "--draws", "-1"], 2),
}


@pytest.mark.parametrize("case", sorted(FOUND))
def test_what_the_fuzzing_found(case, files, monkeypatch, capsys):
    monkeypatch.setenv("PENDUBOT_GYM_BASELINES", str(files / "baselines"))
    argv, expected = FOUND[case]
    argv = [str(files / a[1:]) if a.startswith("@") else a for a in argv]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)
    assert code == expected, (argv, code, err)
