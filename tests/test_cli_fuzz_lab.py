"""Property-based test of ``python -m pendubot_gym.lab`` and its experiments
(``identify``, ``pd-study``, ``figure7``, ``throw-study``, ``phase-portrait``,
``randomized-balance``): whatever arguments they are given, they run (exit 0), answer
with exit code 2 and one line, or exit 1 with one line for a file system error, never
a traceback (issue 27: "the CLIs never print a traceback for bad input").

Each option is drawn from values that are good, bad (out of range: 0, -1, nan, inf,
1e9, ''; of the wrong type: 'x', '1.5'; outputs in a folder, under a file, of the
wrong suffix) or either (no exit code asserted). A command with a bad value must fail,
one with good values only must run. Valid forms of ``pd-study``, ``figure7`` and
``randomized-balance`` run for seconds to minutes: each generated command of theirs
holds a bad value, and must be refused at once; ``throw-study`` and
``phase-portrait`` run a valid command now and then (a one-point grid: a second or
three), ``identify`` (a fraction of a second) whenever one is drawn."""

from __future__ import annotations

import itertools

import pytest

hypothesis = pytest.importorskip("hypothesis")
pytest.importorskip("matplotlib")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pendubot_gym.lab.__main__ import EXPERIMENTS, main  # noqa: E402

PROG = "python -m pendubot_gym.lab"
_SETTINGS = dict(
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
_EXAMPLE = itertools.count()


def values(good=(), bad=(), either=()) -> list[tuple[object, bool | None]]:
    """(value, is_bad) pairs of an option: ``good`` (False), ``bad`` (True) and
    ``either`` (None: no exit code asserted). A value is a word, a tuple of words
    (an option of several), None (a switch), or ``"=..."`` (written ``--flag=...``,
    for a value that starts with a minus sign)."""
    return [(v, False) for v in good] + [(v, True) for v in bad] + [(v, None) for v in either]


def badness(flags) -> bool | None:
    """True if one value is bad, else None if one may be either, else False."""
    flags = list(flags)
    return True if True in flags else None if None in flags else False


#: Output folders: new, existing, new in a new folder; a file, under a file, empty.
FOLDERS = values(["out", "dir", "new/deep"], ["file", "file/sub", ""])


def output_files(suffix: str):
    """Output files: fine (a new folder too, the suffix in capitals), a folder, under a
    file, of the wrong suffix, empty."""
    good = [f"o{suffix}", f"new/o{suffix}", f"O{suffix.upper()}"]
    return values(good, ["dir", f"file/o{suffix}", "o.txt", ""])


#: Options that do not exist, a word that is no option.
JUNK = ["--bogus", "-x", "extra"]
#: The presets (``block_spong`` is every command's default).
PRESETS = ["block_spong", "block_spong_inch", "realaigym", "shoji"]

IDENTIFY = {
    "--preset": values(["block_spong"], ["bogus", ""], PRESETS[1:]),
    "--sensor": values(["ideal", "encoder"], ["sonar", ""]),
    "--excitation": values(["pulse", "step", "chirp", "multisine"], ["x", ""]),
    # Any amplitude may drive the arm to the observation's speed bound: an error then.
    "--amplitude": values([], ["nan", "inf", "=-inf", "1e9", "x", ""], ["1", "0", "-1", "2.5"]),
    "--width": values(["0.6", "0.3", "1e9"], ["0", "-1", "nan", "inf", "x", ""]),
    "--duration": values(["0.5", "1", "12"], ["0", "-1", "nan", "inf", "1e9", "0.01", "x", ""]),
    "--seed": values(["0", "5"], ["-1", "x", "1.5", ""]),
    "--skip": values(["1", "10"], ["0", "-1", "x", "", "100000"]),
    "--json": output_files(".json"),
}
PD_STUDY = {
    "--out": FOLDERS,
    "--preset": values(["block_spong"], ["bogus"], PRESETS[1:]),
    "--sensor": values(["ideal", "encoder"], ["sonar"]),
    "--step-deg": values(["30", "-10"], ["0", "nan", "inf", "1e9", "180", "-180", "x", ""]),
    "--duration": values(["1.5", "5"], ["0", "-1", "nan", "inf", "1e9", "1", "x"]),
    "--kp": values(["20", "5,20"], ["-1", "0", "nan", "1,inf", "a,b", "", ","]),
    "--kv-min": values(["0.05"], ["0", "-1", "nan", "inf", "x"]),
    "--kv-max": values(["40"], ["0", "-1", "nan", "inf", "0.01"]),
    "--kv-points": values(["1", "2"], ["0", "-1", "1e9", "x", "1.5"]),
    "--refine": values(["0", "1"], ["-1", "x"]),
    "--tol": values(["0", "2"], ["-1", "nan", "inf", "x"]),
    "--tip-masses": values(["0", "0,0.1"], ["-1", "nan", "x", "", "0,-0.1"]),
    "--mass-kp": values(["20"], ["0", "-1", "nan", "inf", "x"]),
    "--mass-duration": values(["1.5"], ["0", "nan", "inf", "1e9", "1"]),
    "--no-progress": values([None]),
}
FIGURE7 = {
    "--preset": values(["block_spong"], ["bogus", ""], PRESETS[1:]),
    # 1e-3 deg a pose: more than an hour of poses at any good --max-deg and --period.
    "--step-deg": values(["5", "1"], ["0", "-1", "nan", "inf", "1e9", "1e-3", "x", ""]),
    "--max-deg": values(["89", "10"], ["0", "-1", "nan", "inf", "1e9", "181", "x"]),
    "--period": values(["2", "0.5"], ["0", "-1", "nan", "inf", "1e9", "x"]),
    "--out": FOLDERS,
}


def grid(good):
    """MIN MAX N of a throw-study grid: ``good`` ones (one point), and bad ones."""
    bad = [("nan", "-1", "1"), ("-1", "inf", "1"), ("x", "-1", "1"), ("-1", "-0.5")]
    bad += [("-1", "-0.5", n) for n in ("0", "-1", "1.5", "1e9", "nan", "inf", "")]
    return values(good, bad)


THROW_STUDY = {
    # Both grids always given: the default ones are 336 throws.
    "--theta2d": grid([("-2.6", "-0.4", "1"), ("-1.5", "-1.5", "1")]),
    "--z0": grid([("-1.4", "-0.1", "1"), ("-0.59", "-0.59", "1")]),
    "--torque-limit": values(["20", "6"], ["0", "-1", "nan", "inf", "x"], ["1e9"]),
    "--out": FOLDERS,
}
PHASE_PORTRAIT = {
    "--preset": values(["shoji"], ["bogus", ""], PRESETS[:3]),
    "--without-ball": values([None]),
    "--theta2d": values(
        ["=-pi/2", "-1.2", "=-3pi/4"], ["nan", "inf", "x", "", "pi/0", "=-pi/0"], ["0", "1e9"]
    ),
    "--zmin": values(["-4"], ["nan", "inf", "x", "1e9"]),
    "--zmax": values(["4"], ["nan", "=-inf", "x", "1e9", "=-1e9"]),
    "--dzmax": values(["10"], ["0", "-1", "nan", "inf", "x"], ["1e9"]),
    "--start": values(
        ["=-0.59,0", "0,1", "=-pi/2,0"], ["x", "1", "1,2,3", "nan,0", "0,inf", "pi/0,0", ""]
    ),
    "--dpi": values(["10", "20"], ["0", "-1", "x", "1.5", "1e9"]),
    "--out": output_files(".png"),
}
RANDOMIZED_BALANCE = {
    "--episodes": values(["1"], ["0", "-1", "x", "1.5", "", "1e9"]),
    # An empty folder (no agents); missing, a file, an agent whose JSON is cut short.
    "--models": values(["dir"], ["missing", "file", "cut"]),
    "--out": output_files(".json"),
}


@st.composite
def argvs(draw, experiment, options, force_bad=True, required=()):
    """(argv, badness) of ``experiment``: each option of ``options`` given or not
    (``required`` ones always), a value that does not exist now and then. With
    ``force_bad`` (a good command would run too long) one value at least is bad."""

    def pick(pairs):  # without force_bad, good values half the time
        good = [vb for vb in pairs if vb[1] is False]
        if force_bad or not good:
            return draw(st.sampled_from(pairs))
        return draw(st.one_of(st.sampled_from(good), st.sampled_from(pairs)))

    given_ = [flag for flag in options if flag in required or draw(st.booleans())]
    chosen = {flag: pick(options[flag]) for flag in given_}
    if force_bad and badness(b for _, b in chosen.values()) is not True:
        can_be_bad = [f for f, pairs in options.items() if any(b for _, b in pairs)]
        flag = draw(st.sampled_from(can_be_bad))
        chosen[flag] = draw(st.sampled_from([vb for vb in options[flag] if vb[1]]))
    argv = [experiment]
    for flag, (value, _) in chosen.items():
        if value is None:
            argv.append(flag)
        elif isinstance(value, tuple):
            argv += [flag, *value]
        elif value.startswith("="):
            argv.append(flag + value)
        else:
            argv += [flag, value]
    flags = [b for _, b in chosen.values()]
    if draw(st.sampled_from([False] * 7 + [True])):
        argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from(JUNK)))
        flags.append(True)
    return argv, badness(flags)


def _home(tmp_path, monkeypatch):
    """A working folder of the example's own (hypothesis shares ``tmp_path``) with a
    folder ``dir``, a file ``file`` and a models folder ``cut`` whose agent does not load."""
    home = tmp_path / f"{next(_EXAMPLE)}"
    (home / "dir").mkdir(parents=True)
    (home / "file").write_text("a file, not a folder")
    agent = home / "cut" / "PendubotSwingUp-v0"
    agent.mkdir(parents=True)
    (agent / "scratch.zip").write_bytes(b"PK not a zip")
    (agent / "scratch.json").write_text('{"algo": "s')
    monkeypatch.chdir(home)
    monkeypatch.setenv("PENDUBOT_GYM_BASELINES", str(home / "baselines"))  # never the tree's
    return home


def _code_and_err(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def _check(argv, code, err, bad=None) -> None:
    """Exit 0, 1 or 2, no traceback, a non-zero exit's last line ``PROG ...: error: ...``;
    with ``bad`` True a non-zero exit, with ``bad`` False exit 0."""
    lines = [ln for ln in err.splitlines() if ln.strip() and "\r" not in ln]  # not tqdm's bars
    if hypothesis.currently_in_test_context():  # --hypothesis-show-statistics
        hypothesis.event(f"exit {code}: {lines[-1][:70] if lines else ''}")
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code:  # what is wrong, in one line naming the program
        assert lines and lines[-1].startswith(PROG) and "error" in lines[-1], (argv, err)
    if bad is not None:
        assert (code != 0) == bad, (argv, code, err)


NAMES = [*EXPERIMENTS, "bogus", "", "Identify", "figure-7", "-h", "--help"]


@settings(max_examples=30, **_SETTINGS)
@given(name=st.sampled_from(NAMES), rest=st.sampled_from([[], ["--help"], ["-h", "x"]]))
def test_the_dispatcher_answers_every_experiment_name(name, rest, tmp_path, monkeypatch, capsys):
    _home(tmp_path, monkeypatch)
    if name in EXPERIMENTS:  # their default commands run for seconds to minutes
        rest = ["--help"]
    argv = [name, *rest]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err)
    assert code == (2 if name not in (*EXPERIMENTS, "-h", "--help") else 0), (argv, code, err)


@pytest.mark.parametrize(
    "experiment, options, free, required, n",
    [
        pytest.param(*case, id=case[0])
        for case in (
            ("identify", IDENTIFY, 8, (), 100),
            ("throw-study", THROW_STUDY, 6, ("--theta2d", "--z0"), 50),
            ("phase-portrait", PHASE_PORTRAIT, 3, (), 30),
            ("pd-study", PD_STUDY, 0, (), 150),
            ("figure7", FIGURE7, 0, (), 100),
            ("randomized-balance", RANDOMIZED_BALANCE, 0, (), 60),
        )
    ],
)
def test_every_experiment_runs_or_answers_in_one_line_never_a_traceback(
    experiment, options, free, required, n, tmp_path, monkeypatch, capsys
):
    # ``free`` examples in eight may be good commands, the others hold a bad value.
    force = st.sampled_from([False] * free + [True] * (8 - free))

    @settings(max_examples=n, **_SETTINGS)
    @given(data=st.data())
    def fuzz(data):
        argv, bad = data.draw(argvs(experiment, options, data.draw(force), required))
        _home(tmp_path, monkeypatch)
        code, err = _code_and_err(argv, capsys)
        _check(argv, code, err, bad)

    fuzz()


#: What the fuzzing found (and what reading the commands to write it did): each ran
#: for minutes or hours, wrote where it should not, accepted a bad value or ended in a
#: traceback before the fixes. Small counts elsewhere keep a run that would start short.
SHORT_PD = ["--kp", "20", "--kv-points", "1", "--refine", "0", "--tip-masses", "0"]
SHORT_PD += ["--duration", "1.5", "--mass-duration", "1.5", "--no-progress", "--out", "out"]
SHORT_F7 = ["--step-deg", "1", "--max-deg", "1", "--period", "0.1"]
ONE_THROW = ["--theta2d", "-1", "-1", "1", "--z0", "-1", "-1", "1"]
ONE_EPISODE = ["--episodes", "1", "--out", "o.json"]
FOUND = {
    "unknown experiment": ["bogus"],
    "identify error names no program": ["identify", "--duration", "0"],
    "identify for 1e9 s": ["identify", "--duration", "1e9"],
    "identify negative seed": ["identify", "--seed", "-1"],
    "identify json a folder": ["identify", "--duration", "1", "--json", "dir"],
    "identify skip checked after the run": ["identify", "--skip", "0"],
    "pd-study infinite duration": ["pd-study", *SHORT_PD, "--duration", "inf"],
    "pd-study negative tol": ["pd-study", *SHORT_PD, "--tol", "-1"],
    "pd-study mass-kp nan": ["pd-study", *SHORT_PD, "--mass-kp", "nan"],
    "pd-study kv-max inf": ["pd-study", *SHORT_PD, "--kv-max", "inf"],
    "pd-study out a file": ["pd-study", *SHORT_PD, "--out", "file"],
    "figure7 unknown preset": ["figure7", *SHORT_F7, "--preset", "bogus", "--out", "out"],
    "figure7 period nan": ["figure7", *SHORT_F7, "--period", "nan", "--out", "out"],
    "figure7 for hours": ["figure7", "--step-deg", "1e-3", "--out", "out"],
    "figure7 out under a file": ["figure7", *SHORT_F7, "--out", "file/sub"],
    "figure7 out empty (the root folder)": ["figure7", *SHORT_F7, "--out", ""],
    "throw-study N nan": ["throw-study", *ONE_THROW, "--z0", "-1", "-1", "nan", "--out", "out"],
    "throw-study N 1e9": ["throw-study", *ONE_THROW, "--z0", "-1", "-1", "1e9", "--out", "out"],
    "throw-study N 1.5": ["throw-study", *ONE_THROW, "--z0", "-1", "-1", "1.5", "--out", "out"],
    "throw-study MIN nan": ["throw-study", *ONE_THROW, "--theta2d", "nan", "-1", "1"],
    "throw-study torque limit inf": ["throw-study", *ONE_THROW, "--torque-limit", "inf"],
    "throw-study out empty (the root folder)": ["throw-study", *ONE_THROW, "--out", ""],
    "phase-portrait divided by 0": ["phase-portrait", "--theta2d", "pi/0"],
    "phase-portrait 1e9 rad wide": ["phase-portrait", "--zmax", "1e9", "--out", "o.png"],
    "phase-portrait out not png": ["phase-portrait", "--dpi", "10", "--out", "o.txt"],
    "phase-portrait out a folder": ["phase-portrait", "--dpi", "10", "--out", "dir"],
    "randomized-balance agent cut": ["randomized-balance", *ONE_EPISODE, "--models", "cut"],
    "randomized-balance models missing": ["randomized-balance", *ONE_EPISODE, "--models", "nope"],
    "randomized-balance out a folder": ["randomized-balance", "--episodes", "1", "--out", "dir"],
}


@pytest.mark.parametrize("case", sorted(FOUND))
def test_what_the_fuzzing_found_is_refused_at_once(case, tmp_path, monkeypatch, capsys):
    home = _home(tmp_path, monkeypatch)
    argv = FOUND[case]
    code, err = _code_and_err(argv, capsys)
    _check(argv, code, err, bad=True)
    assert code == 2, (argv, code, err)
    assert not any(p.is_file() for p in (home / "out").rglob("*")), "refused before any work"
