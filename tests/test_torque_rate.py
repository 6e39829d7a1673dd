"""TorqueRate, the RealAIGym agents' action: the zero residual is the reference exactly,
the torque's 2 ms steps are bounded by the rate, and the reward is the protocol's
linearised score, recomputed here from the trajectory by the protocol's own criteria."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pendubot_gym.analysis import realaigym as ra
from pendubot_gym.evaluate import make_policy
from pendubot_gym.models import pendubot as pb
from pendubot_gym.wrappers import TorqueRate, make_agent_env
from pendubot_gym.wrappers.torque_rate import K_SECONDS, W_RATE

WRAPPER = {"pendubot_gym.wrappers.torque_rate:TorqueRate": {"max_rate": 20.0, "repeat": 5}}


class Constant:
    def __init__(self, actions):
        self.actions = iter(actions)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.array([next(self.actions)], np.float32), None


def test_zero_residual_scores_as_the_reference_exactly():
    zero = ra.score_agent(
        Constant(iter(lambda: 0.0, 1)), {"residual": True, "env_wrapper": WRAPPER}
    )
    ref = ra.run_protocol(lambda env: make_policy("reference-fast", env))
    np.testing.assert_array_equal(zero["X"], ref["X"])
    np.testing.assert_array_equal(zero["U"][:-1], ref["U"][:-1])
    assert zero["score"] == pytest.approx(ref["score"], abs=1e-12)


def test_torque_steps_are_bounded_by_the_rate():
    rng = np.random.default_rng(0)
    out = ra.score_agent(Constant(rng.choice([-1.0, 1.0], 2000)), {"env_wrapper": WRAPPER})
    steps = np.abs(np.diff(out["U"][:, 0]))
    assert steps.max() <= 20.0 * ra.DT * (1 + 1e-5)  # float32 actions
    assert steps.max() > 20.0 * ra.DT * (1 - 1e-5)  # reached: the bound is tight
    assert np.abs(out["U"][:, 0]).max() <= 6.0


def test_reward_is_the_linearised_score_of_the_trajectory():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=WRAPPER)
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=3)
    X, U, A, total, done = [info["state"]], [], [], 0.0, False
    while not done:
        a = rng.uniform(-1, 1)
        obs, r, term, trunc, info = env.step(np.array([a]))
        total += r
        X.extend(info["protocol_states"])
        U.extend(info["protocol_torques"])
        A.extend([a] * len(info["protocol_torques"]))
        done = term or trunc
    X = np.asarray(X)
    U.append(U[-1])
    T = ra.DT * np.arange(len(X))
    c = ra.criteria(T, ra.to_realaigym(X), np.column_stack([U, np.zeros(len(U))]))
    p = pb.PendubotParams.preset("realaigym")
    h = pb.tip_position(p, X[1:, :2])[:, 1] / (p.l1 + p.l2)
    expected = (
        ra.DT * np.sum(h + (h > 0.9))
        - K_SECONDS
        * (math.pi / 5)
        * (c["energy"] / 60 + c["torque_cost"] / 20 + c["velocity_cost"] / 400)
        - ra.DT * W_RATE * np.sum(np.square(A))
    )
    assert total == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert len(X) == 5001  # 10 s at 2 ms, the protocol's samples


def test_observation_carries_the_torque_and_errors_are_clear():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, True, env_wrapper=WRAPPER)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,) and env.observation_space.contains(obs)
    obs, *_, info = env.step(np.array([1.0]))
    assert obs[6] == pytest.approx(5 * 20.0 * ra.DT / 6.0)  # r / limit after 5 steps
    assert info["protocol_states"].shape == (5, 4)
    import gymnasium as gym

    with pytest.raises(ValueError, match="PendubotSwingUp-v0"):
        TorqueRate(gym.make("PendubotThrow-v0"))
    with pytest.raises(ValueError, match="max_rate"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), max_rate=-1.0)
    with pytest.raises(ValueError, match="repeat"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), repeat=0)
    with pytest.raises(ValueError, match="module:Class"):
        make_agent_env("PendubotSwingUp-v0", env_wrapper="TorqueRate")
    with pytest.raises(ValueError, match="cannot be imported"):
        make_agent_env("PendubotSwingUp-v0", env_wrapper="pendubot_gym.wrappers:Nope")
