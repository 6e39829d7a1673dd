"""Encoders, friction, dead time and torque noise in PendubotSwingUp-v0."""

import math

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym  # noqa: F401
from pendubot_gym.envs.hardware import EncoderSensor, TorqueActuator
from pendubot_gym.models import pendubot as pb

ID = "PendubotSwingUp-v0"
STEP = 2 * math.pi / 1024


def angles(obs):
    return np.array([math.atan2(obs[1], obs[0]), math.atan2(obs[3], obs[2])])


def swing(env, n=400, seed=0, action=0.0):
    """A smooth free swing from link 1 horizontal: observations and true states."""
    obs, info = env.reset(seed=seed, options={"state": [0.0, 0.3, 0.0, 0.0]})
    O, X = [obs], [info["state"]]
    for _ in range(n):
        obs, _, _, _, info = env.step(np.array([action], dtype=np.float32))
        O.append(obs)
        X.append(info["state"])
    return np.array(O, dtype=np.float64), np.array(X)


def test_encoder_quantises_to_1024_counts_per_revolution():
    O, X = swing(gym.make(ID, sensor="encoder"))
    q_meas = np.array([angles(o) for o in O])
    err = pb.wrap_angle(q_meas - X[:, :2])
    assert np.abs(err).max() <= STEP / 2 + 1e-6  # float32 observation rounding
    counts = q_meas / STEP
    assert np.abs(counts - np.round(counts)).max() < 1e-3
    assert np.abs(err).max() > STEP / 4  # it does quantise


def test_encoder_velocity_is_the_three_sample_difference_of_the_counts():
    # The mean of the last three finite differences is (q[k] - q[k-3]) / (3 dt): from the
    # true angles it is within STEP / (3 dt) of the same difference of the quantised ones.
    env = gym.make(ID, sensor="encoder")
    dt = env.unwrapped.dt
    O, X = swing(env)
    dq_est = O[3:, 4:]
    dq_true_diff = (X[3:, :2] - X[:-3, :2]) / (3 * dt)
    assert np.abs(dq_est - dq_true_diff).max() <= STEP / (3 * dt) + 1e-4
    # ...and close to the true velocity 1.5 steps earlier (the estimate's lag) on this
    # smooth swing: the quantisation noise of a difference of two readings over 3 dt has
    # an RMS of STEP / sqrt(6) / (3 dt) = 0.17 rad/s.
    lagged = 0.5 * (X[1:-2, 2:] + X[2:-1, 2:])
    rms = np.sqrt(np.mean((dq_est - lagged) ** 2))
    assert 0.05 < rms < 0.3
    # The true state is unaffected by the sensor.
    _, X_ideal = swing(gym.make(ID))
    np.testing.assert_array_equal(X, X_ideal)


def test_encoder_reset_reads_once_and_assumes_rest():
    s = EncoderSensor(0.005)
    q, dq = s.reset(np.array([0.001, -0.002, 5.0, 5.0]))
    np.testing.assert_allclose(q, [0.0, 0.0])
    np.testing.assert_array_equal(dq, [0.0, 0.0])
    _, dq = s.measure(np.array([3 * STEP, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(dq, [3 * STEP / 0.005 / 3, 0.0])


def test_friction_dissipates_energy_without_torque():
    p_fric = {"b1": 0.002, "b2": 0.001, "fc1": 0.02, "fc2": 0.005}
    _, X = swing(gym.make(ID, params=p_fric), n=1000)
    E = pb.total_energy(pb.PendubotParams.preset("block_spong").replace(**p_fric), X)
    assert np.all(np.diff(E) <= 1e-9)
    assert E[0] - E[-1] > 0.05 * (
        E[0] - pb.total_energy(gym.make(ID).unwrapped.params, [-np.pi / 2, 0, 0, 0])
    )
    _, X0 = swing(gym.make(ID), n=1000)
    E0 = pb.total_energy(gym.make(ID).unwrapped.params, X0)
    assert np.ptp(E0) < 1e-6


@pytest.mark.parametrize("k", [1, 3])
def test_dead_time_shifts_the_torque_by_k_steps(k):
    env = gym.make(ID, torque_delay=k)
    env.reset(seed=0)
    commands = np.linspace(-1, 1, 20)
    applied = []
    for a in commands:
        *_, info = env.step(np.array([a], dtype=np.float32))
        applied.append(info["torque"])
        assert info["torque_command"] == pytest.approx(a * 10.0, rel=1e-6)
    applied = np.array(applied)
    np.testing.assert_array_equal(applied[:k], 0.0)
    np.testing.assert_allclose(applied[k:], 10.0 * commands[:-k].astype(np.float32), rtol=1e-6)
    # The trajectory equals an undelayed run fed the shifted commands.
    env2 = gym.make(ID)
    env2.reset(seed=0)
    for a in np.concatenate([np.zeros(k), commands[:-k]]):
        *_, info2 = env2.step(np.array([a], dtype=np.float32))
    np.testing.assert_array_equal(info["state"], info2["state"])


def test_torque_noise_is_seeded_and_has_its_std():
    def run(seed):
        env = gym.make(ID, torque_noise=0.5)
        env.reset(seed=seed)
        return np.array([env.step(np.zeros(1, dtype=np.float32))[4]["torque"] for _ in range(4000)])

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a) == pytest.approx(0.5, rel=0.05) and abs(np.mean(a)) < 0.05


def test_bad_hardware_kwargs():
    with pytest.raises(ValueError, match="sensor"):
        gym.make(ID, sensor="camera")
    with pytest.raises(ValueError, match="torque_delay"):
        gym.make(ID, torque_delay=-1)
    with pytest.raises(ValueError, match="torque_noise"):
        gym.make(ID, torque_noise=math.nan)
    with pytest.raises(ValueError, match="torque_delay"):
        TorqueActuator(1.0, delay_steps=1.5)


def test_hardware_is_off_by_default_and_env_checker_passes_with_it():
    import warnings

    from gymnasium.utils.env_checker import check_env

    base = gym.make(ID).unwrapped
    assert base.sensor.name == "ideal" and base.actuator.delay_steps == 0
    assert base.actuator.noise_std == 0.0
    env = gym.make(ID, sensor="encoder", torque_delay=2, torque_noise=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def _from_the_top(policy, env, seed):
    """``run_episode`` from rest within 0.02 rad of the top (angles drawn from ``seed``)."""
    from pendubot_gym.episodes import run_episode

    rng = np.random.default_rng(seed)
    x0 = [math.pi / 2 + rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.0, 0.0]
    return run_episode(policy, env, seed=seed, options={"state": x0})


@pytest.mark.parametrize("fc2, holds", [(0.01, True), (0.03, False)])
def test_the_elbows_coulomb_friction_costs_the_top_lqr_the_top(fc2, holds):
    # README, "Friction at the passive elbow": from rest within 0.02 rad of the top
    # the paper's LQR holds it with 0.01 V of Coulomb friction at the elbow and
    # loses it with 0.03 V (0.3 % of the limit): the elbow sticks and slips, and the
    # arm cycles about the top or rests outside the success region.
    from pendubot_gym.control.reference import reference_policy

    env = gym.make(ID, params={"fc2": fc2}, dt=0.01, episode_time=4.0)
    results = [_from_the_top(reference_policy(env), env, seed)["is_success"] for seed in range(3)]
    assert results == [holds] * 3


@pytest.mark.parametrize("fc2", [0.03, 0.3])
def test_stiction_balance_holds_the_top_where_the_lqr_loses_it(fc2):
    # The same starts and elbow friction under which the LQR above loses the top:
    # balancing the arm as one body while the elbow sticks holds it, and it comes
    # to rest with the links' mass moment over the pivot (no gravity torque at the
    # shoulder) and the elbow held by its friction (|G2| <= fc2).
    from pendubot_gym.control.balance import StictionBalance

    env = gym.make(ID, params={"fc2": fc2}, dt=0.01, episode_time=4.0)
    base = env.unwrapped
    for seed in range(3):
        ep = _from_the_top(StictionBalance(base.params, base.dt, 10.0), env, seed)
        info, x = ep["info"], ep["info"]["state"]
        G = pb.gravity_vector(base.params, x[:2])
        assert info["is_success"], seed
        assert abs(G[0]) < 1e-3 * base.params.theta4 * base.params.g
        assert abs(G[1]) <= fc2 and np.all(np.abs(x[2:]) < 1e-3)


def test_stiction_balance_error_is_the_designed_second_order_response():
    # With the elbow held fast (its friction far above any torque here) the arm is
    # one body, and the mass moment's angle error follows e'' + kd e' + kp e = 0:
    # compared with the closed form (1 ms control steps, so the zero-order hold
    # costs about kd dt / 2 of the response; measured 0.24 % of e0).
    from pendubot_gym.control.balance import StictionBalance

    kp, kd = 50.0, 10.0
    env = gym.make(ID, params={"fc2": 20.0}, dt=0.001, substeps=1, episode_time=1.5)
    base = env.unwrapped
    obs, info = env.reset(options={"state": [math.pi / 2 + 0.05, 0.15, 0.0, 0.0]})
    policy = StictionBalance(base.params, base.dt, 10.0, kp=kp, kd=kd)
    e0 = policy.mass_direction(info["state"])[0] - math.pi / 2
    wd, zw = math.sqrt(kp - kd**2 / 4), kd / 2
    state, errors, done = None, [], False
    while not done:
        a, state = policy.predict(obs, state=state, episode_start=np.array([state is None]))
        obs, _, terminated, truncated, info = env.step(a)
        t = info["time"]
        exact = e0 * math.exp(-zw * t) * (math.cos(wd * t) + zw / wd * math.sin(wd * t))
        errors.append(policy.mass_direction(info["state"])[0] - math.pi / 2 - exact)
        # the elbow stays put (it drifts by 4e-7 rad over the 1.5 s: the impulse
        # corrects the angles to second order in the step)
        assert abs(info["state"][1] - 0.15) < 1e-6
        done = terminated or truncated
    assert np.max(np.abs(errors)) < 0.01 * abs(e0)
