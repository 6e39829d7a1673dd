"""Trained agents on the RealAIGym protocol: their env and their score.

An agent acts through :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate` (its
metadata's ``env_wrapper``); it is scored on the protocol's env without the
training-only episode ends.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from pendubot_gym.agents import AGENTS, load_agent, shipped_models
from pendubot_gym.realaigym import protocol
from pendubot_gym.realaigym.policies import POLICIES
from pendubot_gym.realaigym.protocol import PUBLISHED_SCORES, play_episode, run_protocol
from pendubot_gym.realaigym.torque_rate import TorqueRate
from pendubot_gym.wrappers.agent_env import make_agent_env, resolve_wrapper

__all__ = [
    "MODELS_TASK",
    "agent_scores",
    "protocol_agent_env",
    "score_agent",
    "torque_rate_wrapper",
]

#: The folder of the shipped RealAIGym agents in the models folder.
MODELS_TASK = "realaigym"


def torque_rate_wrapper(spec) -> tuple[type, dict]:
    """The class and kwargs of an ``env_wrapper`` spec that :func:`score_agent` can
    score (a :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate`), else a ValueError."""
    if spec is None:
        raise ValueError("score_agent needs a TorqueRate agent, got no env_wrapper")
    cls, kwargs = resolve_wrapper(spec)
    if not issubclass(cls, TorqueRate):
        raise ValueError(f"score_agent needs a TorqueRate agent, got env_wrapper {cls.__name__}")
    return cls, kwargs


def protocol_agent_env(meta: dict, condition: str = "nominal") -> gym.Env:
    """The protocol's env of a trained agent whose metadata ``meta`` names a
    :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate` wrapper, under ``condition`` (a
    :data:`~pendubot_gym.wrappers.CONDITIONS` name), without the training-only
    episode ends (``catch_horizon``, ``speed_limit``): 10 s at 2 ms."""
    cls, kwargs = torque_rate_wrapper(meta.get("env_wrapper"))
    kwargs = {k: v for k, v in kwargs.items() if k not in ("catch_horizon", "speed_limit")}
    return make_agent_env(
        "PendubotSwingUp-v0",
        protocol.ENV_KWARGS,
        bool(meta.get("residual")),
        condition=condition,
        env_wrapper={f"{cls.__module__}:{cls.__name__}": kwargs},
    )


def score_agent(model, meta: dict) -> dict[str, Any]:
    """One protocol episode of a trained agent (stable-baselines3 ``predict``) whose
    metadata ``meta`` names a :class:`~pendubot_gym.realaigym.torque_rate.TorqueRate` wrapper:
    the protocol's env (:func:`protocol_agent_env`), exactly hanging, 10 s at 2 ms
    (:func:`play_episode`). Returns what :func:`run_protocol` returns."""
    env = protocol_agent_env(meta)
    try:
        return play_episode(model, env, options={"state": protocol.HANGING})
    finally:
        env.close()


def agent_scores(models: Path) -> list[tuple[str, float]]:
    """The protocol scores of ``reference-fast``, ``tvlqr`` and the agents shipped in
    ``models/realaigym/`` (empty if none are shipped or stable-baselines3 is
    missing), beside the published best: ``(label, score)`` pairs."""
    models = shipped_models(f"{MODELS_TASK}/*.zip", models)
    if models is None:
        return []
    out = [
        (name, run_protocol(lambda env, name=name: POLICIES[name](env))["score"])
        for name in ("reference-fast", "tvlqr")
    ]
    for name in AGENTS:
        loaded = load_agent(models, MODELS_TASK, name)
        if loaded is not None:
            label = f"{loaded[1]['algo'].upper()} {name}"
            out.append((label, score_agent(*loaded)["score"]))
    best = max(PUBLISHED_SCORES.items(), key=lambda kv: kv[1])
    out.append((f"published {best[0]}", best[1]))
    return out
