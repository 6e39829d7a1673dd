"""ResidualAction: with a zero residual the episode is the reference's, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym
from pendubot_gym.episodes import run_episode
from pendubot_gym.wrappers import ResidualAction, SwitchResidual

CASES = [
    ("PendubotSwingUp-v0", {}),
    ("PendubotThrow-v0", {}),
    ("TwoLinkFlip-v0", {"case": "D6"}),
    ("SpringAcrobotBalance-v0", {"episode_time": 3.0}),
]


def _residual_episode(env_id, kw, agent_action, seed=0, env=None, options=None):
    """States (T + 1, 4) and return of one episode of ``env`` (default: the reference's
    ResidualAction on ``gym.make(env_id, **kw)``) under ``agent_action(obs)``."""
    env = env or ResidualAction(gym.make(env_id, **kw))
    obs, info = env.reset(seed=seed, options=options)
    states, done = [info["state"]], False
    total = 0.0
    while not done:
        obs, r, term, trunc, info = env.step(agent_action(obs))
        states.append(info["state"])
        total += r
        done = term or trunc
    return np.array(states), total


@pytest.mark.parametrize("env_id, kw", CASES)
def test_zero_residual_is_the_reference_bit_for_bit(env_id, kw):
    env = gym.make(env_id, **kw)
    ep = run_episode(pendubot_gym.reference_policy(env), env, seed=0)
    ref_states = np.vstack([ep["states"], ep["info"]["state"]])
    k = env.action_space.shape[0]
    states, total = _residual_episode(env_id, kw, lambda obs: np.zeros(k, dtype=np.float32))
    assert states.shape == ref_states.shape
    assert np.array_equal(states, ref_states)
    assert total == ep["return"]


def test_untrained_zero_initialised_sac_is_the_reference():
    th = pytest.importorskip("torch")
    from stable_baselines3 import SAC

    env = ResidualAction(gym.make("PendubotSwingUp-v0"))
    model = SAC("MlpPolicy", env, seed=0, learning_starts=0)
    with th.no_grad():  # the residual agent starts as exactly the reference
        model.actor.mu.weight.zero_()
        model.actor.mu.bias.zero_()
    states, _ = _residual_episode(
        "PendubotSwingUp-v0", {}, lambda obs: model.predict(obs, deterministic=True)[0]
    )
    ref_env = gym.make("PendubotSwingUp-v0")
    ep = run_episode(pendubot_gym.reference_policy(ref_env), ref_env, seed=0)
    assert np.array_equal(states, np.vstack([ep["states"], ep["info"]["state"]]))


def test_residual_adds_scaled_action_and_appends_the_base():
    env = ResidualAction(gym.make("PendubotSwingUp-v0"), scale=0.25)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (7,) and env.observation_space.contains(obs)
    base = obs[-1]
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    expected = np.clip(base + 0.25 * 0.5, -1, 1) * env.unwrapped.torque_limit
    assert np.isclose(info["torque"], expected, rtol=1e-6)
    assert info["base_action"][0] == base and info["residual"][0] == 0.5
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(ValueError, match="scale"):
        ResidualAction(gym.make("PendubotSwingUp-v0"), scale=0.0)


def _gated_episode(gate, actions, x0):
    from pendubot_gym.wrappers import make_agent_env

    env = make_agent_env("PendubotSwingUp-v0", {}, True, 1.0, "nominal", None, gate)
    steps = iter(actions)
    return _residual_episode(None, None, lambda obs: next(steps), env=env, options={"state": x0})[0]


def test_swingup_gate_leaves_the_balancing_to_the_reference():
    """Started on the top, the reference balances from the first step: with
    ``gate="swingup"`` a random residual of full authority changes nothing (the
    episode is the reference's bit for bit); without the gate it does."""
    x0 = [np.pi / 2 + 0.02, -0.02, 0.0, 0.0]
    env = gym.make("PendubotSwingUp-v0")
    ep = run_episode(pendubot_gym.reference_policy(env), env, seed=0, options={"state": x0})
    ref_states = np.vstack([ep["states"], ep["info"]["state"]])
    assert ep["info"]["is_success"]
    actions = np.random.default_rng(0).uniform(-1, 1, (len(ref_states) - 1, 1)).astype(np.float32)
    assert np.array_equal(_gated_episode("swingup", actions, x0), ref_states)
    ungated = _gated_episode(None, actions, x0)
    assert not np.array_equal(ungated[: len(ref_states)], ref_states[: len(ungated)])


def test_balance_gate_leaves_the_swing_up_to_the_reference():
    """From hanging, with ``gate="balance"`` a random residual of full authority
    changes nothing until the reference's supervisor first balances (the episode
    is the reference's bit for bit up to there), and acts from then on."""
    x0 = [-np.pi / 2 + 0.03, 0.0, 0.0, 0.0]
    env = gym.make("PendubotSwingUp-v0")
    policy = pendubot_gym.reference_policy(env)
    obs, info = env.reset(seed=0, options={"state": x0})
    ref_states, memory, catch, done = [info["state"]], None, None, False
    while not done:
        k = len(ref_states) - 1
        a, memory = policy.predict(obs, state=memory, episode_start=np.array([k == 0]))
        if catch is None and policy.balancing(memory[0]):
            catch = k
        obs, _, terminated, truncated, info = env.step(a)
        ref_states.append(info["state"])
        done = terminated or truncated
    assert catch is not None and catch > 50  # it swings up, then catches
    ref_states = np.array(ref_states)
    actions = np.random.default_rng(0).uniform(-1, 1, (len(ref_states) - 1, 1)).astype(np.float32)
    gated = _gated_episode("balance", actions, x0)
    assert np.array_equal(gated[: catch + 1], ref_states[: catch + 1])
    assert not np.array_equal(gated[catch + 1 : catch + 3], ref_states[catch + 1 : catch + 3])


def test_swingup_gate_lets_the_residual_act_in_the_swing_up():
    from pendubot_gym.wrappers import make_agent_env

    env = make_agent_env("PendubotSwingUp-v0", {}, True, 0.5, "nominal", None, "swingup")
    env.reset(seed=0)  # hanging: the reference swings up
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    expected = np.clip(info["base_action"][0] + 0.25, -1, 1) * env.unwrapped.torque_limit
    assert info["residual"][0] == 0.5 and np.isclose(info["torque"], expected, rtol=1e-6)


def test_gate_errors_name_the_problem():
    from pendubot_gym.wrappers import make_agent_env

    base = gym.make("PendubotSwingUp-v0")
    with pytest.raises(ValueError, match="gate must be one of"):
        ResidualAction(base, gate="top")
    with pytest.raises(ValueError, match="balancing"):
        ResidualAction(gym.make("PendubotThrow-v0"), gate="swingup")
    with pytest.raises(ValueError, match="residual agents only"):
        make_agent_env("PendubotSwingUp-v0", {}, False, 0.2, "nominal", None, "swingup")


def test_observation_history_puts_the_newest_first_and_keeps_the_reference():
    """``ObservationHistory`` stacks the last n observations newest first (the past
    of a reset is its first observation); a reference reading the env's own
    observation (the first six entries) under it plays its episode bit for bit."""
    from pendubot_gym.wrappers import ObservationHistory, make_agent_env

    env = ObservationHistory(gym.make("PendubotSwingUp-v0"), n=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (18,) and env.observation_space.contains(obs)
    assert np.array_equal(obs[6:12], obs[:6]) and np.array_equal(obs[12:], obs[:6])
    seen = [obs[:6]] * 3  # the padded past
    for a in (0.5, -0.5, 0.2):
        obs, *_ = env.step(np.array([a], dtype=np.float32))
        seen.append(obs[:6])
        assert np.array_equal(obs[6:12], seen[-2]) and np.array_equal(obs[12:], seen[-3])
    spec = {"pendubot_gym.wrappers:ObservationHistory": {"n": 4}}
    wrapped = make_agent_env("PendubotSwingUp-v0", {}, True, 1.0, "nominal", spec)
    states, _ = _residual_episode(None, None, lambda obs: np.zeros(1, np.float32), env=wrapped)
    ref_env = gym.make("PendubotSwingUp-v0")
    ep = run_episode(pendubot_gym.reference_policy(ref_env), ref_env, seed=0)
    assert np.array_equal(states, np.vstack([ep["states"], ep["info"]["state"]]))
    with pytest.raises(ValueError, match="n must be"):
        ObservationHistory(gym.make("PendubotSwingUp-v0"), n=1)


def test_experiment_residuals_switch_and_friction():
    """SwitchResidual: a closed switch leaves the reference's episode bit for bit
    whatever the residual asks, an open one applies it, a latched one stays closed;
    train.shaping.PrivilegedResidual's privileged observation is the plant's elbow
    Coulomb friction over the condition's."""
    from pendubot_gym.wrappers.model_error import FRICTION, make_condition_env
    from train.shaping import PrivilegedResidual

    ref_states, ref_total = _residual_episode("PendubotSwingUp-v0", {}, lambda o: np.zeros(1))
    rng = np.random.default_rng(0)
    closed = SwitchResidual(gym.make("PendubotSwingUp-v0"), scale=1.0, open_above=0.0)
    states, total = _residual_episode(
        None, None, lambda o: np.array([rng.uniform(-1, 1), -0.5]), env=closed
    )
    assert np.array_equal(states, ref_states) and total == ref_total
    opened = SwitchResidual(gym.make("PendubotSwingUp-v0"), scale=1.0, open_above=0.0)
    states, _ = _residual_episode(None, None, lambda o: np.array([0.3, 0.5]), env=opened)
    assert not np.array_equal(states, ref_states)
    # latched: closed once at step 20, the residual stays off though the switch reopens
    steps = iter(range(10**6))
    latched = SwitchResidual(gym.make("PendubotSwingUp-v0"), scale=1.0, open_above=0.0, latch=True)
    states, _ = _residual_episode(
        None, None, lambda o: np.array([0.3, -0.9 if next(steps) == 20 else 0.5]), env=latched
    )
    steps = iter(range(10**6))
    expect, _ = _residual_episode(
        None,
        None,
        lambda o: np.array([0.3 if next(steps) < 20 else 0.0]),
        env=ResidualAction(gym.make("PendubotSwingUp-v0"), scale=1.0),
    )
    assert np.array_equal(states, expect)
    # a reset opens the latch again: the next episode is the open one
    states_open, _ = _residual_episode(None, None, lambda o: np.array([0.3, 0.5]), env=latched)
    again, _ = _residual_episode(None, None, lambda o: np.array([0.3, 0.5]), env=opened)
    assert np.array_equal(states_open, again)
    with pytest.raises(ValueError, match="finite"):
        latched.step(np.array([0.0, np.nan]))
    # untrained (zero action, open_above -0.5: open, residual 0), with 8 frames of history
    hist = SwitchResidual(gym.make("PendubotSwingUp-v0"), history=8, latch=True)
    assert hist.observation_space.shape == (6 * 8 + 1,) and hist.action_space.shape == (2,)
    states, total = _residual_episode(None, None, lambda o: np.zeros(2), env=hist)
    assert np.array_equal(states, ref_states) and total == ref_total
    with pytest.raises(ValueError, match="open_above"):
        SwitchResidual(gym.make("PendubotSwingUp-v0"), open_above=1.0)
    env = PrivilegedResidual(make_condition_env("PendubotSwingUp-v0", "randomized"), gate=None)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        limit = env.unwrapped.torque_limit
        k = info["plant"]["friction"][1] / (FRICTION[1] * limit)
        assert 0.0 <= k <= 1.0 and obs[-1] == np.float32(k)
        assert np.array_equal(env.step(np.zeros(1))[0][-1], np.float32(k))
    nominal = PrivilegedResidual(gym.make("PendubotSwingUp-v0"), gate=None)
    assert nominal.reset(seed=0)[0][-1] == 0.0
