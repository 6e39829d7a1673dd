"""The native vector env of PendubotSwingUp-v0 (issue 28): N envs in one compiled call
give what Gymnasium's own SyncVectorEnv of N single envs gives, bit for bit, in every
autoreset mode; bad input is a ValueError naming it."""

import math
import platform
import re
from functools import partial

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_gym  # noqa: F401 - registers the envs
from pendubot_gym.models import trig
from pendubot_gym.vector import PendubotSwingUpVectorEnv
from pendubot_gym.vector import swingup as vswingup
from pendubot_gym.wrappers import CONDITIONS
from tests import vector_envs

ID = "PendubotSwingUp-v0"
#: Short episodes (many resets), friction (the Coulomb impulse), other targets and periods.
KWARGS = [
    {"episode_time": 0.3},
    {"episode_time": 0.25, "params": {"fc1": 0.2, "fc2": 0.1, "b1": 0.05}, "target": "mid"},
    {"episode_time": 0.5, "dt": 0.01, "substeps": 3, "params": "realaigym"},
    {"episode_time": 0.3, "sensor": "encoder", "torque_delay": 2, "torque_noise": 0.5},
]


native = partial(vector_envs.native, ID)
sync = partial(vector_envs.sync, ID)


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


def test_a_diverged_env_restarts_in_the_same_step_with_its_new_episodes_info():
    """SAME_STEP: the step that diverges env 1 restarts it; its info is its new
    episode's (diverged False, as the single env's reset info), the diverged step's is
    in final_info, as SyncVectorEnv gives them."""
    n = 3
    start = np.array([[-1.5, 0.0, 0.0, 0.0], [0.0, 0.0, 500.0, 0.0], [1.0, 0.2, 0.0, 0.0]])
    ours, theirs = native(n, AutoresetMode.SAME_STEP), sync(n, AutoresetMode.SAME_STEP)
    ours.reset(seed=3, options={"state": start})
    for i, env in enumerate(theirs.envs):
        env.reset(seed=3 + i, options={"state": start[i]})
    a = np.full((n, 1), 0.5, dtype=np.float32)
    r1, r2 = ours.step(a), theirs.step(a)
    for k in range(4):
        assert_same(r1[k], r2[k], k)
    assert r1[2].tolist() == [False, True, False]
    i1, i2 = r1[4], r2[4]
    for key in ("state", "time", "torque", "torque_command", "in_region", "is_success"):
        assert_same(i1[key], i2[key], key)
    assert i1["diverged"].tolist() == i2["diverged"].tolist() == [False, False, False]
    f1, f2 = i1["final_info"], i2["final_info"]
    assert f1["_diverged"].tolist() == [False, True, False] and f1["diverged"][1]
    assert f2["diverged"][1] and np.array_equal(f1["state"][1], f2["state"][1])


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
    # A seeded masked reset reseeds the masked envs only (env i seed 9 + i); the
    # others' generators go on, to their next episodes.
    for m in (~mask, mask):
        o1, _ = ours.reset(seed=9, options={"reset_mask": m})
        o2, _ = theirs.reset(seed=9, options={"reset_mask": m})
        assert np.array_equal(o1, o2)
    o1, _ = ours.reset(options={"reset_mask": ~mask})
    o2, _ = theirs.reset(options={"reset_mask": ~mask})
    assert np.array_equal(o1, o2)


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


def bits(a):
    """The float64 values' bit patterns (the sign of a zero and NaN payloads count)."""
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def _same_as_singles(ours, singles, steps, seed, start=None):
    """``ours`` against ``singles`` (single envs seeded seed + i) over ``steps`` steps of
    random actions within one episode: states bit for bit, observations and rewards
    equal."""
    n = len(singles)
    ours.reset(seed=seed, options=None if start is None else {"state": start})
    for i, env in enumerate(singles):
        env.reset(seed=seed + i, options=None if start is None else {"state": start[i]})
    rng = np.random.default_rng(seed)
    for t in range(steps):
        a = rng.uniform(-1.0, 1.0, (n, 1)).astype(np.float32)
        obs, rew, term, trunc, info = ours.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(a[i])
            assert np.array_equal(bits(inf["state"]), bits(info["state"][i])), (t, i)
            assert np.array_equal(o, obs[i]) and r == rew[i], (t, i)
            assert not (te or tr or term[i] or trunc[i]), (t, i)


def test_chunks_vector_lanes_and_mixed_friction_are_the_single_envs_bit_for_bit():
    """70 envs: a full chunk of 64 lanes (the vectorised loops) and one of 6 (their
    scalar remainder), some with Coulomb friction (the impulse, per env, inside a
    chunk of envs without it): every state bit for bit the single env's."""
    n, kw = 70, {"episode_time": 1.0}
    rough = {"fc1": 0.3, "fc2": 0.1, "b1": 0.05}
    friction = {3, 40, 63, 64, 69}
    ours = native(n, **kw)
    singles = []
    for i in range(n):
        env = gym.make(ID, **kw, params=rough) if i in friction else gym.make(ID, **kw)
        singles.append(env)
        ours.plant_params[i] = env.unwrapped.params.vector
    _same_as_singles(ours, singles, 60, seed=4)


def test_angles_beyond_the_vectorised_range_take_the_single_envs_path():
    """Arms wound far: at 2e6, 3e8 and 5e10 rad (beyond TRIG_BOUND: the single env's sin
    and cos are libm's, which the branch-free reduction is not at 3e8), 9e5 rad (within
    it, but 20 evaluations' |q| sum beyond: the batch steps the env with the single
    env's integrator), 3e4 rad (vectorised) and near hanging, with q1 + q2 crossing the
    bound too: bit for bit the single envs."""
    start = np.array(
        [
            [2.0e6, 0.1, 3.0, -2.0],
            [-9.0e5, -0.2, 0.0, 1.0],
            [3.0e4, 1.0, 5.0, 0.0],
            [-1.5, 0.0, 0.0, 0.0],
            [6.0e5, 5.0e5, 1.0, 1.0],
            [-1.0e6, 2.0, -4.0, 8.0],
            [3.0e8, 0.3, 1.0, 0.0],
            [0.1, -5.0e10, 0.0, -1.0],
        ]
    )
    n = len(start)
    kw = {"episode_time": 1.0}
    _same_as_singles(native(n, **kw), [gym.make(ID, **kw) for _ in range(n)], 40, 9, start)


def test_two_threads_give_the_same_bits_as_one():
    """num_threads=2 splits the chunks over numba's threads: 150 envs under the
    randomized condition (plants with friction, delays, noise), 40 steps, identical
    observations, rewards and states."""
    kw = {"episode_time": 0.1, "condition": "randomized"}
    one, two = native(150, **kw), native(150, num_threads=2, **kw)
    assert two.num_threads == 2 and one.num_threads == 1
    o1, _ = one.reset(seed=2)
    o2, _ = two.reset(seed=2)
    assert np.array_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform(-1, 1, (150, 1)).astype(np.float32)
        r1, r2 = one.step(a), two.step(a)
        for k in range(4):
            assert np.array_equal(r1[k], r2[k])
        assert np.array_equal(bits(r1[4]["state"]), bits(r2[4]["state"]))


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2", 10_000])
def test_bad_num_threads_is_a_value_error(threads):
    with pytest.raises(ValueError, match="num_threads must be an integer from 1 to"):
        native(2, num_threads=threads)


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 assembly")
def test_the_batch_derivative_loop_is_vectorised_without_libm_or_fma():
    """The kernel's derivative loop over a chunk's lanes compiles to packed float64
    arithmetic (divisions too), with no call to libm's sin or cos and no FMA: the
    lanes compute the single env's operations, one for one."""
    venv = native(4)
    venv.reset(seed=0)
    venv.step(np.zeros((4, 1), dtype=np.float32))
    kernel = vswingup._derive_chunk
    asm = kernel.inspect_asm(kernel.signatures[0])
    assert len(re.findall(r"\bv?(mul|add|sub)pd\b", asm)) > 50
    assert re.search(r"\bv?divpd\b", asm)
    assert not re.search(r"\$(sin|cos)\b", asm)
    assert not re.search(r"\bvf(n?m)(add|sub)\w*(pd|sd)\b", asm)


def test_the_observations_sines_and_cosines_are_libms_float32s():
    """The batch takes the observation's cos and sin from the vectorised sin and cos when
    every double within 2^-40 of the value rounds to one float32 (libm's value, the
    single env's, is within 2 ulp), and from libm where a rounding boundary is that near
    (angles found by search) or beyond TRIG_BOUND: the single env's float32s always."""
    rng = np.random.default_rng(5)
    q = rng.uniform(-50.0, 50.0, 2_000_000)
    s, c = trig.sincos_reduced(q)
    near = []
    for v in (c, s):
        e = np.abs(v) * 2.0**-40
        near.append(np.float32(v - e) != np.float32(v + e))
    k = 25
    q1 = np.concatenate([q[near[0]][:k], q[near[1]][:k], [2e6, -3e8, 0.0, -0.0, 1e-30]])
    q2 = np.concatenate([q[near[1]][:k], q[near[0]][:k], [0.5, 1e7, -0.0, 1.0, 5e-324]])
    n = len(q1)
    assert n == 2 * k + 5 <= vswingup._LANES  # one chunk
    X = np.stack([q1, q2, np.linspace(-30, 30, n), np.full(n, 0.5)], axis=1)
    obs = np.zeros((n, 6), dtype=np.float32)
    W = np.zeros(vswingup._ROWS * vswingup._LANES)
    vswingup._observe_chunk(W, X, 0, n)
    row = vswingup._A * vswingup._LANES
    libm = np.isnan(W[row : row + 4 * vswingup._LANES].reshape(4, -1)[:, :n])
    assert libm[0, :k].all() and libm[3, :k].all()  # cos q1, sin q2 near a boundary
    assert libm[1, k : 2 * k].all() and libm[2, k : 2 * k].all()
    assert libm[:2, 2 * k : 2 * k + 2].all() and libm[2:, 2 * k + 1].all()  # beyond
    assert not libm[:, 2 * k + 2 :].any()
    for i in range(n):
        vswingup._observe_from(obs, i, W, i, *X[i], 20.0, 40.0)
    for i in range(n):
        single = np.array(
            [math.cos(q1[i]), math.sin(q1[i]), math.cos(q2[i]), math.sin(q2[i])], np.float32
        )
        assert np.array_equal(bits32(obs[i, :4]), bits32(single)), i
    assert np.array_equal(obs[:, 4], np.clip(X[:, 2], -20, 20).astype(np.float32))


def bits32(a):
    return np.asarray(a, dtype=np.float32).view(np.uint32)
