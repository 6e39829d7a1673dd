"""The kernels' on-disk cache (pendubot_gym.sim.cached_jit).

Each test builds a small package of kernels in a temporary folder and runs it in fresh
processes, as the demo and pytest-xdist's workers do: the next process loads what the
first compiled; a change in a module the kernel calls (not only in its own file)
compiles it again; closures are cached by what they close over; the serial and the
threaded kernels of one function are kept apart; and the index is written under a
lock that other processes wait for.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
import time

import numpy as np

from pendubot_gym import sim

DEP = """
from numba.extending import register_jitable


@register_jitable
def f(x):
    return x + {step}


@register_jitable
def g(x):
    return x * 10.0
"""

OTHER = """
from numba.extending import register_jitable


@register_jitable
def h(x):
    return x - 5.0
"""

KERNELS = """
import numba
import numpy as np

from kpkg.dep import f, g
from kpkg.other import h
from pendubot_gym.sim import cached_jit
from pendubot_gym.vector.batch import compiled_twice


def twice(x):
    return 2.0 * f(x)


TWICE = cached_jit(twice)


def closing(h, c):
    inner = numba.njit(h)

    def k(x):
        return inner(x) * c

    return cached_jit(k)


F2, G2, F3, H2 = closing(f, 2.0), closing(g, 2.0), closing(f, 3.0), closing(h, 2.0)


def doubled(out):
    for i in numba.prange(out.shape[0]):
        out[i] = 2.0 * i


SERIAL, THREADED = compiled_twice(doubled)
"""

RUN = """
import json, sys
import numpy as np
from pendubot_gym import sim
sim._PACKAGES = ("pendubot_gym", "kpkg")
from kpkg import kernels as k
out = {{}}
for name in {names}:
    d = getattr(k, name)
    if name in ("SERIAL", "THREADED"):
        a = np.zeros(1000)
        d(a)
        value = float(a.sum())
    else:
        value = d(1.0)
    s = d.stats
    out[name] = [value, sum(s.cache_hits.values()), sum(s.cache_misses.values())]
print(json.dumps(out))
"""


def write_package(root, step=1.0):
    pkg = root / "kpkg"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "dep.py").write_text(DEP.format(step=step))
    (pkg / "other.py").write_text(OTHER)
    (pkg / "kernels.py").write_text(KERNELS)


def run(root, *names, extra="", wait=True):
    """A fresh process calling the kernels ``names``: {name: [value, hits, misses]}."""
    env = dict(os.environ, NUMBA_NUM_THREADS="2")
    env.pop("NUMBA_CACHE_DIR", None)
    env["PYTHONPATH"] = os.pathsep.join([str(root), *sys.path])
    code = textwrap.dedent(extra) + RUN.format(names=list(names))
    proc = subprocess.Popen(
        [sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    if not wait:
        return proc
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err.decode()
    return json.loads(out.decode().strip().splitlines()[-1])


def index_entries(root, prefix: str) -> dict:
    """The entries (key: data file) of numba's index file of the kernels ``prefix*``."""
    (index,) = (root / "kpkg" / "__pycache__").glob(f"{prefix}*.nbi")
    with open(index, "rb") as f:
        pickle.load(f)  # numba's version
        _, overloads = pickle.loads(f.read())
    return overloads


def test_the_next_process_loads_and_a_changed_dependency_recompiles(tmp_path):
    write_package(tmp_path)
    assert run(tmp_path, "TWICE") == {"TWICE": [4.0, 0, 1]}  # compiled
    assert run(tmp_path, "TWICE") == {"TWICE": [4.0, 1, 0]}  # loaded
    # kpkg/dep.py changes, kernels.py does not: numba's own cache=True would load the
    # old code (it checks the kernel's file only).
    (tmp_path / "kpkg" / "dep.py").write_text(DEP.format(step=2.0))
    assert run(tmp_path, "TWICE") == {"TWICE": [6.0, 0, 1]}
    assert run(tmp_path, "TWICE") == {"TWICE": [6.0, 1, 0]}
    assert len(index_entries(tmp_path, "kernels.twice-")) == 1  # the old one dropped


def test_closures_are_cached_by_what_they_close_over(tmp_path):
    """Four closures of one factory share numba's index file, over functions of two
    modules (two digests of their sources): each keeps its own entry."""
    write_package(tmp_path)
    names = ("F2", "G2", "F3", "H2")
    values = {"F2": 4.0, "G2": 20.0, "F3": 6.0, "H2": -8.0}
    assert run(tmp_path, *names) == {k: [v, 0, 1] for k, v in values.items()}
    assert run(tmp_path, *names) == {k: [v, 1, 0] for k, v in values.items()}
    assert len(index_entries(tmp_path, "kernels.closing.locals.k-")) == 4


def test_the_serial_and_the_threaded_kernel_are_cached_apart(tmp_path):
    """Two entries in the function's one index, each with its own data file (numba's
    key alone, without the variant, would give the second kernel the first's)."""
    write_package(tmp_path)
    total = float(sum(2.0 * i for i in range(1000)))
    for hits in (0, 1):  # compiled, then loaded
        out = run(tmp_path, "SERIAL", "THREADED")
        assert out == {"SERIAL": [total, hits, 1 - hits], "THREADED": [total, hits, 1 - hits]}
    overloads = index_entries(tmp_path, "kernels.doubled-")
    assert sorted(key[2][0] for key in overloads) == ["", "threads"]
    assert len(set(overloads.values())) == 2


def test_saving_waits_for_the_lock_that_another_process_holds(tmp_path):
    write_package(tmp_path)
    kernel = next(line for line in KERNELS.splitlines() if line.startswith("def twice"))
    line = KERNELS.splitlines().index(kernel) + 1
    name = f"kernels.twice-{line}.py{sys.version_info[0]}{sys.version_info[1]}"
    lock = tmp_path / "kpkg" / "__pycache__" / f"{name}{getattr(sys, 'abiflags', '')}.lock"
    lock.parent.mkdir()
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import fcntl, sys, time\n"
            f"f = open({str(lock)!r}, 'a'); fcntl.flock(f, fcntl.LOCK_EX)\n"
            "print('held', flush=True); time.sleep(4)",
        ],
        stdout=subprocess.PIPE,
    )
    try:
        assert holder.stdout.readline().strip() == b"held"
        start = time.monotonic()
        assert run(tmp_path, "TWICE") == {"TWICE": [4.0, 0, 1]}
        assert time.monotonic() - start > 2.5  # it waited for the holder to let go
    finally:
        holder.kill()
        holder.wait()
    assert run(tmp_path, "TWICE") == {"TWICE": [4.0, 1, 0]}


def test_a_closure_over_something_else_is_compiled_uncached():
    half = np.float32(0.5)  # (a numpy scalar: no key for it)

    def k(x):
        return x + half

    kernel = sim.cached_jit(k)
    assert not isinstance(kernel._cache, sim._KernelCache)
    assert kernel(1.0) == 1.5
