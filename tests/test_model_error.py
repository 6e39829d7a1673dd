"""Model-error conditions: seeded repeatability, and the physics of each perturbation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym
from pendubot_gym.models import chains as ch
from pendubot_gym.models import pendubot as pb
from pendubot_gym.wrappers import CONDITIONS, ActionDelay, ActionNoise, make_condition_env


def _run(env, seed, steps=60):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states = [info["state"]]
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        states.append(info["state"])
        if term or trunc:
            break
    return np.array(states)


@pytest.mark.parametrize("env_id", ["PendubotSwingUp-v0", "TwoLinkFlip-v0", "ThreeLinkBalance-v0"])
@pytest.mark.parametrize("condition", CONDITIONS)
def test_conditions_repeat_under_a_seed(env_id, condition):
    if condition in ("friction", "encoder") and env_id != "PendubotSwingUp-v0":
        with pytest.raises(ValueError, match="modelled for"):
            make_condition_env(env_id, condition)
        return
    a = _run(make_condition_env(env_id, condition), seed=3)
    b = _run(make_condition_env(env_id, condition), seed=3)
    assert np.array_equal(a, b)
    if condition == "randomized":
        c = _run(make_condition_env(env_id, condition), seed=4)
        assert not np.array_equal(a[: len(c)], c[: len(a)])


def test_mass_scaling_slows_the_torque_not_gravity():
    # Masses and inertias x1.2: M and G scale alike, so the torque's share of the
    # acceleration shrinks by 1.2 and gravity's does not.
    env = make_condition_env("PendubotSwingUp-v0", "mass+20")
    env.reset(seed=0)
    plant, nominal = env.unwrapped.params, env.unwrapped.nominal_params
    assert nominal == pb.PendubotParams.preset("block_spong")
    x = np.array([0.3, -0.4, 0.0, 0.0])
    g_plant = pb.forward_dynamics(plant, x, 0.0)
    g_nom = pb.forward_dynamics(nominal, x, 0.0)
    np.testing.assert_allclose(g_plant, g_nom, rtol=1e-12)
    du_plant = pb.forward_dynamics(plant, x, 1.0) - g_plant
    du_nom = pb.forward_dynamics(nominal, x, 1.0) - g_nom
    np.testing.assert_allclose(du_plant, du_nom / 1.2, rtol=1e-12)
    # The reference is built from the nominal model, not the plant.
    policy = pendubot_gym.reference_policy(env)
    assert policy is not None and env.unwrapped.nominal_params is nominal


@pytest.mark.parametrize("s, lam", [(1.2, 1.0), (0.8, 1.1)])
def test_scaled_models_scale_energy_as_physics_says(s, lam):
    # Kinetic energy scales with mass length^2, gravity's potential with mass length.
    x = np.array([0.4, 0.7, 1.3, -0.8])
    p = pb.PendubotParams.preset("realaigym")
    q = pb.scaled(p, s, lam)
    assert np.isclose(pb.kinetic_energy(q, x), s * lam**2 * pb.kinetic_energy(p, x), rtol=1e-12)
    assert np.isclose(
        pb.potential_energy(q, x[:2]), s * lam * pb.potential_energy(p, x[:2]), rtol=1e-12
    )
    c = ch.PRESETS["three_link"]
    d = ch.scaled(c, s, lam)
    xc = np.array([1.1, 1.4, -1.5, 0.3, -0.2, 0.5])
    assert np.isclose(ch.kinetic_energy(d, xc), s * lam**2 * ch.kinetic_energy(c, xc))
    assert np.isclose(ch.potential_energy(d, xc), s * lam * ch.potential_energy(c, xc))


def test_friction_dissipates_energy():
    def energy_loss(condition):
        env = make_condition_env("PendubotSwingUp-v0", condition)
        _, info = env.reset(seed=0, options={"state": [0.0, 0.0, 3.0, -2.0]})
        p = env.unwrapped.params
        e0 = pb.total_energy(p, info["state"])
        for _ in range(200):
            _, _, _, _, info = env.step(np.zeros(1, dtype=np.float32))
        return e0 - pb.total_energy(p, info["state"])

    assert abs(energy_loss("nominal")) < 1e-6
    assert energy_loss("friction") > 0.05


def test_delay_applies_each_action_one_step_late():
    env = ActionDelay(gym.make("PendubotSwingUp-v0"), 1)
    env.reset(seed=0)
    limit = env.unwrapped.torque_limit
    actions = np.linspace(-0.9, 0.9, 10)
    applied = [env.step(np.array([a], dtype=np.float32))[4]["torque"] for a in actions]
    assert applied[0] == 0.0
    np.testing.assert_allclose(applied[1:], actions[:-1] * limit, rtol=1e-6)


def test_noise_has_the_stated_spread():
    env = ActionNoise(gym.make("PendubotSwingUp-v0"), 0.05)
    env.reset(seed=0)
    limit = env.unwrapped.torque_limit
    err = [env.step(np.zeros(1, dtype=np.float32))[4]["torque"] / limit for _ in range(2000)]
    assert abs(np.std(err) - 0.05) < 0.005 and abs(np.mean(err)) < 0.005


def test_unknown_condition_and_unmodelled_friction_are_errors():
    with pytest.raises(ValueError, match="unknown condition"):
        make_condition_env("PendubotSwingUp-v0", "wind")
    env = gym.make("SpringAcrobotBalance-v0")
    with pytest.raises(ValueError, match="friction"):
        env.unwrapped.set_plant(friction=(0.1, 0.0))


@pytest.mark.parametrize("env_id", ["PendubotSwingUp-v0", "ThreeLinkBalance-v0"])
def test_delay_checks_each_action_when_given_by_the_envs_rule(env_id):
    """A non-finite action is a ValueError at the step it is given (not one step later,
    when the env meets it); a finite one beyond the bounds is clipped, as the env does."""
    env = ActionDelay(gym.make(env_id), 1)
    env.reset(seed=0)
    shape = env.action_space.shape
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(shape, np.nan))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(shape, np.inf))
    with pytest.raises(ValueError, match="action must be"):
        env.step(np.zeros(shape[0] + 1))  # too many entries
    plain = gym.make(env_id)
    plain.reset(seed=0)
    env.reset(seed=0)
    env.step(np.full(shape, 1e39))  # beyond float32: still a number, clipped to 1
    applied = env.step(np.zeros(shape))[4]["state"]
    plain.step(np.zeros(shape))
    np.testing.assert_array_equal(applied, plain.step(np.full(shape, 1e39))[4]["state"])
