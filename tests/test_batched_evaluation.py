"""evaluate_policy on a native vector env (issue 28, item 6): the same rows, field for field
and bit for bit, as the one-by-one loop with the same seeds, for the reference controllers
and stable-baselines3 agents; policies and envs without a batch fall back to the loop."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import pendubot_gym
from pendubot_gym import episodes
from pendubot_gym.episodes import (
    MIN_BATCH,
    batch_predictor,
    evaluate_policy,
    native_batch,
    run_batch,
    run_episode,
)
from pendubot_gym.wrappers import (
    CONDITIONS,
    PlantPerturbation,
    ResidualAction,
    SwitchResidual,
    make_agent_env,
    make_condition_env,
)

SWINGUP, THROW = "PendubotSwingUp-v0", "PendubotThrow-v0"


def assert_same_rows(batched, looped):
    """Row by row, every field the same value and type (repr: floats to the last bit,
    NaN equal to NaN, numpy scalars apart from Python numbers)."""
    assert len(batched.episodes) == len(looped.episodes)
    for a, b in zip(batched.episodes, looped.episodes, strict=True):
        assert list(a) == list(b), (a, b)
        assert {k: repr(v) for k, v in a.items()} == {k: repr(v) for k, v in b.items()}, a["seed"]


def both(policy, env, n, seed, num_envs, **kw):
    batched = evaluate_policy(policy, env, n_episodes=n, seed=seed, batch=True, num_envs=num_envs)
    looped = evaluate_policy(policy, env, n_episodes=n, seed=seed, batch=False, **kw)
    assert_same_rows(batched, looped)
    return batched


@pytest.mark.parametrize(
    "condition, kwargs",
    [
        ("nominal", {"episode_time": 6.0}),
        ("randomized", {"episode_time": 3.0, "target": "mid"}),
        ("friction", {"episode_time": 3.0, "target": 1.2, "dt": 0.01}),
        ("noise", {"episode_time": 2.0, "params": "realaigym", "swingup": "energy_fast"}),
    ],
)
def test_the_swingup_reference_in_a_batch_gives_the_loops_rows(condition, kwargs):
    """7 episodes on 3 envs (each env plays two or three, one idles at the end): the
    reference's mode switches, clocks and catch times kept per env."""
    kwargs = dict(kwargs)
    swingup = kwargs.pop("swingup", None)
    env = make_condition_env(SWINGUP, condition, **kwargs)
    assert native_batch(env)[1]["condition"] == condition
    policy = pendubot_gym.reference_policy(env, **({"swingup": swingup} if swingup else {}))
    rows = both(policy, env, 7, seed=11, num_envs=3).episodes
    assert [r["seed"] for r in rows] == list(range(11, 18))
    if condition == "nominal":
        assert all(r["is_success"] for r in rows)  # the episodes were the real thing


class Bang:
    """A large torque, larger the further link 1 is from hanging, for any batch (it
    declares it)."""

    predicts_batch = True

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        return np.clip(0.5 + 8.0 * obs[..., :1], -1.0, 1.0), state


def test_episodes_that_end_early_are_reset_with_the_next_seed():
    """A torque that spins the arm past 200 rad/s: episodes end (diverged) at different
    steps, their envs start the next seeds while the others play on."""
    env = gym.make(SWINGUP, episode_time=3.0, torque_limit=60.0)
    rows = both(Bang(), env, 9, seed=0, num_envs=4).episodes
    assert all(r["diverged"] for r in rows)
    assert len({r["length"] for r in rows}) > 3


@pytest.mark.parametrize(
    "condition, release", [("nominal", "paper"), ("nominal", "agent"), ("randomized", "agent")]
)
def test_the_throw_reference_in_a_batch_gives_the_loops_rows(condition, release):
    """The output zeroing and, with the agent's release, its predicted landing and
    release latch per env; episodes of different lengths (the release ends them)."""
    env = make_condition_env(THROW, condition, release=release)
    assert native_batch(env)[1]["condition"] == condition
    rows = both(pendubot_gym.reference_policy(env), env, 8, seed=4, num_envs=5).episodes
    assert all(np.isfinite(r["landing_x"]) for r in rows)


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("TwoLinkFlip-v0", {"case": "D5", "liftoff_noise": (0.02, 0.2)}),
        ("SpringAcrobotBalance-v0", {"episode_time": 2.0}),
        ("ThreeLinkBalance-v0", {"episode_time": 1.0, "task": "knee_bends"}),
    ],
)
def test_the_chains_references_in_a_batch_give_the_loops_rows(env_id, kwargs):
    """The flip (touchdown errors, None before a touchdown, as tuples) and the pivot
    balances (torques of one and two joints)."""
    env = gym.make(env_id, **kwargs)
    both(pendubot_gym.reference_policy(env), env, 3, seed=1, num_envs=2)


@pytest.mark.parametrize("algo", ["PPO", "SAC"])
@pytest.mark.parametrize("normalized", [False, True], ids=["raw", "normalized"])
def test_an_sb3_agent_in_a_batch_gives_the_loops_rows(algo, normalized):
    """An untrained agent (random weights act as some policy), alone and behind
    VecNormalize statistics (NormalizedAgent): a forward pass per row, so its float32
    actions are the single env's to the bit."""
    sb3 = pytest.importorskip("stable_baselines3")
    from pendubot_gym.agents import NormalizedAgent

    env = gym.make(SWINGUP, episode_time=1.5, dt=0.01)
    model = getattr(sb3, algo)(
        "MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]}
    )
    policy = model
    if normalized:
        policy = NormalizedAgent(
            model, mean=np.full(6, 0.1), var=np.full(6, 2.0), epsilon=1e-8, clip=3.0
        )
    both(policy, env, 5, seed=2, num_envs=3)


class Wiggle:
    """Actions that depend on the whole observation (the reference's action in it too),
    swinging between -1 and 1 (a last entry below -0.5 now and then: a switch that
    closes and latches), for any batch."""

    predicts_batch = True

    def __init__(self, n_actions: int = 1):
        self.n_actions = n_actions

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        phase = obs.sum(axis=-1, keepdims=True) * np.arange(1.0, self.n_actions + 1.0)
        return np.sin(3.0 * phase).astype(np.float32), state


@pytest.mark.parametrize(
    "make",
    [
        lambda: ResidualAction(gym.make(SWINGUP, episode_time=4.0), scale=0.3),
        lambda: ResidualAction(gym.make(SWINGUP, episode_time=4.0), gate="swingup"),
        lambda: SwitchResidual(
            gym.make(SWINGUP, episode_time=4.0, dt=0.01), gate="balance", latch=True, history=3
        ),
        lambda: make_agent_env(
            SWINGUP, {"episode_time": 3.0, "target": "mid"}, True, 0.5, "randomized"
        ),
        lambda: ResidualAction(gym.make(THROW, release="agent")),
        lambda: ResidualAction(gym.make("SpringAcrobotBalance-v0", episode_time=1.0)),
    ],
    ids=["always", "swingup-gate", "switch-latch-history", "randomized", "throw", "spring-arm"],
)
def test_a_residual_in_a_batch_gives_the_loops_rows(make):
    """The residual wrappers' vector forms: the reference's action and memory per env
    (its clock, its supervisor's mode behind the gate), the history and the latch per
    env, under a condition too; 7 episodes on 3 envs."""
    env = make()
    assert native_batch(env) is None and episodes.vector_forms(env)[1]  # a vector form
    rows = both(Wiggle(env.action_space.shape[0]), env, 7, seed=3, num_envs=3).episodes
    assert len({r["return"] for r in rows}) == 7  # seven different episodes


def test_a_latched_switch_and_an_sb3_agent_on_a_residual_batch():
    """The shipped residual agents' setting (SwitchResidual, gate balance, latch,
    history 8): the batch's observations, rewards and latches are each single env's,
    step for step, the switch latching in two envs and not in the two others; and an
    untrained SB3 agent's rows the loop's."""
    sb3 = pytest.importorskip("stable_baselines3")

    def make(episode_time=6.0):
        wrapper = {"gate": "balance", "latch": True, "history": 8}
        return make_agent_env(
            SWINGUP,
            {"episode_time": episode_time, "dt": 0.01},
            residual=True,
            env_wrapper={"pendubot_gym.wrappers:SwitchResidual": wrapper},
        )

    env = make()
    venv, _ = episodes._batch_of(env, Wiggle(2), 4)
    singles = [make() for _ in range(4)]
    obs = venv.reset(seed=0)[0]
    for i, single in enumerate(singles):
        assert np.array_equal(single.reset(seed=i)[0], obs[i])
    actions = np.array([[0.3, -0.9], [-0.2, -0.9], [0.3, 0.9], [-0.2, 0.9]])
    for _ in range(500):
        obs, rewards, terminated, truncated, info = venv.step(actions)
        assert not (terminated.any() or truncated.any())
        for i, single in enumerate(singles):
            o, r, _, _, inf = single.step(actions[i])
            assert np.array_equal(o, obs[i]) and r == rewards[i]
            assert inf["latched"] == info["latched"][i]
    assert info["latched"].tolist() == [True, True, False, False]
    env = make(episode_time=1.5)
    model = sb3.PPO("MlpPolicy", env, seed=0, device="cpu", policy_kwargs={"net_arch": [16, 16]})
    both(model, env, 5, seed=2, num_envs=3)


def test_a_policy_without_a_batch_or_an_env_without_one_runs_the_loop():
    class OneAtATime:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            assert np.ndim(observation) == 1
            return np.zeros(1, dtype=np.float32), state

    env = gym.make(SWINGUP, episode_time=0.2)
    assert batch_predictor(OneAtATime()) is None
    default = evaluate_policy(OneAtATime(), env, n_episodes=MIN_BATCH)
    looped = evaluate_policy(OneAtATime(), env, n_episodes=MIN_BATCH, batch=False)
    assert_same_rows(default, looped)
    with pytest.raises(ValueError, match="OneAtATime does not predict a batch"):
        evaluate_policy(OneAtATime(), env, n_episodes=3, batch=True)
    # A wrapper a batch does not model (Gymnasium's TimeLimit, a residual over one),
    # or rendering.
    for other in (
        ResidualAction(gym.wrappers.RecordEpisodeStatistics(gym.make(SWINGUP, episode_time=0.5))),
        gym.make(SWINGUP, episode_time=0.5, max_episode_steps=30),
        gym.make(SWINGUP, episode_time=0.5, render_mode="rgb_array"),
    ):
        assert native_batch(other) is None
        with pytest.raises(ValueError, match="no native vector env"):
            evaluate_policy(Bang(), other, n_episodes=2, batch=True)


def test_the_default_batches_from_min_batch_episodes(monkeypatch):
    def no_loop(*args, **kwargs):
        raise AssertionError("played one by one")

    monkeypatch.setattr(episodes, "run_episode", no_loop)
    env = gym.make(SWINGUP, episode_time=0.2)
    assert len(evaluate_policy(Bang(), env, n_episodes=MIN_BATCH).episodes) == MIN_BATCH
    with pytest.raises(AssertionError, match="one by one"):
        evaluate_policy(Bang(), env, n_episodes=MIN_BATCH - 1)


def test_every_condition_maps_to_its_batch():
    for condition in CONDITIONS:
        found = native_batch(make_condition_env(SWINGUP, condition, episode_time=1.0))
        assert found is not None and found[1]["condition"] == condition
    # A condition's wrapper built by hand, or a condition's env wrapped again, is
    # no condition the batch knows.
    assert native_batch(PlantPerturbation(gym.make(SWINGUP), mass=1.2)) is None
    assert native_batch(gym.wrappers.ClipAction(make_condition_env(SWINGUP, "delay"))) is None


def test_run_batch_needs_disabled_autoreset_and_plays_each_seed_once():
    venv = gym.make_vec(SWINGUP, num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="DISABLED"):
        next(run_batch(Bang().predict, venv, [0, 1]))
    venv = gym.make_vec(
        SWINGUP,
        num_envs=4,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.DISABLED,
        episode_time=0.2,
    )
    done = [k for k, _ in run_batch(Bang().predict, venv, [5, 6])]  # fewer seeds than envs
    assert sorted(done) == [0, 1]


def test_bad_batch_arguments_are_value_errors():
    env = gym.make(SWINGUP, episode_time=0.1)
    with pytest.raises(ValueError, match="num_envs"):
        evaluate_policy(Bang(), env, n_episodes=2, num_envs=0)
    with pytest.raises(ValueError, match="batch"):
        evaluate_policy(Bang(), env, n_episodes=2, batch="yes")


def test_run_episode_renders_every_kth_frame_and_the_last():
    pytest.importorskip("pygame")
    env = gym.make(SWINGUP, episode_time=0.07, render_mode="rgb_array")  # 14 steps
    policy = pendubot_gym.reference_policy(env)
    every = run_episode(policy, env, seed=1, render=True)["frames"]
    some = run_episode(policy, env, seed=1, render=True, render_every=4)["frames"]
    assert len(every) == 15 and len(some) == 5  # frames 0, 4, 8, 12 and 14
    for got, want in zip(some, [*every[::4], every[-1]], strict=True):
        assert np.array_equal(got, want)
    with pytest.raises(ValueError, match="render_every"):
        run_episode(policy, env, render=True, render_every=0)


@pytest.mark.parametrize(
    "env_id, kwargs",
    [(SWINGUP, {"episode_time": 0.3}), (THROW, {"episode_time": 0.5})],
    ids=["whole-episode", "ends-early"],
)
def test_a_gifs_episode_is_the_evaluations_first(tmp_path, env_id, kwargs):
    """The demo plays a GIF's episode once: rendered as record_gif renders it (the same
    bytes; an episode shorter than episode_time rendered again at its length), its row
    the evaluation's."""
    pytest.importorskip("pygame")
    pytest.importorskip("PIL")
    from pendubot_gym import evaluate

    env = gym.make(env_id, **kwargs)
    policy = evaluate.make_policy("reference", env, 0)
    ep, write = evaluate.first_episode_gif(
        env_id, kwargs, "reference", policy, 7, tmp_path / "a.gif"
    )
    whole = ep["length"] == round(kwargs["episode_time"] / env.unwrapped.dt)
    assert whole == (env_id == SWINGUP)  # the throw ends at the release
    assert write() == tmp_path / "a.gif"
    want = evaluate.record_gif(env_id, kwargs, "reference", tmp_path / "b.gif", seed=7)
    assert (tmp_path / "a.gif").read_bytes() == want.read_bytes()
    row = episodes.episode_row(7, ep, env.unwrapped.episode_metrics)
    (looped,) = evaluate_policy(policy, env, n_episodes=1, seed=7, batch=False).episodes
    assert repr(row) == repr(looped)
