"""The RealAIGym "simulation v2" pendubot leaderboard protocol, scored as the leaderboard scores it.

Protocol (dfki-ric-underactuated-lab, pendubot simulation leaderboard v2):
the ``"realaigym"`` arm (design C.1, model 1.0), torque limit 6 N m, no
friction; RK4 with a 2 ms step (the controller acts every step); 10 s; start
exactly hanging at rest; goal the top. The leaderboard measures q1 from the
hanging position: ``pos1 = q1 + pi/2`` in our convention, ``pos2 = q2``.

Criteria, on samples ``T`` (N,), ``X`` (N, 4) and ``U`` (N, 2) where ``U[k]`` is
applied from ``T[k]`` to ``T[k+1]``:

* swing-up time: the start of the final stretch in which the tip is above
  0.9 (l1 + l2); the stretch must reach the second-to-last sample (the
  leaderboard's loop looks no further); success if there is one;
* energy: ``sum_k |(X[k+1, i] - X[k, i]) U[k, i]|`` over both joints (J);
* torque cost: ``sum_k U[k]^2 dt`` (N^2 m^2 s);
* torque smoothness: std of ``diff(U[:, i])``, summed over the joints (N m);
* velocity cost: ``sum_k |dq[k]|^2 dt`` (rad^2/s);

and the score ``success * (1 - 1/5 sum_i tanh(pi c_i / n_i))`` with
``n = (20 s, 60 J, 20, 0.1, 400)``.
"""

from __future__ import annotations

import csv
import math
from typing import Any

import gymnasium as gym
import numpy as np

from pendubot_gym.io import atomic_path
from pendubot_gym.models import pendubot as pb

__all__ = [
    "CRITERIA",
    "NORMALIZATION",
    "PUBLISHED_SCORES",
    "criteria",
    "make_protocol_env",
    "play_episode",
    "protocol_agent_env",
    "run_protocol",
    "score",
    "score_agent",
    "swingup_time",
    "to_realaigym",
    "torque_rate_wrapper",
    "write_trajectory_csv",
]

PROTOCOL = "realaigym-v2"
DT = 0.002
DURATION = 10.0
HEIGHT_FRACTION = 0.9
CRITERIA = ("swingup_time", "energy", "torque_cost", "torque_smoothness", "velocity_cost")
NORMALIZATION = {
    "swingup_time": 20.0,
    "energy": 60.0,
    "torque_cost": 20.0,
    "torque_smoothness": 0.1,
    "velocity_cost": 400.0,
}
#: The protocol's start, exactly hanging at rest (our convention).
HANGING = (-np.pi / 2, 0.0, 0.0, 0.0)
#: ``PendubotSwingUp-v0`` kwargs of the protocol: the arm, 6 N m, RK4 at 2 ms, 10 s.
ENV_KWARGS = {
    "params": "realaigym",
    "target": "top",
    "dt": DT,
    "substeps": 1,
    "torque_limit": 6.0,
    "episode_time": DURATION,
}
#: Published pendubot scores of the v2 leaderboard to compare with.
PUBLISHED_SCORES = {"best (SAC variant: 1.15 s, 7.67 J)": 0.682, "TVLQR": 0.526, "iLQR-MPC": 0.353}


def make_protocol_env(**kwargs) -> gym.Env:
    """``PendubotSwingUp-v0`` set up as the protocol says (``kwargs``: e.g. ``render_mode``)."""
    return gym.make("PendubotSwingUp-v0", **ENV_KWARGS, **kwargs)


def to_realaigym(X: np.ndarray) -> np.ndarray:
    """States (N, 4) in our convention to the leaderboard's (q1 = 0 hanging)."""
    X = np.array(X, dtype=np.float64)
    X[:, 0] += np.pi / 2
    return X


def swingup_time(T: np.ndarray, tip_height: np.ndarray, threshold: float) -> float:
    """Start of the final stretch above ``threshold`` (the leaderboard's rule), else ``T[-1]``."""
    T, up = np.asarray(T), np.asarray(tip_height) > threshold
    index = len(T) - 1
    for i in range(len(up) - 2, 0, -1):
        if not up[i]:
            break
        index = i
    return float(T[index])


def criteria(T, X, U, params: pb.PendubotParams | None = None) -> dict[str, float]:
    """The protocol's criteria and ``success`` from a trajectory in the leaderboard's convention.

    Args:
        T: times (N,) in s. X: states (N, 4), q1 = 0 hanging. U: torques (N, 2) in N m.
        params: the arm (default: the ``"realaigym"`` preset), for the tip height.
    """
    T = np.asarray(T, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    n = T.shape[0]
    if T.ndim != 1 or X.shape != (n, 4) or U.shape != (n, 2) or n < 3:
        raise ValueError(
            f"need T (N,), X (N, 4), U (N, 2) with N >= 3; got {T.shape}, {X.shape}, {U.shape}"
        )
    params = params or pb.PendubotParams.preset("realaigym")
    q_ours = X[:, :2] - np.array([np.pi / 2, 0.0])
    height = pb.tip_position(params, q_ours)[:, 1]
    t_up = swingup_time(T, height, HEIGHT_FRACTION * (params.l1 + params.l2))
    dt = np.diff(T)
    return {
        "success": float(t_up < T[-1]),
        "swingup_time": t_up,
        "energy": float(np.sum(np.abs(np.diff(X[:, :2], axis=0) * U[:-1]))),
        "torque_cost": float(np.sum((U[:-1] ** 2).sum(axis=1) * dt)),
        "torque_smoothness": float(np.std(np.diff(U[:, 0])) + np.std(np.diff(U[:, 1]))),
        "velocity_cost": float(np.sum((X[:-1, 2:] ** 2).sum(axis=1) * dt)),
    }


def score(c: dict[str, float]) -> float:
    """RealAI score ``success * (1 - 1/5 sum tanh(pi c_i / n_i))`` of :func:`criteria`."""
    penalty = sum(math.tanh(math.pi * c[k] / NORMALIZATION[k]) for k in CRITERIA) / len(CRITERIA)
    return float(c["success"]) * (1.0 - penalty)


def run_protocol(policy_factory, start=None, plant: dict | None = None) -> dict[str, Any]:
    """Run one protocol episode of the policy ``policy_factory(env)`` builds.

    ``start`` (4,, our convention; default :data:`HANGING`) and ``plant`` (the
    env's ``set_plant`` kwargs ``mass``, ``length``, ``friction``; the policy keeps
    the nominal model) depart from the protocol, for robustness studies; the
    defaults are the protocol.

    Returns what :func:`play_episode` returns: ``T`` (N,), ``X`` (N, 4) in the
    leaderboard's convention, ``U`` (N, 2) (N = 5001 samples: the start and every
    2 ms step; ``U[k]`` the torque applied from ``T[k]``, ``U[-1]`` repeating the
    last), the criteria and the score.
    """
    env = make_protocol_env()
    try:
        if plant:
            env.unwrapped.set_plant(**plant)
        policy = policy_factory(env)
        return play_episode(policy, env, options={"state": HANGING if start is None else start})
    finally:
        env.close()


def _scored(T, X, U) -> dict[str, Any]:
    """The result of a protocol episode from its times (N,), states (N, 4) in our
    convention and shoulder torques (N,) in N m: trajectory, criteria and score."""
    T = np.asarray(T, dtype=np.float64)
    X = to_realaigym(np.asarray(X))
    U = np.column_stack([np.asarray(U), np.zeros(len(U))])
    c = criteria(T, X, U)
    return {"T": T, "X": X, "U": U, "criteria": c, "score": score(c)}


def torque_rate_wrapper(spec) -> tuple[type, dict]:
    """The class and kwargs of an ``env_wrapper`` spec that :func:`score_agent` can
    score (a :class:`~pendubot_gym.wrappers.TorqueRate`), else a ValueError."""
    from pendubot_gym.wrappers.agent_env import resolve_wrapper
    from pendubot_gym.wrappers.torque_rate import TorqueRate

    if spec is None:
        raise ValueError("score_agent needs a TorqueRate agent, got no env_wrapper")
    cls, kwargs = resolve_wrapper(spec)
    if not issubclass(cls, TorqueRate):
        raise ValueError(f"score_agent needs a TorqueRate agent, got env_wrapper {cls.__name__}")
    return cls, kwargs


def protocol_agent_env(meta: dict, condition: str = "nominal") -> gym.Env:
    """The protocol's env of a trained agent whose metadata ``meta`` names a
    :class:`~pendubot_gym.wrappers.TorqueRate` wrapper, under ``condition`` (a
    :data:`~pendubot_gym.wrappers.CONDITIONS` name), without the training-only
    episode ends (``catch_horizon``, ``speed_limit``): 10 s at 2 ms."""
    from pendubot_gym.wrappers.agent_env import make_agent_env

    cls, kwargs = torque_rate_wrapper(meta.get("env_wrapper"))
    kwargs = {k: v for k, v in kwargs.items() if k not in ("catch_horizon", "speed_limit")}
    return make_agent_env(
        "PendubotSwingUp-v0",
        ENV_KWARGS,
        bool(meta.get("residual")),
        condition=condition,
        env_wrapper={f"{cls.__module__}:{cls.__name__}": kwargs},
    )


def play_episode(policy, env: gym.Env, seed: int | None = None, options=None) -> dict[str, Any]:
    """One episode of ``policy`` (the stable-baselines3 ``predict`` contract, memory
    passed back) in ``env``, a ``PendubotSwingUp-v0`` env at 2 ms, plain or under a
    :class:`~pendubot_gym.wrappers.TorqueRate` wrapper, scored by the protocol's
    criteria. The trajectory is the true state after every 2 ms step and the torque
    applied there (``info``: ``state`` and ``torque``, or TorqueRate's
    ``protocol_states`` and ``protocol_torques``); ``U[-1]``, which no criterion but
    smoothness sees, repeats the last applied torque. Returns what
    :func:`run_protocol` returns."""
    obs, info = env.reset(seed=seed, options=options)
    X, U = [info["state"]], []
    state, start, done = None, True, False
    while not done:
        action, state = policy.predict(
            obs, state=state, episode_start=np.array([start]), deterministic=True
        )
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        if "protocol_states" in info:
            X.extend(info["protocol_states"])
            U.extend(info["protocol_torques"])
        else:
            X.append(info["state"])
            U.append(info["torque"])
        done = terminated or truncated
    U.append(U[-1])
    return _scored(DT * np.arange(len(X)), X, U)


def score_agent(model, meta: dict) -> dict[str, Any]:
    """One protocol episode of a trained agent (stable-baselines3 ``predict``) whose
    metadata ``meta`` names a :class:`~pendubot_gym.wrappers.TorqueRate` wrapper:
    the protocol's env (:func:`protocol_agent_env`), exactly hanging, 10 s at 2 ms
    (:func:`play_episode`). Returns what :func:`run_protocol` returns."""
    env = protocol_agent_env(meta)
    try:
        return play_episode(model, env, options={"state": HANGING})
    finally:
        env.close()


def write_trajectory_csv(path, T, X, U) -> None:
    """Write ``time,pos1,pos2,vel1,vel2,tau1,tau2`` (the leaderboard's convention), atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["time", "pos1", "pos2", "vel1", "vel2", "tau1", "tau2"])
            for t, x, u in zip(T, X, U, strict=True):
                w.writerow([f"{t:.6f}", *(f"{v:.12g}" for v in x), *(f"{v:.12g}" for v in u)])
