"""SpringAcrobotBalance-v0, ThreeLinkBalance-v0 and TwoLinkFlip-v0: the env contracts,
energy and momentum balances of their integration, touchdown, and the flip reference
against the paper's open loop."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pendubot_gym
from pendubot_gym.control.flip import FlipReference
from pendubot_gym.envs.flip import TOLERANCE
from pendubot_gym.episodes import run_episode
from pendubot_gym.models import chains as ch
from pendubot_gym.models.flight import LIFTOFF, flight_time, liftoff_state

MAKES = [
    ("SpringAcrobotBalance-v0", {}),
    ("ThreeLinkBalance-v0", {}),
    ("ThreeLinkBalance-v0", {"task": "knee_bends"}),
    ("TwoLinkFlip-v0", {}),
    ("TwoLinkFlip-v0", {"case": "D6"}),
]


@pytest.mark.parametrize("env_id, kw", MAKES)
def test_check_env_without_warnings(env_id, kw):
    env = gym.make(env_id, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id, kw", MAKES)
def test_seeded_runs_repeat_and_info_holds_the_contract(env_id, kw):
    def run(seed):
        env = gym.make(env_id, **kw)
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(30):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            out.append(obs)
            assert isinstance(info["state"], np.ndarray) and info["state"].dtype == np.float64
            assert info["time"] > 0 and "is_success" in info and "torque" in info
            if term or trunc:
                break
        return np.array(out), info["state"]

    a, xa = run(3)
    b, xb = run(3)
    c, _ = run(4)
    assert np.array_equal(a, b) and np.array_equal(xa, xb)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("env_id, kw", MAKES)
def test_reset_state_option_starts_exactly_there(env_id, kw):
    env = gym.make(env_id, **kw)
    n = env.unwrapped.params.n_dof * 2
    x0 = np.linspace(0.1, 0.5, n)
    if env_id == "TwoLinkFlip-v0":
        x0[3] = 2.0  # in the air
    _, info = env.reset(options={"state": x0})
    assert np.array_equal(info["state"], x0)
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": x0[:-1]})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"bogus": 1})


@pytest.mark.parametrize(
    "env_id, kw, match",
    [
        ("SpringAcrobotBalance-v0", {"torque_limit": -1.0}, "torque_limit"),
        ("SpringAcrobotBalance-v0", {"dt": 0.0}, "dt"),
        ("SpringAcrobotBalance-v0", {"params": "three_link", "start_noise": -1}, "start_noise"),
        ("SpringAcrobotBalance-v0", {"params": {"masses": (7.0, -1.0)}}, "masses"),
        ("SpringAcrobotBalance-v0", {"params": "three_link"}, "2 links, got params with 3"),
        ("ThreeLinkBalance-v0", {"task": "cartwheel"}, "task"),
        ("ThreeLinkBalance-v0", {"params": "spring_two_link"}, "three links"),
        ("TwoLinkFlip-v0", {"case": "D7"}, "case"),
        ("TwoLinkFlip-v0", {"liftoff_noise": 0.1}, "liftoff_noise"),
        ("TwoLinkFlip-v0", {"params": "three_link"}, "free two-link"),
        ("TwoLinkFlip-v0", {"render_mode": "movie"}, "render_mode"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_bad_kwargs_name_what_is_wrong(env_id, kw, match):
    with pytest.raises(ValueError, match=match):
        gym.make(env_id, **kw)


@pytest.mark.parametrize("env_id, kw", MAKES)
def test_non_finite_or_misshapen_actions_are_errors(env_id, kw):
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    k = env.action_space.shape[0]
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(k, np.nan))
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(k + 1))


def _energy_balance(env, actions):
    """Per step, E(x') - E(x) - u . (q' - q)_actuated: the torque is held over the step,
    so its work is exactly u times the joint's travel (there is no friction)."""
    p = env.unwrapped.params
    n = p.n_links
    _, info = env.reset(seed=1)
    worst, scale = 0.0, 0.0
    for a in actions:
        x = info["state"]
        _, _, term, trunc, info = env.step(a)
        if info["diverged"]:  # the state is clipped there
            break
        x2 = info["state"]
        work = float(np.sum(np.atleast_1d(info["torque"]) * (x2 - x)[1:n]))
        dE = float(ch.total_energy(p, x2) - ch.total_energy(p, x))
        worst = max(worst, abs(dE - work))
        scale = max(scale, abs(work))
        if term or trunc:
            break
    return worst, scale


@pytest.mark.parametrize("env_id", ["SpringAcrobotBalance-v0", "ThreeLinkBalance-v0"])
def test_pivot_envs_balance_energy_with_the_work_of_the_torques(env_id):
    env = gym.make(env_id, torque_limit=20.0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (25, env.action_space.shape[0]))
    worst, scale = _energy_balance(env, actions)
    # RK4 at 5 ms: the balance holds to about 1e-7 of the work done per step.
    assert scale > 1e-3 and worst < 1e-6 * max(1.0, scale), (worst, scale)


def test_flip_conserves_momentum_and_balances_energy_in_flight():
    env = gym.make("TwoLinkFlip-v0")
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=0)
    sigma0 = info["momentum"]
    for _ in range(200):
        _, _, term, trunc, info = env.step(rng.uniform(-0.2, 0.2, 1))
        assert abs(info["momentum"] - sigma0) < 1e-9  # about the centre of mass, (9)-(10)
        if term or trunc:
            break
    worst, scale = _energy_balance(env, rng.uniform(-0.2, 0.2, (200, 1)))
    assert scale > 1e-3 and worst < 1e-7 * max(1.0, scale)


def test_flip_centre_of_mass_is_ballistic():
    env = gym.make("TwoLinkFlip-v0")
    _, info = env.reset(seed=0)
    x0 = info["state"]
    for _ in range(300):
        _, _, term, _, info = env.step(np.array([0.1], dtype=np.float32))
        if term:
            break
    t, x = info["time"], info["state"]
    g = env.unwrapped.params.g
    assert abs(x[2] - (x0[2] + x0[6] * t)) < 1e-10
    assert abs(x[3] - (x0[3] + x0[7] * t - 0.5 * g * t * t)) < 1e-10


@pytest.mark.parametrize("case, T_paper", [("D5", 0.5173), ("D6", 0.7062)])
def test_flip_reference_lands_on_the_target_at_the_papers_time(case, T_paper):
    env = gym.make("TwoLinkFlip-v0", case=case)
    ep = run_episode(pendubot_gym.reference_policy(env), env, seed=0)
    info = ep["info"]
    assert info["touchdown"] and info["contact"] == "m2" and ep["is_success"]
    # Touchdown is cut at the crossing: m2 on the ground, at the planned time.
    assert abs(ch.positions(env.unwrapped.params, info["state"])[2, 1]) < 1e-9
    assert round(info["time"], 3) == round(T_paper, 3)
    e0, e1, e2 = info["touchdown_error"]
    # At the 1 ms step with the held torque (the continuous law lands to 1e-11).
    assert abs(e0) < 1e-3 and abs(e1) < 1e-3 and abs(e2) < 0.01 < TOLERANCE[2]
    # Other masses stayed above the ground.
    heights = ch.positions(env.unwrapped.params, ep["states"])[:, :2, 1]
    assert heights.min() > -1e-6
    assert np.abs(ep["torques"]).max() <= env.unwrapped.torque_limit


def test_the_printed_d6_plan_pushes_m0_into_the_ground():
    env = gym.make("TwoLinkFlip-v0", case="D6")
    policy = pendubot_gym.reference_policy(env, start_at_rest=False)
    ep = run_episode(policy, env, seed=0)
    assert ep["info"]["contact"] == "m0" and not ep["is_success"]
    assert ep["info"]["time"] < 0.01


def test_closed_loop_planner_lands_where_the_open_loop_misses():
    # Lift-offs perturbed by up to 0.02 rad and 0.2 rad/s: the paper's open-loop torque,
    # computed for the nominal lift-off, misses; replanning from the measured lift-off and
    # tracking in the linearising coordinates lands within the tolerance.
    env = gym.make("TwoLinkFlip-v0", liftoff_noise=(0.02, 0.2))
    base = env.unwrapped
    closed = pendubot_gym.reference_policy(env)
    open_loop = FlipReference(
        base.nominal_params,
        base.dt,
        base.torque_limit,
        nominal_liftoff=base.nominal_liftoff,
        feedback=False,
        replan=False,
    )
    misses = 0
    for seed in range(6):
        assert run_episode(closed, env, seed=seed)["is_success"]
        misses += not run_episode(open_loop, env, seed=seed)["is_success"]
    assert misses >= 4
    # With the nominal lift-off both land: the open loop is the paper's plan.
    assert run_episode(open_loop, env, options={"liftoff": LIFTOFF["D5"]})["is_success"]


def test_flip_ends_in_failure_when_another_mass_lands_first():
    env = gym.make("TwoLinkFlip-v0")
    env.reset(seed=0)
    for _ in range(3000):
        _, r, term, trunc, info = env.step(np.array([1.0], dtype=np.float32))
        if term or trunc:
            break
    assert term and info["contact"] in ("m0", "m1") and not info["is_success"]
    assert r < -5
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1))


def test_flip_liftoff_option_and_nominal_flight_time():
    env = gym.make("TwoLinkFlip-v0")
    _, info = env.reset(options={"liftoff": LIFTOFF["D6"]})
    p = env.unwrapped.params
    x = info["state"]
    np.testing.assert_allclose(ch.positions(p, x)[0], 0.0, atol=1e-14)  # m0 on the ground
    np.testing.assert_allclose(ch.velocities(p, x)[0], 0.0, atol=1e-14)  # at rest
    assert round(env.unwrapped.nominal_flight_time, 4) == 0.5173
    assert math.isclose(flight_time(p, x), 0.70618, abs_tol=1e-5)
    assert np.allclose(liftoff_state(p, *LIFTOFF["D6"]), x)


@pytest.mark.parametrize("env_id, kw", MAKES[::2] + MAKES[3:4])
def test_rgb_rendering(env_id, kw):
    pytest.importorskip("pygame")
    env = gym.make(env_id, render_mode="rgb_array", **kw)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8 and frame.std() > 1
    env.close()
