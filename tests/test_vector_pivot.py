"""The native vector envs of SpringAcrobotBalance-v0 and ThreeLinkBalance-v0 (issue 28): N
envs in one compiled call give what Gymnasium's own SyncVectorEnv of N single envs (under
the same condition) gives, bit for bit, in every autoreset mode, every info key included;
bad input is a ValueError naming it."""

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_gym  # noqa: F401 - registers the envs
from pendubot_gym.models import chain_kernel
from pendubot_gym.sim import rk4_integrator
from pendubot_gym.vector.pivot import (
    PivotBalanceVectorEnv,
    SpringAcrobotBalanceVectorEnv,
    ThreeLinkBalanceVectorEnv,
)
from pendubot_gym.wrappers import CONDITIONS
from tests import vector_envs
from tests.test_chain_kernel import random_chain, random_state

SPRING, THREE = "SpringAcrobotBalance-v0", "ThreeLinkBalance-v0"
CLASSES = {SPRING: SpringAcrobotBalanceVectorEnv, THREE: ThreeLinkBalanceVectorEnv}
#: The conditions these envs model (friction and encoders are the Pendubot's only).
PIVOT_CONDITIONS = [c for c in CONDITIONS if c not in ("friction", "encoder")]
#: Short episodes (many resets), other periods, substeps, limits, noise and plants, and
#: the knee bends (their reference in the observation and their cost).
KWARGS = [
    (SPRING, {"episode_time": 0.3}),
    (
        SPRING,
        {
            "episode_time": 0.4,
            "dt": 0.02,
            "substeps": 3,
            "torque_limit": 4.0,
            "start_noise": 0.4,
            "params": {"spring": 2.0, "masses": (5.0, 9.0)},
        },
    ),
    (THREE, {"episode_time": 0.3}),
    (THREE, {"episode_time": 0.4, "task": "knee_bends"}),
    (
        THREE,
        {
            "episode_time": 0.5,
            "task": "knee_bends",
            "dt": 0.02,
            "substeps": 1,
            "torque_limit": 120.0,
            "start_noise": 0.1,
        },
    ),
]
KWARGS_IDS = ["spring", "spring-dt-params", "three", "knee-bends", "knee-bends-dt"]


native, sync = vector_envs.native, vector_envs.sync


def bits(a):
    """The values' bit patterns (the sign of a zero counts): float64 as uint64."""
    a = np.asarray(a)
    return a.astype(np.float64).view(np.uint64) if a.dtype.kind == "f" else a


def assert_same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, (what, a, b)
    assert np.array_equal(bits(a), bits(b)), (what, a, b)


def assert_infos(ours, theirs, what, only=None):
    """Every key of the SyncVectorEnv's info (and its mask) in ours, the same bits (at the
    envs ``only`` if given); ``plant`` as ours' ``plant_mass`` etc."""
    rows = slice(None) if only is None else only
    keys = set()
    for key, value in theirs.items():
        if key in ("final_obs", "final_info", "_final_obs", "_final_info"):
            continue
        if key == "plant":
            for field in ("mass", "length", "friction"):
                mine = ours[f"plant_{field}"][rows]
                want = np.array(value[field][rows].tolist(), dtype=np.float64)
                assert_same(mine, want, f"{what}: plant {field}")
                assert_same(ours[f"_plant_{field}"], value[f"_{field}"], f"{what}: _plant")
                keys |= {f"plant_{field}", f"_plant_{field}"}
        elif key == "_plant":
            continue
        else:
            mine = ours[key]
            if not key.startswith("_"):
                mine, value = mine[rows], value[rows]
            assert_same(mine, value, f"{what}: info {key}")
            keys.add(key)
    extra = set(ours) - keys - {"final_obs", "final_info", "_final_obs", "_final_info"}
    assert not extra, (what, extra)


def run_against_sync(env_id, mode, kwargs, seeds=(0, 1, 12345), n=5, steps=120, scale=1.3):
    """The native batch and SyncVectorEnv of single envs, seeded alike, over ``steps``
    steps of random actions (beyond the limits too): every returned array and info key
    bit for bit, SAME_STEP's final observations and infos too. Returns the episodes
    ended."""
    ends = 0
    for seed in seeds:
        ours, theirs = native(env_id, n, mode, **kwargs), sync(env_id, n, mode, **kwargs)
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = theirs.reset(seed=seed)
        assert_same(o1, o2, "reset obs")
        assert_infos(i1, i2, "reset")
        rng = np.random.default_rng(seed)
        k = ours.single_action_space.shape[0]
        for t in range(steps):
            a = rng.uniform(-scale, scale, (n, k)).astype(np.float32)
            r1, r2 = ours.step(a), theirs.step(a)
            where = f"step {t}, seed {seed}"
            for j, name in enumerate(("obs", "reward", "terminated", "truncated")):
                assert_same(r1[j], r2[j], f"{name} at {where}")
            assert_infos(r1[4], r2[4], where)
            if "final_obs" in r2[4]:
                mask = r2[4]["_final_obs"]
                assert_same(r1[4]["_final_obs"], mask, "final_obs mask")
                assert_same(r1[4]["_final_info"], r2[4]["_final_info"], "final_info mask")
                for i in np.flatnonzero(mask):
                    assert_same(r1[4]["final_obs"][i], r2[4]["final_obs"][i], "final_obs")
                assert_infos(r1[4]["final_info"], r2[4]["final_info"], f"final {where}", mask)
            else:
                assert "final_obs" not in r1[4]
            ends += int(np.sum(r2[2] | r2[3]))
    return ends


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id, kwargs", KWARGS, ids=KWARGS_IDS)
def test_the_native_batch_is_gymnasiums_sync_vector_env_bit_for_bit(env_id, kwargs, mode):
    """5 envs, 3 seeds, 120 steps of random actions each (several episodes per env, falls
    and truncations, resets inside the batch)."""
    ends = run_against_sync(env_id, mode, kwargs)
    assert ends >= 3 * 5 * 2  # every env ended an episode twice per seed, or so


@pytest.mark.parametrize("condition", PIVOT_CONDITIONS)
@pytest.mark.parametrize("env_id", [SPRING, THREE])
def test_every_condition_is_drawn_per_env_and_episode_as_its_wrappers_draw_it(env_id, condition):
    """The batch under each condition these envs model against SyncVectorEnv of
    make_condition_env envs: each env's plant, delay and noise level drawn per episode
    from its own generators (the noise per action entry), bit for bit."""
    kwargs = {"episode_time": 0.25, "condition": condition}
    if env_id == THREE:
        kwargs["task"] = "knee_bends"
    assert run_against_sync(env_id, AutoresetMode.NEXT_STEP, kwargs, seeds=(0, 7), steps=80)


def test_the_knee_bends_end_and_the_balance_cost_takes_over_as_in_the_single_env():
    """Without gravity the body does not fall: 50 steps of 1 s, the knee bends for the
    first 40 s (its reference and cost), then the balance cost and a zero reference;
    small random torques, bit for bit the single envs."""
    kwargs = {
        "task": "knee_bends",
        "dt": 1.0,
        "substeps": 20,
        "episode_time": 50.0,
        "params": {"g": 0.0},
        "start_noise": 0.0,
    }
    n = 2
    ours, theirs = native(THREE, n, **kwargs), sync(THREE, n, **kwargs)
    assert_same(ours.reset(seed=3)[0], theirs.reset(seed=3)[0], "reset")
    rng = np.random.default_rng(3)
    bending = []
    for t in range(50):
        a = rng.uniform(-1e-5, 1e-5, (n, 2)).astype(np.float32)
        r1, r2 = ours.step(a), theirs.step(a)
        for j in range(4):
            assert_same(r1[j], r2[j], f"{j} at step {t}")
        assert_infos(r1[4], r2[4], f"step {t}")
        assert not r2[2].any()
        bending.append(r2[4]["reference"][0] != 0.0)
    assert all(bending[:39]) and not any(bending[39:])


def test_the_knee_bend_cost_is_the_single_envs_at_many_states():
    """The knee bends' cost squares ``x_c / 0.1`` by libm's pow, as the single env's
    Python ``** 2`` does (not ``x * x``, which differs for about 1 value in 1200, and
    about 1 reward in 2000): the batch's rewards at some 15000 states are what the
    single env's cost gives at those states."""
    n = 2048
    kw = {"task": "knee_bends", "start_noise": 0.3}
    ours = native(THREE, n, **kw)
    single = gym.make(THREE, **kw).unwrapped
    ours.reset(seed=0)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(8):
        a = rng.uniform(-0.3, 0.3, (n, 2)).astype(np.float32)
        obs, rew, term, trunc, info = ours.step(a)
        for i in np.flatnonzero(info["time"] > 0):  # stepped, not restarted
            u = np.clip(a[i].astype(np.float64), -1.0, 1.0)
            cost = single._cost(info["state"][i], info["time"][i])
            want = math.exp(-cost) - 0.01 * float(u @ u) - (10.0 if term[i] else 0.0)
            assert rew[i] == want, i
            checked += 1
    assert checked > 15000


def test_disabled_autoreset_resets_and_reseeds_only_the_masked_envs():
    """DISABLED: a reset_mask (with a seed: only the masked envs are reseeded, as in
    SyncVectorEnv) resets those envs alone; a step after an unreset fall is a
    RuntimeError."""
    n = 4
    kw = {"episode_time": 2.0, "condition": "randomized", "task": "knee_bends"}
    mode = AutoresetMode.DISABLED
    ours, theirs = native(THREE, n, mode, **kw), sync(THREE, n, mode, **kw)
    assert_same(ours.reset(seed=5)[0], theirs.reset(seed=5)[0], "reset")
    rng = np.random.default_rng(5)
    resets = 0
    for t in range(120):
        a = rng.uniform(-0.3, 0.3, (n, 2)).astype(np.float32)
        r1, r2 = ours.step(a), theirs.step(a)
        for j in range(4):
            assert_same(r1[j], r2[j], f"{j} at step {t}")
        assert_infos(r1[4], r2[4], f"step {t}")
        done = r2[2] | r2[3]
        if t == 5:
            done[::2] = True  # envs 0 and 2 mid-episode
        if r2[2].any():
            with pytest.raises(RuntimeError, match=r"terminated \(fell|diverged\)"):
                ours.step(a)
        if done.any():
            seed = 100 + t if t % 2 else None
            o1, i1 = ours.reset(seed=seed, options={"reset_mask": done})
            o2, i2 = theirs.reset(seed=seed, options={"reset_mask": done})
            assert_same(o1, o2, f"masked reset at {t}")
            assert_infos(i1, i2, f"masked reset at {t}", done)
            resets += 1
    assert resets >= 3


def test_a_truncated_env_steps_on_with_disabled_autoreset_as_the_single_env():
    """DISABLED, the knee bends' reference beyond the episode (the table grows): a
    truncated env steps on, truncated at every step, as the single env does."""
    kw = {"task": "knee_bends", "episode_time": 0.2, "params": {"g": 0.0}}
    ours = native(THREE, 2, AutoresetMode.DISABLED, **kw)
    singles = [gym.make(THREE, **kw) for _ in range(2)]
    ours.reset(seed=9)
    for i, env in enumerate(singles):
        env.reset(seed=9 + i)
    a = np.zeros((2, 2), dtype=np.float32)
    for t in range(70):
        obs, rew, term, trunc, info = ours.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, inf = env.step(a[i])
            assert_same(obs[i], o, f"obs at {t}")
            assert rew[i] == r and term[i] == te and trunc[i] == tr == (t >= 19)
            assert_same(info["state"][i], inf["state"], f"state at {t}")
            assert info["reference"][i] == inf["reference"]
    assert ours.unwrapped._ref.shape[0] > 21


@pytest.mark.parametrize("env_id", [SPRING, THREE])
def test_start_states_and_divergence_are_the_single_envs(env_id):
    """options["state"] for every env ((2 n,)) and each ((N, 2 n)); an env started at
    50 rad/s (beyond the 30 rad/s bound) and one at 1e300 rad/s (non-finite after the
    step: NaN 0, inf clamped) diverge and fall as the single env's do, state and all."""
    size = 4 if env_id == SPRING else 6
    single = gym.make(env_id)
    q_e = single.unwrapped.q_e
    start = np.tile(np.concatenate([q_e, np.zeros(size // 2)]), (3, 1))
    start[1, size // 2] = 50.0
    start[2, size - 1] = 1e300
    ours = native(env_id, 3)
    o1, i1 = ours.reset(seed=0, options={"state": start[0]})
    o0, _ = single.reset(options={"state": start[0]})
    assert all(np.array_equal(o, o0) for o in o1) and i1["is_success"].all()
    ours.reset(seed=0, options={"state": start})
    singles = [gym.make(env_id) for _ in range(3)]
    for i, env in enumerate(singles):
        env.reset(seed=i, options={"state": start[i]})
    a = np.full((3, size // 2 - 1), 0.25, dtype=np.float32)
    obs, rew, term, trunc, info = ours.step(a)
    assert term.tolist() == [False, True, True] == info["diverged"].tolist()
    assert np.all(np.isfinite(info["state"]))
    for i, env in enumerate(singles):
        o, r, te, tr, inf = env.step(a[i])
        assert_same(obs[i], o, "obs")
        assert_same(info["state"][i], inf["state"], "state")
        assert rew[i] == r and te == term[i] and inf["diverged"] == info["diverged"][i]
        assert info["momentum"][i] == inf["momentum"] and info["error"][i] == inf["error"]
    obs, rew, term, trunc, info = ours.step(a)  # NEXT_STEP: the diverged envs restart
    assert rew[1:].tolist() == [0.0, 0.0] and info["time"].tolist() == [0.02, 0.0, 0.0]
    for i in (1, 2):
        assert_same(obs[i], singles[i].reset()[0], "restart from the env's generator")


def test_seeding_and_spaces():
    """Spaces are the single env's batched; a list of seeds is the int seed's; a batch of
    one action entry takes (N,) actions too."""
    v = native(THREE, 5)
    single = gym.make(THREE)
    assert v.single_observation_space == single.observation_space
    assert v.single_action_space == single.action_space
    assert v.observation_space.shape == (5, 8) and v.action_space.shape == (5, 2)
    o1, _ = v.reset(seed=[10, 11, 12, 13, 14])
    assert_same(native(THREE, 5).reset(seed=10)[0], o1, "seeds")
    o3, _ = v.reset(seed=11)
    assert not np.array_equal(o1, o3) and np.array_equal(o1[1:], o3[:4])
    spring = native(SPRING, 3)
    assert spring.observation_space.shape == (3, 4) and spring.action_space.shape == (3, 1)
    assert "reference" not in spring.reset(seed=0)[1]
    assert spring.step(np.zeros(3))[0].shape == (3, 4)


def test_two_threads_give_the_same_bits_as_one():
    """num_threads=2 splits the envs over numba's threads: 100 envs under the randomized
    condition (plants, delays, noise), the knee bends, 25 steps, the same bits."""
    kw = {"episode_time": 0.15, "condition": "randomized", "task": "knee_bends"}
    one, two = native(THREE, 100, **kw), native(THREE, 100, num_threads=2, **kw)
    assert one.unwrapped.num_threads == 1 and two.unwrapped.num_threads == 2
    assert_same(one.reset(seed=2)[0], two.reset(seed=2)[0], "reset")
    rng = np.random.default_rng(0)
    for t in range(25):
        a = rng.uniform(-1, 1, (100, 2)).astype(np.float32)
        r1, r2 = one.step(a), two.step(a)
        for j in range(4):
            assert_same(r1[j], r2[j], f"{j} at {t}")
        for key in ("state", "momentum", "reference", "plant_mass"):
            assert_same(r1[4][key], r2[4][key], f"{key} at {t}")


def assert_same_or_nan(a, b, what):
    """The same bits, or NaN both: IEEE leaves a NaN's sign and payload to the operands'
    order, which LLVM may commute in either kernel (a product or sum is the same number
    either way); no batch returns a NaN (a diverged state is restored or clamped)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    nan = np.isnan(a)
    assert np.array_equal(nan, np.isnan(b)), (what, a, b)
    assert np.array_equal(bits(a[~nan]), bits(b[~nan])), (what, a, b)


def assert_specialised_kernels_are_the_general_ones(n_links, base, seed, names, draws=200):
    """The chain kernels of one shape that a batch runs
    (:func:`~pendubot_gym.models.chain_kernel.specialised`: its RK4, and the kernels
    ``names`` of ``momentum``, ``center_of_mass`` and ``positions``) give the single
    env's general kernels' numbers bit for bit, at ``draws`` random chains of
    ``n_links`` links on ``base`` (lengths, masses, g, spring), states (a third with
    huge, tiny, infinite or NaN entries: the divergences the batches meet), torques,
    steps and substep counts."""
    sp = chain_kernel.specialised(n_links, base)
    ours, theirs = (
        rk4_integrator(sp.state_derivative),
        rk4_integrator(chain_kernel.state_derivative),
    )
    rng = np.random.default_rng(seed)
    for k in range(draws):
        p = random_chain(rng, n_links, base)
        x = random_state(rng, p)
        if k % 3 == 0:
            picks = rng.integers(0, x.size, 2)
            x[picks] = rng.choice([1e8, -1e12, 1e-310, np.inf, -np.inf, np.nan], 2)
        u = rng.normal(0.0, 20.0, p.n_inputs)
        h, n_sub = float(rng.uniform(1e-4, 0.05)), int(rng.integers(1, 4))
        x1, x2 = x.copy(), x.copy()
        ours(x1, u, p.vector, h, n_sub, np.zeros((5, x.size)))
        theirs(x2, u, p.vector, h, n_sub, np.zeros((5, x.size)))
        where = f"draw {k}: {x}"
        assert_same_or_nan(x1, x2, f"RK4 at {where}")
        for y in (x, x1):
            for name in names:
                mine, general = getattr(sp, name), getattr(chain_kernel, name)
                if name == "positions":
                    r1, r2 = np.zeros((n_links + 1, 2)), np.zeros((n_links + 1, 2))
                    mine(y, p.vector, r1)
                    general(y, p.vector, r2)
                else:
                    r1, r2 = mine(y, p.vector), general(y, p.vector)
                assert_same_or_nan(r1, r2, f"{name} at {where}")


@pytest.mark.parametrize("n_links", [2, 3])
def test_the_batches_chain_kernels_are_the_single_envs_bit_for_bit(n_links):
    """The spring arm's and the three links' kernels with their shapes compiled in are the
    single env's general ones, bit for bit, beyond the states an episode reaches."""
    names = ("momentum", "center_of_mass")  # (the pivots' batch calls no positions)
    assert_specialised_kernels_are_the_general_ones(n_links, "pivot", n_links, names)


def test_specialised_refuses_a_shape_the_kernels_do_not_handle():
    for n_links, base, match in [
        (2, "fixed", "base"),
        (1, "pivot", "2 or more links"),
        (2.5, "pivot", "2 or more links"),
        (9, "pivot", "at most 8"),
        (7, "free", "at most 8"),
    ]:
        with pytest.raises(ValueError, match=match):
            chain_kernel.specialised(n_links, base)


def test_a_pickled_batch_goes_on_as_the_original():
    """A batch pickled mid-episode (as training's checkpoints pickle it) steps on with the
    same bits as the one that was not: states, plants, rings, generators and the
    reference table."""
    kw = {"episode_time": 0.3, "condition": "randomized", "task": "knee_bends"}
    ours = native(THREE, 6, **kw)
    ours.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(17):
        ours.step(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
    copy = pickle.loads(pickle.dumps(ours))
    for t in range(60):
        a = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        r1, r2 = ours.step(a), copy.step(a)
        for j in range(4):
            assert_same(r1[j], r2[j], f"{j} at {t}")
        for key in ("state", "plant_mass", "momentum"):
            assert_same(r1[4][key], r2[4][key], f"{key} at {t}")


@pytest.mark.parametrize(
    "env_id, kwargs, match",
    [
        (SPRING, {"num_envs": 0}, "num_envs must be a positive integer"),
        (SPRING, {"num_envs": 2.5}, "num_envs must be a positive integer"),
        (SPRING, {"autoreset_mode": "later"}, "autoreset_mode must be one of"),
        (SPRING, {"condition": "friction"}, "modelled for"),
        (THREE, {"condition": "encoder"}, "modelled for"),
        (THREE, {"condition": "storm"}, "unknown condition 'storm'"),
        (SPRING, {"render_mode": "rgb_array"}, "render_mode"),
        (SPRING, {"dt": -1.0}, "dt"),
        (SPRING, {"params": {"torque_limit": 3.0}}, "torque_limit"),
        (THREE, {"task": "jump"}, "task must be one of"),
        (THREE, {"params": "spring_two_link"}, "three links"),
        (THREE, {"start_noise": -0.1}, "start_noise"),
        (THREE, {"num_threads": 0}, "num_threads must be an integer from 1 to"),
        (THREE, {"num_threads": True}, "num_threads must be an integer from 1 to"),
    ],
)
def test_bad_kwargs_are_value_errors_naming_them(env_id, kwargs, match):
    kwargs = {"num_envs": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        CLASSES[env_id](**kwargs)


def test_bad_actions_options_and_seeds_are_value_errors():
    v = native(THREE, 3)
    with pytest.raises(RuntimeError, match="call reset"):
        v.step(np.zeros((3, 2)))
    v.reset(seed=0)
    for bad, match in [
        (np.zeros((3, 1)), r"actions must have shape \(3, 2\)"),
        (np.zeros(3), r"actions must have shape \(3, 2\)"),
        (np.array([[0.0, 0.0], [np.inf, 0.0], [0.0, 0.0]]), "actions must be finite"),
        ([["a", "b"]] * 3, "actions must be numbers"),
    ]:
        with pytest.raises(ValueError, match=match):
            v.step(bad)
    for options, match in [
        ({"nope": 1}, "unknown reset option"),
        ({"reset_mask": np.array([True, False, True])}, "only with autoreset_mode DISABLED"),
        ({"reset_mask": np.array([1, 0, 1])}, "reset_mask"),
        ({"reset_mask": np.zeros(3, dtype=bool)}, "at least one True"),
        ({"state": np.zeros((2, 6))}, r'options\["state"\]'),
        ({"state": np.zeros(4)}, r'options\["state"\]'),
        ({"state": [np.nan] * 6}, r'options\["state"\]'),
        ({"state": "upright"}, r'options\["state"\]'),
        ("state", "reset options must be a dict"),
    ]:
        with pytest.raises(ValueError, match=match):
            v.reset(options=options)
    for seed in (1.5, [1, 2], "0"):
        with pytest.raises(ValueError, match="seed must be None, an int or a list of 3"):
            v.reset(seed=seed)
    assert isinstance(v.unwrapped, PivotBalanceVectorEnv)
