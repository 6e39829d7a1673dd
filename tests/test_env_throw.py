"""PendubotThrow-v0 and the output-zeroing controller of Shoji, Sekiguchi & Sampei."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.integrate import solve_ivp

import pendubot_gym  # noqa: F401
from pendubot_gym import reference_policy
from pendubot_gym.control.throw import KD, KP, output_zeroing_torque
from pendubot_gym.episodes import run_episode
from pendubot_gym.models import pendubot as pb
from pendubot_gym.sim import ballistic_flight

ID = "PendubotThrow-v0"
X_EXPLOSIVE = [-0.59, -1.57, 0.0, 0.0]


@pytest.mark.parametrize("release", ["paper", "agent"])
def test_check_env_without_warnings(release):
    env = gym.make(ID, release=release)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_ballistic_flight_against_a_fine_ode_integration():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.4, 0.5)])
        v0 = rng.normal(0, 4, 2)
        f = ballistic_flight(p0, v0, 9.81, -0.5)

        def hit(t, s):
            return s[1] + 0.5

        hit.terminal, hit.direction = True, -1
        sol = solve_ivp(
            lambda t, s: [s[2], s[3], 0.0, -9.81],
            (0, 10),
            [*p0, *v0],
            events=hit,
            rtol=1e-12,
            atol=1e-12,
            max_step=0.01,
            dense_output=True,
        )
        t_hit = sol.t_events[0][-1]
        assert f["flight_time"] == pytest.approx(t_hit, rel=1e-9)
        assert f["landing_x"] == pytest.approx(sol.y_events[0][-1][0], abs=1e-9)
        ts = np.linspace(0, t_hit, 20001)
        assert f["apex_y"] == pytest.approx(sol.sol(ts)[1].max(), abs=1e-6)
    with pytest.raises(ValueError, match="below the floor"):
        ballistic_flight([0, -1], [0, 0], 9.81, -0.5)


def test_output_zeroing_keeps_y_at_zero_in_continuous_time():
    # The closed loop (19) + (28) on the nominal model, integrated finely: from y = 0,
    # dy = 0 the elbow stays at theta2d (here a periodic start, so the arm stays bounded).
    p = pb.PendubotParams.preset("shoji")
    td = -math.pi / 2

    def f(t, x):
        return pb.dynamics(p, x, output_zeroing_torque(p, x, td))

    sol = solve_ivp(f, (0, 2.0), [-0.40, td, 0.0, 0.0], rtol=1e-12, atol=1e-12, max_step=1e-3)
    after = sol.t >= 1.0
    assert np.abs(sol.y[1, after] - td).max() < 1e-6
    assert np.abs(sol.y[0]).max() > 0.3  # joint 1 does move: the zero dynamics are not trivial


def test_output_converges_with_the_papers_poles():
    # From y(0) = 0.1, dy(0) = 0 the output follows y'' + 30 y' + 200 y = 0, poles -10 and -20:
    # y(t) = 0.1 (2 e^{-10t} - e^{-20t}).
    p = pb.PendubotParams.preset("shoji")
    td = -math.pi / 2
    assert np.allclose(sorted(np.roots([1, KD, KP]).real), [-20, -10])
    sol = solve_ivp(
        lambda t, x: pb.dynamics(p, x, output_zeroing_torque(p, x, td)),
        (0, 0.3),
        [-0.40, td + 0.1, 0.0, 0.0],
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    t = np.linspace(0, 0.3, 31)
    np.testing.assert_allclose(
        sol.sol(t)[1] - td, 0.1 * (2 * np.exp(-10 * t) - np.exp(-20 * t)), atol=1e-8
    )


def test_zoh_env_holds_the_elbow_to_a_millirad():
    env = gym.make(ID, release="agent", torque_limit=1000.0)
    obs, info = env.reset(options={"state": [-0.40, -math.pi / 2, 0.0, 0.0]})
    pol, state, worst = reference_policy(env), None, 0.0
    for k in range(3000):
        action, state = pol.predict(obs, state=state, episode_start=np.array([k == 0]))
        action = action.copy()
        action[1] = -1.0  # never release: the periodic case stays bounded
        obs, _, term, trunc, info = env.step(action)
        if k >= 1000:
            worst = max(worst, abs(info["state"][1] + math.pi / 2))
        assert not term
    assert worst < 2e-3  # 1 ms zero-order hold: 7e-4 rad measured


def test_paper_release_rule_and_the_throw():
    env = gym.make(ID)
    ep = run_episode(reference_policy(env), env, options={"state": X_EXPLOSIVE})
    info = ep["info"]
    assert "release_time" in info and not info["held"]
    pos, vel = info["release_position"], info["release_velocity"]
    assert pos[0] > 0 and pos[1] > 0 and pos[0] * vel[1] - pos[1] * vel[0] > 0
    # The step before the release the tip was not yet in the first quadrant.
    x_prev = ep["states"][-1]
    assert pb.tip_position(env.unwrapped.params, x_prev[:2])[1] <= 0
    f = ballistic_flight(pos, vel, 9.81, -0.5)
    assert ep["return"] == pytest.approx(f["landing_x"])
    assert info["landing_point"][0] == pytest.approx(f["landing_x"])
    assert np.abs(ep["torques"]).max() <= 20.0


def test_release_switches_the_arm_to_the_parameters_without_the_ball():
    env = gym.make(ID, release="agent")
    base = env.unwrapped
    env.reset(options={"state": X_EXPLOSIVE})
    *_, info = env.step(np.array([0.2, -1.0], dtype=np.float32))
    assert info["held"]
    np.testing.assert_array_equal(base._sim.p, base.params.vector)
    obs, r, term, _, info = env.step(np.array([0.2, 1.0], dtype=np.float32))
    assert term and not info["held"] and obs[6] == 0.0
    np.testing.assert_array_equal(base._sim.p, base.params_released.vector)
    assert base.params_released.theta5 == pytest.approx(1.5 * 0.15)  # m2 lc2, no ball
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0, 0.0], dtype=np.float32))


def test_analytic_release_throws_farther_than_the_paper_rule():
    paper = gym.make(ID)
    agent = gym.make(ID, release="agent")
    d_paper = run_episode(reference_policy(paper), paper, options={"state": X_EXPLOSIVE})["return"]
    d_agent = run_episode(reference_policy(agent), agent, options={"state": X_EXPLOSIVE})["return"]
    assert d_agent > d_paper + 0.5


def test_finite_escape_ends_with_diverged_and_finite_observation():
    env = gym.make(ID, release="agent")
    obs, _ = env.reset(options={"state": X_EXPLOSIVE})
    pol, state = reference_policy(env), None
    for k in range(3000):
        action, state = pol.predict(obs, state=state, episode_start=np.array([k == 0]))
        action = action.copy()
        action[1] = -1.0
        obs, r, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert term and info["diverged"] and r == 0.0
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)


def test_seeded_and_bad_input():
    env = gym.make(ID)
    a = env.reset(seed=3)[0]
    b = env.reset(seed=3)[0]
    assert a.tobytes() == b.tobytes()
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(np.array([np.nan], dtype=np.float32))
    for kw, match in (
        ({"release": "now"}, "release"),
        ({"objective": "speed"}, "objective"),
        ({"params": "block_spong"}, "ball"),
        ({"dt": 0.0}, "dt"),
    ):
        with pytest.raises(ValueError, match=match):
            gym.make(ID, **kw)
    with pytest.raises(ValueError, match="state"):
        env.reset(options={"state": [0, 0]})


def test_render_rgb_array():
    env = gym.make(ID, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (400, 400, 3)


@pytest.mark.parametrize("dt,steps", [(0.001, 3000), (0.002, 1500)])
def test_episodes_last_three_seconds_at_any_step(dt, steps):
    env = gym.make(ID, release="agent", dt=dt)
    env.reset(options={"state": [-0.40, -math.pi / 2, 0.0, 0.0]})  # periodic: no escape
    n, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step(np.array([0.0, -1.0], dtype=np.float32))
        done = term or trunc
        n += 1
    assert trunc and n == steps
