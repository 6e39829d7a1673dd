"""Every kwarg of every env is checked at gym.make: a bad value is a ValueError that names
the kwarg (issue 27, item 4), and the valid defaults still make the same env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym
import pendubot_gym.registration
from pendubot_gym.models import chains

NAN, INF = math.nan, math.inf

#: (env id, kwargs, the name the error must contain).
BAD = [
    # PendubotThrow-v0: the issue's cases first.
    ("PendubotThrow-v0", {"floor_y": NAN}, "floor_y"),
    ("PendubotThrow-v0", {"floor_y": 10.0}, "floor_y"),
    ("PendubotThrow-v0", {"floor_y": "low"}, "floor_y"),
    ("PendubotThrow-v0", {"floor_y": -0.3, "release": "agent"}, "floor_y"),
    ("PendubotThrow-v0", {"torque_limit": INF}, "torque_limit"),
    ("PendubotThrow-v0", {"torque_limit": None, "params": {"torque_limit": INF}}, "torque_limit"),
    ("PendubotThrow-v0", {"torque_limit": "20"}, "torque_limit"),
    ("PendubotThrow-v0", {"torque_limit": True}, "torque_limit"),
    ("PendubotThrow-v0", {"substeps": 2.7}, "substeps"),
    ("PendubotThrow-v0", {"substeps": "3"}, "substeps"),
    ("PendubotThrow-v0", {"substeps": 0}, "substeps"),
    ("PendubotThrow-v0", {"theta2d": True}, "theta2d"),
    ("PendubotThrow-v0", {"release": ["paper"]}, "release"),
    ("PendubotThrow-v0", {"torque_noise": True}, "torque_noise"),
    ("PendubotThrow-v0", {"torque_delay": 10**12}, "torque_delay"),
    ("PendubotThrow-v0", {"episode_time": 1e-4}, "episode_time"),
    # PendubotSwingUp-v0
    ("PendubotSwingUp-v0", {"substeps": 2.5}, "substeps"),
    ("PendubotSwingUp-v0", {"substeps": "3"}, "substeps"),
    ("PendubotSwingUp-v0", {"substeps": True}, "substeps"),
    ("PendubotSwingUp-v0", {"substeps": INF}, "substeps"),
    ("PendubotSwingUp-v0", {"torque_limit": "10"}, "torque_limit"),
    ("PendubotSwingUp-v0", {"torque_limit": NAN}, "torque_limit"),
    ("PendubotSwingUp-v0", {"torque_limit": INF}, "torque_limit"),
    ("PendubotSwingUp-v0", {"params": {"torque_limit": "x"}}, "torque_limit"),
    ("PendubotSwingUp-v0", {"torque_delay": None}, "torque_delay"),
    ("PendubotSwingUp-v0", {"torque_delay": INF}, "torque_delay"),
    ("PendubotSwingUp-v0", {"torque_delay": NAN}, "torque_delay"),
    ("PendubotSwingUp-v0", {"torque_delay": True}, "torque_delay"),
    ("PendubotSwingUp-v0", {"torque_noise": None}, "torque_noise"),
    ("PendubotSwingUp-v0", {"torque_noise": "0.1"}, "torque_noise"),
    ("PendubotSwingUp-v0", {"sensor": np.array(["ideal", "encoder"])}, "sensor"),
    ("PendubotSwingUp-v0", {"dt": 5e-324}, "dt"),
    ("PendubotSwingUp-v0", {"dt": 20.0}, "episode_time"),
    # the pivots
    ("SpringAcrobotBalance-v0", {"start_noise": True}, "start_noise"),
    ("SpringAcrobotBalance-v0", {"start_noise": 1e308}, "start_noise"),
    ("SpringAcrobotBalance-v0", {"substeps": True}, "substeps"),
    ("SpringAcrobotBalance-v0", {"substeps": INF}, "substeps"),
    ("SpringAcrobotBalance-v0", {"substeps": NAN}, "substeps"),
    ("SpringAcrobotBalance-v0", {"episode_time": 1e-3}, "episode_time"),
    ("SpringAcrobotBalance-v0", {"params": {"torque_limit": 5.0}}, "torque_limit"),
    ("ThreeLinkBalance-v0", {"params": {"torque_limit": 100.0}}, "torque_limit"),
    ("ThreeLinkBalance-v0", {"task": np.array(["balance"])}, "task"),
    ("ThreeLinkBalance-v0", {"start_noise": "0.1"}, "start_noise"),
    # the flip
    ("TwoLinkFlip-v0", {"params": {"torque_limit": 150.0}}, "torque_limit"),
    ("TwoLinkFlip-v0", {"liftoff_noise": ("0.1", 0.0)}, "liftoff_noise"),
    ("TwoLinkFlip-v0", {"liftoff_noise": (True, 0.0)}, "liftoff_noise"),
    ("TwoLinkFlip-v0", {"liftoff_noise": (0.0, 1e308)}, "liftoff_noise"),
    ("TwoLinkFlip-v0", {"substeps": 1.5}, "substeps"),
    ("TwoLinkFlip-v0", {"dt": 1e-310}, "dt"),
]


@pytest.mark.parametrize(("env_id", "kwargs", "name"), BAD)
@pytest.mark.filterwarnings("ignore:.*render_mode")  # Gymnasium's own warning before ours
def test_a_bad_kwarg_is_a_value_error_naming_it(env_id, kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make(env_id, **kwargs)


@pytest.mark.parametrize("env_id", ["PendubotSwingUp-v0", "TwoLinkFlip-v0"])
def test_an_unhashable_render_mode_is_a_value_error(env_id):
    # gym.make itself fails on a list before the env sees it: build the class directly.
    cls = gym.spec(env_id).entry_point
    cls = pendubot_gym.registration.resolve(cls)
    with pytest.raises(ValueError, match="render_mode"):
        cls(render_mode=["human"])


def test_throw_floor_nan_no_longer_gives_nan_rewards():
    """The issue's case: floor_y=NaN used to play and return a NaN reward at the release."""
    with pytest.raises(ValueError, match="floor_y"):
        gym.make("PendubotThrow-v0", floor_y=NAN)


#: Values that were accepted and stay accepted, with what the env makes of them.
GOOD = [
    ("PendubotSwingUp-v0", {"substeps": 3.0}, "substeps", 3),
    ("PendubotSwingUp-v0", {"substeps": np.int64(4)}, "substeps", 4),
    ("PendubotSwingUp-v0", {"torque_limit": np.float32(8.0)}, "torque_limit", 8.0),
    ("PendubotThrow-v0", {"floor_y": -0.3}, "floor_y", -0.3),
    ("PendubotThrow-v0", {"floor_y": -0.5, "release": "agent"}, "floor_y", -0.5),
    ("PendubotThrow-v0", {"floor_y": np.float64(-2.0)}, "floor_y", -2.0),
    ("PendubotThrow-v0", {"torque_limit": None}, "torque_limit", 20.0),
    ("SpringAcrobotBalance-v0", {"start_noise": np.float32(0.25)}, "start_noise", 0.25),
    ("SpringAcrobotBalance-v0", {"start_noise": 0}, "start_noise", 0.0),
    ("ThreeLinkBalance-v0", {"substeps": 3.0}, "substeps", 3),
    ("TwoLinkFlip-v0", {"liftoff_noise": np.array([0.01, 0.1])}, "liftoff_noise", (0.01, 0.1)),
]


@pytest.mark.parametrize(("env_id", "kwargs", "attr", "value"), GOOD)
def test_valid_kwargs_are_still_accepted(env_id, kwargs, attr, value):
    env = gym.make(env_id, **kwargs)
    got = getattr(env.unwrapped, attr)
    assert got == value and type(got) is type(value)
    env.reset(seed=0)
    env.step(env.action_space.sample())


def test_chain_params_with_an_unset_limit_are_accepted():
    p = chains.ChainParams.preset("spring_two_link")
    assert math.isinf(p.torque_limit)
    env = gym.make("SpringAcrobotBalance-v0", params=p, torque_limit=7.0)
    assert env.unwrapped.torque_limit == 7.0


@pytest.mark.parametrize("limit", [True, np.float32(2.0), "3"])
def test_chain_params_torque_limit_field_is_checked(limit):
    if isinstance(limit, np.floating):
        assert chains.three_link(torque_limit=limit).torque_limit == 2.0
        return
    with pytest.raises(ValueError, match="torque_limit"):
        chains.three_link(torque_limit=limit)


#: Every env, made with its defaults.
ENV_IDS = [
    "PendubotSwingUp-v0",
    "PendubotThrow-v0",
    "SpringAcrobotBalance-v0",
    "ThreeLinkBalance-v0",
    "TwoLinkFlip-v0",
]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("state", [{"q1": 0.0}, "abcd", [[0, 1], [2]], {1, 2, 3, 4}])
def test_a_malformed_reset_state_is_a_value_error(env_id, state):
    """TwoLinkFlip-v0 with a dict as state was a TypeError; the others a ValueError."""
    env = gym.make(env_id)
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": state})


def test_flip_malformed_liftoff_option_is_a_value_error():
    env = gym.make("TwoLinkFlip-v0")
    with pytest.raises(ValueError, match="liftoff"):
        env.reset(options={"liftoff": {"q0": 1.0}})
    with pytest.raises(ValueError, match="liftoff"):
        env.reset(options={"liftoff": (1.0, 2.0)})


def _terminate(env_id):
    """An env whose episode has just terminated, and the reason its error must give."""
    env = gym.make(env_id)
    u = env.unwrapped
    k = env.action_space.shape[0]
    if env_id == "PendubotSwingUp-v0":
        env.reset(options={"state": [0.0, 0.0, 199.0, 199.0]})
        why = "diverged"
    elif env_id == "PendubotThrow-v0":
        # the tip in the first quadrant, turning counter-clockwise: the paper's release
        env.reset(options={"state": [0.5, 0.0, 5.0, 0.0]})
        why = "released"
    elif env_id == "TwoLinkFlip-v0":
        env.reset(seed=0)
        why = "touched down"
    else:
        n = u.params.n_dof
        env.reset(options={"state": np.concatenate([u.q_e, np.full(n, 29.9)])})
        why = "diverged"
    for _ in range(10_000):
        _, _, term, trunc, info = u.step(np.ones(k) if why == "diverged" else np.zeros(k))
        if term:
            return env, why
        assert not trunc
    raise AssertionError("the episode did not terminate")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_step_after_termination_raises_naming_reset(env_id):
    """One rule for every env (issue 27, item 9): the swing-up went on after
    ``diverged`` with terminated=False, the pivots kept returning terminated; the throw
    and the flip raised already (the throw not after a divergence)."""
    env, why = _terminate(env_id)
    k = env.action_space.shape[0]
    with pytest.raises(RuntimeError, match=r"reset\(\)") as e:
        env.unwrapped.step(np.zeros(k))
    assert why in str(e.value) and env.spec.id in str(e.value)
    env.reset(seed=1)
    env.unwrapped.step(np.zeros(k))  # a new episode plays


@pytest.mark.parametrize(
    ("env_id", "kw"),
    [
        ("PendubotSwingUp-v0", {"episode_time": 0.02}),
        ("PendubotThrow-v0", {"episode_time": 0.005}),
        ("SpringAcrobotBalance-v0", {"episode_time": 0.05}),
        ("ThreeLinkBalance-v0", {"episode_time": 0.05}),
        ("TwoLinkFlip-v0", {"episode_time": 0.005}),
    ],
)
def test_after_a_truncation_the_env_plays_on_and_reports_it_again(env_id, kw):
    env = gym.make(env_id, **kw)
    u = env.unwrapped
    k = env.action_space.shape[0]
    env.reset(seed=0)
    n = u._max_steps
    for i in range(n + 2):
        _, _, term, trunc, info = u.step(np.zeros(k))
        assert not term and trunc == (i >= n - 1)
        assert info["time"] == pytest.approx((i + 1) * u.dt)


def test_swingup_step_after_divergence_raises():
    env = gym.make("PendubotSwingUp-v0")
    env.reset(options={"state": [0.0, 0.0, 199.0, 199.0]})
    term = False
    while not term:
        _, _, term, _, info = env.unwrapped.step(np.ones(1))
    assert info["diverged"]
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.unwrapped.step(np.ones(1))


def test_throw_step_after_divergence_raises():
    env = gym.make("PendubotThrow-v0", release="agent", floor_y=-1.0)
    env.reset(options={"state": [-0.59, -1.57, 0.0, 99.9]})
    term = False
    while not term:
        _, _, term, _, info = env.unwrapped.step(np.array([1.0, -1.0]))
    assert info["diverged"]
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.unwrapped.step(np.array([1.0, -1.0]))


def test_agent_release_below_the_floor_of_a_longer_plant_lands_where_it_is():
    """A perturbed plant (the "randomized" condition scales lengths up to 1.1) reaches
    below the default floor; a release there was a ValueError in the middle of a step."""
    env = gym.make("PendubotThrow-v0", release="agent")
    env.unwrapped.set_plant(length=1.1)
    env.reset(options={"state": [-np.pi / 2, 0.0, 0.0, 0.0]})
    _, reward, term, _, info = env.step(np.array([0.0, 1.0]))
    assert term and info["flight_time"] == 0.0
    assert info["landing_point"][0] == pytest.approx(0.0, abs=1e-12)
    assert math.isfinite(reward)
