"""The native vector env of PendubotSwingUp-v0 (issue 28): N envs in one compiled call
give what Gymnasium's own SyncVectorEnv of N single envs gives, bit for bit, in every
autoreset mode; bad input is a ValueError naming it."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import pendubot_gym  # noqa: F401 - registers the envs
from pendubot_gym.vector import PendubotSwingUpVectorEnv
from pendubot_gym.wrappers import CONDITIONS, make_condition_env

ID = "PendubotSwingUp-v0"
#: Short episodes (many resets), friction (the Coulomb impulse), other targets and periods.
KWARGS = [
    {"episode_time": 0.3},
    {"episode_time": 0.25, "params": {"fc1": 0.2, "fc2": 0.1, "b1": 0.05}, "target": "mid"},
    {"episode_time": 0.5, "dt": 0.01, "substeps": 3, "params": "realaigym"},
    {"episode_time": 0.3, "sensor": "encoder", "torque_delay": 2, "torque_noise": 0.5},
]


def native(n, mode=AutoresetMode.NEXT_STEP, **kwargs):
    return gym.make_vec(
        ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )


def sync(n, mode=AutoresetMode.NEXT_STEP, condition="nominal", **kwargs):
    return SyncVectorEnv(
        [lambda: make_condition_env(ID, condition, **kwargs) for _ in range(n)],
        autoreset_mode=mode,
    )


def assert_same(a, b, what):
    assert np.array_equal(a, b), what


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(
    "kwargs", KWARGS, ids=["short", "friction-mid", "realaigym-dt", "encoder-lag-noise"]
)
def test_the_native_vector_env_is_gymnasiums_sync_vector_env_bit_for_bit(mode, kwargs):
    """7 envs, 3 seeds, 150 steps of random actions each (several episodes per env,
    resets inside the batch): observations, rewards, terminations, truncations,
    info["state"] (and SAME_STEP's final observations) identical to the last bit."""
    _same_as_sync(mode, kwargs)


@pytest.mark.parametrize("condition", CONDITIONS)
def test_every_condition_is_drawn_per_env_and_episode_as_its_wrappers_draw_it(condition):
    """The batch under a model-error condition against SyncVectorEnv of
    make_condition_env envs: each env's plant, delay and noise drawn per episode from
    its own generators, bit for bit."""
    kwargs = {"episode_time": 0.2, "condition": condition}
    _same_as_sync(AutoresetMode.NEXT_STEP, kwargs, seeds=(0, 7))


def _same_as_sync(mode, kwargs, seeds=(0, 1, 12345)):
    n = 7
    for seed in seeds:
        ours, theirs = native(n, mode, **kwargs), sync(n, mode, **kwargs)
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = theirs.reset(seed=seed)
        assert_same(o1, o2, "reset obs")
        assert_same(i1["state"], i2["state"], "reset state")
        rng = np.random.default_rng(seed)
        ends = 0
        for t in range(150):
            a = rng.uniform(-1.2, 1.2, (n, 1)).astype(np.float32)
            r1, r2 = ours.step(a), theirs.step(a)
            for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
                assert_same(r1[k], r2[k], f"{name} at step {t}, seed {seed}")
            assert_same(r1[4]["state"], r2[4]["state"], f"state at step {t}")
            for key in ("time", "torque", "torque_command", "in_region", "diverged"):
                assert_same(r1[4][key], r2[4][key], f"info {key} at step {t}")
            if "plant" in r2[4]:
                assert_same(r1[4]["plant_mass"], r2[4]["plant"]["mass"], "plant mass")
                assert_same(r1[4]["plant_length"], r2[4]["plant"]["length"], "plant length")
            if mode == AutoresetMode.SAME_STEP and "final_obs" in r2[4]:
                mask = r2[4]["_final_obs"]
                assert_same(r1[4]["_final_obs"], mask, "final_obs mask")
                for i in np.flatnonzero(mask):
                    assert_same(r1[4]["final_obs"][i], r2[4]["final_obs"][i], "final_obs")
                    f1, f2 = r1[4]["final_info"], r2[4]["final_info"]
                    assert_same(f1["state"][i], f2["state"][i], "final_info state")
            ends += int(np.sum(r2[2] | r2[3]))
        assert ends >= n  # every env ended an episode at least once


def test_a_diverged_env_is_terminated_and_reset_alone_as_in_the_sync_env():
    """Env 1 starts at 500 rad/s (beyond the 200 rad/s bound): terminated, its
    state clamped, reset at the next step (NEXT_STEP) with its action ignored."""
    n = 3
    start = np.array([[-1.5, 0.0, 0.0, 0.0], [0.0, 0.0, 500.0, 0.0], [1.0, 0.2, 0.0, 0.0]])
    ours, theirs = native(n), sync(n)
    o1, _ = ours.reset(seed=3, options={"state": start})
    for i, env in enumerate(theirs.envs):
        env.reset(seed=3 + i, options={"state": start[i]})
    a = np.full((n, 1), 0.5, dtype=np.float32)
    obs, rew, term, trunc, info = ours.step(a)
    assert term.tolist() == [False, True, False] and info["diverged"].tolist() == term.tolist()
    assert abs(info["state"][1, 2]) <= 200.0 and np.all(np.isfinite(obs))
    for i, env in enumerate(theirs.envs):
        o, r, te, tr, inf = env.step(a[i])
        assert np.array_equal(o, obs[i]) and r == rew[i] and te == term[i]
        assert np.array_equal(inf["state"], info["state"][i])
    obs, rew, term, trunc, info = ours.step(a)
    assert rew[1] == 0.0 and not term[1] and info["time"][1] == 0.0
    assert info["time"].tolist() == [2 * 0.005, 0.0, 2 * 0.005]
    restarted = theirs.envs[1].reset()[0]  # from its own generator, as ours drew it
    assert np.array_equal(obs[1], restarted)


def test_disabled_autoreset_resets_only_the_masked_envs():
    n = 4
    ours, theirs = native(n, AutoresetMode.DISABLED), sync(n, AutoresetMode.DISABLED)
    ours.reset(seed=5)
    theirs.reset(seed=5)
    a = np.zeros((n, 1), dtype=np.float32)
    for _ in range(3):
        ours.step(a)
        theirs.step(a)
    mask = np.array([True, False, True, False])
    o1, _ = ours.reset(options={"reset_mask": mask})
    o2, _ = theirs.reset(options={"reset_mask": mask})
    assert np.array_equal(o1, o2)
    assert np.array_equal(ours.step(a)[0], theirs.step(a)[0])


def test_seeding_and_spaces():
    v = native(5)
    assert v.single_observation_space == gym.make(ID).observation_space
    assert v.observation_space.shape == (5, 6) and v.action_space.shape == (5, 1)
    o1, _ = v.reset(seed=[10, 11, 12, 13, 14])
    o2, _ = native(5).reset(seed=10)
    assert np.array_equal(o1, o2)
    o3, _ = v.reset(seed=11)
    assert not np.array_equal(o1, o3) and np.array_equal(o1[1:], o3[:4])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_envs": 0}, "num_envs must be a positive integer"),
        ({"num_envs": 2.5}, "num_envs must be a positive integer"),
        ({"autoreset_mode": "later"}, "autoreset_mode must be one of"),
        ({"torque_noise": -0.1}, "torque_noise"),
        ({"sensor": "sonar"}, "sensor must be"),
        ({"condition": "storm"}, "unknown condition 'storm'"),
        ({"render_mode": "rgb_array"}, "render_mode"),
        ({"dt": -1.0}, "dt"),
        ({"target": "side"}, "target must be"),
    ],
)
def test_bad_kwargs_are_value_errors_naming_them(kwargs, match):
    kwargs = {"num_envs": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        PendubotSwingUpVectorEnv(**kwargs)


def test_bad_actions_and_options_are_value_errors():
    v = native(3)
    with pytest.raises(RuntimeError, match="call reset"):
        v.step(np.zeros((3, 1)))
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 1\)"):
        v.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="actions must be finite"):
        v.step(np.array([[0.0], [np.nan], [0.0]]))
    with pytest.raises(ValueError, match="unknown reset option"):
        v.reset(options={"nope": 1})
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match=r'options\["state"\]'):
        v.reset(options={"state": np.zeros((2, 4))})
