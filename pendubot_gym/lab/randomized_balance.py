"""Which controller holds the top under ``randomized``, and which part of it topples the LQR.

A study for the residual target on ``PendubotSwingUp-v0`` ("strictly better than
the reference on ``randomized``"). Every episode starts at rest within 0.02 rad of
the top (angles uniform), so only the balance is asked; success is the env's own
(2 s inside the region). Two controllers on the same seeded plants:

* ``reference``: the reference policy (its LQR on the nominal model, from the
  observations, as the comparison runs it);
* ``oracle``: the same LQR weights (``balance_gain``) designed on the episode's
  *true* plant, masses, lengths and viscous friction included, acting on the
  true state: the best an LQR can do, knowing what no policy observes;
* ``stiction``: :class:`~pendubot_gym.control.balance.StictionBalance` on the
  nominal model, from the observations: it balances the arm as one rigid body
  while the elbow's static friction holds it, where the LQR assumes a free elbow;
* the shipped agents of ``PendubotSwingUp-v0`` (``--models``, default
  ``baselines/models``), on the ``randomized`` row only.

Rows: the parts of ``randomized`` alone (masses and lengths; friction, U(0, 1)
times the ``friction`` condition's), then all of it; then the friction
condition scaled by k on both joints, everything else nominal; then friction on
one joint alone (``params``). Prints a table and writes
``baselines/randomized_balance.json``::

    python -m pendubot_gym.lab randomized-balance [--episodes 50] [--models DIR] [--out F]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from pendubot_gym.agents import AGENTS, baselines_dir, load_agent, models_dir, shipped_agent_env
from pendubot_gym.control.balance import LQRBalance, StictionBalance
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path, check_writable
from pendubot_gym.wrappers.model_error import FRICTION, PlantPerturbation, make_condition_env

ENV_ID = "PendubotSwingUp-v0"
#: The comparison's env (baselines/results.json): a 10 ms control step; 4 s episodes
#: (the 2 s hold fits twice).
ENV_KWARGS = {"dt": 0.01, "episode_time": 4.0}
START_SPREAD = 0.02  # rad, each angle, at rest
CONTROLLERS = ("reference", "oracle", "stiction")


def top_start(seed: int) -> dict:
    """Reset options: at rest, each angle within START_SPREAD of the top."""
    rng = np.random.default_rng((seed, 7))
    x = np.array([np.pi / 2, 0.0, 0.0, 0.0])
    x[:2] += rng.uniform(-START_SPREAD, START_SPREAD, 2)
    return {"state": x}


class TrueStateLQR:
    """The LQR of the episode's true plant acting on the true state (the ``oracle``):
    what no policy observes, read from the env. Built at each episode's start, once the
    plant of the episode is drawn."""

    def __init__(self, env: gym.Env) -> None:
        self.base = env.unwrapped

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        base = self.base
        if episode_start is not None and episode_start[0]:
            self.lqr = LQRBalance(base.params, np.pi / 2, base.dt, base.torque_limit)
        u = np.clip(self.lqr.torque(base.state), -base.torque_limit, base.torque_limit)
        return np.array([u / base.torque_limit], np.float32), state


def held(env: gym.Env, controller, seed: int) -> bool:
    """One episode from the top; True if the env counts it a success. ``controller``:
    ``"reference"``, ``"oracle"``, ``"stiction"`` or a model with ``predict`` (an agent
    in its env)."""
    base = env.unwrapped
    if controller == "reference":
        policy = reference_policy(env)
    elif controller == "oracle":  # the LQR of the true plant, on the true state
        policy = TrueStateLQR(env)
    elif controller == "stiction":  # on the nominal model, as the reference
        policy = StictionBalance(base.nominal_params, base.dt, base.torque_limit)
    else:
        policy = controller
    return run_episode(policy, env, seed=seed, options=top_start(seed))["is_success"]


def hold_rate(make_env, episodes: int) -> dict:
    """Episodes held (of ``episodes``) by each controller on the same seeded plants."""
    env = make_env()
    return {c: sum(held(env, c, s) for s in range(episodes)) for c in CONTROLLERS}


def parts(episodes: int) -> dict:
    kw = ENV_KWARGS
    rows = {
        "masses and lengths": lambda: PlantPerturbation(
            gym.make(ENV_ID, **kw), mass=(0.8, 1.2), length=(0.9, 1.1)
        ),
        "friction, U(0, 1) x the condition's": lambda: PlantPerturbation(
            gym.make(ENV_ID, **kw), friction=FRICTION, random_friction=True
        ),
        "randomized (all of it)": lambda: make_condition_env(ENV_ID, "randomized", **kw),
    }
    return {name: hold_rate(make, episodes) for name, make in rows.items()}


def friction_sweep(episodes: int, scales=(0.01, 0.02, 0.05, 0.1, 0.3, 1.0)) -> dict:
    """Hold rates with the friction condition scaled by k (viscous and Coulomb, both
    joints), everything else nominal."""
    out = {}
    for k in scales:
        b, fc = FRICTION[0] * k, FRICTION[1] * k
        out[f"both joints, k = {k}"] = hold_rate(
            lambda b=b, fc=fc: PlantPerturbation(gym.make(ENV_ID, **ENV_KWARGS), friction=(b, fc)),
            episodes,
        )
    return out


#: Friction on one joint (``params``, torque unit): the elbow's, then the shoulder's.
ONE_JOINT = (
    {"b2": 0.02},
    {"b2": 0.04},
    {"b2": 0.06},
    {"b2": 0.1},
    {"fc2": 0.003},
    {"fc2": 0.01},
    {"fc2": 0.03},
    {"fc2": 0.1},
    {"fc2": 0.3},
    {"b1": 0.1, "fc1": 0.3},
)


def one_joint(episodes: int) -> dict:
    """Hold rates with friction on one joint alone."""
    out = {}
    for params in ONE_JOINT:
        name = ", ".join(f"{k} = {v:g}" for k, v in params.items())
        out[name] = hold_rate(lambda p=params: gym.make(ENV_ID, params=p, **ENV_KWARGS), episodes)
    return out


def agents(episodes: int, models) -> dict:
    """Episodes held under ``randomized`` by each shipped agent (its own env)."""
    out = {}
    for name in AGENTS:
        loaded = load_agent(models, ENV_ID, name)
        if loaded is not None:
            model, meta = loaded
            kw = {**meta.get("env_kwargs", {}), **ENV_KWARGS}
            env = shipped_agent_env(ENV_ID, meta, "randomized", kw)
            out[f"{name} ({meta['algo'].upper()})"] = sum(
                held(env, model, s) for s in range(episodes)
            )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.lab randomized-balance",
        description=__doc__,
        formatter_class=argparse.RawTextHelpFormatter,
    )
    ap.add_argument("--episodes", type=int, default=50, help="episodes per row (default 50)")
    ap.add_argument("--models", help="the shipped agents' folder (default baselines/models)")
    ap.add_argument(
        "--out", help="the JSON file to write (default baselines/randomized_balance.json)"
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.models is not None and not Path(args.models).is_dir():
        ap.error(f"--models {args.models}: no such folder")
    for name in AGENTS:  # an agent that does not load: before the episodes, not after
        try:
            load_agent(models_dir(args.models), ENV_ID, name)
        except ValueError as e:
            ap.error(f"--models: {e}")
    out = Path(args.out) if args.out is not None else baselines_dir() / "randomized_balance.json"
    try:
        check_writable(out, ".json")
    except ValueError as e:
        ap.error(f"--out: {e}; choose another path")
    n = args.episodes
    result = {
        "episodes": n,
        "env_kwargs": ENV_KWARGS,
        "parts": parts(n),
        "friction_sweep": friction_sweep(n),
        "one_joint": one_joint(n),
        "agents_randomized": agents(n, models_dir(args.models)),
    }
    limit = gym.make(ENV_ID).unwrapped.torque_limit
    print(f"From rest within {START_SPREAD} rad of the top, {n} episodes per row: held by")
    print(f"{'plant':44s} {'reference':>10s} {'oracle LQR':>11s} {'stiction':>9s}")
    for name, r in {**result["parts"], **result["friction_sweep"], **result["one_joint"]}.items():
        print(f"{name:44s} {r['reference']:10d} {r['oracle']:11d} {r['stiction']:9d}")
    for name, k in result["agents_randomized"].items():
        print(f"randomized, the shipped agent {name}: {k} of {n}")
    print(f"(k = 1: viscous {FRICTION[0] * limit:g} V s/rad and Coulomb {FRICTION[1] * limit:g} V)")
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")
    return 0
