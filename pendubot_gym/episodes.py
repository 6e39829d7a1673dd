"""The episode runner: one episode of a policy on an env, and many seeded ones with the
task's metrics."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from pendubot_gym.metrics import summarize, wilson_interval

__all__ = ["EvaluationResult", "evaluate_policy", "run_episode"]


@dataclass
class EvaluationResult:
    """Per-episode rows and their summary. ``episodes[i]`` holds seed, success, return,
    length, diverged and the env's own metrics (``episode_metrics``)."""

    env_id: str
    policy: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    episodes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return (
            float(np.mean([e["is_success"] for e in self.episodes])) if self.episodes else math.nan
        )

    def summary(self) -> dict[str, Any]:
        n = len(self.episodes)
        k = int(sum(bool(e["is_success"]) for e in self.episodes))
        out: dict[str, Any] = {
            "episodes": n,
            "success_rate": k / n if n else None,
            "success_ci95": list(wilson_interval(k, n)) if n else None,
            "return": summarize(e["return"] for e in self.episodes),
        }
        keys = [
            key
            for key in (self.episodes[0] if self.episodes else {})
            if key not in ("seed", "is_success", "return", "length", "diverged")
        ]
        for key in keys:
            out[key] = summarize(e[key] for e in self.episodes)
        return out

    def to_dict(self) -> dict[str, Any]:
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {
            "env_id": self.env_id,
            "policy": self.policy,
            "env_kwargs": self.env_kwargs,
            "summary": self.summary(),
            "episodes": [{k: clean(v) for k, v in e.items()} for e in self.episodes],
        }


def run_episode(
    policy,
    env: gym.Env,
    seed: int | None = None,
    options: dict | None = None,
    render: bool = False,
    on_step: Callable[[dict, Any, np.ndarray, dict], None] | None = None,
) -> dict[str, Any]:
    """One episode of ``policy`` (the ``predict`` contract, its memory passed back) on ``env``.

    The package's one episode loop: every evaluation, protocol and study plays its
    episodes through it. ``on_step(info_before, memory, obs, info)``, if given, is
    called after every step with the ``info`` the step started from, the policy's
    memory (the ``state`` its ``predict`` returned), and the step's observation and
    ``info``: for a caller that needs more of the trajectory than the states and
    torques recorded here (it may raise to stop the episode).

    Returns a dict with ``is_success``, ``return``, ``length``, ``diverged``,
    ``states`` (N, n) at the start of each step, ``torques`` (N,), the last
    ``info``, and ``frames`` (list of RGB arrays) if ``render``.
    """
    obs, info = env.reset(seed=seed, options=options)
    state, start = None, True
    states, torques, frames = [], [], []
    total, done = 0.0, False
    if render:
        frames.append(env.render())
    while not done:
        action, state = policy.predict(
            obs, state=state, episode_start=np.array([start]), deterministic=True
        )
        start = False
        states.append(info["state"])
        info_before = info
        obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(info_before, state, obs, info)
        torques.append(info["torque"])
        total += float(reward)
        done = terminated or truncated
        if render:
            frames.append(env.render())
    return {
        "is_success": bool(info.get("is_success", False)),
        "return": total,
        "length": len(torques),
        "diverged": bool(info.get("diverged", False)),
        "states": np.asarray(states),
        "torques": np.asarray(torques, dtype=np.float64),
        "info": info,
        "frames": frames,
    }


def evaluate_policy(
    policy,
    env: gym.Env | str,
    n_episodes: int = 100,
    seed: int = 0,
    env_kwargs: dict | None = None,
    policy_name: str | None = None,
    progress: bool = False,
) -> EvaluationResult:
    """Evaluate ``policy`` on ``n_episodes`` episodes seeded ``seed, seed + 1, ...``.

    Args:
        policy: anything with ``predict(obs, state, episode_start, deterministic)``,
            e.g. :func:`pendubot_gym.reference_policy` or a stable-baselines3 model;
            or a callable ``env -> policy`` (built once the env exists).
        env: an env or an env id (made with ``env_kwargs``).
        progress: show a progress bar on stderr.

    Returns an :class:`EvaluationResult`; its episodes carry the env's own
    metrics (``env.unwrapped.episode_metrics``) when it defines them.
    """
    if not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be a positive integer, got {n_episodes!r}")
    env_kwargs = dict(env_kwargs or {})
    own_env = isinstance(env, str)
    env_obj = gym.make(env, **env_kwargs) if own_env else env
    try:
        if not hasattr(policy, "predict") and callable(policy):
            policy = policy(env_obj)
        env_id = env_obj.spec.id if env_obj.spec is not None else type(env_obj.unwrapped).__name__
        result = EvaluationResult(
            env_id=env_id, env_kwargs=env_kwargs, policy=policy_name or type(policy).__name__
        )
        metrics_fn = getattr(env_obj.unwrapped, "episode_metrics", None)
        episodes = range(n_episodes)
        if progress:
            episodes = tqdm(episodes, desc=f"{env_id} {result.policy}", unit="ep", leave=False)
        for i in episodes:
            ep = run_episode(policy, env_obj, seed=seed + i)
            row = {
                "seed": seed + i,
                "is_success": ep["is_success"],
                "return": ep["return"],
                "length": ep["length"],
                "diverged": ep["diverged"],
            }
            if metrics_fn is not None:
                row.update(metrics_fn(ep["states"], ep["torques"], ep["info"]))
            result.episodes.append(row)
        return result
    finally:
        if own_env:
            env_obj.close()
