"""The SB3 VecEnv of a native batch (issue 28): what stable-baselines3's DummyVecEnv
of single envs gives, bit for bit, with SB3's reset-in-the-same-step semantics; it
trains under VecNormalize and VecMonitor."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import pendubot_gym  # noqa: E402, F401
from pendubot_gym.vector.sb3 import make_sb3_vec_env  # noqa: E402
from pendubot_gym.wrappers import make_condition_env  # noqa: E402

ID = "PendubotSwingUp-v0"


@pytest.mark.parametrize("condition", ["nominal", "randomized"])
def test_the_adapter_is_dummy_vec_env_of_single_envs_bit_for_bit(condition):
    n, kwargs = 5, {"episode_time": 0.2}
    ours = make_sb3_vec_env(ID, n, seed=3, condition=condition, **kwargs)
    theirs = DummyVecEnv([lambda: make_condition_env(ID, condition, **kwargs)] * n)
    theirs.seed(3)
    assert np.array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(130):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = theirs.step(a)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2) and np.array_equal(d1, d2), t
        for i in np.flatnonzero(d2):
            assert np.array_equal(i1[i]["terminal_observation"], i2[i]["terminal_observation"])
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
            assert i1[i]["is_success"] == i2[i]["is_success"]
            ends += 1
    assert ends >= 2 * n


def test_ppo_trains_on_it_under_vec_normalize_and_vec_monitor():
    venv = VecNormalize(VecMonitor(make_sb3_vec_env(ID, 8, seed=0, episode_time=0.1)))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(512)
    assert model.num_timesteps == 512
    # 64 steps per env: 3 whole episodes of 20 steps each, all logged.
    assert len(model.ep_info_buffer) == 8 * 3
    assert all(e["l"] == 20 for e in model.ep_info_buffer)


def test_bad_input_is_a_value_error():
    with pytest.raises(ValueError, match="n_envs"):
        make_sb3_vec_env(ID, 0)
    with pytest.raises(ValueError, match="Acrobot-v1: no native vector env"):
        make_sb3_vec_env("Acrobot-v1", 2)  # every package env has one; Gymnasium's not
    with pytest.raises(ValueError, match="autoreset_mode"):
        make_sb3_vec_env(ID, 2, autoreset_mode="NextStep")
    with pytest.raises(ValueError, match="unknown condition"):
        make_sb3_vec_env(ID, 2, condition="storm")
