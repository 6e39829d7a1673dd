"""Property-based checks of the env contracts (hypothesis): generated kwargs, actions and
reset states. Each either works within the env's documented contract or is a ValueError
that names the argument; an observation or a reward is never NaN.

Bounded in time: a few dozen examples per property, no deadline. Numpy's overflow
warnings from absurd (but finite) states are ignored: the envs end such episodes as
diverged, with finite observations, which is what is checked.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import pendubot_gym  # noqa: E402
from pendubot_gym.registration import ENTRY_POINTS, resolve  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

#: Repeatable runs that write no example database into the tree. Set
#: PENDUBOT_HYPOTHESIS_EXPLORE=1 for fresh random examples (and 10x as many).
EXPLORE = bool(os.environ.get("PENDUBOT_HYPOTHESIS_EXPLORE"))


def bounded(n: int):
    return settings(
        max_examples=10 * n if EXPLORE else n,
        deadline=None,
        database=None,
        derandomize=not EXPLORE,
        suppress_health_check=list(HealthCheck),
    )


#: Each env's kwargs (the signature's, all of them).
KWARGS = {
    "PendubotSwingUp-v0": (
        "params",
        "target",
        "dt",
        "substeps",
        "torque_limit",
        "render_mode",
        "sensor",
        "torque_delay",
        "torque_noise",
        "episode_time",
    ),
    "PendubotThrow-v0": (
        "params",
        "release",
        "objective",
        "theta2d",
        "torque_limit",
        "dt",
        "substeps",
        "floor_y",
        "render_mode",
        "episode_time",
        "sensor",
        "torque_delay",
        "torque_noise",
    ),
    "SpringAcrobotBalance-v0": (
        "params",
        "dt",
        "substeps",
        "torque_limit",
        "start_noise",
        "episode_time",
        "render_mode",
    ),
    "ThreeLinkBalance-v0": (
        "task",
        "params",
        "dt",
        "substeps",
        "torque_limit",
        "start_noise",
        "episode_time",
        "render_mode",
    ),
    "TwoLinkFlip-v0": (
        "case",
        "params",
        "dt",
        "substeps",
        "torque_limit",
        "liftoff_noise",
        "episode_time",
        "render_mode",
    ),
}

#: Extremes and wrong types, tried on every kwarg.
EXTREMES = [
    math.nan,
    math.inf,
    -math.inf,
    -1.0,
    -1,
    0,
    0.0,
    1e-300,
    5e-324,
    1e300,
    -1e300,
    1e6,
    0.5,
    2.5,
    3,
    3.0,
    2,
    True,
    False,
    None,
    "3",
    "x",
    "",
    [1.0],
    (0.1, 0.2),
    (0.0, -1.0),
    {},
    {"bogus": 1},
    np.float32(0.25),
    np.int64(2),
    np.nan,
]
#: Valid values of some kwargs, so that the generated envs also play.
VALID = {
    "params": [None],
    "target": ["top", "mid", 0.3, -1.0],
    "release": ["paper", "agent"],
    "objective": ["distance", "height"],
    "task": ["balance", "knee_bends"],
    "case": ["D5", "D6"],
    "sensor": ["ideal", "encoder"],
    "render_mode": [None, "rgb_array", "ascii"],
    "floor_y": [-0.5, -3.0, 0.0],
    "liftoff_noise": [(0.05, 0.5), (0.0, 0.0)],
    "substeps": [1, 4],
    "torque_delay": [0, 1, 5],
    "torque_noise": [0.0, 0.2, 1e6],
}
#: Beyond this many RK4 substeps per step a valid env is only made, not stepped (a
#: valid but absurd substeps=1e300 would run for ever).
MAX_STEPPED_SUBSTEPS = 20_000


def _make(env_id, kwargs):
    cls = resolve(ENTRY_POINTS[env_id])
    return cls(**kwargs)


def _finite(obs, reward=0.0):
    return bool(np.all(np.isfinite(obs)) and math.isfinite(reward))


def _play(env, rng, steps=5):
    """Reset and a few random steps: finite observations and rewards, in the space."""
    obs, info = env.reset(seed=int(rng.integers(1 << 30)))
    assert _finite(obs) and env.observation_space.contains(obs), obs
    assert info["state"].dtype == np.float64 and "time" in info
    k = env.action_space.shape[0]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, k).astype(np.float32))
        assert _finite(obs, reward), (obs, reward)
        assert env.observation_space.contains(obs), obs
        if term:
            break


kwarg_cases = st.sampled_from(sorted(KWARGS)).flatmap(
    lambda env_id: st.tuples(
        st.just(env_id),
        st.sampled_from(KWARGS[env_id]).flatmap(
            lambda name: st.tuples(st.just(name), st.sampled_from(EXTREMES + VALID.get(name, [])))
        ),
    )
)


@bounded(250)
@given(kwarg_cases, st.integers(0, 2**31 - 1))
def test_every_kwarg_works_or_is_a_value_error_naming_it(case, seed):
    env_id, (name, value) = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            env = _make(env_id, {name: value})
        except ValueError as e:
            # params errors name the field or the preset; the others the kwarg.
            if name != "params":
                assert name in str(e), f"{env_id} {name}={value!r}: {e}"
            return
        u = env.unwrapped
        substeps = getattr(u, "substeps", None) or u._sim.substeps
        if substeps > MAX_STEPPED_SUBSTEPS:
            return
        _play(env, np.random.default_rng(seed))


floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-10, 10),
    st.sampled_from([0.0, 1e300, -1e300, math.nan, math.inf]),
)


@bounded(60)
@given(
    st.sampled_from(sorted(KWARGS)), st.lists(floats, min_size=1, max_size=30), st.integers(0, 99)
)
def test_actions_are_clipped_or_a_value_error(env_id, values, seed):
    env = _make(env_id, {})
    env.reset(seed=seed)
    k = env.action_space.shape[0]
    for v in values:
        a = np.full(k, v)
        if not np.all(np.isfinite(a)):
            with pytest.raises(ValueError, match="action"):
                env.step(a)
            continue
        obs, reward, term, trunc, info = env.step(a)
        assert _finite(obs, reward) and env.observation_space.contains(obs)
        if term:
            with pytest.raises(RuntimeError, match=r"reset\(\)"):
                env.step(a)
            env.reset(seed=seed)


@bounded(80)
@given(st.sampled_from(sorted(KWARGS)), st.data())
def test_reset_states_start_there_or_are_a_value_error(env_id, data):
    env = _make(env_id, {})
    n = (
        2 * env.unwrapped.params.n_dof
        if env_id not in ("PendubotSwingUp-v0", "PendubotThrow-v0")
        else 4
    )
    state = data.draw(
        st.one_of(
            st.lists(floats, min_size=n, max_size=n),
            st.lists(st.floats(-3, 3), min_size=n, max_size=n),
            st.lists(floats, min_size=0, max_size=n + 2),
            st.sampled_from(["abc", {"q": 1.0}, None, [[1.0, 2.0]], [True] * n]),
        )
    )
    x = None
    try:
        x = np.array(state, dtype=np.float64)
    except (TypeError, ValueError):
        pass
    valid = x is not None and x.shape == (n,) and np.all(np.isfinite(x)) and state is not None
    if state is None:
        env.reset(seed=0, options={"state": None})  # None: the default start
        return
    if not valid or isinstance(state, str):
        with pytest.raises(ValueError, match="state"):
            env.reset(options={"state": state})
        return
    obs, info = env.reset(options={"state": state})
    assert np.array_equal(info["state"], x)
    assert _finite(obs) and env.observation_space.contains(obs)
    rng = np.random.default_rng(0)
    k = env.action_space.shape[0]
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, k))
        assert _finite(obs, reward) and env.observation_space.contains(obs), (obs, reward)
        if term:
            break


def test_every_env_is_covered():
    assert set(KWARGS) == set(pendubot_gym.ENV_IDS)
