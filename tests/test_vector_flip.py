"""The native vector env of TwoLinkFlip-v0 (issue 28): N flights in one compiled call
give what Gymnasium's own SyncVectorEnv of N single envs gives, bit for bit, in every
autoreset mode and condition, touchdowns and other contacts inside the batch; the
touchdown time agrees with an independent fine integration; bad input is an error
naming it."""

import math
from functools import partial

import gymnasium as gym
import numba
import numpy as np
import pytest
import scipy.optimize
from gymnasium.vector import AutoresetMode
from scipy.integrate import solve_ivp

import pendubot_gym
from pendubot_gym.envs.flip import CONTACT_SLACK
from pendubot_gym.models import chains
from pendubot_gym.vector import flip as vflip
from pendubot_gym.vector.flip import TwoLinkFlipVectorEnv
from pendubot_gym.wrappers import CONDITIONS, make_condition_env
from tests import vector_envs
from tests.test_vector_pivot import assert_specialised_kernels_are_the_general_ones

ID = "TwoLinkFlip-v0"
NEXT, SAME, DISABLED = AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED


def _applies(condition):
    try:
        make_condition_env(ID, condition)
    except ValueError:
        return False
    return True


#: The conditions the flip models (friction and encoders are the Pendubot's only).
FLIP_CONDITIONS = tuple(c for c in CONDITIONS if _applies(c))
#: Coarse periods (short flights, many episodes), the singular case with substeps and
#: lift-off noise, another plant, torque limit and a short episode (truncations), and
#: a TimeLimit.
KWARGS = {
    "dt5": {"dt": 0.005},
    "d6-substeps-noise": {"case": "D6", "dt": 0.004, "substeps": 2, "liftoff_noise": (0.05, 0.5)},
    "plant-limit-short": {
        "dt": 0.01,
        "substeps": 3,
        "torque_limit": 80.0,
        "episode_time": 0.3,
        "params": {"g": 8.0, "masses": (2.5, 0.8)},
    },
    "time-limit": {"dt": 0.005, "max_episode_steps": 40},
}
#: Per-env action scales: violent (early contacts of m0, m1) to gentle (touchdowns).
SCALES = np.array([1.2, 0.6, 0.25, 0.1, 0.03, 0.0])


native = partial(vector_envs.native, ID)
sync = partial(vector_envs.sync, ID)


def bits(a):
    """The float64 values' bit patterns (the sign of a zero and NaN payloads count)."""
    return np.asarray(a, dtype=np.float64).view(np.uint64)


def assert_same_info(ours, theirs, where, envs=None):
    """Every key of the single envs' infos (as SyncVectorEnv batches them) in ours, for
    the envs ``envs`` (default all): floats to the bit, None as NaN
    (``touchdown_error``) or None (``contact``), the plant's dict as plant_* arrays."""
    envs = np.arange(len(ours["state"])) if envs is None else envs
    for key in theirs:
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        if key == "plant":
            for part in ("mass", "length", "friction"):
                mine = ours[f"plant_{part}"][envs]
                single = np.array([theirs["plant"][part][i] for i in envs], dtype=np.float64)
                assert np.array_equal(bits(mine), bits(single)), (where, key, part)
            continue
        assert key in ours and ours[f"_{key}"][envs].all(), (where, key)
        mine, single = ours[key][envs], theirs[key][envs]
        if key == "touchdown_error":
            single = np.array([(math.nan,) * 3 if e is None else e for e in single])
        if key == "contact":
            assert list(mine) == list(single), (where, key, mine, single)
        else:
            assert np.array_equal(bits(mine), bits(single)), (where, key, mine, single)


def _same_as_sync(mode, kwargs, seeds, steps=260):
    """The batch against SyncVectorEnv over ``steps`` steps of random actions (scaled
    per env by SCALES) for each seed: every output to the bit. Returns the count of
    each kind of episode end."""
    n = len(SCALES)
    ends = {"m0": 0, "m1": 0, "m2": 0, "diverged": 0, "truncated": 0}
    for seed in seeds:
        ours, theirs = native(n, mode, **kwargs), sync(n, mode, **kwargs)
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = theirs.reset(seed=seed)
        assert np.array_equal(o1, o2), "reset obs"
        assert_same_info(i1, i2, "reset")
        rng = np.random.default_rng(seed)
        for t in range(steps):
            a = (SCALES[:, None] * rng.uniform(-1.0, 1.0, (n, 1))).astype(np.float32)
            r1, r2 = ours.step(a), theirs.step(a)
            for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
                assert np.array_equal(r1[k], r2[k]), f"{name} at step {t}, seed {seed}"
            assert r1[0].dtype == np.float32 and r1[1].dtype == np.float64
            info, single = r1[4], r2[4]
            assert_same_info(info, single, f"step {t}, seed {seed}")
            if mode == SAME and "final_obs" in single:
                done = single["_final_obs"]
                assert np.array_equal(info["_final_obs"], done), "final_obs mask"
                assert np.array_equal(info["_final_info"], single["_final_info"])
                idx = np.flatnonzero(done)
                for i in idx:
                    assert np.array_equal(info["final_obs"][i], single["final_obs"][i])
                assert_same_info(info["final_info"], single["final_info"], "final_info", idx)
            last = single["final_info"] if mode == SAME and "final_info" in single else single
            for i in np.flatnonzero(r2[2] | r2[3]):
                if last["diverged"][i]:
                    ends["diverged"] += 1
                elif last["contact"][i] is not None:
                    ends[last["contact"][i]] += 1
                else:
                    ends["truncated"] += 1
    return ends


@pytest.mark.parametrize("mode", [NEXT, SAME], ids=["next-step", "same-step"])
@pytest.mark.parametrize("name", list(KWARGS))
def test_the_native_vector_env_is_gymnasiums_sync_vector_env_bit_for_bit(mode, name):
    """6 envs, 3 seeds, 260 steps of random actions each (several episodes per env,
    resets inside the batch, contacts of m0 and m1 and touchdowns of m2 among them):
    observations, rewards, terminations, truncations, every info key (and SAME_STEP's
    final observations and infos) identical to the last bit."""
    ends = _same_as_sync(mode, KWARGS[name], seeds=(0, 1, 12345))
    assert ends["m0"] > 0, ends  # the root finding ran
    if name in ("plant-limit-short", "time-limit"):  # episodes shorter than a flight
        assert ends["truncated"] > 0, ends
    else:  # touchdowns of m2 (the other level)
        assert ends["m2"] > 0, ends


@pytest.mark.parametrize(
    "condition, mode",
    [(c, NEXT) for c in FLIP_CONDITIONS] + [("randomized", SAME)],
    ids=[*FLIP_CONDITIONS, "randomized-same-step"],
)
def test_every_condition_is_drawn_per_env_and_episode_as_its_wrappers_draw_it(condition, mode):
    """The batch under each condition the flip models against SyncVectorEnv of
    make_condition_env envs: each env's plant, delay and noise level drawn per episode
    from its own generators, bit for bit, with lift-off noise (the env's generator)."""
    kwargs = {"dt": 0.005, "liftoff_noise": (0.02, 0.2), "condition": condition}
    ends = _same_as_sync(mode, kwargs, seeds=(0, 7), steps=200)
    assert sum(ends.values()) >= len(SCALES)


def test_the_conditions_are_those_the_flip_models():
    assert FLIP_CONDITIONS == ("nominal", "mass+20", "mass-20", "delay", "noise", "randomized")
    for condition in set(CONDITIONS) - set(FLIP_CONDITIONS):
        with pytest.raises(ValueError, match=f"condition '{condition}' is modelled for"):
            TwoLinkFlipVectorEnv(2, condition=condition)


def test_the_reference_flip_lands_in_the_batch_as_in_the_single_envs():
    """The paper's flip (the reference policy on env 0's observations) flown in 3 envs,
    envs 1 and 2 with its action nudged by +-0.02, to the end of each one's flight: the
    landing's bonus, touchdown errors and success bit for bit the single envs' (env 0
    on target)."""
    n = 3
    ours, theirs = native(n), sync(n)
    policy = pendubot_gym.reference_policy(gym.make(ID))
    ours.reset(seed=3)
    obs, _ = theirs.reset(seed=3)
    nudge = np.array([[0.0], [0.02], [-0.02]], dtype=np.float32)
    memory, start, landed = None, np.ones(1, dtype=bool), {}
    for t in range(1200):
        a, memory = policy.predict(obs[:1], state=memory, episode_start=start)
        r1, r2 = ours.step(a + nudge), theirs.step(a + nudge)
        for k in range(4):
            assert np.array_equal(r1[k], r2[k]), (t, k)
        assert_same_info(r1[4], r2[4], f"step {t}")
        obs, start = r2[0], r2[2][:1] | r2[3][:1]
        for i in np.flatnonzero(r1[2]):
            landed.setdefault(i, (r1[1][i], {k: v[i] for k, v in r1[4].items()}))
        if len(landed) == n:
            break
    assert sorted(landed) == [0, 1, 2], t
    reward, info = landed[0]
    assert info["contact"] == "m2" and info["touchdown"] and info["is_success"] and reward > 5.0
    assert np.all(np.isfinite(info["touchdown_error"]))
    assert {landed[i][1]["contact"] for i in (1, 2)} <= {"m0", "m1", "m2"}


def test_two_thousand_landings_score_as_the_single_env_scores_them():
    """2000 envs started just above the ground in m2, falling, near the touchdown target
    (errors within and beyond the tolerances): the first step's touchdown, its bonus
    (libm's pow and exp, as the single env's **: e * e differs from pow(e, 2) about
    once in a thousand), errors and success bit for bit the single env's."""
    n = 2000
    single = gym.make(ID)
    env = single.unwrapped
    rng = np.random.default_rng(4)
    q0 = -0.5 + rng.uniform(-0.1, 0.1, n)
    q1 = -np.pi / 4 + rng.uniform(-0.1, 0.1, n)
    x = np.stack(
        [q0, q1, np.zeros(n), np.zeros(n), rng.uniform(-3, 3, n), rng.uniform(-1, 1, n),
         np.zeros(n), rng.uniform(-4, -2, n)],
        axis=1,
    )  # fmt: skip
    x[:, 3] = rng.uniform(1e-5, 1e-3, n) - chains.positions(env.params, x)[:, 2, 1]
    venv = TwoLinkFlipVectorEnv(n)
    venv.reset(seed=0, options={"state": x})
    a = rng.uniform(-0.2, 0.2, (n, 1)).astype(np.float32)
    obs, rew, term, _, info = venv.step(a)
    for i in range(n):
        single.reset(options={"state": x[i]})
        o, r, te, _, inf = single.step(a[i])
        assert bits(r) == bits(rew[i]) and te == term[i] and np.array_equal(o, obs[i]), i
        assert inf["contact"] == info["contact"][i] and inf["is_success"] == info["is_success"][i]
        if inf["touchdown_error"] is not None:
            assert np.array_equal(bits(inf["touchdown_error"]), bits(info["touchdown_error"][i]))
    touchdowns = info["touchdown"].sum()
    assert touchdowns > 1900 and 100 < info["is_success"].sum() < touchdowns


def _flight(params, x_start, u, level, k, horizon):
    """An independent touchdown: ``chains.dynamics`` (the numpy model, not the compiled
    kernel) from ``x_start`` with the torque ``u`` held, by scipy's DOP853 at tight
    tolerance, to the crossing of mass ``k``'s height with ``level`` (an event, found
    by bisection to 1e-15 s). Returns (time s, state)."""

    def height(_t, x):
        return chains.positions(params, x)[k, 1] - level

    height.terminal, height.direction = True, -1.0
    sol = solve_ivp(
        lambda _t, x: chains.dynamics(params, x, np.array([u])),
        (0.0, 2.0 * horizon),
        x_start,
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        events=height,
    )
    assert sol.t_events[0].size == 1, "no crossing within the horizon"
    return float(sol.t_events[0][0]), sol.y_events[0][0]


def test_the_touchdown_time_agrees_with_a_fine_independent_integration():
    """The step cut at a contact: for episode ends by contacts of m0, m1 and m2 in a
    batch of random actions (dt 5 ms and 2 ms), the time of the cut step (info time -
    the step's start time) against the crossing of an independent integration of the
    numpy model from the step's start state: within 1e-9 s (RK4's error over one step
    of at most 5 ms, the root found to 1e-14 s), the configurations within 1e-8 and
    the rates within 1e-6 (RK4's), and the mass at its level within 1e-11 m."""
    checked = {0: 0, 1: 0, 2: 0}
    for dt in (0.005, 0.002):
        n = len(SCALES)
        venv = TwoLinkFlipVectorEnv(n, dt=dt)
        params = venv.nominal_params
        _, info = venv.reset(seed=11)
        rng = np.random.default_rng(11)
        for _ in range(int(1.6 / dt)):
            before, t_before = info["state"].copy(), info["time"].copy()
            a = (SCALES[:, None] * rng.uniform(-1, 1, (n, 1))).astype(np.float32)
            _, _, term, _, info = venv.step(a)
            for i in np.flatnonzero(term & ~info["diverged"]):
                k = int(info["contact"][i][1])
                if checked[k] >= 4 * (1 + (dt == 0.002)):
                    continue
                level = 0.0 if k == 2 else -CONTACT_SLACK
                tau = info["time"][i] - t_before[i]
                when, x = _flight(params, before[i], info["torque"][i], level, k, dt)
                assert abs(tau - when) < 1e-9, (k, tau, when)
                error = np.abs(info["state"][i] - x)
                assert error[:4].max() < 1e-8 and error[4:].max() < 1e-6, (k, error)
                height = chains.positions(params, info["state"][i])[k, 1] - level
                assert abs(height) < 1e-11, height
                checked[k] += 1
    assert checked[0] > 0 and checked[2] >= 4, checked  # both levels


def test_a_touchdown_the_single_env_cannot_bracket_fails_alike():
    """With 10 substeps of a 50 ms step, m2 below ground after the step but above after
    one RK4 step of 50 ms (the single env's bracket): scipy's brentq in the single env
    raises "f(a) and f(b) must have different signs"; so does the batch, naming the
    env, and it then needs a reset."""
    kw = {"dt": 0.05, "substeps": 10, "episode_time": 1.0}
    single = gym.make(ID, **kw)
    single.reset(seed=0)
    env = single.unwrapped
    x = env._advance(env.nominal_liftoff, 0.0, 0.001, 400)  # m2 falling, 0.4 s in
    full = env._heights(env._advance(x, -200.0, 0.005, 10))[2]
    one = env._heights(env._advance(x, -200.0, 0.05, 1))[2]
    assert one > full  # the one big step lands later
    x[3] -= 0.5 * (full + one)  # between the two: crossed after the step, not in the bracket
    single.reset(options={"state": x})
    with pytest.raises(ValueError, match="f\\(a\\) and f\\(b\\) must have different signs"):
        single.step(np.array([-1.0], dtype=np.float32))
    venv = TwoLinkFlipVectorEnv(3, **kw)
    states = np.stack([env.nominal_liftoff, x, env.nominal_liftoff])
    venv.reset(seed=0, options={"state": states})
    with pytest.raises(ValueError, match="env 1.*f\\(a\\) and f\\(b\\) must have different"):
        venv.step(np.array([[0.0], [-1.0], [0.0]], dtype=np.float32))
    with pytest.raises(RuntimeError, match="call reset"):
        venv.step(np.zeros((3, 1), dtype=np.float32))
    venv.reset(seed=0)
    venv.step(np.zeros((3, 1), dtype=np.float32))


@numba.njit
def _test_function(x, args):
    kind, a, b = args
    if kind == 0.0:
        return math.cos(a * x) - b * x
    if kind == 1.0:
        return (x - a) ** 3 * b + 1e-3 * math.sin(40.0 * x)
    return math.nan if x > a else x - b  # NaN past a


def test_the_brent_port_is_scipys_brentq():
    """vflip._brentq against scipy.optimize.brentq on functions whose iterations take
    the interpolation, the extrapolation and the bisection: the same root to the bit
    at several tolerances; the same failures (brackets without a sign change, NaN
    values, too few iterations)."""
    rng = np.random.default_rng(0)
    for _ in range(300):
        kind = float(rng.integers(0, 2))
        args = (kind, rng.uniform(-0.5, 2.0), rng.uniform(0.1, 5.0))
        lo, hi = -1.0, rng.uniform(2.5, 4.0)
        for xtol in (1e-14, 2e-12, 1e-4):
            try:
                expect, failure = scipy.optimize.brentq(_test_function, lo, hi, (args,), xtol), 0
            except ValueError:
                expect, failure = None, vflip._SIGN_ERROR
            root, outcome = vflip._brentq(_test_function, lo, hi, xtol, vflip._RTOL, 100, args)
            assert outcome == failure
            if expect is not None:
                assert bits(root) == bits(expect), (args, xtol)
    nan_args = (2.0, 0.5, -0.3)
    with pytest.raises(ValueError, match="is NaN"):
        scipy.optimize.brentq(_test_function, -1.0, 3.0, (nan_args,))
    assert vflip._brentq(_test_function, -1.0, 3.0, 1e-14, vflip._RTOL, 100, nan_args)[1] == 3
    few = (1.0, 0.3, 2.0)
    with pytest.raises(RuntimeError, match="Failed to converge"):
        scipy.optimize.brentq(_test_function, -1.0, 3.0, (few,), 1e-14, maxiter=3)
    root, outcome = vflip._brentq(_test_function, -1.0, 3.0, 1e-14, vflip._RTOL, 3, few)
    assert outcome == vflip._NOT_CONVERGED


def test_the_batchs_chain_kernels_are_the_single_envs_bit_for_bit():
    """The flip's kernels with the two-link free chain's shape compiled in (its RK4,
    momentum and positions, which the touchdown's root finding calls) are the single
    env's general ones, bit for bit, beyond the states a flight reaches."""
    assert_specialised_kernels_are_the_general_ones(2, "free", 2, ("momentum", "positions"))


def test_disabled_autoreset_resets_only_the_masked_envs():
    """DISABLED: the envs that ended are reset with a reset_mask (reseeded: only they),
    bit for bit SyncVectorEnv in DISABLED mode; a step after an unreset termination is
    a RuntimeError."""
    n, kw = len(SCALES), {"dt": 0.005, "episode_time": 0.15}
    ours, theirs = native(n, DISABLED, **kw), sync(n, DISABLED, **kw)
    ours.reset(seed=5)
    theirs.reset(seed=5)
    rng = np.random.default_rng(5)
    resets = 0
    for t in range(120):
        a = (SCALES[:, None] * rng.uniform(-1, 1, (n, 1))).astype(np.float32)
        r1, r2 = ours.step(a), theirs.step(a)
        for k in range(4):
            assert np.array_equal(r1[k], r2[k]), (t, k)
        assert_same_info(r1[4], r2[4], f"step {t}")
        mask = r2[2] | r2[3]
        if mask.any():
            if r2[2].any() and resets == 0:
                with pytest.raises(RuntimeError, match="reset_mask"):
                    ours.step(a)
            o1, i1 = ours.reset(seed=100 + t, options={"reset_mask": mask.copy()})
            o2, i2 = theirs.reset(seed=100 + t, options={"reset_mask": mask.copy()})
            assert np.array_equal(o1[mask], o2[mask])
            assert_same_info(i1, i2, f"reset {t}", np.flatnonzero(mask))
            assert np.array_equal(i1["_state"], mask)
            resets += 1
    assert resets > 2


def test_a_truncated_env_steps_on_as_the_single_env_does():
    """After its episode_time the single env steps on (truncated again each step, -10
    each); so does the batch's env in DISABLED mode, bit for bit."""
    kw = {"dt": 0.005, "episode_time": 0.05}
    venv, single = native(2, DISABLED, **kw), gym.make(ID, **kw)
    venv.reset(seed=1)
    single.reset(seed=1)
    a = np.zeros((2, 1), dtype=np.float32)
    for t in range(20):
        obs, rew, term, trunc, info = venv.step(a)
        o, r, te, tr, inf = single.step(a[0])
        assert np.array_equal(o, obs[0]) and r == rew[0] and (te, tr) == (term[0], trunc[0])
        assert np.array_equal(bits(inf["state"]), bits(info["state"][0])) and not te
        assert tr == (t >= 9)
    assert info["time"][0] > 0.05 + 0.04


def test_start_options_state_and_liftoff_per_env_or_for_all():
    """options["state"] (8,) or (N, 8) and options["liftoff"] (4,) or (N, 4) start the
    envs as the single env's reset(options=...) starts each, then step alike."""
    n = 3
    singles = [gym.make(ID, dt=0.005) for _ in range(n)]
    base = singles[0].unwrapped.nominal_liftoff
    lifts = np.array([[2.3, -0.7, -5.5, 0.3], [2.4, -0.8, -4.0, -1.0], [2.35, -0.75, -5.0, 0.0]])
    states = base + np.linspace(-0.02, 0.02, 8 * n).reshape(n, 8)
    cases = [
        ({"state": states}, [{"state": s} for s in states]),
        ({"state": base}, [{"state": base}] * n),
        ({"liftoff": lifts}, [{"liftoff": lift} for lift in lifts]),
        ({"liftoff": lifts[0]}, [{"liftoff": lifts[0]}] * n),
        ({"liftoff": lifts, "state": base}, [{"state": base}] * n),  # the state wins
    ]
    for options, each in cases:
        venv = native(n, dt=0.005)
        obs, info = venv.reset(seed=2, options=options)
        for i, env in enumerate(singles):
            o, inf = env.reset(seed=2 + i, options=each[i])
            assert np.array_equal(o, obs[i]), (options, i)
            assert np.array_equal(bits(inf["state"]), bits(info["state"][i]))
            assert inf["momentum"] == info["momentum"][i]
        a = np.array([[0.02], [-0.01], [0.0]], dtype=np.float32)
        obs, rew, term, trunc, info = venv.step(a)  # (m0 started below ground: contact at 0)
        for i, env in enumerate(singles):
            o, r, te, _, inf = env.step(a[i])
            assert np.array_equal(o, obs[i]) and r == rew[i] and te == term[i]
            assert np.array_equal(bits(inf["state"]), bits(info["state"][i]))
            assert inf["contact"] == info["contact"][i]


def test_two_threads_give_the_same_bits_as_one():
    """num_threads=2 steps 150 envs in two ranges on two threads (the calling one and a
    pool's): under the randomized condition, 80 steps with resets, identical outputs;
    the pool is dropped by pickling and stopped by close()."""
    import pickle

    kw = {"dt": 0.005, "condition": "randomized", "liftoff_noise": (0.02, 0.2)}
    one, two = native(150, **kw), native(150, num_threads=2, **kw)
    assert two.unwrapped._parts == [(0, 75), (75, 150)] and one.unwrapped._parts == [(0, 150)]
    o1, _ = one.reset(seed=2)
    o2, _ = two.reset(seed=2)
    assert np.array_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(80):
        a = (0.5 * rng.uniform(-1, 1, (150, 1))).astype(np.float32)
        r1, r2 = one.step(a), two.step(a)
        for k in range(4):
            assert np.array_equal(r1[k], r2[k])
        assert np.array_equal(bits(r1[4]["state"]), bits(r2[4]["state"]))
    copy = pickle.loads(pickle.dumps(two.unwrapped))
    assert copy._pool is None
    assert np.array_equal(copy.step(a)[0], two.step(a)[0])
    two.close()
    assert two.unwrapped._pool is None


def test_seeding_and_spaces():
    v = native(5)
    single = gym.make(ID)
    assert v.single_observation_space == single.observation_space
    assert v.single_action_space == single.action_space
    assert v.observation_space.shape == (5, 7) and v.action_space.shape == (5, 1)
    kw = {"liftoff_noise": (0.1, 1.0)}
    o1, _ = native(5, **kw).reset(seed=[10, 11, 12, 13, 14])
    o2, _ = native(5, **kw).reset(seed=10)
    assert np.array_equal(o1, o2)
    o3, _ = native(5, **kw).reset(seed=11)
    assert not np.array_equal(o1, o3) and np.array_equal(o1[1:], o3[:4])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_envs": 0}, "num_envs must be a positive integer"),
        ({"num_envs": 2.5}, "num_envs must be a positive integer"),
        ({"autoreset_mode": "later"}, "autoreset_mode must be one of"),
        ({"condition": "storm"}, "unknown condition 'storm'"),
        ({"render_mode": "rgb_array"}, "render_mode"),
        ({"case": "D7"}, "case must be one of"),
        ({"dt": -1.0}, "dt"),
        ({"liftoff_noise": (0.1,)}, "liftoff_noise"),
        ({"params": "three_link"}, "free two-link chain"),
        ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"num_threads": 0}, "num_threads must be an integer from 1 to"),
        ({"num_threads": True}, "num_threads must be an integer from 1 to"),
        ({"num_threads": 10_000}, "num_threads must be an integer from 1 to"),
    ],
)
def test_bad_kwargs_are_value_errors_naming_them(kwargs, match):
    kwargs = {"num_envs": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        TwoLinkFlipVectorEnv(**kwargs)


def test_bad_actions_and_options_are_errors():
    with pytest.raises(ValueError, match="only after a reset of every env"):
        native(3, DISABLED).reset(options={"reset_mask": np.array([True, False, True])})
    v = native(3)
    with pytest.raises(RuntimeError, match="call reset"):
        v.step(np.zeros((3, 1)))
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(3, 1\)"):
        v.step(np.zeros((2, 1)))
    with pytest.raises(ValueError, match="actions must be finite"):
        v.step(np.array([[0.0], [np.nan], [0.0]]))
    with pytest.raises(ValueError, match="actions must be numbers"):
        v.step([["a"], ["b"], ["c"]])
    with pytest.raises(ValueError, match="unknown reset option"):
        v.reset(options={"nope": 1})
    with pytest.raises(ValueError, match="reset options must be a dict"):
        v.reset(options=[1])
    with pytest.raises(ValueError, match="autoreset_mode DISABLED"):
        v.reset(options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(ValueError, match="reset_mask"):
        v.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match=r'options\["state"\]'):
        v.reset(options={"state": np.zeros((2, 8))})
    with pytest.raises(ValueError, match=r'options\["state"\]'):
        v.reset(options={"state": np.full(8, np.inf)})
    with pytest.raises(ValueError, match=r'options\["liftoff"\]'):
        v.reset(options={"liftoff": np.zeros(3)})
    with pytest.raises(ValueError, match="seed must be"):
        v.reset(seed=[1, 2])
