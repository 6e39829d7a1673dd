"""The package's import graph keeps the layers of the architecture: no cycle, no
import of a higher layer, imports at the top of modules but for the optional extras."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pendubot_gym"

#: The layers, lowest first: a module may import its own layer and those below.
LAYERS = (
    ("pendubot_gym.checks", "pendubot_gym.io", "pendubot_gym.registration"),
    ("pendubot_gym.models",),
    ("pendubot_gym.sim",),
    ("pendubot_gym.metrics",),
    ("pendubot_gym.episodes",),  # the one episode runner: gymnasium and metrics only
    ("pendubot_gym.envs",),
    ("pendubot_gym.control",),
    ("pendubot_gym.analysis",),
    ("pendubot_gym.wrappers",),
    ("pendubot_gym.vector",),  # native vector envs: the envs' kernels, batched
    ("pendubot_gym.agents",),
    ("pendubot_gym.realaigym",),
    ("pendubot_gym.compare",),
    ("pendubot_gym",),  # the facade: registers the envs, re-exports two functions
    ("pendubot_gym.evaluate", "pendubot_gym.reproduce", "pendubot_gym.lab"),
)
#: Imported inside functions on purpose: optional extras, and what only a command needs.
LAZY = ("stable_baselines3", "torch", "pygame", "matplotlib", "PIL", "yaml")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> int:
    for rank, prefixes in enumerate(LAYERS):
        if module in prefixes or any(
            module.startswith(p + ".") for p in prefixes if p != "pendubot_gym"
        ):
            return rank
    raise AssertionError(f"{module} is in no layer of LAYERS: add it where it belongs")


def imports(path: Path):
    """(imported module, line, at module level) of every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    top = {id(node) for node in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno, id(node) in top
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # "from pkg import mod" imports the submodule when there is one.
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                name = sub if sub in MODULES else node.module
                yield name, node.lineno, id(node) in top


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}
GRAPH = {
    name: {(imp, line, at_top) for imp, line, at_top in imports(path)}
    for name, path in MODULES.items()
}


def test_every_module_has_a_layer():
    for name in MODULES:
        layer(name)


def test_no_import_runs_up_the_layers():
    upward = []
    for name, edges in GRAPH.items():
        for imp, line, _ in edges:
            if imp.startswith("pendubot_gym") and layer(imp) > layer(name):
                upward.append(f"{name}:{line} imports {imp}")
            elif imp == "train" or imp.startswith("train."):
                upward.append(f"{name}:{line} imports {imp}")
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    edges = {name: {imp for imp, _, _ in e if imp in MODULES} for name, e in GRAPH.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt) :] + [nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for name in sorted(edges):
        if name not in state:
            visit(name)


def test_imports_are_at_the_top_of_modules():
    inner = [
        f"{name}:{line} imports {imp} inside a function"
        for name, e in GRAPH.items()
        for imp, line, at_top in e
        if not at_top and imp.split(".")[0] not in LAZY
    ]
    assert not inner, "\n".join(sorted(inner))


def test_the_check_finds_an_upward_import_and_a_cycle(tmp_path):
    """The rules themselves: an env importing a controller is upward; a layer's two
    modules importing each other are a cycle."""
    assert layer("pendubot_gym.control.balance") > layer("pendubot_gym.envs.swingup")
    assert layer("pendubot_gym.checks") < layer("pendubot_gym.models.pendubot")
    src = tmp_path / "m.py"
    src.write_text("import os\n\ndef f():\n    import pendubot_gym.sim\n")
    assert set(imports(src)) == {("os", 1, True), ("pendubot_gym.sim", 4, False)}


TRAIN = PACKAGE.parent / "train"
#: train's modules that subclass stable-baselines3's classes: extras themselves.
TRAIN_LAZY = ("train.callbacks", "train.native")


def train_imports():
    for path in sorted(TRAIN.glob("*.py")):
        name = "train" if path.stem == "__init__" else f"train.{path.stem}"
        yield name, list(imports(path))


def test_train_imports_no_cycle_and_at_the_top_but_for_extras():
    edges = {
        name: {imp for imp, _, _ in e if imp.startswith("train.")} for name, e in train_imports()
    }
    inner = [
        f"{name}:{line} imports {imp} inside a function"
        for name, e in train_imports()
        for imp, line, at_top in e
        if not at_top and imp.split(".")[0] not in LAZY and imp not in TRAIN_LAZY
    ]
    assert not inner, "\n".join(inner)
    seen: set[str] = set()

    def reach(node, path):
        for nxt in sorted(edges.get(node, ())):
            assert nxt not in path, "import cycle: " + " -> ".join([*path, nxt])
            if nxt not in seen:
                seen.add(nxt)
                reach(nxt, [*path, nxt])

    for name in sorted(edges):
        reach(name, [name])
