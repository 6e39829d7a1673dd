"""The reference policy of PendubotSwingUp-v0: success over seeded episodes, and its contract."""

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym
from pendubot_gym import evaluate_policy, reference_policy
from pendubot_gym.episodes import run_episode

ID = "PendubotSwingUp-v0"


@pytest.mark.slow
@pytest.mark.parametrize("target", ["top", "mid"])
def test_reference_swings_up_and_balances_in_95_of_100_episodes(target):
    env = gym.make(ID, target=target)
    result = evaluate_policy(reference_policy(env), env, n_episodes=100, seed=0)
    rows = result.episodes
    assert result.success_rate >= 0.95, result.summary()
    for r in rows:
        assert r["max_abs_torque"] <= env.unwrapped.torque_limit + 1e-9
        if r["is_success"]:
            assert r["swingup_time"] <= 8.0


@pytest.mark.slow
@pytest.mark.parametrize("target", [0.3, 1.2, 2.6, -0.6, -2.0])
def test_reference_reaches_other_points_of_the_manifold(target):
    env = gym.make(ID, target=target)
    result = evaluate_policy(reference_policy(env), env, n_episodes=40, seed=100)
    assert result.success_rate >= 0.95, result.summary()


def test_paper_mid_recipe_from_exact_hanging_and_with_noise():
    # The printed recipe (PFL trajectory, Kp = 32, Kd = 4.85, Figure 6 gains) catches from
    # the exact hanging state with a latched switch, but it is fragile under the env's
    # start noise with the printed memoryless rule; the reference fixes the energy after
    # the trajectory and balances every episode.
    env = gym.make(ID, target="mid")
    latched = reference_policy(env, swingup="pfl_mid", exit_windows=(np.inf, np.inf))
    np.testing.assert_array_equal(latched.balance.K, [15.31, 22.86, 1.76, 3.38])
    ep = run_episode(latched, env, options={"state": [-np.pi / 2, 0, 0, 0]})
    assert ep["is_success"]
    printed = reference_policy(env, swingup="pfl_mid", exit_windows=None)
    assert evaluate_policy(printed, env, n_episodes=20).success_rate <= 0.25
    assert evaluate_policy(reference_policy(env), env, n_episodes=20).success_rate == 1.0


@pytest.mark.parametrize("target", [0.0, 0.1, -0.15, np.pi, -np.pi + 0.1, 3.0])
def test_no_reference_near_the_uncontrollable_poses(target):
    env = gym.make(ID, target=target)
    with pytest.raises(ValueError, match="controllability"):
        reference_policy(env)


def test_plain_predict_loop_keeps_the_controller_clock():
    # `action, _ = policy.predict(obs)` without passing the state back (mid needs its clock).
    env = gym.make(ID, target="mid")
    pol = reference_policy(env)
    for seed in (0, 1):
        obs, info = env.reset(seed=seed)
        pol.reset()
        done = False
        while not done:
            action, _ = pol.predict(obs)
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        assert info["is_success"]


def test_reference_from_a_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # Worker processes import the package through the "module:id" form.
    venv = make_vec_env(
        f"pendubot_gym:{ID}",
        n_envs=2,
        seed=0,
        env_kwargs={"target": "mid"},
        vec_env_cls=SubprocVecEnv,
    )
    try:
        pol = reference_policy(venv)
        assert pol.balance.x_eq[0] == pytest.approx(-np.pi / 2) and pol.dt == 0.005
    finally:
        venv.close()


def test_reference_policy_is_built_from_the_nominal_model():
    env = gym.make(ID, params="realaigym", target="mid")
    pol = reference_policy(env)
    assert pol.torque_limit == 6.0 and pol.dt == env.unwrapped.dt
    np.testing.assert_allclose(pol.balance.x_eq, [-np.pi / 2, -np.pi, 0, 0])


def test_predict_contract_single_and_batch():
    env = gym.make(ID)
    pol = reference_policy(env)
    obs, _ = env.reset(seed=0)
    a, state = pol.predict(obs)
    assert a.shape == (1,) and a.dtype == np.float32 and -1 <= a[0] <= 1
    batch = np.stack([obs, obs, obs])
    a3, s3 = pol.predict(batch, state=None, episode_start=np.ones(3, bool))
    assert a3.shape == (3, 1) and s3.shape[0] == 3
    np.testing.assert_array_equal(a3[:, 0], a[0])
    with pytest.raises(ValueError, match="finite"):
        pol.predict(np.full(6, np.nan, dtype=np.float32))


def test_episode_start_resets_the_controller_memory():
    env = gym.make(ID, target="mid")
    pol = reference_policy(env)
    obs, _ = env.reset(seed=0)
    _, s = pol.predict(obs)
    for _ in range(10):
        _, s = pol.predict(obs, state=s, episode_start=np.array([False]))
    assert s[0, 0] == pytest.approx(11 * env.unwrapped.dt)
    _, s = pol.predict(obs, state=s, episode_start=np.array([True]))
    assert s[0, 0] == pytest.approx(env.unwrapped.dt)


def test_stable_baselines3_evaluate_policy_runs_the_reference():
    import stable_baselines3 as sb3  # the test suite installs the train extra
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy as sb3_evaluate

    venv = make_vec_env(ID, n_envs=2, seed=0, env_kwargs={"target": "top"})
    pol = reference_policy(venv.envs[0])
    mean, std = sb3_evaluate(pol, venv, n_eval_episodes=4, deterministic=True)
    ours = evaluate_policy(pol, ID, n_episodes=4, env_kwargs={"target": "top"})
    # Balancing earns about +1 per step: a swung-up episode returns well above 1000.
    assert mean > 1000 and ours.summary()["return"]["mean"] > 1000
    assert sb3.__version__


def test_reference_is_deterministic():
    env = gym.make(ID)
    pol = reference_policy(env)
    a = run_episode(pol, env, seed=5)["torques"]
    b = run_episode(pol, env, seed=5)["torques"]
    assert a.tobytes() == b.tobytes()


def test_unknown_env_has_no_reference():
    with pytest.raises(ValueError, match="no reference policy"):
        reference_policy(gym.make("Acrobot-v1"))
    assert "PendubotSwingUp-v0" in pendubot_gym.ENV_IDS
