"""Every command and the Python example of README.md run as written."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_quick_start_is_exactly_make_demo_and_make_test():
    quick = README.split("## Quick start", 1)[1].split("##", 1)[0]
    cmds = re.findall(r"```bash\n(.*?)```", quick, flags=re.S)[0].split("\n")
    assert [c for c in cmds if c.strip()] == ["make demo", "make test"]
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^demo:", makefile, re.M) and re.search(r"^test:", makefile, re.M)
    assert "python -m pendubot_gym.evaluate --all" in makefile


def test_python_examples_run(tmp_path):
    codes = blocks("python")
    assert len(codes) >= 2
    for i, code in enumerate(codes):
        proc = subprocess.run(
            [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
        )
        assert proc.returncode == 0, (i, proc.stderr)
        if i == 0:  # the quick example prints the success rate of the reference
            assert float(proc.stdout.split()[0]) == 1.0


@pytest.mark.slow
def test_listed_commands_run(tmp_path):
    commands = "\n".join(blocks("bash")[1:]).replace("\\\n", " ")
    for line in commands.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        argv = shlex.split(line)
        assert argv[0] == "python"
        if argv[1].endswith(".py"):
            argv[1] = str(ROOT / argv[1])
            argv += ["--steps", "2000", "--repeats", "1"]  # just that it runs
        elif "--all" in argv:
            # The demo: test_cli.test_evaluate_all_writes_demo_outputs runs this very
            # command (one episode each, GIFs included) and checks what it writes.
            assert argv[1:] == ["-m", "pendubot_gym.evaluate", "--all"], line
            continue
        proc = subprocess.run(
            [sys.executable, *argv[1:]],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=600,
            env={"SDL_VIDEODRIVER": "dummy", "PATH": "/usr/bin:/bin"},
        )
        assert proc.returncode == 0, (line, proc.stderr[-2000:])
    assert (tmp_path / "runs" / "mid.json").exists() and (tmp_path / "runs" / "mid.gif").exists()
    assert (tmp_path / "runs" / "reproduce.json").exists()
