"""What every native batch shares (pendubot_gym.vector.batch.NativeBatch, issue 28), on
each of the five: the rules of Gymnasium's SyncVectorEnv of gym.make envs for
``max_episode_steps`` (a TimeLimit), seeded masked resets, masks before a first reset
and all-False masks; the training hook ``start_sampler``; the infos' conventions (masks
read only and shared, copies of the values, ``final_info`` its own copies)."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_gym  # noqa: F401 - registers the envs
from pendubot_gym.vector.batch import NativeBatch
from tests import vector_envs

NEXT, SAME, DISABLED = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED
#: Each batch's env with short episodes (the throw's paper release: no release within
#: the steps below; the flip with lift-off noise: its generator draws the starts).
ENVS = {
    "PendubotSwingUp-v0": {"episode_time": 0.1},
    "PendubotThrow-v0": {"episode_time": 0.03},
    "TwoLinkFlip-v0": {"dt": 0.005, "liftoff_noise": (0.02, 0.2), "episode_time": 0.08},
    "SpringAcrobotBalance-v0": {"episode_time": 0.2},
    "ThreeLinkBalance-v0": {"episode_time": 0.2, "task": "knee_bends"},
}
IDS = list(ENVS)


def native(env_id, n, mode=NEXT, **kwargs):
    """The env's native batch with its kwargs of ENVS (and ``kwargs``)."""
    return vector_envs.native(env_id, n, mode, **{**ENVS[env_id], **kwargs})


def sync(env_id, n, mode=NEXT, condition="nominal", **kwargs):
    return vector_envs.sync(env_id, n, mode, condition, **{**ENVS[env_id], **kwargs})


def actions(rng, venv, scale=0.3):
    n, k = venv.num_envs, venv.single_action_space.shape[0]
    return (scale * rng.uniform(-1.0, 1.0, (n, k))).astype(np.float32)


def bits(a):
    a = np.asarray(a)
    return a.astype(np.float64).view(np.uint64) if a.dtype.kind == "f" else a


def assert_same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and np.array_equal(bits(a), bits(b)), (what, a, b)


def assert_steps(r1, r2, what):
    """A step of ours against SyncVectorEnv's: the arrays, the states and SAME_STEP's
    final observations and their masks."""
    for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
        assert_same(r1[k], r2[k], (what, name))
    assert_same(r1[4]["state"], r2[4]["state"], (what, "state"))
    assert ("final_obs" in r1[4]) == ("final_obs" in r2[4]), what
    if "final_obs" in r2[4]:
        done = r2[4]["_final_obs"]
        assert_same(r1[4]["_final_obs"], done, what)
        for i in np.flatnonzero(done):
            assert_same(r1[4]["final_obs"][i], r2[4]["final_obs"][i], (what, "final_obs"))
        final = r1[4]["final_info"]["state"][done]
        want = np.stack([r2[4]["final_info"]["state"][i] for i in np.flatnonzero(done)])
        assert_same(final, want, (what, "final state"))


@pytest.mark.parametrize("mode", [NEXT, SAME, DISABLED], ids=["next", "same", "disabled"])
@pytest.mark.parametrize("env_id", IDS)
def test_max_episode_steps_is_gym_makes_time_limit(env_id, mode):
    """max_episode_steps=7 truncates each episode after 7 steps, as gym.make(id,
    max_episode_steps=7) does: the batch against SyncVectorEnv of such envs, bit for
    bit, over episodes ended by the TimeLimit and by the env's own end."""
    n, limit = 3, 7
    ours = native(env_id, n, mode, max_episode_steps=limit)
    theirs = sync(env_id, n, mode, max_episode_steps=limit)
    assert ours.unwrapped.max_episode_steps == limit
    assert_same(ours.reset(seed=2)[0], theirs.reset(seed=2)[0], "reset")
    rng = np.random.default_rng(2)
    cut = 0
    for t in range(25):
        a = actions(rng, ours)
        r1, r2 = ours.step(a), theirs.step(a)
        assert_steps(r1, r2, t)
        cut += int(r2[3].sum())  # (the envs' own episodes last 16 steps or more)
        ended = r2[2] | r2[3]
        if mode == DISABLED and ended.any():
            o1, _ = ours.reset(options={"reset_mask": ended})
            o2, _ = theirs.reset(options={"reset_mask": ended.copy()})
            assert_same(o1[ended], o2[ended], (t, "masked reset"))
    assert cut >= n


@pytest.mark.parametrize("env_id", IDS)
def test_a_time_limit_keeps_truncating_a_disabled_env_that_steps_on(env_id):
    """With autoreset DISABLED an env past its TimeLimit steps on (truncated at every
    step after the 4th), as gym.make(id, max_episode_steps=4) does."""
    ours = native(env_id, 2, DISABLED, max_episode_steps=4)
    singles = [gym.make(env_id, **ENVS[env_id], max_episode_steps=4) for _ in range(2)]
    ours.reset(seed=8)
    for i, env in enumerate(singles):
        env.reset(seed=8 + i)
    a = np.zeros((2, ours.single_action_space.shape[0]), dtype=np.float32)
    for t in range(8):
        obs, rew, term, trunc, info = ours.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(a[i])
            assert_same(obs[i], o, (t, i))
            assert rew[i] == r and not term[i] and not te and trunc[i] == tr == (t >= 3)


@pytest.mark.parametrize("env_id", IDS)
def test_bad_max_episode_steps_is_a_value_error(env_id):
    for bad in (0, -3, 2.5, "7"):
        with pytest.raises(ValueError, match="max_episode_steps must be a positive integer"):
            native(env_id, 2, max_episode_steps=bad)


@pytest.mark.parametrize("env_id", IDS)
def test_a_seeded_masked_reset_reseeds_only_the_masked_envs(env_id):
    """Under the randomized condition (plants, delays, noise levels and starts from each
    env's generators): reset(seed=9, reset_mask=m) reseeds the envs of m (seed 9 + i);
    the others' generators go on, so their next unseeded reset is SyncVectorEnv's too."""
    n, kw = 4, {"condition": "randomized"}
    ours, theirs = native(env_id, n, DISABLED, **kw), sync(env_id, n, DISABLED, **kw)
    assert_same(ours.reset(seed=1)[0], theirs.reset(seed=1)[0], "reset")
    rng = np.random.default_rng(1)
    for t in range(3):
        step_both(ours, theirs, rng, t)
    mask = np.array([True, False, True, False])
    for m, seed in ((mask, 9), (~mask, None), (mask, None)):
        o1, i1 = ours.reset(seed=seed, options={"reset_mask": m})
        o2, i2 = theirs.reset(seed=seed, options={"reset_mask": m.copy()})
        assert_same(o1[m], o2[m], (m, seed))
        assert_same(i1["state"][m], i2["state"][m], (m, seed))
        assert_same(i1["plant_mass"][m], i2["plant"]["mass"][m].astype(float), (m, seed))
        step_both(ours, theirs, rng, (m, seed))


def step_both(ours, theirs, rng, what):
    """A step of small random actions of both (autoreset DISABLED), then an unseeded
    reset of the envs that ended, alike."""
    a = actions(rng, ours, 0.1)
    r1, r2 = ours.step(a), theirs.step(a)
    assert_steps(r1, r2, what)
    ended = r2[2] | r2[3]
    if ended.any():
        o1, _ = ours.reset(options={"reset_mask": ended})
        o2, _ = theirs.reset(options={"reset_mask": ended.copy()})
        assert_same(o1[ended], o2[ended], (what, "reset of the ended envs"))


@pytest.mark.parametrize("env_id", IDS)
def test_reset_masks_follow_sync_vector_env(env_id):
    """A partial reset_mask before a reset of every env is a ValueError naming it (the
    other envs would have no episode); an all-True one is a full reset; an all-False
    one is a ValueError, as SyncVectorEnv's."""
    partial = np.array([True, False, True])
    venv = native(env_id, 3, DISABLED)
    with pytest.raises(ValueError, match=r"reset_mask.*only after a reset of every env"):
        venv.reset(seed=0, options={"reset_mask": partial})
    with pytest.raises(RuntimeError, match="call reset"):
        venv.step(np.zeros((3, venv.single_action_space.shape[0])))
    obs, info = venv.reset(seed=0, options={"reset_mask": np.ones(3, dtype=bool)})
    assert_same(obs, native(env_id, 3, DISABLED).reset(seed=0)[0], "all-True mask")
    venv.reset(seed=1, options={"reset_mask": partial})  # fine after a full reset
    none = np.zeros(3, dtype=bool)
    with pytest.raises(ValueError, match="at least one True"):
        sync(env_id, 3, DISABLED).reset(options={"reset_mask": none})
    with pytest.raises(ValueError, match=r'options\["reset_mask"\].*at least one True'):
        venv.reset(options={"reset_mask": none})


class Starts:
    """A start sampler: ``rows`` (N, S) the start of each env (NaN: the env's own),
    recording what it is given."""

    def __init__(self, rows):
        self.rows, self.seeds, self.calls = rows, [], []

    def seed(self, seeds):
        self.seeds.append(list(seeds))

    def __call__(self, indices, steps_taken):
        self.calls.append((list(indices), steps_taken))
        return self.rows[indices]


@pytest.mark.parametrize("env_id", IDS)
def test_the_start_sampler_sets_the_starts_it_gives_and_counts_the_steps(env_id):
    """Envs 0 and 2 start where the sampler says (as a single env reset with that
    state), envs 1 and 3 as their own single envs seeded alike; the sampler gets each
    reset's seeds (None where a mask leaves an env) and, at each start, the starting
    envs and the batch's step() count."""
    n = 4
    single = gym.make(env_id, **ENVS[env_id])
    x = single.reset(seed=100)[1]["state"]
    rows = np.full((n, len(x)), np.nan)
    rows[[0, 2]] = x
    venv = native(env_id, n)
    sampler = Starts(rows)
    venv.unwrapped.start_sampler = sampler
    obs, info = venv.reset(seed=5)
    assert sampler.seeds == [[5, 6, 7, 8]] and sampler.calls == [([0, 1, 2, 3], 0)]
    at_x = single.reset(options={"state": x})[0]
    for i in range(n):
        want = at_x if i in (0, 2) else single.reset(seed=5 + i)[0]
        assert_same(obs[i], want, i)
    assert_same(info["state"][[0, 2]], np.stack([x, x]), "sampled states")
    rng = np.random.default_rng(5)
    restarts = 0
    for t in range(1, 40):
        before = len(sampler.calls)
        obs, _, term, trunc, info = venv.step(actions(rng, venv))
        if len(sampler.calls) > before:  # NEXT_STEP: the ended envs restart now
            indices, steps = sampler.calls[-1]
            assert steps == t and all(info["time"][i] == 0.0 for i in indices)
            for i in set(indices) & {0, 2}:
                assert_same(obs[i], at_x, (t, i))
                assert_same(info["state"][i], x, (t, i))
            restarts += len(indices)
    assert restarts >= n
    assert venv.unwrapped.steps_taken == 39
    masked = native(env_id, n, DISABLED)
    masked.unwrapped.start_sampler = sampler
    masked.reset(seed=0)
    masked.reset(seed=20, options={"reset_mask": np.array([False, True, False, True])})
    assert sampler.seeds[-1] == [None, 21, None, 23] and sampler.calls[-1] == ([1, 3], 0)


@pytest.mark.parametrize("env_id", IDS)
def test_a_start_sampler_of_the_wrong_shape_is_a_value_error(env_id):
    venv = native(env_id, 2)
    size = venv.reset(seed=0)[1]["state"].shape[1]
    venv.unwrapped.start_sampler = Starts(np.zeros((2, size + 1)))
    with pytest.raises(ValueError, match=rf"start_sampler must give starts of shape \(2, {size}\)"):
        venv.reset(seed=0)
    venv.unwrapped.start_sampler = Starts(np.array([[np.inf] * size, [np.nan] * size]))
    with pytest.raises(ValueError, match="start_sampler's starts must be finite"):
        venv.reset(seed=0)
    with pytest.raises(RuntimeError, match="call reset"):  # a start failed: reset first
        venv.step(np.zeros((2, venv.single_action_space.shape[0])))


def _masks(info):
    return {k: v for k, v in info.items() if k.startswith("_")}


@pytest.mark.parametrize("env_id", IDS)
def test_the_infos_masks_are_read_only_and_shared_the_values_copies(env_id):
    """Every mask of the infos (and of final_info) is read only, one array for the keys
    of every env (the throw's release keys have their own), after pickling too; the
    values are the batch's copies: a batch whose returned arrays are scribbled over
    steps on as its twin; final_info's arrays are its own."""
    n = 3
    ours, twin = native(env_id, n, SAME), native(env_id, n, SAME)
    results = [ours.reset(seed=4), twin.reset(seed=4)]
    assert isinstance(ours.unwrapped, NativeBatch)
    rng = np.random.default_rng(4)
    ends = 0
    for t in range(40):
        obs, info = results[0][0], results[0][-1]
        masks = _masks(info)
        assert masks and not any(m.flags.writeable for m in masks.values()), t
        shared = {id(info[f"_{k}"]) for k in ("state", "time", "torque", "diverged")}
        assert len(shared) == 1 and len({id(m) for m in masks.values()}) <= 3, t
        if "final_info" in info:
            ends += 1
            final, done = info["final_info"], info["_final_obs"]
            assert np.array_equal(info["_final_info"], done)
            assert np.array_equal(final["_state"], done)
            assert not any(m.flags.writeable for m in _masks(final).values())
            for key, value in final.items():
                if not key.startswith("_"):
                    assert value is not info[key] and not np.shares_memory(value, info[key])
        for array in [obs, *(v for k, v in info.items() if not k.startswith("_"))]:
            if isinstance(array, np.ndarray) and array.flags.writeable and array.dtype != object:
                array[...] = 7  # scribbled over: the batch must not care
        a = actions(rng, ours, 1.0)
        results = [ours.step(a), twin.step(a)]
        for k in range(4):
            assert_same(results[0][k], results[1][k], (t, k))
        assert_same(results[0][4]["state"], results[1][4]["state"], t)
    assert ends >= 1
    copy = pickle.loads(pickle.dumps(ours))
    info = copy.step(actions(rng, ours))[4]
    assert not any(m.flags.writeable for m in _masks(info).values())
