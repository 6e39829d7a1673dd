"""Steps per second of the package's envs against Gymnasium's Acrobot-v1, in one run.

    python benchmarks/step_throughput.py [--steps N] [--repeats R] [--json PATH]

Every env runs N steps per repeat: PendubotSwingUp-v0 and the three chain envs
of Grizzle et al. (SpringAcrobotBalance-v0, ThreeLinkBalance-v0, TwoLinkFlip-v0,
each on the compiled chain kernel of ``pendubot_gym.models.chain_kernel``), with
their default kwargs. Every env is made with ``gym.make`` (so all carry the same
wrappers) and stepped with random actions from its action space; episodes that
end are reset. The figure is the best of R repeats of N steps each, after a
warm-up (which also compiles our kernels); each repeat runs every env in turn.
Acrobot-v1 is the peer: one RK4 step of a two-link arm per env step, in pure
Python/numpy. Targets: the Pendubot at least 2x Acrobot-v1, each chain env at
least 1x.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time

import gymnasium as gym
import numpy as np

import pendubot_gym

#: The envs of the chain models (pendubot_gym.models.chains), on the compiled kernel.
CHAIN_ENVS = ("SpringAcrobotBalance-v0", "ThreeLinkBalance-v0", "TwoLinkFlip-v0")


def steps_per_second(env_ids, n_steps: int, repeats: int, seed: int = 0) -> dict[str, float]:
    """Best steps/s of each env over ``repeats`` runs of ``n_steps``, interleaved: each
    repeat times every env in turn, so that a load from other processes weighs on all
    of them alike and the ratios compare like with like."""
    envs = {}
    for env_id in env_ids:
        env = gym.make(env_id)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        actions = [env.action_space.sample() for _ in range(1000)]
        for a in actions:  # warm-up (compiles our kernels)
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        envs[env_id] = env, actions
    best = dict.fromkeys(env_ids, 0.0)
    for _ in range(repeats):
        for env_id, (env, actions) in envs.items():
            env.reset(seed=seed)
            t0 = time.perf_counter()
            for k in range(n_steps):
                _, _, term, trunc, _ = env.step(actions[k % 1000])
                if term or trunc:
                    env.reset()
            best[env_id] = max(best[env_id], n_steps / (time.perf_counter() - t0))
    for env, _ in envs.values():
        env.close()
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    rates = steps_per_second(
        ("PendubotSwingUp-v0", "Acrobot-v1", *CHAIN_ENVS), args.steps, args.repeats
    )
    ours, peer = rates["PendubotSwingUp-v0"], rates["Acrobot-v1"]
    chains = {env_id: rates[env_id] for env_id in CHAIN_ENVS}
    base = gym.make("PendubotSwingUp-v0").unwrapped
    integration = {
        env_id: f"{env.substeps} RK4 substeps per {env.dt * 1e3:g} ms step"
        for env_id in CHAIN_ENVS
        for env in [gym.make(env_id).unwrapped]
    }
    result = {
        "PendubotSwingUp-v0": ours,
        "Acrobot-v1": peer,
        "ratio": ours / peer,
        **{env_id: v for env_id, v in chains.items()},
        **{f"ratio {env_id}": v / peer for env_id, v in chains.items()},
        **{f"{env_id} integration": v for env_id, v in integration.items()},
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
        print(
            f"{env_id + ':':<25} {v:8.0f} steps/s  ({v / peer:.2f}x Acrobot-v1, target >= 1x; "
            f"{integration[env_id]})"
        )
    if args.json:
        from pendubot_gym.io import write_json_atomic

        print(f"wrote {write_json_atomic(args.json, result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
