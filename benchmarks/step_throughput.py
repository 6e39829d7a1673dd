"""Steps per second of the package's envs against Gymnasium's Acrobot-v1, in one run.

    python benchmarks/step_throughput.py [--steps N] [--repeats R] [--json PATH]

PendubotSwingUp-v0 runs N steps per repeat; the chain envs of Grizzle et al.
(numpy models, no compiled kernel) N / 10.
Both envs are made with ``gym.make`` (so both carry the same wrappers) and
stepped with random actions from their action spaces; episodes that end are
reset. The figure is the best of R repeats of N steps each, after a warm-up
(which also compiles our kernel). Acrobot-v1 is the peer: one RK4 step of a
two-link arm per env step, in pure Python/numpy.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import pendubot_gym


def steps_per_second(env_id: str, n_steps: int, repeats: int, seed: int = 0, **kwargs) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    for a in actions:  # warm-up
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    best = 0.0
    for _ in range(repeats):
        env.reset(seed=seed)
        t0 = time.perf_counter()
        for k in range(n_steps):
            _, _, term, trunc, _ = env.step(actions[k % 1000])
            if term or trunc:
                env.reset()
        best = max(best, n_steps / (time.perf_counter() - t0))
    env.close()
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    ours = steps_per_second("PendubotSwingUp-v0", args.steps, args.repeats)
    peer = steps_per_second("Acrobot-v1", args.steps, args.repeats)
    chains = {
        env_id: steps_per_second(env_id, max(1000, args.steps // 10), args.repeats)
        for env_id in ("SpringAcrobotBalance-v0", "ThreeLinkBalance-v0", "TwoLinkFlip-v0")
    }
    base = gym.make("PendubotSwingUp-v0").unwrapped
    result = {
        "PendubotSwingUp-v0": ours,
        "Acrobot-v1": peer,
        "ratio": ours / peer,
        **{env_id: v for env_id, v in chains.items()},
        **{f"ratio {env_id}": v / peer for env_id, v in chains.items()},
        "pendubot_integration": f"{base.substeps} RK4 substeps per {base.dt * 1e3:g} ms step",
        "acrobot_integration": "1 RK4 step per 200 ms step",
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "pendubot_gym": pendubot_gym.__version__,
        "machine": platform.machine(),
    }
    print(f"PendubotSwingUp-v0: {ours:10.0f} steps/s  ({result['pendubot_integration']})")
    print(f"Acrobot-v1:         {peer:10.0f} steps/s  ({result['acrobot_integration']})")
    print(f"ratio:              {ours / peer:10.2f}x  (target >= 2x)")
    for env_id, v in chains.items():
        print(f"{env_id + ':':<25} {v:8.0f} steps/s  ({v / peer:.3f}x Acrobot-v1)")
    if args.json:
        from pendubot_gym.io import write_json_atomic

        print(f"wrote {write_json_atomic(args.json, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
