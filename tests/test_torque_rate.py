"""TorqueRate, the RealAIGym agents' action: the zero residual is the reference exactly,
the torque's 2 ms steps are bounded by the rate, and the reward is the protocol's
linearised score, recomputed here from the trajectory by the protocol's own criteria."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pendubot_gym import realaigym as ra
from pendubot_gym.evaluate import make_policy
from pendubot_gym.models import pendubot as pb
from pendubot_gym.realaigym import TorqueRate
from pendubot_gym.realaigym.torque_rate import K_SECONDS, W_RATE
from pendubot_gym.wrappers import make_agent_env

WRAPPER = {"pendubot_gym.realaigym.torque_rate:TorqueRate": {"max_rate": 20.0, "repeat": 5}}


class Constant:
    def __init__(self, actions):
        self.actions = iter(actions)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.array([next(self.actions)], np.float32), None


def test_zero_residual_scores_as_the_reference_exactly():
    zero = ra.score_agent(
        Constant(iter(lambda: 0.0, 1)), {"residual": True, "env_wrapper": WRAPPER}
    )
    ref = ra.run_protocol(lambda env: make_policy("reference-fast", env))
    np.testing.assert_array_equal(zero["X"], ref["X"])
    np.testing.assert_array_equal(zero["U"][:-1], ref["U"][:-1])
    assert zero["score"] == pytest.approx(ref["score"], abs=1e-12)


def test_torque_steps_are_bounded_by_the_rate():
    rng = np.random.default_rng(0)
    out = ra.score_agent(Constant(rng.choice([-1.0, 1.0], 2000)), {"env_wrapper": WRAPPER})
    steps = np.abs(np.diff(out["U"][:, 0]))
    assert steps.max() <= 20.0 * ra.DT * (1 + 1e-5)  # float32 actions
    assert steps.max() > 20.0 * ra.DT * (1 - 1e-5)  # reached: the bound is tight
    assert np.abs(out["U"][:, 0]).max() <= 6.0


def _episode(env, info, next_action):
    """Run ``env`` (reset, its reset ``info`` given) to its end with actions from
    ``next_action()``: states (N + 1, 4), torques [N], the action of each 2 ms step
    [N], the return and the last info."""
    X, U, A, total, done = [info["state"]], [], [], 0.0, False
    while not done:
        a = next_action()
        _, r, term, trunc, info = env.step(np.array([a]))
        total += r
        X.extend(info["protocol_states"])
        U.extend(info["protocol_torques"])
        A.extend([a] * len(info["protocol_torques"]))
        done = term or trunc
    return np.asarray(X), U, A, total, info


def test_reward_is_the_linearised_score_of_the_trajectory():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=WRAPPER)
    rng = np.random.default_rng(1)
    _, info = env.reset(seed=3)
    X, U, A, total, _ = _episode(env, info, lambda: rng.uniform(-1, 1))
    U.append(U[-1])
    T = ra.DT * np.arange(len(X))
    c = ra.criteria(T, ra.to_realaigym(X), np.column_stack([U, np.zeros(len(U))]))
    p = pb.PendubotParams.preset("realaigym")
    h = pb.tip_position(p, X[1:, :2])[:, 1] / (p.l1 + p.l2)
    expected = (
        ra.DT * np.sum(h + (h > 0.9))
        - K_SECONDS
        * (math.pi / 5)
        * (c["energy"] / 60 + c["torque_cost"] / 20 + c["velocity_cost"] / 400)
        - ra.DT * W_RATE * np.sum(np.square(A))
    )
    assert total == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert len(X) == 5001  # 10 s at 2 ms, the protocol's samples


def test_observation_carries_the_torque_and_errors_are_clear():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, True, env_wrapper=WRAPPER)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,) and env.observation_space.contains(obs)
    obs, *_, info = env.step(np.array([1.0]))
    assert obs[6] == pytest.approx(5 * 20.0 * ra.DT / 6.0)  # r / limit after 5 steps
    assert info["protocol_states"].shape == (5, 4)
    import gymnasium as gym

    with pytest.raises(ValueError, match="PendubotSwingUp-v0"):
        TorqueRate(gym.make("PendubotThrow-v0"))
    with pytest.raises(ValueError, match="max_rate"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), max_rate=-1.0)
    with pytest.raises(ValueError, match="repeat"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), repeat=0)
    with pytest.raises(ValueError, match="module:Class"):
        make_agent_env("PendubotSwingUp-v0", env_wrapper="TorqueRate")
    with pytest.raises(ValueError, match="cannot be imported"):
        make_agent_env("PendubotSwingUp-v0", env_wrapper="pendubot_gym.wrappers:Nope")


CATCH = {
    "pendubot_gym.realaigym.torque_rate:TorqueRate": {
        "max_rate": 30.0,
        "repeat": 5,
        "catch": True,
        "catch_horizon": 1.0,
        "catch_bonus": 20.0,
        "step_price": 1.5,
    }
}
NEAR_TOP = (math.pi / 2 + 0.05, -0.05, 0.3, 0.0)


def test_catch_hands_the_top_to_the_lqr_without_a_torque_jump():
    from pendubot_gym.control.reference import reference_policy
    from pendubot_gym.realaigym.torque_rate import CATCH_TAU

    spec = {k: dict(v, catch_horizon=None) for k, v in CATCH.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    obs, info = env.reset(options={"state": NEAR_TOP})
    lqr = reference_policy(env, swingup="energy_fast").balance
    # Full torque rate asked throughout: the LQR's output overrides it.
    X, U, _, _, info = _episode(env, info, lambda: 1.0)
    U = np.asarray(U)
    assert len(U) == 5000 and info["caught"]
    # The applied torque: the LQR's at each state plus the torque difference at
    # the catch (0 - the LQR's first output), decaying with CATCH_TAU.
    u_lqr = np.array([lqr.torque(x.copy()) for x in X[:-1]])
    t = ra.DT * np.arange(len(U))
    expected = np.clip(u_lqr - u_lqr[0] * np.exp(-t / CATCH_TAU), -6, 6)
    np.testing.assert_allclose(U, expected, atol=1e-5)  # float32 actions
    assert U[0] == 0.0 and np.abs(np.diff(U)).max() < 0.1  # no jump at the catch
    assert np.abs(X[-1] - [math.pi / 2, 0, 0, 0]).max() < 1e-6  # and it holds the top


def test_catch_horizon_ends_the_episode_with_the_bonus_and_prices_what_it_scores():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=CATCH)
    obs, info = env.reset(options={"state": NEAR_TOP})
    x0 = info["state"]
    obs, r, term, trunc, info = env.step(np.array([1.0]))
    X = np.vstack([x0, info["protocol_states"]])
    U = np.asarray(info["protocol_torques"])
    assert term and not trunc and len(U) == 5 + 500  # the step, then 1 s with the LQR
    # The reward recomputed from the trajectory: criteria costs, the applied
    # torque's steps priced at step_price, no time cost once caught, and the bonus.
    dt, tau = ra.DT, U
    cost = (
        np.sum(tau**2) * dt / 20
        + np.sum(np.abs(np.diff(X[:, 0]) * tau)) / 60
        + np.sum(X[:-1, 2] ** 2 + X[:-1, 3] ** 2) * dt / 400
    )
    du = np.diff(np.concatenate([[0.0], U]))
    expected = -K_SECONDS * (math.pi / 5) * cost - 1.5 * np.sum(du**2) + 20.0
    assert r == pytest.approx(expected, rel=1e-6)


def test_catch_is_scored_over_the_protocols_whole_episode_and_errors_are_clear(monkeypatch):
    monkeypatch.setattr(ra.protocol, "HANGING", NEAR_TOP)  # caught at the first step
    out = ra.score_agent(Constant(iter(lambda: 0.0, 1)), {"env_wrapper": CATCH})
    assert len(out["X"]) == 5001  # catch_horizon is for training only: 10 s, not 1 s
    assert out["criteria"]["success"] == 1.0
    import gymnasium as gym

    with pytest.raises(ValueError, match="catch_horizon"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), catch_horizon=1.0)
    with pytest.raises(ValueError, match="catch_bonus"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), catch=True, catch_bonus=-1.0)


def test_residual_catch_leaves_the_balance_to_the_reference(monkeypatch):
    # Started where the reference catches at once, a residual with catch is the
    # reference exactly whatever it asks; without catch, its torque is added.
    monkeypatch.setattr(ra.protocol, "HANGING", NEAR_TOP)
    ref = ra.run_protocol(lambda env: make_policy("reference-fast", env))
    rng = np.random.default_rng(2)
    actions = rng.uniform(-1, 1, 1000)
    caught = ra.score_agent(Constant(iter(actions)), {"residual": True, "env_wrapper": CATCH})
    np.testing.assert_allclose(caught["U"][:-1], ref["U"][:-1], atol=1e-5)  # float32
    free = ra.score_agent(Constant(iter(actions)), {"residual": True, "env_wrapper": WRAPPER})
    assert np.abs(free["U"][:-1, 0] - ref["U"][:-1, 0]).max() > 0.5


def test_height_and_energy_prices_are_the_time_cost_below_the_top():
    # At rest exactly hanging with zero rate the arm stays put: no criterion
    # costs anything, and each 2 ms step costs dt (1 + height_price (1 - h) +
    # energy_price), h = -1 and the energy's gap the whole span.
    spec = {k: dict(v, height_price=3.0, energy_price=4.0) for k, v in CATCH.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    env.reset(options={"state": ra.HANGING})
    _, r, term, trunc, info = env.step(np.array([0.0]))
    assert np.abs(info["protocol_states"][-1] - ra.HANGING).max() < 1e-12
    assert r == pytest.approx(-5 * ra.DT * (1 + 3.0 * 2 + 4.0), rel=1e-9)


def test_basin_price_is_the_top_lqrs_cost_to_go_on_the_arm():
    from pendubot_gym.control.balance import BALANCE_Q, BALANCE_R

    spec = {k: dict(v, basin_price=2.0, height_price=0.0) for k, v in CATCH.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    # Hanging at rest the price is basin_price (the fraction is 1) on top of the time.
    env.reset(options={"state": ra.HANGING})
    _, r, _, _, _ = env.step(np.array([0.0]))
    assert r == pytest.approx(-5 * ra.DT * (1 + 2.0), rel=1e-9)
    # V = e'Pe is the LQR's cost-to-go on the arm's own dynamics: near the top, under
    # u = u_eq - R^-1 b'P e (b the torque's effect, by central differences of the
    # nonlinear model), dV/dt = -(e'Qe + R (u - u_eq)^2) to first order in e.
    w = env
    while not isinstance(w, TorqueRate):
        w = w.env
    params = env.unwrapped.nominal_params
    x_top, u_eq = pb.equilibrium(params, math.pi / 2)
    h = 1e-6
    b = (pb.dynamics(params, x_top, u_eq + h) - pb.dynamics(params, x_top, u_eq - h)) / (2 * h)
    R = float(np.asarray(BALANCE_R).reshape(-1)[0])
    rng = np.random.default_rng(4)
    for _ in range(5):
        e = 1e-4 * rng.normal(size=4)
        u = u_eq - (b @ w._P @ e) / R
        v_dot = 2 * e @ w._P @ pb.dynamics(params, x_top + e, u)
        assert v_dot == pytest.approx(-(e @ BALANCE_Q @ e + R * (u - u_eq) ** 2), rel=1e-3)
    with pytest.raises(ValueError, match="basin_price"):
        TorqueRate(ra.make_protocol_env(), catch=True, basin_price=-1.0)
    with pytest.raises(ValueError, match="basin_price prices the time before a catch"):
        TorqueRate(ra.make_protocol_env(), basin_price=1.0)
    with pytest.raises(ValueError, match="energy_price prices the time before a catch"):
        TorqueRate(ra.make_protocol_env(), energy_price=1.0)


def test_speed_limit_ends_a_whirl_in_training_only(monkeypatch):
    # Full torque rate from hanging spins the frictionless arm up; with a speed
    # limit the episode ends at the first 2 ms step over it, with the penalty.
    spec = {k: dict(v, speed_limit=20.0, speed_penalty=50.0) for k, v in CATCH.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    obs, info = env.reset(options={"state": ra.HANGING})
    X, U, _, total, info = _episode(env, info, lambda: 1.0)
    speed = np.abs(X[:, 2:]).max(axis=1)
    assert speed[-1] > 20.0 and speed[:-1].max() <= 20.0
    assert not info["caught"] and total < -50.0
    # The protocol's scoring drops the limit: it runs its whole 10 s.
    kick = [1.0] * 20 + [-1.0] * 20 + [0.0] * 1000  # up to 6 N m and back: the arm whirls
    out = ra.score_agent(Constant(kick), {"env_wrapper": spec})
    assert len(out["X"]) == 5001 and np.abs(out["X"][:, 2:]).max() > 20.0
    import gymnasium as gym

    with pytest.raises(ValueError, match="speed_limit"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), catch=True, speed_limit=-1.0)
    with pytest.raises(ValueError, match="catch_rule"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), catch=True, catch_rule="windows")
    with pytest.raises(ValueError, match="needs catch=True"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), catch_rule="basin")


def test_basin_catch_takes_the_arm_where_the_windows_do_not():
    # Outside Block & Spong's windows (|e1| = 0.3 rad), inside the LQR's basin:
    # the basin rule catches at the first step and holds the top; the windows'
    # rule leaves the arm to the agent, whose zero rate lets it fall.
    x0 = (math.pi / 2 + 0.3, -0.4, 0.0, 0.0)
    ends = {}
    for rule in ("basin", "switch"):
        spec = {k: dict(v, catch_horizon=None, catch_rule=rule) for k, v in CATCH.items()}
        env = make_agent_env(
            "PendubotSwingUp-v0", dict(ra.ENV_KWARGS, episode_time=3.0), env_wrapper=spec
        )
        obs, info = env.reset(options={"state": x0})
        _, r, term, trunc, info = env.step(np.array([0.0]))
        caught = info["caught"]
        X, *_ = _episode(env, info, lambda: 0.0)
        ends[rule] = (caught, np.abs(X[-1] - [math.pi / 2, 0, 0, 0]).max())
    assert ends["basin"][0] and ends["basin"][1] < 1e-3
    assert not ends["switch"][0] and ends["switch"][1] > 0.5


def test_torque_command_slews_to_the_asked_torque_at_the_rate():
    # command="torque": the agent asks a torque; its torque follows at max_rate.
    spec = {k: dict(v, command="torque", max_rate=50.0) for k, v in WRAPPER.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    env.reset(options={"state": ra.HANGING})
    asks = [0.5] * 10 + [-0.25] * 30  # 3 N m, then -1.5 N m
    U = []
    for a in asks:
        _, _, _, _, info = env.step(np.array([a]))
        U.extend(info["protocol_torques"])
    U = np.asarray(U)
    t = ra.DT * np.arange(1, len(U) + 1)
    ramp_up = np.minimum(50.0 * t, 3.0)  # 60 ms to 3 N m, held to 100 ms
    down = np.maximum(3.0 - 50.0 * (t - 0.1), -1.5)  # then 90 ms down to -1.5 N m
    expected = np.where(t <= 0.1 + 1e-12, ramp_up, down)
    np.testing.assert_allclose(U, expected, atol=1e-5)  # float32 actions
    import gymnasium as gym

    with pytest.raises(ValueError, match="command"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), command="position")


def test_ramp_command_is_piecewise_linear_through_the_asked_torques():
    # command="ramp": each decision's torque runs in equal 2 ms steps to the one asked,
    # reached at the decision's end; a step larger than max_rate * 2 ms is cut to it.
    spec = {k: dict(v, command="ramp", max_rate=50.0, repeat=10) for k, v in WRAPPER.items()}
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, env_wrapper=spec)
    env.reset(options={"state": ra.HANGING})
    asks = [0.1, 0.05, -0.1, 0.5]  # 0.6, 0.3, -0.6 N m; then 3 N m, beyond 50 N m/s
    U = []
    for a in asks:
        _, _, _, _, info = env.step(np.array([a]))
        U.extend(info["protocol_torques"])
    knots_t = np.array([0.0, 0.02, 0.04, 0.06])
    knots_u = np.array([0.0, 0.6, 0.3, -0.6])
    t = ra.DT * np.arange(1, 31)
    np.testing.assert_allclose(U[:30], np.interp(t, knots_t, knots_u), atol=1e-5)
    # The last decision asks 3.6 N m more in 20 ms: 180 N m/s, cut to 50 (0.1 N m a step).
    np.testing.assert_allclose(np.diff(U[29:]), 0.1, atol=1e-5)
    assert U[-1] == pytest.approx(-0.6 + 1.0, abs=1e-5)


def test_residual_scale_bounds_the_residual_torque_on_the_reference():
    # A residual asking the full torque gets residual_scale of it, slewed: the applied
    # torque is the reference's (observed before each 2 ms step) plus the ramp.
    import gymnasium as gym

    spec = {
        k: dict(v, command="torque", max_rate=50.0, repeat=1, residual_scale=0.25)
        for k, v in WRAPPER.items()
    }
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, residual=True, env_wrapper=spec)
    obs, _ = env.reset(options={"state": ra.HANGING})
    t = ra.DT * np.arange(1, 61)
    ramp = np.minimum(50.0 * t, 1.5)  # 30 ms to 0.25 of 6 N m, then held
    for k in range(60):
        u_ref = 6.0 * float(obs[-1])
        obs, _, _, _, info = env.step(np.array([1.0]))
        expected = min(max(u_ref + ramp[k], -6.0), 6.0)
        assert info["protocol_torques"][0] == pytest.approx(expected, abs=1e-4)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="residual_scale"):
            TorqueRate(gym.make("PendubotSwingUp-v0"), residual=True, residual_scale=bad)
    with pytest.raises(ValueError, match="residual_scale"):
        TorqueRate(gym.make("PendubotSwingUp-v0"), residual_scale=0.5)


def test_zero_residual_on_the_tvlqr_base_scores_as_the_tracked_profile():
    # The residual's base "tvlqr": with a zero residual the protocol's episode is the
    # profile_tvlqr policy's own, through the same catch the residual's training uses.
    import gymnasium as gym

    from pendubot_gym.realaigym.profile import profile_tvlqr

    kwargs = {
        "command": "torque", "max_rate": 20.0, "repeat": 5, "catch": True,
        "residual_scale": 0.25, "residual_base": "tvlqr",
    }  # fmt: skip
    spec = {"pendubot_gym.realaigym.torque_rate:TorqueRate": kwargs}
    zero = ra.score_agent(Constant(iter(lambda: 0.0, 1)), {"residual": True, "env_wrapper": spec})
    base = ra.run_protocol(profile_tvlqr)
    np.testing.assert_array_equal(zero["X"], base["X"])
    np.testing.assert_array_equal(zero["U"][:-1], base["U"][:-1])
    assert zero["score"] > 0.682  # the published best
    env = gym.make("PendubotSwingUp-v0")
    with pytest.raises(ValueError, match="residual_base"):
        TorqueRate(env, residual=True, residual_base="ilqr")
    with pytest.raises(ValueError, match="needs residual=True"):
        TorqueRate(env, residual_base="tvlqr")
    with pytest.raises(ValueError, match="catch_rule='switch'"):
        TorqueRate(env, residual=True, catch=True, catch_rule="basin", residual_base="tvlqr")
    with pytest.raises(ValueError, match="differs in"):  # the default env is not the protocol's
        TorqueRate(env, residual=True, residual_base="tvlqr")


def test_an_action_of_other_than_one_finite_number_is_an_error():
    env = make_agent_env("PendubotSwingUp-v0", ra.ENV_KWARGS, False, env_wrapper=WRAPPER)
    env.reset(seed=0)
    for bad in (np.array([0.5, 0.5]), np.zeros(0), np.zeros((1, 2))):
        with pytest.raises(ValueError, match="one number"):
            env.step(bad)
    for bad in (np.array([np.inf]), np.array([-np.inf]), np.array([np.nan])):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
    obs, *_ = env.step(np.array([[0.5]]))  # one number, of any shape, is the action
    assert obs.shape == (7,)
