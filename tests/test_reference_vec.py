"""``reference_policy`` on vectorised envs (stable-baselines3's and Gymnasium's, in this
process and in others), and its policies pickled: each acts as the policy of one env."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym
from pendubot_gym import reference_policy

#: Every env id, and the variants whose controllers differ in what they hold.
ENVS = [(env_id, {}) for env_id in pendubot_gym.ENV_IDS] + [
    ("ThreeLinkBalance-v0", {"task": "knee_bends"}),
    ("PendubotThrow-v0", {"release": "agent"}),
    ("PendubotSwingUp-v0", {"target": "mid"}),
]
IDS = [env_id + "".join(f"-{v}" for v in kw.values()) for env_id, kw in ENVS]


def _observations(env_id: str, kw: dict, steps: int = 5) -> list[np.ndarray]:
    """The first observations of a seeded episode under the env's own reference."""
    env = gym.make(env_id, **kw)
    policy = reference_policy(env)
    obs, _ = env.reset(seed=1)
    out = [obs]
    for _ in range(steps - 1):
        obs, *_ = env.step(policy.predict(obs)[0])
        out.append(obs)
    env.close()
    return out


def _actions(policy, observations) -> np.ndarray:
    """The actions of ``policy`` on ``observations``, one episode (plain-loop memory)."""
    return np.array([policy.predict(obs)[0] for obs in observations])


def _expected(env_id: str, kw: dict, observations) -> np.ndarray:
    return _actions(reference_policy(gym.make(env_id, **kw)), observations)


PICKLED = [pytest.param(env_id, kw, id=name) for (env_id, kw), name in zip(ENVS, IDS, strict=True)]


@pytest.mark.parametrize("env_id,kw", PICKLED)
def test_pickled_reference_acts_as_the_original(env_id, kw):
    observations = _observations(env_id, kw)
    policy = reference_policy(gym.make(env_id, **kw))
    copy = pickle.loads(pickle.dumps(policy))
    assert type(copy) is type(policy)
    np.testing.assert_array_equal(_actions(copy, observations), _actions(policy, observations))
    # Mid-episode too: the copy goes on from the memory it was pickled with.
    policy = reference_policy(gym.make(env_id, **kw))
    first = _actions(policy, observations[:2])
    copy = pickle.loads(pickle.dumps(policy))
    np.testing.assert_array_equal(
        _actions(copy, observations[2:]), _actions(policy, observations[2:])
    )
    assert first.shape[0] == 2


def _vec(kind: str, env_id: str, kw: dict):
    # "pendubot_gym:ID" imports the package (which registers the envs) in the workers.
    fns = [lambda: gym.make(f"pendubot_gym:{env_id}", **kw)] * 2
    if kind == "gymnasium-sync":
        return gym.vector.SyncVectorEnv(fns)
    if kind == "gymnasium-async":
        return gym.vector.AsyncVectorEnv(fns)
    vec_env = pytest.importorskip("stable_baselines3.common.vec_env")
    if kind == "sb3-dummy":
        return vec_env.DummyVecEnv(fns)
    return vec_env.SubprocVecEnv(fns)


@pytest.mark.parametrize("kind", ["sb3-dummy", "sb3-subproc", "gymnasium-sync", "gymnasium-async"])
@pytest.mark.parametrize("env_id,kw", ENVS, ids=IDS)
def test_reference_of_a_vectorised_env_is_that_of_its_env(kind, env_id, kw):
    observations = _observations(env_id, kw)
    venv = _vec(kind, env_id, kw)
    try:
        policy = reference_policy(venv)
    finally:
        venv.close()
    np.testing.assert_array_equal(
        _actions(policy, observations), _expected(env_id, kw, observations)
    )
    # One policy serves the batch: rows of a batched predict are the single env's actions.
    batch = np.stack([observations[0], observations[0]])
    actions, _ = policy.predict(batch, episode_start=np.ones(2, bool))
    np.testing.assert_array_equal(actions[1], _expected(env_id, kw, observations[:1])[0])


def test_reference_of_something_else_is_a_clear_error():
    with pytest.raises(ValueError, match="Gymnasium env or a vectorised env"):
        reference_policy(object())
    with pytest.raises(ValueError, match="no reference policy for CartPoleEnv"):
        reference_policy(gym.vector.SyncVectorEnv([lambda: gym.make("CartPole-v1")]))
