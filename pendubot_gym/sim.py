"""Fixed-step RK4 integration with substeps and a zero-order-hold input.

One implementation for every env: :func:`rk4_integrator` compiles, once per
model, a numba kernel around the model's element-wise ``state_derivative(x, u,
p, out)`` (see :func:`pendubot_gym.models.pendubot.state_derivative` and, for
the point-mass chains, :func:`pendubot_gym.models.chain_kernel.state_derivative`)
and, if the kernel carries one as its ``impulse`` attribute, ``impulse(x, p, h)``
after each step (the Pendubot's Coulomb friction,
:func:`pendubot_gym.models.pendubot.coulomb_impulse`). The kernel advances the
state in place and allocates nothing; the caller owns a work array of shape
(5, n).

:func:`cached_jit` compiles the package's kernels with an on-disk cache (numba's
``cache=True``, keyed also by the package sources a kernel runs and safe for
processes that compile at once); the integrator is one of them.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import types
from collections.abc import Callable
from functools import cache

import numba
import numpy as np

try:  # a lock on the cache's index while it is written (POSIX)
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: numba's own atomic writes only
    fcntl = None

__all__ = ["Simulator", "ballistic_flight", "cached_jit", "rk4", "rk4_integrator"]


# --------------------------------------------------------------------------
# The kernels' on-disk cache.
# --------------------------------------------------------------------------


def cached_jit(py_func: Callable, variant: str = "", **options):
    """``numba.njit(**options)(py_func)`` whose compiled code is kept on disk, as numba's
    ``cache=True`` keeps it (``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR``),
    so that a process loads it instead of compiling (a kernel of the batches takes
    2-10 s to compile, under 0.1 s to load).

    Unlike ``cache=True`` alone:

    * the cache is valid only for the package sources it was compiled from: the
      source files of ``py_func``'s module and of every ``pendubot_gym`` module it and
      the functions and kernels it closes over import, transitively (numba checks the
      defining file only, so a change in a model would leave a stale kernel);
    * a closure is cached too: its cells are keyed by what they are (functions and
      kernels by module and name, numbers, strings and arrays by value), not by
      numba's pickles of them (whose kernels carry a fresh id in every process);
    * the cache index is written under a file lock, so that processes compiling
      other signatures at once (pytest-xdist's workers) cannot hand one signature's
      code to another (numba picks the data file's number from the index it read);
    * ``variant`` tells apart kernels compiled from one ``py_func`` with other
      options (the serial and the threaded batch kernels).

    A closure over anything else, or no writable cache directory: the kernel is
    compiled in each process, as without a cache. The results are the same bits
    either way (numba's object code, saved and loaded).
    """
    dispatcher = numba.njit(**options)(py_func)
    try:
        identity = (variant, _describe_cells(py_func), _sources_digest(py_func))
        dispatcher._cache = _KernelCache(py_func, identity)
    except (AttributeError, OSError, RuntimeError, TypeError):
        pass  # no cache: compiled in every process
    return dispatcher


def _describe(value):
    """A closure cell's content as the cache key takes it (a TypeError if it cannot)."""
    if isinstance(value, numba.core.dispatcher.Dispatcher):
        f = value.py_func
        options = repr(sorted(value.targetoptions.items()))
        return ("kernel", f.__module__, f.__qualname__, _describe_cells(f), options)
    if isinstance(value, types.FunctionType):
        return ("function", value.__module__, value.__qualname__, _describe_cells(value))
    if value is None or isinstance(value, (bool, int, float, complex, str)):
        return ("value", repr(value))
    if isinstance(value, tuple):
        return ("tuple", tuple(_describe(v) for v in value))
    if isinstance(value, np.ndarray) and value.dtype.kind in "biufc":
        digest = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
        return ("array", value.dtype.str, value.shape, digest)
    raise TypeError(f"no cache key for a closure over a {type(value).__name__}")


def _describe_cells(f) -> tuple:
    return tuple(_describe(c.cell_contents) for c in (f.__closure__ or ()))


def _closure_modules(f) -> set[str]:
    """``f``'s module and those of the functions and kernels it closes over, transitively."""
    out = {f.__module__}
    for cell in f.__closure__ or ():
        value = cell.cell_contents
        inner = value.py_func if isinstance(value, numba.core.dispatcher.Dispatcher) else value
        if isinstance(inner, types.FunctionType):
            out |= _closure_modules(inner)
    return out


#: The packages whose sources :func:`cached_jit` follows (the tests add their own).
_PACKAGES = ("pendubot_gym",)


def _package_files(modules) -> list[str]:
    """The source files of the ``pendubot_gym`` modules among ``modules`` and of those
    their globals come from (modules, functions, classes, kernels), transitively."""
    seen: dict[str, str | None] = {}
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen or name.split(".")[0] not in _PACKAGES:
            continue
        module = sys.modules.get(name)
        seen[name] = getattr(module, "__file__", None)
        for value in list(vars(module).values()) if module is not None else ():
            ref = value.__name__ if isinstance(value, types.ModuleType) else None
            if ref is None:
                ref = getattr(value, "__module__", None)
            if isinstance(ref, str):
                todo.append(ref)
    return sorted(path for path in seen.values() if path)


@cache
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _sources_digest(py_func) -> str:
    """A digest of the contents of the package's sources ``py_func`` runs."""
    h = hashlib.sha256()
    for path in _package_files(_closure_modules(py_func)):
        st = os.stat(path)
        h.update(
            f"{os.path.basename(path)}:{_file_digest(path, st.st_mtime_ns, st.st_size)};".encode()
        )
    return h.hexdigest()


@contextlib.contextmanager
def _locked(path: str):
    """An exclusive lock on the file ``path`` (created) while the block runs (POSIX)."""
    if fcntl is None:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


class _KernelCache(numba.core.caching.FunctionCache):
    """numba's per-function cache with :func:`cached_jit`'s key (``identity``: the
    variant, the closure and the sources' digest) and a lock on its index.

    Functions of one file and name (a factory's closures) share numba's index file, an
    entry per key. Saving drops the entries of this kernel compiled from other sources
    (the same variant and closure, another digest): their data files are numbered anew,
    so the cache does not grow as the sources change."""

    def __init__(self, py_func, identity: tuple) -> None:
        super().__init__(py_func)
        self._identity = identity
        for name in ("_load_index", "_save_index"):  # (numba's, used on saving)
            getattr(self._cache_file, name)

    def _index_key(self, sig, codegen):
        return (sig, codegen.magic_tuple(), self._identity)

    def save_overload(self, sig, data):
        lock = os.path.join(self.cache_path, self._impl.filename_base + ".lock")
        with _locked(lock):  # numba reads the index, picks a data file, writes both
            index = self._cache_file._load_index()
            mine = self._index_key(sig, data.codegen)
            stale = [
                key
                for key in index
                if key[:2] == mine[:2] and key[2][:2] == mine[2][:2] and key[2] != mine[2]
            ]
            if stale:
                for key in stale:
                    del index[key]
                self._cache_file._save_index(index)
            super().save_overload(sig, data)


# --------------------------------------------------------------------------
# RK4.
# --------------------------------------------------------------------------


def rk4(deriv: Callable[[np.ndarray], np.ndarray], x, h: float, n_sub: int = 1) -> np.ndarray:
    """``n_sub`` classical RK4 steps of length ``h`` (s) of ``dx/dt = deriv(x)`` from ``x``.

    The plain-numpy counterpart of :func:`rk4_integrator`, for models written
    with numpy arrays (e.g. :func:`pendubot_gym.models.chains.dynamics`, in the
    tests and analyses); returns a new array.
    """
    x = np.array(x, dtype=np.float64)
    for _ in range(n_sub):
        k1 = deriv(x)
        k2 = deriv(x + 0.5 * h * k1)
        k3 = deriv(x + 0.5 * h * k2)
        k4 = deriv(x + h * k3)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@cache
def rk4_integrator(state_derivative: Callable) -> Callable:
    """A compiled ``integrate(x, u, p, h, n_sub, work)``.

    Advances ``x`` (n,) in place by ``n_sub`` classical RK4 steps of length ``h``
    (s) with the input ``u`` held constant (zero-order hold). ``u`` is whatever the
    model's kernel reads: a float (the Pendubot's torque) or a float64 array (the
    chains' ``n - 1`` joint torques); numba compiles one specialisation per type,
    so neither slows the other. ``p`` is the model's parameter vector, ``work`` a
    float64 scratch array (5, n).
    ``state_derivative.impulse(x, p, h)``, if the kernel has that attribute, acts
    on ``x`` in place after each RK4 step: forces that the step cannot integrate,
    such as the Pendubot's Coulomb friction
    (:func:`pendubot_gym.models.pendubot.coulomb_impulse`). The model declares it
    once, so no simulator of the model can leave it out. Cached on disk
    (:func:`cached_jit`).
    """
    deriv = numba.njit(state_derivative)
    kick = numba.njit(getattr(state_derivative, "impulse", _no_impulse))

    def integrate(x, u, p, h, n_sub, work):  # pragma: no cover - compiled
        k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
        n = x.shape[0]
        for _ in range(n_sub):
            deriv(x, u, p, k1)
            for i in range(n):
                xt[i] = x[i] + 0.5 * h * k1[i]
            deriv(xt, u, p, k2)
            for i in range(n):
                xt[i] = x[i] + 0.5 * h * k2[i]
            deriv(xt, u, p, k3)
            for i in range(n):
                xt[i] = x[i] + h * k3[i]
            deriv(xt, u, p, k4)
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            kick(x, p, h)

    return cached_jit(integrate)


def _no_impulse(x, p, h):  # pragma: no cover - compiled
    pass


class Simulator:
    """Holds a model's state and advances it by control periods.

    Args:
        state_derivative: the model's element-wise kernel ``f(x, u, p, out)``.
        params_vector: the model's parameter vector (float64).
        dt: control period (s); the input is held over it.
        substeps: RK4 steps per control period.
        x0: initial state.
    """

    def __init__(
        self, state_derivative: Callable, params_vector: np.ndarray, dt: float, substeps: int, x0
    ) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self._integrate = rk4_integrator(state_derivative)
        self.p = np.array(
            params_vector, dtype=np.float64
        )  # own copy: models may switch (a release)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.x = np.array(x0, dtype=np.float64)
        self._work = np.zeros((5, self.x.shape[0]))

    def set_state(self, x) -> None:
        """Overwrite the state in place."""
        self.x[:] = x

    def step(self, u: float) -> np.ndarray:
        """Advance by one control period with input ``u``; returns the state (no copy)."""
        self._integrate(self.x, float(u), self.p, self.h, self.substeps, self._work)
        return self.x

    def rollout(self, us) -> np.ndarray:
        """States after each input of ``us`` (N,): array (N + 1, n), the first the current."""
        us = np.asarray(us, dtype=np.float64).reshape(-1)
        out = np.empty((us.shape[0] + 1, self.x.shape[0]))
        out[0] = self.x
        for k, u in enumerate(us):
            out[k + 1] = self.step(u)
        return out


def ballistic_flight(position, velocity, g: float, floor_y: float) -> dict[str, float]:
    """Free flight of a point mass from ``position`` (2,) with ``velocity`` (2,) under gravity
    ``g`` (pointing to -y) until it reaches the floor ``y = floor_y`` (closed form).

    The landing time is the later root of ``y0 + vy t - g t^2 / 2 = floor_y``.
    Returns ``flight_time`` (s), ``landing_x``, ``apex_y`` (the highest point of the
    flight; ``y0`` if the ball starts downwards) and ``apex_time``. Raises ValueError
    if the ball starts below the floor or gravity is not positive.
    """
    x0, y0 = (float(v) for v in position)
    vx, vy = (float(v) for v in velocity)
    if not all(map(np.isfinite, (x0, y0, vx, vy))):
        raise ValueError("ballistic_flight needs a finite position and velocity")
    if not g > 0:
        raise ValueError(f"g must be positive, got {g!r}")
    h = y0 - floor_y
    if h < 0:
        raise ValueError(f"the ball starts below the floor ({y0} < {floor_y})")
    t = (vy + np.sqrt(vy * vy + 2.0 * g * h)) / g
    t_apex = max(vy / g, 0.0)
    return {
        "flight_time": float(t),
        "landing_x": float(x0 + vx * t),
        "apex_y": float(y0 + vy * t_apex - 0.5 * g * t_apex**2),
        "apex_time": float(t_apex),
    }
