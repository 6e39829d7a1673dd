"""Soak test: every env under random actions and under every model-error condition.

For each registered env and each condition of ``pendubot_gym.wrappers.CONDITIONS``
(made by ``make_condition_env``; a condition the env does not model is reported as
skipped), plays ``--steps`` steps of uniformly random actions, resetting at the end of
every episode, and counts non-finite observations or rewards and exceptions (by type).
Resident memory (``/proc/self/statm``, else ``resource.getrusage``'s peak) is sampled
at the start, after every (env, condition) run and at the end.

    python benchmarks/soak.py                 # 10^6 steps per env and condition
    python benchmarks/soak.py --steps 20000 --json soak.json
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
import traceback
from collections import Counter

import gymnasium as gym
import numpy as np

import pendubot_gym
from pendubot_gym.io import write_json_atomic
from pendubot_gym.wrappers import CONDITIONS, make_condition_env


def rss_mib() -> float:
    """Resident set size now (MiB), from /proc/self/statm; the peak where there is none."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def soak(env_id: str, condition: str, steps: int, seed: int) -> dict:
    """Play ``steps`` random steps of ``env_id`` under ``condition``; the counts."""
    try:
        env = make_condition_env(env_id, condition)
    except ValueError as e:
        return {"env": env_id, "condition": condition, "skipped": str(e)}
    rng = np.random.default_rng(seed)
    k = env.action_space.shape[0]
    errors: Counter = Counter()
    first_error = None
    nan_obs = nan_reward = episodes = done_steps = 0
    obs, _ = env.reset(seed=seed)
    t0 = time.perf_counter()
    for i in range(steps):
        action = rng.uniform(-1.0, 1.0, k).astype(np.float32)
        try:
            obs, reward, term, trunc, _ = env.step(action)
        except Exception as e:  # noqa: BLE001 - counting every failure is the point
            errors[type(e).__name__] += 1
            if first_error is None:
                first_error = "".join(traceback.format_exception_only(type(e), e)).strip()
            obs, _ = env.reset(seed=seed + i + 1)
            episodes += 1
            continue
        done_steps += 1
        nan_obs += int(not np.all(np.isfinite(obs)))
        nan_reward += int(not np.isfinite(reward))
        if term or trunc:
            episodes += 1
            obs, _ = env.reset(seed=seed + i + 1)
    env.close()
    return {
        "env": env_id,
        "condition": condition,
        "steps": done_steps,
        "episodes": episodes,
        "nan_observations": nan_obs,
        "nan_rewards": nan_reward,
        "exceptions": dict(errors),
        "first_exception": first_error,
        "seconds": round(time.perf_counter() - t0, 2),
        "rss_mib": round(rss_mib(), 1),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10**6, help="steps per env and condition")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", action="append", help="env id (default: all); repeatable")
    parser.add_argument("--json", help="write the results to this file")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error("--steps must be >= 1")
    env_ids = args.env or list(pendubot_gym.ENV_IDS)
    gym.logger.min_level = 40  # no warnings in the counts' output
    rss_start = rss_mib()
    runs = []
    for env_id in env_ids:
        for condition in CONDITIONS:
            r = soak(env_id, condition, args.steps, args.seed)
            runs.append(r)
            print(json.dumps(r), flush=True)
    played = [r for r in runs if "skipped" not in r]
    summary = {
        "steps_per_run": args.steps,
        "runs": len(played),
        "skipped": len(runs) - len(played),
        "steps": sum(r["steps"] for r in played),
        "episodes": sum(r["episodes"] for r in played),
        "nan_observations": sum(r["nan_observations"] for r in played),
        "nan_rewards": sum(r["nan_rewards"] for r in played),
        "exceptions": sum(sum(r["exceptions"].values()) for r in played),
        "rss_start_mib": round(rss_start, 1),
        "rss_end_mib": round(rss_mib(), 1),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    }
    print(json.dumps({"summary": summary}), flush=True)
    if args.json:
        write_json_atomic(args.json, {"summary": summary, "runs": runs})
    failed = summary["nan_observations"] + summary["nan_rewards"] + summary["exceptions"]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
