"""Every command and the Python example of README.md, and every Python example of the
documentation pages (docs/*.md), run as written; the README stays a short front door,
every relative link resolves and every page is in the site's navigation."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
PAGES = sorted((ROOT / "docs").glob("*.md"))


def blocks(lang: str, text: str = README) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def run_python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300
    )


#: (page, index, code) of every ```python block of the documentation pages.
PAGE_BLOCKS = [
    (page.name, i, code)
    for page in PAGES
    for i, code in enumerate(blocks("python", page.read_text()))
]


def test_quick_start_is_exactly_make_demo_and_make_test():
    quick = README.split("## Quick start", 1)[1].split("##", 1)[0]
    cmds = re.findall(r"```bash\n(.*?)```", quick, flags=re.S)[0].split("\n")
    assert [c for c in cmds if c.strip()] == ["make demo", "make test"]
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^demo:", makefile, re.M) and re.search(r"^test:", makefile, re.M)
    assert "python -m pendubot_gym.evaluate --all" in makefile


def test_python_examples_run(tmp_path):
    codes = blocks("python")
    assert len(codes) >= 1  # the README keeps one example; the pages hold the others
    for i, code in enumerate(codes):
        proc = run_python(code, tmp_path)
        assert proc.returncode == 0, (i, proc.stderr)
        if i == 0:  # the quick example prints the success rate of the reference
            assert float(proc.stdout.split()[0]) == 1.0


def test_pages_have_python_examples():
    assert len(PAGE_BLOCKS) >= 10, "no ```python blocks found in docs/*.md"


@pytest.mark.parametrize(
    "page, index, code", PAGE_BLOCKS, ids=[f"{p}[{i}]" for p, i, _ in PAGE_BLOCKS]
)
def test_page_python_examples_run(tmp_path, page, index, code):
    proc = run_python(code, tmp_path)
    assert proc.returncode == 0, (page, index, proc.stderr)


def test_readme_is_at_most_300_lines():
    assert len(README.splitlines()) <= 300


def test_relative_links_point_at_existing_files():
    missing = []
    for path in [ROOT / "README.md", *PAGES]:
        text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)  # not inside code blocks
        for target in re.findall(r"\]\(([^)\s]+)", text):
            if re.match(r"[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith("#"):
                continue  # a URL, or an anchor on the same page
            file = target.split("#", 1)[0]
            if not (path.parent / file).exists():
                missing.append(f"{path.relative_to(ROOT)}: {target}")
    assert missing == []


def test_every_page_is_in_the_nav():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())

    def files(nav) -> list[str]:
        if isinstance(nav, str):
            return [nav]
        if isinstance(nav, dict):
            return [f for v in nav.values() for f in files(v)]
        return [f for item in nav for f in files(item)]

    in_nav = files(config["nav"])
    assert config.get("docs_dir", "docs") == "docs"
    assert sorted(p.name for p in PAGES) == sorted(f for f in in_nav if f.endswith(".md"))
    assert in_nav[-1] == "api.md"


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
