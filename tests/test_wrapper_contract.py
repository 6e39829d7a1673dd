"""Property-based tests of the model-error wrappers (issue 27): whatever arguments they
are given, they either work within their contract (finite observations and rewards
under any finite action) or raise a ValueError naming the argument."""

import math

import gymnasium as gym
import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import pendubot_gym  # noqa: E402, F401
from pendubot_gym.wrappers import ActionDelay, ActionNoise, PlantPerturbation  # noqa: E402

#: Values of every kind an argument may wrongly be given, extremes included.
ANY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**9), 10**9),
    st.booleans(),
    st.none(),
    st.text(max_size=3),
    st.lists(st.floats(-2, 2), max_size=3),
    st.tuples(st.integers(-3, 5), st.integers(-3, 5)),
    st.sampled_from([0, 1, 0.5, 2, 1e-300, 1e300, (0.8, 1.2), (1.2, 0.8), (0.0, 0.05)]),
)
WRAPPERS = {
    "PlantPerturbation": (PlantPerturbation, ("mass", "length", "friction", "random_friction")),
    "ActionDelay": (ActionDelay, ("delay",)),
    "ActionNoise": (ActionNoise, ("sigma",)),
}
SETTINGS = settings(max_examples=120, deadline=None, derandomize=True, database=None)


def make(name, kwargs):
    cls, _ = WRAPPERS[name]
    return cls(gym.make("PendubotSwingUp-v0", dt=0.01, episode_time=0.2), **kwargs)


@SETTINGS
@given(
    name=st.sampled_from(sorted(WRAPPERS)),
    values=st.lists(ANY, min_size=1, max_size=4),
    actions=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=5),
    seed=st.integers(0, 2**31 - 1),
)
def test_a_wrapper_works_or_names_its_bad_argument(name, values, actions, seed):
    _, params = WRAPPERS[name]
    kwargs = dict(zip(params, values, strict=False))
    try:
        env = make(name, kwargs)
    except ValueError as e:
        assert any(p in str(e) for p in kwargs), (kwargs, str(e))
        return
    except Exception as e:  # anything else is a defect
        pytest.fail(f"{name}({kwargs}) raised {type(e).__name__}: {e}")
    obs, _ = env.reset(seed=seed)
    assert np.all(np.isfinite(obs)), (kwargs, obs)
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(np.array([a], np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward), (kwargs, a, obs, reward)
        if terminated or truncated:
            break


@pytest.mark.parametrize(
    "name, kwargs",
    [
        ("PlantPerturbation", {"mass": float("nan")}),
        ("PlantPerturbation", {"mass": -1.0}),
        ("PlantPerturbation", {"length": (1.2, 0.8)}),
        ("PlantPerturbation", {"friction": ("a", 0)}),
        ("PlantPerturbation", {"friction": (-0.1, 0.0)}),
        ("PlantPerturbation", {"random_friction": "yes"}),
        ("ActionDelay", {"delay": -1}),
        ("ActionDelay", {"delay": 2.5}),
        ("ActionDelay", {"delay": 10**12}),
        ("ActionDelay", {"delay": (2, 1)}),
        ("ActionNoise", {"sigma": float("inf")}),
        ("ActionNoise", {"sigma": -0.1}),
        ("ActionNoise", {"sigma": (0.1, "x")}),
    ],
)
def test_bad_wrapper_arguments_are_named_at_construction(name, kwargs):
    (param,) = kwargs
    with pytest.raises(ValueError, match=param):
        make(name, kwargs)


def test_noise_rejects_a_mis_sized_action_at_once():
    env = make("ActionNoise", {"sigma": 0.05})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        env.step(np.zeros(3, np.float32))
