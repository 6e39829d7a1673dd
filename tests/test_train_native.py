"""A run's training envs as one native batch with start and reward shaping (issue 28):
the batch of :func:`train.native.native_vec_env` gives what the DummyVecEnv of the
run's single envs (:func:`train.make_env.make_vec_env`, each under its
:mod:`train.shaping` wrappers) gives, bit for bit: observations, rewards, dones and
the terminal observations, over many episodes of random actions."""

import numpy as np
import pytest

import pendubot_gym  # noqa: F401 - registers the envs
from train.config import load_config
from train.make_env import make_vec_env, native_blocker

ENV = "PendubotSwingUp-v0"
#: Short episodes (many starts), each shaping key alone and together.
SHAPING = {
    "starts": {"random_starts": 0.3, "target_starts": 0.4, "balance_first": 60},
    "fixed": {"fixed_start": [-1.5707963267948966, 0.0, 0.0, 0.0]},
    "top": {"top_bonus": 1.0, "target_starts": 0.5, "target_spread": [0.3, 1.0]},
    "energy": {"energy_shaping": 0.5, "gamma": 0.97},
    "rate-success": {"action_rate_penalty": 0.2, "success_bonus": 2.0, "target_starts": 0.7},
    "all": {
        "random_starts": 0.2,
        "target_starts": 0.5,
        "balance_first": 90,
        "top_bonus": 0.5,
        "energy_shaping": 1.0,
        "action_rate_penalty": 0.1,
        "success_bonus": 1.0,
    },
}


def _config(over):
    base = {"n_envs": 5, "env_kwargs": {"dt": 0.01, "episode_time": 0.2}}
    base |= {"random_starts": 0.0, "target_starts": 0.0, "balance_first": 0, "top_bonus": 0.0}
    return load_config(ENV, "ppo", overrides=base | over)


@pytest.mark.parametrize("name", list(SHAPING))
@pytest.mark.parametrize("seed", [0, 11])
def test_the_shaped_native_batch_is_the_shaped_dummy_vec_env_bit_for_bit(name, seed):
    config = _config(SHAPING[name])
    assert native_blocker(ENV, config, residual=False) is None
    native = make_vec_env(ENV, config, False, seed, native=True)
    dummy = make_vec_env(ENV, config, False, seed)
    native.seed(seed), dummy.seed(seed)
    assert np.array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(seed)
    ended = 0
    for _ in range(120):
        actions = rng.uniform(-1.2, 1.2, size=(5, 1)).astype(np.float32)
        native.step_async(actions), dummy.step_async(actions)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = native.step_wait(), dummy.step_wait()
        assert np.array_equal(o1, o2) and np.array_equal(d1, d2)
        assert np.array_equal(r1, r2), name
        for i in np.flatnonzero(d1):
            ended += 1
            assert np.array_equal(i1[i]["terminal_observation"], i2[i]["terminal_observation"])
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
    assert ended >= 5 * 5  # every env through several episodes


def test_the_batch_draws_its_starts_from_each_envs_distribution():
    """Not only equal to the DummyVecEnv: the starts follow the run keys. With
    balance_first every start of the first steps is within target_spread of the top;
    then about target_starts of them are."""
    config = _config({"target_starts": 0.5, "balance_first": 40 * 64, "target_spread": [0.3, 1.0]})
    venv = make_vec_env(ENV, config | {"n_envs": 64}, False, 3, native=True)
    venv.seed(3)
    venv.reset()
    batch = venv.venv.venv  # BatchMonitor, NativeVecEnv, the batch
    target = batch.template.unwrapped.target_state
    near = []
    for k in range(400):
        venv.step_async(np.zeros((64, 1), dtype=np.float32))
        _, _, dones, _ = venv.step_wait()
        if dones.any():
            e = np.abs(batch.states[dones] - target)
            close = (e[:, :2] <= 0.3).all(axis=1) & (e[:, 2:] <= 1.0).all(axis=1)
            if k + 1 < 40:  # the (k+1)-th step, within balance_first
                assert close.all()
            else:
                near += close.tolist()
    assert len(near) > 1000
    assert abs(np.mean(near) - 0.5) < 0.05
