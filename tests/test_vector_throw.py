"""The native vector env of PendubotThrow-v0 (issue 28): N envs in one compiled call
give what Gymnasium's own SyncVectorEnv of N single envs gives, bit for bit (the
observations, rewards, terminations, truncations and every info key, the release's
too), in every autoreset mode and model-error condition; bad input is a ValueError
naming it."""

import math
import pickle
from functools import partial

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_gym  # noqa: F401 - registers the envs
from pendubot_gym.models import pendubot as pb
from pendubot_gym.vector.throw import PendubotThrowVectorEnv
from pendubot_gym.wrappers import CONDITIONS
from tests import vector_envs

ID = "PendubotThrow-v0"
NEXT, SAME, DISABLED = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED
#: Each release rule and objective, control periods and substeps, friction, another
#: preset with a ball, another floor and torque limit, encoders, dead time, torque noise.
KWARGS = {
    "paper": {"episode_time": 0.2},
    "agent-height-coarse": {
        "release": "agent",
        "objective": "height",
        "dt": 0.01,
        "substeps": 4,
        "episode_time": 0.5,
    },
    "paper-friction-floor": {
        "dt": 0.004,
        "substeps": 2,
        "episode_time": 0.4,
        "params": {"fc1": 0.3, "fc2": 0.1, "b1": 0.05, "b2": 0.02},
        "floor_y": -1.0,
        "torque_limit": 12.0,
    },
    "agent-encoder-lag-noise": {
        "release": "agent",
        "dt": 0.002,
        "episode_time": 0.2,
        "sensor": "encoder",
        "torque_delay": 3,
        "torque_noise": 0.8,
        "params": {"mb": 0.2, "m2": 1.2},
        "floor_y": -0.8,
    },
    "paper-realaigym-height-encoder": {
        "objective": "height",
        "dt": 0.003,
        "episode_time": 0.4,
        "sensor": "encoder",
        "torque_delay": 1,
        "params": pb.PRESETS["realaigym"].replace(mb=0.05),
        "torque_limit": None,
        "theta2d": -1.0,
    },
}


native = partial(vector_envs.native, ID)
sync = partial(vector_envs.sync, ID)


def bits(a):
    """The values' bit patterns (a float's sign of zero and NaN payload count)."""
    a = np.asarray(a)
    if a.dtype.kind == "f":
        return a.view(np.uint32 if a.dtype == np.float32 else np.uint64)
    return a


def assert_bits(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, (what, a, b)
    assert np.array_equal(bits(a), bits(b)), (what, a, b)


def assert_infos(ours, theirs, what):
    """Every key of the SyncVectorEnv's infos in ours with the same mask and, where
    masked, the same values to the bit (its ``plant`` dict as ``plant_*``); every other
    key of ours masked nowhere."""
    seen = set()
    for key, value in theirs.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        if key == "plant":
            for sub in ("mass", "length", "friction"):
                mask = value[f"_{sub}"]
                assert np.array_equal(ours[f"_plant_{sub}"], mask), (what, sub)
                want = np.array([value[sub][i] for i in np.flatnonzero(mask)], dtype=np.float64)
                assert_bits(ours[f"plant_{sub}"][mask], want, (what, sub))
                seen.add(f"plant_{sub}")
            continue
        mask = theirs[f"_{key}"]
        assert np.array_equal(ours[f"_{key}"], mask), (what, key)
        assert_bits(ours[key][mask], value[mask], (what, key))
        seen.add(key)
    for key in ours:
        if not key.startswith("_") and key not in seen and key not in ("final_obs", "final_info"):
            assert not ours[f"_{key}"].any(), (what, key)


def assert_steps(r1, r2, what):
    """One step's results of ours (r1) and of the SyncVectorEnv (r2), bit for bit."""
    for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
        assert_bits(r1[k], r2[k], (what, name))
    i1, i2 = r1[4], r2[4]
    assert_infos(i1, i2, what)
    assert ("final_obs" in i1) == ("final_obs" in i2), what
    if "final_obs" in i2:
        mask = i2["_final_obs"]
        assert np.array_equal(i1["_final_obs"], mask) and np.array_equal(i1["_final_info"], mask)
        for i in np.flatnonzero(mask):
            assert_bits(i1["final_obs"][i], i2["final_obs"][i], (what, "final_obs", i))
        assert_infos(i1["final_info"], i2["final_info"], (what, "final_info"))


def random_actions(rng, n, k, bias, eager=True):
    """Torques about a per-env bias (beyond +-1 at times: the clip), and with k = 2 a
    release command that lets go in about 1 step of 10 where ``eager`` (never
    elsewhere, but for the noise of a condition)."""
    a = np.empty((n, k), dtype=np.float32)
    a[:, 0] = bias + 0.6 * rng.standard_normal(n)
    if k == 2:
        a[:, 1] = rng.uniform(-1.2, np.where(eager, 0.15, -0.1), n)
    return a


def same_as_sync(mode, kwargs, seeds, n=7, steps=150):
    """``steps`` steps of random actions of ours against SyncVectorEnv for each seed;
    returns the counts of releases, divergences and truncations it went through."""
    counts = {"released": 0, "diverged": 0, "truncated": 0}
    for seed in seeds:
        ours, theirs = native(n, mode, **kwargs), sync(n, mode, **kwargs)
        r1, r2 = ours.reset(seed=seed), theirs.reset(seed=seed)
        assert_bits(r1[0], r2[0], "reset obs")
        assert_infos(r1[1], r2[1], "reset info")
        rng = np.random.default_rng(seed)
        k = ours.single_action_space.shape[0]
        bias = rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1.0, n)
        eager = rng.uniform(size=n) < 0.6
        for t in range(steps):
            a = random_actions(rng, n, k, bias, eager)
            r1, r2 = ours.step(a), theirs.step(a)
            assert_steps(r1, r2, (seed, t))
            ended = r2[4].get("final_info", r2[4])
            counts["released"] += int(ended.get("_release_time", np.zeros(n, bool)).sum())
            counts["diverged"] += int(np.sum(ended["diverged"] & ended["_diverged"]))
            counts["truncated"] += int(r2[3].sum())
    return counts


@pytest.mark.parametrize("mode", [NEXT, SAME])
@pytest.mark.parametrize("name", list(KWARGS))
def test_the_native_vector_env_is_gymnasiums_sync_vector_env_bit_for_bit(mode, name):
    """7 envs, 3 seeds, 150 or 300 steps of random actions each (episodes per env,
    resets inside the batch): observations, rewards, terminations, truncations and
    every info key (the release's record, SAME_STEP's final observations and infos)
    identical to the last bit, through releases and truncations."""
    steps = 300 if name == "paper" else 150  # at dt = 1 ms a release takes 130 steps or more
    counts = same_as_sync(mode, KWARGS[name], seeds=(0, 1, 12345), steps=steps)
    assert counts["released"] >= 3 and counts["truncated"] >= 3, counts


@pytest.mark.parametrize("release", ["paper", "agent"])
@pytest.mark.parametrize("condition", CONDITIONS)
def test_every_condition_is_drawn_per_env_and_episode_as_its_wrappers_draw_it(condition, release):
    """The batch under a model-error condition against SyncVectorEnv of
    make_condition_env envs: each env's plant, delay and noise (on each action entry)
    drawn per episode from its own generators, bit for bit."""
    kwargs = {"release": release, "dt": 0.004, "episode_time": 0.2, "condition": condition}
    mode = SAME if condition == "randomized" else NEXT
    counts = same_as_sync(mode, kwargs, seeds=(0, 7), steps=120)
    assert counts["released"] >= 2 and counts["truncated"] >= 2, counts


def test_divergence_far_wound_arms_and_a_release_below_the_floor_are_the_single_envs():
    """Per-env start states: near the 100 rad/s escape (terminated, diverged, the state
    stopped, finite observations), arms wound beyond the vectorised sin and cos's range
    (the single env's integrator), hanging arms made longer than the floor allows by
    the randomized plants, let go at once (the ball lands where it is, flight time 0):
    bit for bit the single envs, then on through the batch's own resets."""
    n = 8
    start = np.array(
        [
            [-0.59, -1.57, 0.0, 99.99],
            [-0.59, -1.57, -99.5, 0.0],
            [2.0e6, -1.0, 3.0, 0.0],
            [-0.5, -3.0e8, 0.0, 1.0],
            [-math.pi / 2, 0.0, 0.0, 0.0],
            [-math.pi / 2, 0.0, 0.0, 0.0],
            [-math.pi / 2, 0.01, 0.0, 0.0],
            [-math.pi / 2, -0.01, 0.0, 0.0],
        ]
    )
    kw = {"release": "agent", "condition": "randomized", "episode_time": 0.05}
    ours, theirs = native(n, **kw), sync(n, **kw)
    r1 = ours.reset(seed=3, options={"state": start})
    theirs.reset(seed=3)
    for i, env in enumerate(theirs.envs):
        env.reset(seed=3 + i, options={"state": start[i]})
    assert_bits(r1[1]["state"], start, "start")
    rng = np.random.default_rng(3)
    below = diverged = 0
    for t in range(80):
        a = random_actions(rng, n, 2, np.where(np.arange(n) < 2, 1.0, 0.0))
        if t < 2:  # the hanging arms let go at once (or a step late under a delay)
            a[:, 1] = np.where(np.arange(n) >= 4, 1.0, -1.0)
            a[:2, 0] = 1.0
        r1, r2 = ours.step(a), theirs.step(a)
        assert_steps(r1, r2, t)
        info = r1[4]
        released = info["_release_time"]
        lower = info["release_position"][released, 1] < ours.floor_y
        assert np.array_equal(info["flight_time"][released] == 0.0, lower)
        assert_bits(
            info["landing_point"][released][lower, 0],
            info["release_position"][released][lower, 0],
            t,
        )
        below += int(lower.sum())
        diverged += int(info["diverged"].sum())
        assert np.all(np.isfinite(r1[0])) and np.all(np.abs(info["state"][:, 2:]) <= 100.0)
    assert below >= 1 and diverged >= 2


def test_disabled_autoreset_resets_only_the_masked_envs():
    """autoreset_mode DISABLED: the caller resets the envs that ended with
    options={"reset_mask": m} (reseeding only those), as in Gymnasium's SyncVectorEnv;
    a step after an unreset release is a RuntimeError."""
    n = 5
    kw = {"release": "agent", "episode_time": 0.03, "condition": "noise"}
    ours, theirs = native(n, DISABLED, **kw), sync(n, DISABLED, **kw)
    assert_infos(ours.reset(seed=5)[1], theirs.reset(seed=5)[1], "reset")
    rng = np.random.default_rng(5)
    resets = 0
    for t in range(100):
        a = random_actions(rng, n, 2, 0.3)
        r1, r2 = ours.step(a), theirs.step(a)
        assert_steps(r1, r2, t)
        done = r2[2] | r2[3]
        if done.any():
            if r2[2].any():
                with pytest.raises(RuntimeError, match="reset_mask"):
                    ours.step(a)
            seed = None if t % 2 else 100 + t
            o1, i1 = ours.reset(seed=seed, options={"reset_mask": done})
            o2, i2 = theirs.reset(seed=seed, options={"reset_mask": done.copy()})
            assert_bits(o1[done], o2[done], "reset obs")
            assert_infos(i1, i2, "reset info")
            resets += int(done.sum())
    assert resets >= n


def test_seeding_and_spaces():
    single = gym.make(ID, release="agent")
    v = native(5, release="agent")
    assert v.single_observation_space == single.observation_space
    assert v.single_action_space == single.action_space
    assert v.observation_space.shape == (5, 7) and v.action_space.shape == (5, 2)
    assert native(3).action_space.shape == (3, 1)
    o1, _ = v.reset(seed=[10, 11, 12, 13, 14])
    o2, _ = native(5, release="agent").reset(seed=10)
    assert_bits(o1, o2, "list seeds")
    o3, _ = v.reset(seed=11)
    assert not np.array_equal(o1, o3) and np.array_equal(o1[1:], o3[:4])
    assert np.all(o1[:, 6] == 1.0)  # the ball held


def test_a_pickled_batch_steps_on_as_the_original():
    """Training checkpoints pickle a batch whole: the copy, mid-episode under the
    randomized condition (generators, delay rings, encoders), goes on bit for bit."""
    kw = {"release": "agent", "episode_time": 0.05, "condition": "randomized"}
    v = native(6, SAME, **kw)
    v.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(7):
        v.step(random_actions(rng, 6, 2, 0.5))
    copy = pickle.loads(pickle.dumps(v))
    for t in range(40):
        a = random_actions(rng, 6, 2, 0.5)
        r1, r2 = v.step(a), copy.step(a)
        for k in range(4):
            assert_bits(r1[k], r2[k], t)
        assert_infos(r1[4], {k: x for k, x in r2[4].items() if not k.startswith("final")}, t)


def test_two_threads_give_the_same_bits_as_one():
    """num_threads=2 splits the chunks of 64 envs over numba's threads: 150 envs under
    the randomized condition, 60 steps, identical results."""
    kw = {"release": "agent", "episode_time": 0.05, "condition": "randomized"}
    one, two = native(150, **kw), native(150, num_threads=2, **kw)
    assert two.num_threads == 2 and one.num_threads == 1
    assert_bits(one.reset(seed=2)[0], two.reset(seed=2)[0], "reset")
    rng = np.random.default_rng(0)
    for t in range(60):
        a = random_actions(rng, 150, 2, 0.5)
        r1, r2 = one.step(a), two.step(a)
        for k in range(4):
            assert_bits(r1[k], r2[k], t)
        for key in ("state", "objective", "landing_point", "_objective"):
            assert_bits(r1[4][key], r2[4][key], (t, key))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_envs": 0}, "num_envs must be a positive integer"),
        ({"num_envs": 2.5}, "num_envs must be a positive integer"),
        ({"autoreset_mode": "later"}, "autoreset_mode must be one of"),
        ({"num_threads": 0}, "num_threads must be an integer from 1 to"),
        ({"num_threads": True}, "num_threads must be an integer from 1 to"),
        ({"release": "sometimes"}, "release must be"),
        ({"objective": "style"}, "objective must be"),
        ({"floor_y": 0.1}, "floor_y must be"),
        ({"release": "agent", "floor_y": -0.2}, "floor_y must be"),
        ({"params": "realaigym"}, "with a ball"),
        ({"torque_limit": -1.0}, "torque_limit"),
        ({"dt": 0.0}, "dt"),
        ({"substeps": 2.5}, "substeps"),
        ({"sensor": "sonar"}, "sensor must be"),
        ({"torque_delay": -1}, "torque_delay"),
        ({"condition": "storm"}, "unknown condition 'storm'"),
        ({"render_mode": "rgb_array"}, "render_mode"),
        ({"max_episode_steps": 0}, "max_episode_steps must be a positive integer"),
    ],
)
def test_bad_kwargs_are_value_errors_naming_them(kwargs, match):
    kwargs = {"num_envs": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        PendubotThrowVectorEnv(**kwargs)


def test_bad_actions_and_options_are_value_errors():
    v = native(3, release="agent")
    with pytest.raises(RuntimeError, match="call reset"):
        v.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="only after a reset of every env"):
        native(3, DISABLED).reset(options={"reset_mask": np.array([True, False, True])})
    v.reset(seed=0)
    for bad in (np.zeros((3, 1)), np.zeros((2, 2)), np.zeros(3), np.zeros((3, 2, 1))):
        with pytest.raises(ValueError, match=r"actions must have shape \(3, 2\)"):
            v.step(bad)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 1\)"):
        _step(native(3), np.zeros((3, 2)))
    for bad in (np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]), np.full((3, 2), np.inf)):
        with pytest.raises(ValueError, match="actions must be finite"):
            v.step(bad)
    with pytest.raises(ValueError, match="actions must be numbers"):
        v.step([["a", "b"]] * 3)
    with pytest.raises(ValueError, match="unknown reset option"):
        v.reset(options={"nope": 1})
    with pytest.raises(ValueError, match="unknown reset option"):
        v.reset(options={"state": np.zeros((3, 4)), "nope": 1})
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match=r'options\["state"\]'):
        v.reset(options={"state": np.zeros((2, 4))})
    with pytest.raises(ValueError, match=r'options\["state"\]'):
        v.reset(options={"state": [0.0, math.nan, 0.0, 0.0]})
    with pytest.raises(ValueError, match="seed must be"):
        v.reset(seed=[1, 2])


def _step(venv, actions):
    venv.reset(seed=0)
    return venv.step(actions)
