"""Batch speed: the native vector envs against their peers, and PPO on them, in one run.

    python benchmarks/vector_throughput.py [--envs ID ...] [--sizes 1 16 256 1024]
        [--seconds S] [--threads T] [--ppo-steps N] [--json PATH]

For each env with a native vector env (``pendubot_gym.registration.VECTOR_ENTRY_POINTS``,
or those of ``--envs``) and each batch size N, env-steps per second (N x batch steps
per second) under random actions (64 batches drawn beforehand, stepped in turn),
default kwargs, episodes that end reset by the batch's autoreset, of:

* ``native``: the native vector env (``gym.make_vec(id, num_envs=N,
  vectorization_mode="vector_entry_point")``, one compiled call per batch step) on
  one thread, and ``native_<T>_threads`` with ``num_threads=T`` (``--threads``,
  default 2; 1 for none);
* ``sync``: Gymnasium's ``SyncVectorEnv`` of N single envs (``gym.make(id)``, one
  Python env at a time);
* ``bare_kernel``: the env's bare compiled kernel, the limit of its batch: only the
  integration of its N plants over one control step (the batch's start states and
  plants, a fixed random torque), no action, reward, observation or reset. The
  Pendubot envs (the swing-up, the throw): the batch's own layout, chunks of 64 envs
  integrated stage by stage (``pendubot_gym.vector.swingup``), and ``bare_loop``,
  the single env's integrator over the envs one at a time; the chain envs (the
  flip, the pivots): the single env's integrator on
  ``pendubot_gym.models.chain_kernel`` with the chain's shape compiled in
  (``chain_kernel.specialised``), over the envs one at a time, as their batch runs it;

and per size once, Gymnasium's own native ``CartPoleVectorEnv`` (one Euler step,
numpy), the field's reference batch. Each figure is timed for ``--seconds`` (at least
one batch step) after a short warm-up, which also compiles the kernels (and before
an env's figures, 1000 steps of its single env compile that one's).

Then PPO's training env-steps per second on ``PendubotSwingUp-v0`` (64x64 tanh,
``n_epochs`` 10, torch on one thread): ``adapter_256``, on the SB3 adapter
(:func:`pendubot_gym.vector.sb3.make_sb3_vec_env`, 256 envs, ``n_steps`` 64, batch
4096); ``adapter_256_relu``, the same with ReLU and 5 epochs (the cheapest update
tried in ``docs/lessons.md``); ``dummy_16``, on SB3's ``DummyVecEnv`` of 16 single
envs (``n_steps`` 256, batch 64, rl-baselines3-zoo's style); and ``shipped``, the configuration
``python -m train --algo ppo`` trains with (``baselines/hyperparams/ppo.yml`` as
:func:`train.config.load_config` reads it at run time: its envs, env kwargs, start
and reward shaping, VecNormalize and algorithm kwargs; no evaluations or
checkpoints). Each after a warm-up of one rollout and update, for ``--ppo-steps``
env steps (at least one rollout); the ratios are against ``dummy_16``.

The load average is recorded at the start and the end: figures under load are not
comparable. A figure that fails (an exception) is reported as failed, the run goes
on, and the exit status is 1. Progress goes to stderr, the table to stdout, the
figures with ``--json`` to a file (written atomically).
"""

from __future__ import annotations

import argparse
import functools
import itertools
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numba
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.vector import SyncVectorEnv

import pendubot_gym
from pendubot_gym.io import write_json_atomic
from pendubot_gym.models import chain_kernel
from pendubot_gym.models import pendubot as pb
from pendubot_gym.registration import VECTOR_ENTRY_POINTS
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector import swingup as vs

SIZES = (1, 16, 256, 1024)
#: The repository's root (its ``train`` package).
ROOT = Path(__file__).resolve().parents[1]
#: The env the PPO figures train on, and the targets' env.
SWINGUP = "PendubotSwingUp-v0"
#: Environment variables recorded with the figures: they change the threaded ones.
THREAD_SETTINGS = (
    "OMP_NUM_THREADS",
    "OMP_WAIT_POLICY",
    "NUMBA_THREADING_LAYER",
    "NUMBA_NUM_THREADS",
)
#: Random action batches drawn per figure, stepped in turn.
ACTION_BATCHES = 64
#: Warm-up before each figure: at most this many calls, or this share of --seconds.
WARMUP_CALLS, WARMUP_SHARE = 10, 0.2


def log(message: str) -> None:
    """What the benchmark is doing, on stderr."""
    print(message, file=sys.stderr, flush=True)


# --- timing ------------------------------------------------------------------------------
def timed(step: Callable[[], object], batch: int, seconds: float) -> tuple[float, int]:
    """``(env-steps per second, calls timed)`` of ``step()``, one batch step of
    ``batch`` envs: called for ``seconds`` (at least once, the clock read after each
    call) after a warm-up of at least one call (the first compiles), at most
    :data:`WARMUP_CALLS` or :data:`WARMUP_SHARE` of ``seconds`` after the first."""
    step()
    calls, t0 = 1, time.perf_counter()
    while calls < WARMUP_CALLS and time.perf_counter() - t0 < WARMUP_SHARE * seconds:
        step()
        calls += 1
    calls, t0 = 0, time.perf_counter()
    while True:
        step()
        calls += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return calls * batch / elapsed, calls


def vector_stepper(venv, seed: int = 0) -> tuple[Callable[[], object], Callable[[], None]]:
    """``(step, close)``: a random-action batch step of ``venv`` (reset with ``seed``;
    the actions cycle through :data:`ACTION_BATCHES` batches drawn beforehand from
    its action space seeded alike) and its ``close``."""
    venv.reset(seed=seed)
    venv.action_space.seed(seed)
    actions = itertools.cycle([venv.action_space.sample() for _ in range(ACTION_BATCHES)])
    return (lambda: venv.step(next(actions))), venv.close


def warm_single(env_id: str, steps: int = 1000, seed: int = 0) -> None:
    """``steps`` random-action steps of ``gym.make(env_id)``, reset at each episode's
    end: the single env's compiled paths (e.g. a touchdown's) compiled before the
    timing of ``SyncVectorEnv``, whose warm-up at many envs is one batch step."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    env.close()


# --- bare kernels ------------------------------------------------------------------------
def _loop_kernel(integrate):
    """A compiled ``loop(X, X0, U, P, h, n_sub, work)``: each env ``i`` of the N
    (rows of ``X``, (N, n)) set to its start ``X0[i]`` and advanced by ``integrate``
    (an :func:`pendubot_gym.sim.rk4_integrator`: ``n_sub`` RK4 steps of ``h`` (s))
    with its input ``U[i]`` (a torque (N m), or a row of torques) and parameters
    ``P[i]``, one env at a time (``work`` (5, n) scratch)."""

    @numba.njit
    def loop(X, X0, U, P, h, n_sub, work):  # pragma: no cover - compiled
        for i in range(X.shape[0]):
            for k in range(X.shape[1]):
                X[i, k] = X0[i, k]
            integrate(X[i], U[i], P[i], h, n_sub, work)

    return loop


#: The single env's integrator (rk4_integrator is cached: the batches' own function).
_PENDUBOT_LOOP = _loop_kernel(rk4_integrator(pb.state_derivative))


@functools.cache
def _chain_loop(n_links: int, base: str):
    """The chain batches' integrator over their envs, one at a time: the chain kernel
    with its shape compiled in (:func:`pendubot_gym.models.chain_kernel.specialised`),
    as the batches run it."""
    derivative = chain_kernel.specialised(n_links, base).state_derivative
    return _loop_kernel(rk4_integrator(derivative))


@numba.njit
def _pendubot_chunks(X, X0, U, P, h, n_sub, W, tmp):  # pragma: no cover - compiled
    """The Pendubot batches' integration alone: each chunk of envs loaded from the
    starts ``X0`` (N, 4) with torques ``U`` (N,) and parameters ``P`` (N, 10), advanced
    by ``n_sub`` RK4 steps of ``h`` (s) vectorised over the chunk
    (:func:`pendubot_gym.vector.swingup._rk4_chunk`, the Coulomb impulse in chunks
    with friction) and stored into ``X``; ``W`` and ``tmp`` the chunks' scratch."""
    n, L = X.shape[0], vs._LANES
    for c in range((n + L - 1) // L):
        i0 = c * L
        m = min(L, n - i0)
        kick = vs._load_chunk(W[c], X0, U, P, i0, m)
        vs._rk4_chunk(W[c], m, h, n_sub, P, i0, kick, tmp[c])
        for j in range(m):
            for k in range(4):
                X[i0 + j, k] = W[c, (vs._X + k) * L + j]


def is_pendubot(env) -> bool:
    """Whether ``env`` (a single env, any wrappers) simulates the Pendubot (the
    swing-up's and the throw's :class:`~pendubot_gym.models.pendubot.PendubotParams`),
    else a point-mass chain."""
    return isinstance(env.unwrapped.params, pb.PendubotParams)


def bare_kernels(env_id: str, n: int, seed: int = 0) -> dict[str, Callable[[], None]]:
    """The bare kernels of the native vector env of ``n`` envs of ``env_id``: one
    control period (its ``dt``, in its ``substeps`` RK4 steps) of its N plants from
    the start states of its ``reset(seed=seed)``, with its plants' parameters and a
    torque per env drawn once (uniform over the torque limit), each call from those
    starts. ``bare_kernel`` is the batch's layout (the Pendubot's chunks, the chains'
    loop); ``bare_loop``, for the Pendubot only, its single env's integrator in a loop."""
    batch = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    batch.reset(seed=seed)
    X0 = np.array(batch.states, dtype=np.float64)
    X, P = X0.copy(), np.array(batch.plant_params, dtype=np.float64)
    h, n_sub = batch.dt / batch.substeps, int(batch.substeps)
    k, limit = batch.single_action_space.shape[0], batch.torque_limit
    pendubot = is_pendubot(batch.template)
    batch.close()
    rng = np.random.default_rng(seed)
    work = np.zeros((5, X.shape[1]))
    if not pendubot:
        U = limit * rng.uniform(-1.0, 1.0, (n, k))
        params = batch.template.unwrapped.params
        loop = _chain_loop(params.n_links, params.base)
        return {"bare_kernel": lambda: loop(X, X0, U, P, h, n_sub, work)}
    U = limit * rng.uniform(-1.0, 1.0, n)
    chunks = (n + vs._LANES - 1) // vs._LANES
    W, tmp = np.zeros((chunks, vs._ROWS * vs._LANES)), np.zeros((chunks, 4))
    return {
        "bare_kernel": lambda: _pendubot_chunks(X, X0, U, P, h, n_sub, W, tmp),
        "bare_loop": lambda: _PENDUBOT_LOOP(X, X0, U, P, h, n_sub, work),
    }


# --- the figures -------------------------------------------------------------------------
class Figures:
    """The run's measurements: each timed, logged, and a failure recorded, not raised."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self.failures: list[str] = []

    def measure(self, row: dict, name: str, make: Callable[[], tuple]) -> None:
        """``row[name]``: the env-steps per second of the stepper of ``make()`` (``(step,
        close)``, close None or called after the timing), a batch of
        ``row["num_envs"]``; None if building, stepping or closing it raised."""
        label = f"{row['env']} N={row['num_envs']} {name}"
        row[name] = None
        try:
            step, close = make()
            try:
                rate, calls = timed(step, row["num_envs"], self.seconds)
            finally:
                if close is not None:
                    close()
        except Exception as e:  # a failed figure is reported, the others still run
            log(f"  {label}: FAILED {type(e).__name__}: {e}")
            self.failures.append(f"{label}: {type(e).__name__}: {e}")
            return
        row[name] = rate
        row.setdefault("calls", {})[name] = calls
        log(f"  {label}: {rate:,.0f} env-steps/s ({calls} calls)")


def _ratio(a, b):
    return None if a is None or b is None else a / b


def env_rows(env_id: str, sizes, threads: int, figures: Figures) -> list[dict]:
    """The rows of ``env_id``, one per batch size (see the module's docstring)."""
    log(f"{env_id}: warming up its single env")
    warm_single(env_id)
    return [size_row(env_id, n, threads, figures) for n in sizes]


def size_row(env_id: str, n: int, threads: int, figures: Figures) -> dict:
    """The figures of ``env_id`` at ``n`` envs, and their ratios."""
    log(f"{env_id}, {n} envs")
    row: dict = {"env": env_id, "num_envs": n}
    vec = {"num_envs": n, "vectorization_mode": "vector_entry_point"}
    figures.measure(row, "native", lambda: vector_stepper(gym.make_vec(env_id, **vec)))
    if threads > 1:
        figures.measure(
            row,
            f"native_{threads}_threads",
            lambda: vector_stepper(gym.make_vec(env_id, num_threads=threads, **vec)),
        )
    figures.measure(row, "bare_kernel", lambda: (bare_kernels(env_id, n)["bare_kernel"], None))
    single = gym.make(env_id)
    if is_pendubot(single):
        figures.measure(row, "bare_loop", lambda: (bare_kernels(env_id, n)["bare_loop"], None))
    single.close()
    figures.measure(
        row, "sync", lambda: vector_stepper(SyncVectorEnv([lambda: gym.make(env_id)] * n))
    )
    row["native_over_sync"] = _ratio(row["native"], row["sync"])
    row["native_over_bare"] = _ratio(row["native"], row["bare_kernel"])
    return row


def cartpole_rows(sizes, figures: Figures) -> dict[str, float | None]:
    """Gymnasium's ``CartPoleVectorEnv`` at each size: ``{str(N): env-steps/s}``."""
    out = {}
    for n in sizes:
        row = {"env": "CartPoleVectorEnv", "num_envs": n}
        figures.measure(row, "native", lambda n=n: vector_stepper(CartPoleVectorEnv(num_envs=n)))
        out[str(n)] = row["native"]
    return out


def _ppo_run(name: str):
    """PPO's run ``name`` (``adapter_256``, ``dummy_16`` or ``shipped``): ``(its VecEnv,
    PPO's kwargs, a description)``."""
    base = {"policy": "MlpPolicy", "n_epochs": 10}
    if name in ("adapter_256", "adapter_256_relu"):
        import torch

        from pendubot_gym.vector.sb3 import make_sb3_vec_env

        kwargs = {**base, "n_steps": 64, "batch_size": 4096}
        what = "SB3 adapter, 256 envs"
        if name == "adapter_256_relu":
            kwargs.update(n_epochs=5, policy_kwargs={"activation_fn": torch.nn.ReLU})
            what += ", ReLU"
        return make_sb3_vec_env(SWINGUP, 256, seed=0), kwargs, what
    if name == "dummy_16":
        from stable_baselines3.common.env_util import make_vec_env

        kwargs = {**base, "n_steps": 256, "batch_size": 64}
        return make_vec_env(SWINGUP, 16, seed=0), kwargs, "DummyVecEnv, 16 envs"
    # What python -m train builds (train.run.Run.build), without monitor files; the
    # train package is the repository's (not installed: python -m train runs from there).
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from train.config import algorithm_kwargs, load_config
    from train.make_env import make_vec_env as train_vec_env
    from train.make_env import native_blocker

    config = load_config(SWINGUP, "ppo")
    native = native_blocker(SWINGUP, config, False) is None
    venv = train_vec_env(SWINGUP, config, False, seed=0, native=native)
    if config["normalize"]:
        from stable_baselines3.common.vec_env import VecNormalize

        venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    net = config.get("policy_kwargs") or {}
    what = (
        f"ppo.yml, {config['n_envs']} envs ({'native batch' if native else 'DummyVecEnv'}), "
        f"env_kwargs {config['env_kwargs']}, net {net.get('net_arch', '64x64')} "
        f"{net.get('activation_fn', 'tanh')}" + (", VecNormalize" if config["normalize"] else "")
    )
    return venv, algorithm_kwargs(config), what


#: The PPO runs, the reference (``dummy_16``) among them, and their shape in the table.
PPO_RUNS = ("adapter_256", "adapter_256_relu", "dummy_16", "shipped")
PPO_SHAPE = ("n_envs", "n_steps", "batch_size", "n_epochs")


def ppo_rows(steps: int, figures: Figures) -> dict:
    """PPO's training env-steps per second of each run of :data:`PPO_RUNS`
    (:func:`_ppo_run`), torch on one thread, and its ratio to ``dummy_16``'s."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    out: dict = {}
    for name in PPO_RUNS:
        log(f"PPO {name}")
        row: dict = {"name": name, "what": name, "env_steps_per_s": None}
        venv = None
        try:
            venv, kwargs, row["what"] = _ppo_run(name)
            row["n_envs"] = venv.num_envs
            row.update({k: kwargs.get(k) for k in ("n_steps", "batch_size")})
            row["n_epochs"] = kwargs.get("n_epochs", 10)  # PPO's default
            model = PPO(**{**kwargs, "env": venv, "seed": 0, "device": "cpu"})
            rollout = model.n_steps * venv.num_envs
            model.learn(rollout)  # warm-up: the first rollout and update
            start, t0 = model.num_timesteps, time.perf_counter()
            model.learn(max(steps, rollout), reset_num_timesteps=False)
            row["env_steps_per_s"] = (model.num_timesteps - start) / (time.perf_counter() - t0)
        except Exception as e:  # a failed figure is reported, the others still run
            log(f"  PPO {name}: FAILED {type(e).__name__}: {e}")
            figures.failures.append(f"PPO {name}: {type(e).__name__}: {e}")
        else:
            log(f"  PPO {name} ({row['what']}): {row['env_steps_per_s']:,.0f} env-steps/s")
        finally:
            if venv is not None:
                venv.close()
        out[name] = row
    for row in out.values():
        row["over_dummy_16"] = _ratio(row["env_steps_per_s"], out["dummy_16"]["env_steps_per_s"])
    return out


# --- the report --------------------------------------------------------------------------
def fig(v) -> str:
    """A figure to 3 significant digits, thousands spaced (the docs' style); "failed"
    for None."""
    if v is None:
        return "failed"
    if v == 0:
        return "0"
    decimals = 2 - math.floor(math.log10(abs(v)))
    return f"{round(v, decimals):,.{max(decimals, 0)}f}".replace(",", " ")


def table(rows: list[dict], cartpole: dict, threads: int) -> list[str]:
    """The env rows as a Markdown table (env-steps/s; the ratios native / sync and
    native / bare kernel)."""
    cols = ["native"] + ([f"native_{threads}_threads"] if threads > 1 else [])
    cols += ["sync", "cartpole", "bare_kernel", "bare_loop"]
    heads = ["native, 1 thread"] + ([f"native, {threads} threads"] if threads > 1 else [])
    heads += ["SyncVectorEnv", "CartPoleVectorEnv", "bare kernel", "bare, per-env loop"]
    lines = [
        "| env | N | " + " | ".join(heads) + " | native / sync | native / bare |",
        "|---|---|" + "---|" * (len(heads) + 2),
    ]
    for r in rows:
        cells = []
        for c in cols:
            v = cartpole.get(str(r["num_envs"])) if c == "cartpole" else r.get(c, "-")
            cells.append(v if v == "-" else fig(v))
        sync = "-" if r["native_over_sync"] is None else f"{r['native_over_sync']:.1f}x"
        bare = "-" if r["native_over_bare"] is None else f"{r['native_over_bare']:.2f}"
        lines.append(
            f"| {r['env']} | {r['num_envs']} | " + " | ".join(cells) + f" | {sync} | {bare} |"
        )
    return lines


def targets(rows: list[dict], ppo: dict) -> list[dict]:
    """Issue 28's targets that this run measured: ``{target, figure, met}``."""
    out = []

    def add(target: str, figure, least: float) -> None:
        if figure is not None:
            out.append({"target": target, "figure": figure, "met": figure >= least})

    for r in rows:
        if r["env"] == SWINGUP and r["num_envs"] == 1024:
            add(f"{SWINGUP} native at 1024 envs, one thread >= 1M env-steps/s", r["native"], 1e6)
            add(f"{SWINGUP} native / bare kernel at 1024 envs >= 0.7", r["native_over_bare"], 0.7)
        if r["num_envs"] == 256:
            add(f"{r['env']} native / SyncVectorEnv at 256 envs >= 20", r["native_over_sync"], 20)
    for name, what in (("adapter_256", "tanh, 10 epochs"), ("adapter_256_relu", "ReLU, 5 epochs")):
        adapter = (ppo.get(name) or {}).get("over_dummy_16")
        add(f"PPO's env-steps/s, adapter (256 envs, {what}) / DummyVecEnv(16) >= 20", adapter, 20)
    return out


def report(result: dict, threads: int) -> None:
    """The run's figures on stdout: the env table, the PPO table, the targets, the
    failures."""
    load = result["load_average"]
    layer = result["threading_layer"]
    print(
        f"# {result['machine']}, {load['cpus']} cores, numba {result['numba']} "
        f"({numba.config.NUMBA_NUM_THREADS} threads{f', {layer} layer' if layer else ''}); "
        f"load average {load['start'][0]:.2f} at the start, {load['end'][0]:.2f} at the end"
    )
    print("# env-steps/s, random actions, default kwargs")
    print("\n".join(table(result["envs"], result["cartpole_vector"], threads)))
    if result["ppo"]:
        print(
            "\n| PPO on PendubotSwingUp-v0 | envs | n_steps | batch | epochs | env-steps/s "
            "| vs DummyVecEnv(16) |"
        )
        print("|---|---|---|---|---|---|---|")
        for r in result["ppo"].values():
            shape = " | ".join(str(r.get(k, "-")) for k in PPO_SHAPE)
            ratio = "-" if r["over_dummy_16"] is None else f"{r['over_dummy_16']:.1f}x"
            print(f"| {r['name']}: {r['what']} | {shape} | {fig(r['env_steps_per_s'])} | {ratio} |")
    if result["targets"]:
        print("\nTargets (issue 28):")
        for t in result["targets"]:
            print(f"- {t['target']}: {fig(t['figure'])}, {'met' if t['met'] else 'NOT met'}")
    for failure in result["failures"]:
        print(f"FAILED {failure}")


def threading_layer() -> str | None:
    """numba's threading layer, None if no parallel kernel ran (none chosen)."""
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--envs", nargs="+", default=list(VECTOR_ENTRY_POINTS), metavar="ID",
        help=f"envs with a native vector env (default all: {', '.join(VECTOR_ENTRY_POINTS)})",
    )  # fmt: skip
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="batch sizes N")
    ap.add_argument("--seconds", type=float, default=2.0, help="time per figure (s)")
    ap.add_argument(
        "--threads", type=int, default=2, help="the native env on this many threads too (1: not)"
    )
    ap.add_argument("--ppo-steps", type=int, default=100_000, help="0: no PPO figures")
    ap.add_argument("--json", metavar="PATH", help="also write the figures to this .json file")
    args = ap.parse_args(argv)
    unknown = [e for e in args.envs if e not in VECTOR_ENTRY_POINTS]
    if unknown:
        ap.error(
            f"--envs: no native vector env for {unknown}; choose from {list(VECTOR_ENTRY_POINTS)}"
        )
    if min(args.sizes) < 1 or not (args.seconds > 0 and math.isfinite(args.seconds)):
        ap.error("--sizes must be >= 1 and --seconds a number > 0")
    if args.ppo_steps < 0:
        ap.error("--ppo-steps must be >= 0")
    if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
        ap.error(f"--threads must be from 1 to {numba.config.NUMBA_NUM_THREADS}")
    envs, sizes = list(dict.fromkeys(args.envs)), list(dict.fromkeys(args.sizes))
    load_start, cpus = os.getloadavg(), os.cpu_count()
    log(
        f"{len(envs)} envs x sizes {sizes}, {args.seconds:g} s per figure; load average "
        f"{load_start[0]:.2f} on {cpus} cores (figures under load are not comparable)"
    )
    figures = Figures(args.seconds)
    rows = [row for env_id in envs for row in env_rows(env_id, sizes, args.threads, figures)]
    log("CartPoleVectorEnv")
    cartpole = cartpole_rows(sizes, figures)
    ppo = ppo_rows(args.ppo_steps, figures) if args.ppo_steps else {}
    result = {
        "envs": rows,
        "cartpole_vector": cartpole,
        "ppo": ppo,
        "targets": targets(rows, ppo),
        "failures": figures.failures,
        "load_average": {"start": list(load_start), "end": list(os.getloadavg()), "cpus": cpus},
        "settings": {
            "sizes": sizes,
            "seconds": args.seconds,
            "threads": args.threads,
            "ppo_steps": args.ppo_steps,
        },
        "threading_layer": threading_layer(),
        # The settings that change the threaded figures (omp's spinning under a load).
        "environment": {k: os.environ.get(k) for k in THREAD_SETTINGS},
        "machine": platform.processor() or platform.machine(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "numba": numba.__version__,
        "gymnasium": gym.__version__,
        "pendubot_gym": pendubot_gym.__version__,
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    report(result, args.threads)
    if args.json:
        log(f"wrote {write_json_atomic(args.json, result)}")
    return 1 if figures.failures else 0


if __name__ == "__main__":
    sys.exit(main())
