"""Batch speed: the native vector envs against their peers, in one run.

    python benchmarks/vector_throughput.py [--sizes 1 16 256 1024] [--seconds S]
        [--threads T] [--ppo-steps N] [--json PATH]

For each env with a native vector env (``gym.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")``) and each batch size N, env-steps per
second (N x batch steps / s) under random actions of:

* the native vector env (one compiled call per batch step), on one thread and, with
  ``--threads T`` (default 2; 1 for none), on T threads (its ``num_threads``);
* Gymnasium's ``SyncVectorEnv`` of N single envs (the same numbers, one Python env
  at a time);
* Gymnasium's own native ``CartPoleVectorEnv`` (one Euler step, numpy), the
  field's reference batch;
* the bare compiled kernel: only the RK4 integration of the N plants, no action,
  reward or observation (the limit of the layout): the batch's own, chunks of 64 envs
  vectorised stage by stage (``bare_kernel``), and the single env's integrator in a
  loop over the envs (``bare_loop``, one env at a time: libm-free but not vectorised).

Then PPO's training env-steps per second with the SB3 adapter
(:func:`pendubot_gym.vector.sb3.make_sb3_vec_env`, 256 envs, ``n_steps`` 64, batch
4096) against PPO on ``DummyVecEnv`` of 16 single envs (``n_steps`` 256, batch 64,
rl-baselines3-zoo's style), torch on one thread. Each figure is timed for at least
``--seconds`` after a warm-up; the ratios are within this run.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import gymnasium as gym
import numba
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv
from gymnasium.vector import SyncVectorEnv

import pendubot_gym
from pendubot_gym.io import write_json_atomic
from pendubot_gym.models import pendubot as pb
from pendubot_gym.registration import VECTOR_ENTRY_POINTS
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector import swingup as vs


def timed(step, batch: int, seconds: float) -> float:
    """Env-steps per second of ``step()`` (one batch step of ``batch`` envs), run for at
    least ``seconds`` after 10 warm-up calls."""
    for _ in range(10):
        step()
    calls, t0 = 0, time.perf_counter()
    while True:
        for _ in range(10):
            step()
        calls += 10
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return calls * batch / elapsed


def vector_stepper(venv, seed: int = 0):
    """A random-action batch step of ``venv`` (its actions drawn once, reused)."""
    venv.reset(seed=seed)
    venv.action_space.seed(seed)
    actions = venv.action_space.sample()
    return lambda: venv.step(actions)


_INTEGRATE = rk4_integrator(pb.state_derivative)


@numba.njit
def _bare_loop(X, P, u, h, n_sub, work):  # pragma: no cover - compiled
    for i in range(X.shape[0]):
        _INTEGRATE(X[i], u[i], P[i], h, n_sub, work)


@numba.njit
def _bare_chunks(X, P, u, h, n_sub, W, tmp):  # pragma: no cover - compiled
    """The batch kernel's integration alone: each chunk of envs loaded, integrated
    (vectorised over the chunk) and stored back."""
    n, L = X.shape[0], vs._LANES
    for c in range((n + L - 1) // L):
        i0 = c * L
        m = min(L, n - i0)
        kick = vs._load_chunk(W[c], X, u, P, i0, m)
        vs._rk4_chunk(W[c], m, h, n_sub, P, i0, kick, tmp[c])
        for j in range(m):
            for k in range(4):
                X[i0 + j, k] = W[c, (vs._X + k) * L + j]


def bare_kernel(env_id: str, n: int, layout: str = "chunks"):
    """The swing-up's RK4 integration of ``n`` plants alone (5 substeps of 1 ms), from
    near hanging with a torque of 0.5: the batch's chunks or the per-env loop."""
    single = gym.make(env_id).unwrapped
    X = np.tile(np.array([-np.pi / 2, 0.01, 0.0, 0.0]), (n, 1))
    P = np.tile(single.params.vector, (n, 1))
    u, h = np.full(n, 0.5), single.dt / single.substeps
    if layout == "loop":
        work = np.zeros((5, 4))
        return lambda: _bare_loop(X, P, u, h, single.substeps, work)
    chunks = (n + vs._LANES - 1) // vs._LANES
    W, tmp = np.zeros((chunks, vs._ROWS * vs._LANES)), np.zeros((chunks, 4))
    return lambda: _bare_chunks(X, P, u, h, single.substeps, W, tmp)


def env_rows(env_id: str, sizes: list[int], seconds: float, threads: int) -> list[dict]:
    rows = []
    for n in sizes:
        native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
        row = {"env": env_id, "num_envs": n, "native": timed(vector_stepper(native), n, seconds)}
        if threads > 1:
            par = gym.make_vec(
                env_id, num_envs=n, vectorization_mode="vector_entry_point", num_threads=threads
            )
            row[f"native_{threads}_threads"] = timed(vector_stepper(par), n, seconds)
        sync = SyncVectorEnv([lambda: gym.make(env_id)] * n)
        row["sync"] = timed(vector_stepper(sync), n, seconds)
        row["cartpole_vector"] = timed(vector_stepper(CartPoleVectorEnv(num_envs=n)), n, seconds)
        if env_id == "PendubotSwingUp-v0":
            row["bare_kernel"] = timed(bare_kernel(env_id, n), n, seconds)
            row["bare_loop"] = timed(bare_kernel(env_id, n, "loop"), n, seconds)
            row["native_over_bare"] = row["native"] / row["bare_kernel"]
        row["native_over_sync"] = row["native"] / row["sync"]
        rows.append(row)
    return rows


def ppo_rows(steps: int) -> dict:
    """PPO's training env-steps per second: the adapter against DummyVecEnv(16)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from pendubot_gym.vector.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    env_id = "PendubotSwingUp-v0"
    out = {}
    for name, venv, kw in (
        ("adapter_256", make_sb3_vec_env(env_id, 256, seed=0), {"n_steps": 64, "batch_size": 4096}),
        ("dummy_16", make_vec_env(env_id, 16, seed=0), {"n_steps": 256, "batch_size": 64}),
    ):
        model = PPO("MlpPolicy", venv, seed=0, device="cpu", n_epochs=10, **kw)
        rollout = kw["n_steps"] * venv.num_envs
        model.learn(rollout)  # warm-up: the first rollout and update
        t0 = time.perf_counter()
        model.learn(max(steps, rollout), reset_num_timesteps=False)
        out[name] = (model.num_timesteps - rollout) / (time.perf_counter() - t0)
    out["ratio"] = out["adapter_256"] / out["dummy_16"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 1024])
    ap.add_argument("--seconds", type=float, default=2.0, help="time per figure (s)")
    ap.add_argument(
        "--threads", type=int, default=2, help="the native env on this many threads too (1: not)"
    )
    ap.add_argument("--ppo-steps", type=int, default=100_000, help="0: no PPO figures")
    ap.add_argument("--json", help="also write the figures to this .json file")
    args = ap.parse_args(argv)
    if min(args.sizes) < 1 or args.seconds <= 0 or args.ppo_steps < 0:
        ap.error("--sizes must be >= 1, --seconds > 0, --ppo-steps >= 0")
    if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
        ap.error(f"--threads must be from 1 to {numba.config.NUMBA_NUM_THREADS}")
    print(
        f"# {platform.processor() or platform.machine()}, numba {numba.__version__}, "
        f"{numba.config.NUMBA_NUM_THREADS} threads"
    )
    rows = []
    for env_id in VECTOR_ENTRY_POINTS:
        rows += env_rows(env_id, args.sizes, args.seconds, args.threads)
    if args.threads > 1:
        print(f"# threading layer: {numba.threading_layer()}")
    cols = ("native", f"native_{args.threads}_threads", "sync", "cartpole_vector")
    cols += ("bare_kernel", "bare_loop")
    print("| env | N | " + " | ".join(cols) + " | native / sync | native / bare |")
    print("|---|---|" + "---|" * (len(cols) + 2))
    for r in rows:
        cells = [f"{r[c]:,.0f}" if c in r else "-" for c in cols]
        bare = f"{r['native_over_bare']:.2f}" if "native_over_bare" in r else "-"
        print(
            f"| {r['env']} | {r['num_envs']} | "
            + " | ".join(cells)
            + f" | {r['native_over_sync']:.1f}x | {bare} |"
        )
    result = {"envs": rows, "version": pendubot_gym.__version__}
    if args.ppo_steps:
        ppo = ppo_rows(args.ppo_steps)
        result["ppo"] = ppo
        print(
            f"PPO env-steps/s: adapter (256 envs) {ppo['adapter_256']:,.0f}, "
            f"DummyVecEnv(16) {ppo['dummy_16']:,.0f}: {ppo['ratio']:.1f}x"
        )
    if args.json:
        print(f"wrote {write_json_atomic(args.json, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
