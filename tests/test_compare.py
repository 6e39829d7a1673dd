"""The comparison suite: shipped agents beside the reference on every condition."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from pendubot_gym.compare import compare, write_results  # noqa: E402
from train.config import load_config  # noqa: E402
from train.run import Run  # noqa: E402
from train.ship import ship  # noqa: E402

KW = {"dt": 0.01, "episode_time": 2.0}


def _train(tmp_path, name, residual, steps=64):
    over = dict(
        n_timesteps=steps,
        learning_starts=32,
        batch_size=16,
        buffer_size=500,
        eval_freq=10**9,
        checkpoint_freq=10**9,
        eval_episodes=1,
        env_kwargs=KW,
        policy_kwargs={"net_arch": [8]},
    )
    run_dir = tmp_path / "runs" / name
    Run(
        run_dir,
        "PendubotSwingUp-v0",
        "sac",
        residual=residual,
        config=load_config("PendubotSwingUp-v0", "sac", overrides=over),
    ).train(progress=False)
    return ship(run_dir, name, "final", tmp_path / "models")


def test_compare_writes_tables_and_a_zero_residual_matches_the_reference(tmp_path):
    _train(tmp_path, "scratch", residual=False)
    # A residual agent straight from its zero initialisation (0 training steps).
    paths = _train(tmp_path, "residual", residual=True, steps=0)
    meta = json.loads(paths[1].read_text())
    assert meta["algo"] == "sac" and meta["residual"] and meta["env_kwargs"] == KW
    result = compare(
        "PendubotSwingUp-v0",
        n_episodes=2,
        models_dir=tmp_path / "models",
        conditions=("nominal", "delay", "friction"),
    )
    policies = {(r["policy"], r["condition"]) for r in result["rows"]}
    assert policies == {
        (p, c)
        for p in ("reference", "scratch", "residual")
        for c in ("nominal", "delay", "friction")
    }
    assert result["env_kwargs"] == KW
    rows = {(r["policy"], r["condition"]): r for r in result["rows"]}
    for c in ("nominal", "delay", "friction"):  # the untrained residual is the reference
        assert rows["residual", c]["return_mean"] == rows["reference", c]["return_mean"]
        assert rows["residual", c]["success_rate"] == rows["reference", c]["success_rate"]
    written = write_results(result, tmp_path / "out")
    text = (tmp_path / "out" / "RESULTS.md").read_text()
    assert "## PendubotSwingUp-v0" in text and "| nominal | reference |" in text
    assert json.loads((tmp_path / "out" / "results.json").read_text())["PendubotSwingUp-v0"]
    assert any(str(p).endswith(".png") for p in written)


def test_compare_without_agents_reports_the_reference(tmp_path):
    result = compare(
        "TwoLinkFlip-v0",
        n_episodes=1,
        models_dir=tmp_path,
        conditions=("nominal", "friction", "mass+20"),
    )
    assert [r["condition"] for r in result["rows"]] == ["nominal", "mass+20"]  # no friction model
    assert all(r["policy"] == "reference" for r in result["rows"])
    assert result["rows"][0]["success_rate"] == 1.0


def test_a_normalised_run_ships_its_statistics_and_acts_on_raw_observations(tmp_path):
    """A PPO run behind VecNormalize: the shipped agent (load_agent) on a raw observation
    acts as stable-baselines3's own VecNormalize.normalize_obs + predict does."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from pendubot_gym.agents import NormalizedAgent, load_agent

    over = dict(
        n_timesteps=256,
        n_envs=2,
        n_steps=64,
        batch_size=32,
        n_epochs=1,
        normalize=True,
        eval_freq=128,
        checkpoint_freq=10**9,
        eval_episodes=1,
        env_kwargs=KW,
        policy_kwargs={"net_arch": [8]},
    )
    run_dir = tmp_path / "run"
    Run(
        run_dir,
        "PendubotSwingUp-v0",
        "ppo",
        config=load_config("PendubotSwingUp-v0", "ppo", overrides=over),
    ).train(progress=False)
    for name in ("best", "final"):
        assert (run_dir / f"{name}_vecnormalize.pkl").exists()
        ship(run_dir, "scratch", name, tmp_path / "models", replace=name == "final")
        agent, meta = load_agent(tmp_path / "models", "PendubotSwingUp-v0", "scratch")
        assert isinstance(agent, NormalizedAgent) and meta["observation_normalization"]
        venv = VecNormalize.load(
            str(run_dir / f"{name}_vecnormalize.pkl"),
            DummyVecEnv([lambda: gym.make("PendubotSwingUp-v0", **KW)]),
        )
        model = PPO.load(str(run_dir / f"{name}_model.zip"), device="cpu")
        env = gym.make("PendubotSwingUp-v0", **KW)
        obs, _ = env.reset(seed=3)
        for _ in range(20):
            a, _ = agent.predict(obs, deterministic=True)
            b, _ = model.predict(venv.normalize_obs(obs[None])[0], deterministic=True)
            np.testing.assert_array_equal(a, b)
            obs, *_ = env.step(a)
    # A normalised run without the statistics of the model asked for is an error.
    (run_dir / "best_vecnormalize.pkl").unlink()
    with pytest.raises(ValueError, match="best_vecnormalize.pkl"):
        ship(run_dir, "scratch", "best", tmp_path / "models", replace=True)
    # Nor is an agent shipped already replaced by mistake.
    with pytest.raises(ValueError, match="shipped already: give --replace"):
        ship(run_dir, "scratch", "final", tmp_path / "models")


def test_a_gated_residual_ships_its_gate_and_is_evaluated_through_it(tmp_path):
    from pendubot_gym.agents import shipped_agent_env
    from pendubot_gym.wrappers import ResidualAction

    over = dict(
        n_timesteps=0,
        eval_freq=10**9,
        checkpoint_freq=10**9,
        eval_episodes=1,
        env_kwargs=KW,
        residual_gate="swingup",
        policy_kwargs={"net_arch": [8]},
    )
    run_dir = tmp_path / "run"
    Run(
        run_dir,
        "PendubotSwingUp-v0",
        "sac",
        residual=True,
        config=load_config("PendubotSwingUp-v0", "sac", overrides=over, residual=True),
    ).train(progress=False)
    meta = json.loads(ship(run_dir, "residual", "final", tmp_path / "models")[1].read_text())
    assert meta["residual_gate"] == "swingup"
    env = shipped_agent_env("PendubotSwingUp-v0", meta, "delay")
    assert isinstance(env, ResidualAction) and env.gate == "swingup"
    models = tmp_path / "models"
    result = compare("PendubotSwingUp-v0", 1, models_dir=models, conditions=["nominal"])
    write_results(result, tmp_path / "out")
    text = (tmp_path / "out" / "RESULTS.md").read_text()
    assert f"residual (scale {meta['residual_scale']}, gate swingup)" in text


def test_a_kept_checkpoint_ships_with_its_step(tmp_path):
    import shutil

    from pendubot_gym.agents import load_agent

    _train(tmp_path, "scratch", residual=False)
    run_dir = tmp_path / "runs" / "scratch"
    kept = tmp_path / "kept_128.zip"
    shutil.copyfile(run_dir / "checkpoint" / "model.zip", kept)
    zip_path, json_path = ship(run_dir, "scratch", str(kept), tmp_path / "m2", steps=128)
    meta = json.loads(json_path.read_text())
    assert meta["model"] == kept.name and meta["model_timesteps"] == 128
    assert zip_path.read_bytes() == kept.read_bytes()
    agent, _ = load_agent(tmp_path / "m2", "PendubotSwingUp-v0", "scratch")
    assert agent is not None
    with pytest.raises(ValueError, match="--steps"):
        ship(run_dir, "scratch", str(kept), tmp_path / "m3")
