"""Property-based test of ``python -m pendubot_gym.reproduce``: whatever arguments it
is given, it prints the table (exit 0), or answers with exit code 2 and one line, or
exits 1 with one line for a file system error, never a traceback (issue 27: "the CLIs
never print a traceback for bad input"). The table takes a few milliseconds: every
generated command runs."""

from __future__ import annotations

import itertools
import json

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from pendubot_gym.reproduce import main  # noqa: E402

PROG = "python -m pendubot_gym.reproduce"
#: --json paths: fine (a new folder too), a folder, under a file, of the wrong suffix, empty.
GOOD_JSON = ["table.json", "new/deep/table.json", "TABLE.JSON"]
BAD_JSON = ["dir", "file/table.json", "table.csv", "table", ""]
_EXAMPLE = itertools.count()


def _check(argv, code, err) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if hypothesis.currently_in_test_context():  # --hypothesis-show-statistics
        hypothesis.event(f"exit {code}: {lines[-1][:60] if lines else ''}")
    assert code in (0, 1, 2), (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code:  # what is wrong, in one line naming the program
        assert lines and lines[-1].startswith(PROG) and "error" in lines[-1], (argv, err)


@st.composite
def argvs(draw):
    """Arguments, the --json path given (or None) and whether one argument is bad."""
    argv, bad, path = [], False, None
    if draw(st.booleans()):
        path = draw(st.sampled_from(GOOD_JSON + BAD_JSON))
        argv += [draw(st.sampled_from(["--json", "--js"])), path]  # argparse takes prefixes
        bad = path in BAD_JSON
    if draw(st.sampled_from([False] * 3 + [True])):
        junk = draw(st.sampled_from(["--bogus", "extra", "--json", "-x", "-h"]))
        argv.insert(draw(st.integers(0, len(argv))), junk)
        bad = bad or junk != "-h"
    return argv, path, bad


@settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=argvs())
def test_reproduce_prints_or_answers_in_one_line_never_a_traceback(case, tmp_path, capsys):
    argv, path, bad = case
    home = tmp_path / f"{next(_EXAMPLE)}"  # hypothesis shares tmp_path between examples
    (home / "dir").mkdir(parents=True)
    (home / "file").write_text("a file, not a folder")
    argv = [str(home / a) if a == path and a else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    _check(argv, code, err)
    if "-h" in argv or "--help" in argv:
        return  # help wins over what follows it
    if bad:
        assert code == 2, (argv, code, err)
    elif path is not None:
        assert code == 0, (argv, code, err)
        assert json.loads((home / path).read_text()), argv


@pytest.mark.parametrize("path", ["dir", "file/table.json", "table.csv", ""])
def test_a_json_path_that_cannot_be_written_is_refused_before_the_table(path, tmp_path, capsys):
    (tmp_path / "dir").mkdir()
    (tmp_path / "file").write_text("a file, not a folder")
    argv = ["--json", str(tmp_path / path) if path else ""]
    with pytest.raises(SystemExit) as e:
        main(argv)
    captured = capsys.readouterr()
    _check(argv, e.value.code, captured.err)
    assert e.value.code == 2 and "--json" in captured.err
    assert not captured.out  # refused before the table
