"""PendubotSwingUp-v0: the env contracts of DESIGN.md and the issue."""

import math
import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pendubot_gym  # noqa: F401  (registers the envs)
from pendubot_gym.models import pendubot as pb

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
ID = "PendubotSwingUp-v0"


def test_check_env_passes_without_warnings():
    env = gym.make(ID)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_spaces_defaults_and_time_limit():
    env = gym.make(ID)
    assert env.spec.max_episode_steps is None  # the env ends episodes after 10 s itself
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (6,) and env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.high))
    base = env.unwrapped
    assert base.dt == 0.005 and base.params.name == "block_spong" and base.torque_limit == 10.0
    obs, info = env.reset(seed=0)
    x = info["state"]
    assert np.all(np.abs(x - [-np.pi / 2, 0, 0, 0]) <= 0.05)
    assert info["time"] == 0.0
    steps = 0
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        steps += 1
        done = term or trunc
    assert steps == 2000 and trunc and not term
    assert info["time"] == pytest.approx(10.0)
    assert "is_success" in info


def test_observation_is_the_state_and_action_scales_torque():
    env = gym.make(ID)
    x0 = np.array([0.3, -1.2, 0.5, -2.0])
    obs, info = env.reset(options={"state": x0})
    np.testing.assert_array_equal(info["state"], x0)
    np.testing.assert_allclose(
        obs, [math.cos(0.3), math.sin(0.3), math.cos(-1.2), math.sin(-1.2), 0.5, -2.0], rtol=1e-6
    )
    obs, r, *_, info = env.step(np.array([0.5], dtype=np.float32))
    assert info["torque"] == pytest.approx(5.0)
    obs, r, *_, info = env.step(np.array([3.0], dtype=np.float32))
    assert info["torque"] == pytest.approx(10.0)  # clipped to the limit
    assert info["time"] == pytest.approx(0.01)


def test_state_in_info_is_a_copy():
    env = gym.make(ID)
    _, info = env.reset(seed=1)
    saved = info["state"].copy()
    env.step(np.array([1.0], dtype=np.float32))
    np.testing.assert_array_equal(info["state"], saved)


def test_observation_clips_velocity_but_not_the_state():
    env = gym.make(ID)
    x0 = np.array([0.0, 0.0, 150.0, -120.0])
    obs, info = env.reset(options={"state": x0})
    assert obs[4] == pytest.approx(env.observation_space.high[4])
    assert obs[5] == pytest.approx(env.observation_space.low[5])
    assert info["state"][2] == 150.0
    assert env.observation_space.contains(obs)


def test_seeded_runs_are_bit_for_bit_repeatable():
    def run(seed):
        env = gym.make(ID)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(300):
            obs, r, *_ = env.step(env.action_space.sample())
            out.append(obs)
            out.append(np.float32(r))
        return np.concatenate([np.ravel(o) for o in out])

    a, b, c = run(3), run(3), run(4)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


@pytest.mark.parametrize("bad", [np.array([np.nan], dtype=np.float32), [np.inf], "x", [1.0, 2.0]])
def test_bad_action_raises(bad):
    env = gym.make(ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(bad)


@pytest.mark.parametrize("state", [[0, 0, np.nan, 0], [0, 0, 0], "abc"])
def test_bad_reset_state_raises(state):
    env = gym.make(ID)
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": state})


def test_unknown_reset_option_raises():
    with pytest.raises(ValueError, match="unknown reset option"):
        gym.make(ID).reset(options={"sate": [0, 0, 0, 0]})


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"target": "side"}, "target"),
        ({"target": math.nan}, "target"),
        ({"dt": -0.01}, "dt"),
        ({"params": "nope"}, "preset"),
        ({"params": {"theta1": -1}}, "theta1"),
        ({"torque_limit": 2.0, "target": 0.0}, "holding torque"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode")  # Gymnasium's own warning before our error
def test_bad_make_kwargs_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ID, **kwargs)


def test_make_accepts_preset_dataclass_and_overrides():
    p = pb.PendubotParams.preset("realaigym")
    assert gym.make(ID, params="realaigym").unwrapped.params == p
    assert gym.make(ID, params=p).unwrapped.torque_limit == 6.0
    env = gym.make(ID, params={"b1": 0.01}, torque_limit=8.0, dt=0.002, target=0.5)
    base = env.unwrapped
    assert base.params.b1 == 0.01 and base.torque_limit == 8.0 and base.substeps == 2
    np.testing.assert_allclose(base.target_state, [0.5, np.pi / 2 - 0.5, 0, 0])


def test_targets_and_region_success():
    for target, x_t in (("top", [np.pi / 2, 0, 0, 0]), ("mid", [-np.pi / 2, np.pi, 0, 0])):
        env = gym.make(ID, target=target)
        _, info = env.reset(options={"state": x_t})
        assert info["in_region"]
        u = env.unwrapped.target_torque / env.unwrapped.torque_limit
        for _ in range(10):
            *_, info = env.step(np.array([u], dtype=np.float32))
        assert info["in_region"] and not info["is_success"]  # too short a stay


def test_success_needs_two_seconds_in_the_region():
    # Holding the exact equilibrium: in the region from t = 0, success after 2 s.
    env = gym.make(ID, target=1.0)
    base = env.unwrapped
    _, info = env.reset(options={"state": base.target_state})
    u = np.array([base.target_torque / base.torque_limit], dtype=np.float32)
    for k in range(1, 401):
        *_, info = env.step(u)
        if k < 399:
            assert not info["is_success"]
    assert info["is_success"] and info["swingup_time"] == 0.0


def test_reward_is_higher_balanced_than_hanging():
    env = gym.make(ID)
    env.reset(options={"state": [np.pi / 2, 0, 0, 0]})
    _, r_top, *_ = env.step(np.zeros(1, dtype=np.float32))
    env.reset(options={"state": [-np.pi / 2, 0, 0, 0]})
    _, r_hang, *_ = env.step(np.zeros(1, dtype=np.float32))
    assert r_top > 0.9 and -0.55 < r_hang < -0.45


def test_divergence_ends_the_episode_with_finite_observation():
    env = gym.make(ID)
    env.reset(options={"state": [0.0, 0.0, 0.0, 199.9]})
    obs, r, term, trunc, info = env.step(np.ones(1, dtype=np.float32))
    for _ in range(50):
        if term:
            break
        obs, r, term, trunc, info = env.step(np.ones(1, dtype=np.float32))
    assert term and info["diverged"]
    assert np.all(np.isfinite(obs)) and np.isfinite(r)


def test_render_rgb_array():
    env = gym.make(ID, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    assert frame.std() > 0
    env.step(np.ones(1, dtype=np.float32))
    assert env.render().shape == (400, 400, 3)
    env.close()


def test_render_human_with_dummy_driver():
    env = gym.make(ID, render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    env.close()


def test_make_without_torch_or_pygame_imports():
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, pendubot_gym; e = gym.make('PendubotSwingUp-v0'); "
        "e.reset(seed=0); e.step(e.action_space.sample()); "
        "print('torch' in sys.modules, 'pygame' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


@pytest.mark.parametrize("dt,steps", [(0.005, 2000), (0.002, 5000), (0.01, 1000)])
def test_episodes_last_ten_seconds_at_any_control_period(dt, steps):
    env = gym.make(ID, dt=dt)
    env.reset(seed=0)
    n, trunc, info = 0, False, {}
    while not trunc:
        *_, trunc, info = env.step(np.zeros(1, dtype=np.float32))
        n += 1
    assert n == steps and info["time"] == pytest.approx(10.0)


def test_max_episode_steps_shortens_and_episode_time_lengthens():
    def length(**kw):
        env = gym.make(ID, **kw)
        env.reset(seed=0)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(1, dtype=np.float32))
            done = term or trunc
            n += 1
        return n

    assert length(max_episode_steps=1500) == 1500
    assert length(episode_time=12.5) == 2500
    with pytest.raises(ValueError, match="episode_time"):
        gym.make(ID, episode_time=0.0)
    assert gym.make(ID, dt=np.float32(0.004)).unwrapped.dt == pytest.approx(0.004)
