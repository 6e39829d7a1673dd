"""``python -m train``: smoke runs of every algorithm on every env (they save, load and
evaluate), residual runs, configuration errors, and resume after an interruption."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from train.config import load_config  # noqa: E402
from train.run import Run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHORT = {
    "PendubotSwingUp-v0": {"dt": 0.01, "episode_time": 1.0},
    "PendubotThrow-v0": {"release": "agent", "episode_time": 0.3},
    "SpringAcrobotBalance-v0": {"episode_time": 1.0},
    "ThreeLinkBalance-v0": {"episode_time": 0.5},
    "TwoLinkFlip-v0": {"episode_time": 1.0},
}
TINY = {
    "sac": {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000},
    "td3": {"learning_starts": 64, "batch_size": 32, "buffer_size": 1000},
    "ppo": {"n_steps": 64, "batch_size": 32, "n_envs": 2, "n_epochs": 1},
}


def tiny_config(env_id, algo, **extra):
    over = dict(TINY[algo], n_timesteps=192, eval_freq=10**9, checkpoint_freq=10**9)
    over.update(eval_episodes=1, env_kwargs=SHORT[env_id], policy_kwargs={"net_arch": [16]})
    over.update(extra)
    return load_config(env_id, algo, overrides=over)


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
@pytest.mark.parametrize("env_id", list(SHORT))
def test_smoke_run_saves_loads_and_evaluates(tmp_path, env_id, algo):
    from train.config import algorithm_class

    run = Run(tmp_path, env_id, algo, config=tiny_config(env_id, algo))
    summary = run.train(progress=False)
    assert summary["num_timesteps"] >= 192 and not summary["stopped"]
    for name in ("config.yml", "final_model.zip", "best_model.zip", "summary.json"):
        assert (tmp_path / name).exists(), name
    assert (tmp_path / "checkpoint" / "state.json").exists()
    assert list((tmp_path / "monitor").glob("*.monitor.csv"))
    assert list((tmp_path / "tb").iterdir())
    model = algorithm_class(algo).load(str(tmp_path / "final_model.zip"))
    import gymnasium as gym

    env = gym.make(env_id, **SHORT[env_id])
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    assert not list(tmp_path.rglob("*.tmp"))  # atomic writes leave nothing behind
    if algo == "sac" and env_id == "PendubotSwingUp-v0":  # a new run never overwrites one
        with pytest.raises(ValueError, match="holds a run already"):
            Run(tmp_path, env_id, algo, config=tiny_config(env_id, algo)).train(progress=False)


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_residual_run_starts_as_the_reference(tmp_path, algo):
    run = Run(
        tmp_path,
        "TwoLinkFlip-v0",
        algo,
        residual=True,
        config=tiny_config("TwoLinkFlip-v0", algo, n_timesteps=64),
    )
    run.train(progress=False)
    evals = json.loads((tmp_path / "evaluations.json").read_text())
    assert evals[-1]["num_timesteps"] >= 64
    # The first evaluation, before any step, is the reference's on the same seeds.
    import gymnasium as gym

    import pendubot_gym
    from pendubot_gym.episodes import evaluate_policy
    from train.eval_records import EVAL_SEED

    env = gym.make("TwoLinkFlip-v0", **SHORT["TwoLinkFlip-v0"])
    ref = evaluate_policy(pendubot_gym.reference_policy(env), env, n_episodes=1, seed=EVAL_SEED)
    assert evals[0]["num_timesteps"] == 0
    assert evals[0]["return_mean"] == ref.summary()["return"]["mean"]


def test_untrained_residual_sac_explores_near_the_reference(tmp_path):
    # Its actions' mean is 0 and their spread that of log_std_init (stable-baselines3
    # applies log_std_init only with gSDE; unset, a std near 1, the whole range).
    pk = {"net_arch": [16], "log_std_init": -2.0}
    c = tiny_config("TwoLinkFlip-v0", "sac", policy_kwargs=pk)
    model = Run(tmp_path, "TwoLinkFlip-v0", "sac", residual=True, config=c).build(False)
    env = model.get_env()
    obs = env.reset()
    draws = np.array([model.predict(obs, deterministic=False)[0] for _ in range(4000)])
    z = np.random.default_rng(0).normal(0.0, math.exp(-2.0), 200_000)
    assert abs(draws.mean()) < 0.01
    assert draws.std() == pytest.approx(np.tanh(z).std(), rel=0.05)  # about 0.135


def test_eval_conditions_evaluate_each_condition_on_the_same_seeds(tmp_path):
    """eval_conditions: the step-0 evaluation of a residual run is the reference's on
    each condition (computed apart), and the row's figures are their means."""
    import pendubot_gym
    from pendubot_gym.episodes import evaluate_policy
    from pendubot_gym.wrappers.model_error import make_condition_env
    from train.eval_records import EVAL_SEED

    config = tiny_config("PendubotSwingUp-v0", "ppo", eval_episodes=2)
    config["eval_conditions"] = ["nominal", "delay"]
    Run(tmp_path, "PendubotSwingUp-v0", "ppo", residual=True, config=config).train(progress=False)
    first = json.loads((tmp_path / "evaluations.json").read_text())[0]
    assert set(first["conditions"]) == {"nominal", "delay"}
    for name, row in first["conditions"].items():
        env = make_condition_env("PendubotSwingUp-v0", name, **SHORT["PendubotSwingUp-v0"])
        ref = evaluate_policy(pendubot_gym.reference_policy(env), env, n_episodes=2, seed=EVAL_SEED)
        assert row["return_mean"] == ref.summary()["return"]["mean"]
    returns = [r["return_mean"] for r in first["conditions"].values()]
    assert first["return_mean"] == pytest.approx(np.mean(returns))
    assert returns[0] != returns[1]
    with pytest.raises(ValueError, match="eval_conditions"):
        config["eval_conditions"] = "nominal"
        Run(tmp_path / "bad", "PendubotSwingUp-v0", "ppo", config=config).train(progress=False)


def test_residual_warmup_keeps_the_agent_the_reference_while_the_critic_learns(tmp_path):
    """residual_warmup: the actor's output stays zero for the first steps, so the
    evaluations within it (and a model saved within it) are the reference's exactly;
    without it, the actor moves off the reference at once."""
    from train.config import algorithm_class

    def run(out, warmup):
        config = tiny_config("TwoLinkFlip-v0", "sac", n_timesteps=256, eval_freq=64)
        config["residual_warmup"] = warmup
        Run(out, "TwoLinkFlip-v0", "sac", residual=True, config=config).train(progress=False)
        return json.loads((out / "evaluations.json").read_text())

    held = run(tmp_path / "held", 10**6)
    assert len(held) >= 4 and len({e["return_mean"] for e in held}) == 1
    model = algorithm_class("sac").load(str(tmp_path / "held" / "final_model.zip"))
    mu = model.policy.actor.mu
    assert not mu.weight.detach().abs().sum() and not mu.bias.detach().abs().sum()
    # Without the warm-up the same run's actor moves off the reference.
    free = run(tmp_path / "free", 0)
    assert len({e["return_mean"] for e in free}) > 1
    with pytest.raises(ValueError, match="residual_warmup"):
        run(tmp_path / "bad", -1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"env_id": "Nope-v0", "algo": "sac"}, "unknown env id"),
        ({"env_id": "PendubotSwingUp-v0", "algo": "dqn"}, "unknown algorithm"),
        (
            {"env_id": "PendubotSwingUp-v0", "algo": "sac", "overrides": {"lerning_rate": 1}},
            "unknown hyperparameter",
        ),
        (
            {"env_id": "PendubotSwingUp-v0", "algo": "sac", "overrides": {"learning_rate": "abc"}},
            "learning_rate must be a number > 0, got 'abc'",
        ),
        (
            {"env_id": "PendubotSwingUp-v0", "algo": "sac", "overrides": {"batch_size": -3}},
            "batch_size must be a whole number >= 1, got -3",
        ),
        (
            {"env_id": "PendubotSwingUp-v0", "algo": "ppo", "overrides": {"n_timesteps": -5}},
            "n_timesteps must be a whole number of steps >= 0, got -5",
        ),
        (
            {"env_id": "PendubotSwingUp-v0", "algo": "td3", "overrides": {"gamma": 1.5}},
            r"gamma must be a number in \(0, 1\], got 1.5",
        ),
        (
            {
                "env_id": "PendubotSwingUp-v0",
                "algo": "ppo",
                "overrides": {"policy_kwargs": {"activation_fn": "ReLU"}},
            },
            "activation_fn \\(if given\\) one of tanh, relu, elu, silu",
        ),
    ],
)
def test_configuration_errors_name_what_is_wrong(kwargs, match):
    with pytest.raises(ValueError, match=match):
        load_config(**kwargs)


def test_a_command_that_fails_in_its_setup_leaves_no_run(tmp_path, caplog):
    # The corrected command then runs in the same folder, a new run, not a resume; a
    # residual run records the learning_starts it uses in place of its config's, and
    # a run no longer than its learning_starts warns that it makes no gradient step.
    bad = tiny_config("TwoLinkFlip-v0", "sac", condition="windy")
    with pytest.raises(ValueError, match="unknown condition 'windy'"):
        Run(tmp_path, "TwoLinkFlip-v0", "sac", residual=True, config=bad).train(progress=False)
    assert not (tmp_path / "config.yml").exists()
    good = tiny_config("TwoLinkFlip-v0", "sac", n_timesteps=32)
    Run(tmp_path, "TwoLinkFlip-v0", "sac", residual=True, config=good).train(progress=False)
    record = yaml.safe_load((tmp_path / "config.yml").read_text())
    assert record["config"]["learning_starts"] == 64 and record["effective"] == {
        "learning_starts": 0
    }
    with caplog.at_level("WARNING", logger="train.run"):
        Run(tmp_path / "short", "TwoLinkFlip-v0", "sac", config=good).train(progress=False)
    assert "learning_starts 64 >= n_timesteps 32: the run makes no gradient step" in caplog.text
    assert "effective" not in yaml.safe_load((tmp_path / "short" / "config.yml").read_text())


def test_ppo_says_it_rounds_n_timesteps_up_to_whole_rollouts(tmp_path, caplog):
    config = tiny_config("PendubotSwingUp-v0", "ppo", n_timesteps=192)  # rollouts of 2 x 64
    with caplog.at_level("WARNING", logger="train.run"):
        summary = Run(tmp_path, "PendubotSwingUp-v0", "ppo", config=config).train(progress=False)
    assert "n_steps 64 x n_envs 2 = 128 steps: n_timesteps 192 runs to 256" in caplog.text
    assert summary["num_timesteps"] == 256  # stable-baselines3's own count
    caplog.clear()
    with caplog.at_level("WARNING", logger="train.run"):
        config = tiny_config("PendubotSwingUp-v0", "ppo", n_timesteps=256)
        Run(tmp_path / "whole", "PendubotSwingUp-v0", "ppo", config=config).train(progress=False)
    assert "rollouts" not in caplog.text


def test_cli_errors_are_clear():
    proc = subprocess.run(
        [sys.executable, "-m", "train", "--env", "PendubotSwingUp-v0", "--algo", "a2c"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "unknown algorithm" in proc.stderr


@pytest.mark.slow
def test_interrupted_run_resumes_without_losing_steps(tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "train",
        "--env",
        "SpringAcrobotBalance-v0",
        "--algo",
        "sac",
        "--timesteps",
        "3000",
        "--out",
        str(out),
        "--no-progress",
        "--hp",
        "learning_starts=100",
        "batch_size=32",
        "checkpoint_freq=500",
        "eval_freq=100000",
        "eval_episodes=1",
        "env_kwargs={episode_time: 1.0}",
        "policy_kwargs={net_arch: [16]}",
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    state = out / "checkpoint" / "state.json"
    deadline = time.time() + 300
    while not state.exists() and time.time() < deadline:
        time.sleep(0.5)
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    stdout, _ = proc.communicate(timeout=300)
    stopped = json.loads(state.read_text())["num_timesteps"]
    assert b"stopped at" in stdout and 500 <= stopped < 3000
    # The monitor logged every completed episode up to the stop.
    resumed = subprocess.run(
        [*cmd, "--resume"], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert json.loads(state.read_text())["num_timesteps"] == 3000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_timesteps"] == 3000 and not summary["stopped"]
    # The Monitor log continued: 100-step episodes before and after the stop (the one
    # cut by the stop is not logged), and the same configuration adds no history.
    rows = (out / "monitor" / "env0.monitor.csv").read_text().splitlines()[2:]
    assert sum(int(r.split(",")[1]) for r in rows) >= 3000 - 100
    assert "history" not in (out / "config.yml").read_text()
    # The replay buffer came back with the checkpoint: it holds every step.
    from stable_baselines3 import SAC

    model = SAC.load(str(out / "checkpoint" / "model.zip"))
    model.load_replay_buffer(str(out / "checkpoint" / "replay_buffer.pkl"))
    assert model.replay_buffer.size() == 3000
    assert np.isfinite(summary["wall_time_s"])


def test_a_resume_past_a_lost_checkpoint_marks_what_it_redoes(tmp_path):
    # A run killed without its stop checkpoint resumes from an earlier one: simulated
    # by putting back the checkpoint of step 96 after the run went on to 192. The
    # rows after 96 stay, marked superseded; the unmarked rows are one per step.
    import shutil

    env_id = "TwoLinkFlip-v0"
    out = tmp_path / "run"
    # A condition per env: a DummyVecEnv, a Monitor log per env (not one native batch).
    c = tiny_config(
        env_id,
        "sac",
        learning_starts=16,
        eval_freq=32,
        n_timesteps=96,
        n_envs=2,
        condition=["nominal", "mass+20"],
    )
    Run(out, env_id, "sac", config=c).train(progress=False)
    assert c["policy_kwargs"] == {"net_arch": [16]}  # the caller's config is left as it was
    shutil.copytree(out / "checkpoint", tmp_path / "at96")  # the link's folder
    c = dict(c, n_timesteps=192)
    Run(out, env_id, "sac", config=c).train(resume=True, progress=False)
    shutil.rmtree(out / "checkpoints")
    shutil.copytree(tmp_path / "at96", out / "checkpoints" / f"{96:012d}")
    Run(out, env_id, "sac", config=c).train(resume=True, progress=False)
    rows = json.loads((out / "evaluations.json").read_text())
    old = [e["num_timesteps"] for e in rows if e.get("superseded")]
    live = [e["num_timesteps"] for e in rows if not e.get("superseded")]
    assert old and min(old) > 96
    assert live == sorted(set(live)) and live[0] == 0 and live[-1] == 192
    assert set(old) <= set(live)  # each was evaluated again on the resumed timeline
    # The Monitor logs likewise: the episodes that ended after 96 on the lost timeline
    # moved to env<i>.superseded.csv, and what load_results reads is one timeline, on
    # which each episode's steps (2 envs stepped together) fit after the one before.
    from stable_baselines3.common.monitor import get_monitor_files

    for i in range(2):
        lost = (out / "monitor" / f"env{i}.superseded.csv").read_text().splitlines()
        assert lost[0] == "r,l,t,run_step" and all(int(r.split(",")[3]) > 96 for r in lost[1:])
        kept = (out / "monitor" / f"env{i}.monitor.csv").read_text().splitlines()[2:]
        ends = [0] + [int(r.split(",")[3]) for r in kept]
        lengths = [int(r.split(",")[1]) for r in kept]
        assert all(b - a >= 2 * n for a, b, n in zip(ends[:-1], ends[1:], lengths, strict=True))
        assert len(lost) > 1 and ends[-1] <= 192
        times = [float(r.split(",")[2]) for r in kept]  # from the log's t_start, each process
        assert times == sorted(times)
    assert sorted(Path(f).name for f in get_monitor_files(str(out / "monitor"))) == [
        "env0.monitor.csv",
        "env1.monitor.csv",
    ]


def test_a_resume_names_the_settings_it_changes(tmp_path):
    # The configuration of a resumed run is its command's: a setting changed or left
    # out is named (old -> new) on stderr, and the earlier one goes to the history.
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "train", "--env", "SpringAcrobotBalance-v0", "--algo", "sac"]
    cmd += ["--out", str(out), "--no-progress", "--hp", "learning_starts=50", "eval_freq=100000"]
    cmd += ["eval_episodes=1", "env_kwargs={episode_time: 0.5}", "policy_kwargs={net_arch: [8]}"]
    first = subprocess.run(
        [*cmd, "batch_size=32", "--timesteps", "200"], cwd=ROOT, capture_output=True, text=True
    )
    assert first.returncode == 0, first.stderr[-2000:]
    resumed = subprocess.run(
        [*cmd, "batch_size=16", "--timesteps", "300", "--resume"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "--resume changes the configuration: batch_size 32 -> 16, n_timesteps 200 -> 300" in (
        resumed.stderr
    )
    history = yaml.safe_load((out / "config.yml").read_text())["history"]
    assert history[0]["config"]["batch_size"] == 32


def test_init_model_starts_a_new_run_from_a_trained_agent(tmp_path):
    # A second stage: the trained agent's weights (actor, critics, entropy
    # coefficient), bit for bit, with the new run's hyperparameters, an empty buffer,
    # a step count from 0 and no uniform random warm-up; its first evaluation, on the
    # same seeds, is the trained agent's last.
    import torch as th
    from stable_baselines3 import SAC

    env_id = "TwoLinkFlip-v0"
    Run(tmp_path / "a", env_id, "sac", config=tiny_config(env_id, "sac")).train(progress=False)
    trained = SAC.load(str(tmp_path / "a" / "final_model.zip"))
    # A sharp policy (std 0.007 before the squashing), so that its draws are told
    # apart from stable-baselines3's uniform warm-up below.
    with th.no_grad():
        trained.actor.log_std.weight.zero_()
        trained.actor.log_std.bias.fill_(-5.0)
    source = tmp_path / "sharp.zip"
    trained.save(str(source))
    c = tiny_config(env_id, "sac", init_model=str(source), learning_rate=1e-4, n_timesteps=96)
    run = Run(tmp_path / "b", env_id, "sac", config=c)
    model = run.build(False)
    a, b = trained.policy.state_dict(), model.policy.state_dict()
    assert list(a) == list(b) and all(th.equal(a[k], b[k]) for k in a)
    assert th.equal(model.log_ent_coef, trained.log_ent_coef)
    assert model.num_timesteps == 0 and model.learning_starts == 0
    assert model.replay_buffer.size() == 0 and model.learning_rate == 1e-4
    summary = run.train(progress=False)
    assert summary["num_timesteps"] == 96
    # The evaluation is deterministic (the mean action), which the std leaves alone.
    first = json.loads((tmp_path / "b" / "evaluations.json").read_text())[0]
    last = json.loads((tmp_path / "a" / "evaluations.json").read_text())[-1]
    assert first["num_timesteps"] == 0 and first["return_mean"] == last["return_mean"]
    # Its first learning_starts (64) steps act with the trained policy and update
    # nothing; the updates come after them.
    ckpt = tmp_path / "b" / "checkpoint"
    final = SAC.load(str(ckpt / "model.zip"))
    final.load_replay_buffer(str(ckpt / "replay_buffer.pkl"))
    assert final._n_updates == 96 - 64  # counted from 0, as the steps
    obs, acts = final.replay_buffer.observations[:64, 0], final.replay_buffer.actions[:64, 0]
    mean = trained.policy.scale_action(trained.predict(obs, deterministic=True)[0])
    assert np.abs(acts - mean).max() < 0.05
    bad = [
        ({"init_model": str(tmp_path / "none.zip")}, False, "no model file"),
        ({"policy_kwargs": {"net_arch": [8]}}, False, "the run's policy_kwargs ask"),
        ({}, True, "a residual run starts as its reference"),
    ]
    for over, residual, match in bad:
        with pytest.raises(ValueError, match=match):
            Run(tmp_path / "c", env_id, "sac", residual, config=dict(c, **over)).build(False)
    other = tiny_config("SpringAcrobotBalance-v0", "sac", init_model=str(source))
    with pytest.raises(ValueError, match="not a sac model of this env"):
        Run(tmp_path / "c", "SpringAcrobotBalance-v0", "sac", config=other).build(False)


def test_critic_warmup_holds_the_trained_actor_while_the_critic_learns(tmp_path):
    # A second stage whose reward changed: for its first critic_warmup steps the
    # trained agent's actor and entropy coefficient are put back at every step (its
    # evaluations and saved actor are the trained agent's exactly), while the critic
    # learns; without it, the actor moves at once.
    import torch as th
    from stable_baselines3 import SAC

    env_id = "TwoLinkFlip-v0"
    Run(tmp_path / "a", env_id, "sac", config=tiny_config(env_id, "sac")).train(progress=False)
    source = tmp_path / "a" / "final_model.zip"
    trained = SAC.load(str(source))

    def run(out, critic_warmup):
        c = tiny_config(env_id, "sac", init_model=str(source), learning_starts=16)
        c.update(n_timesteps=128, eval_freq=32, critic_warmup=critic_warmup)
        Run(out, env_id, "sac", config=c).train(progress=False)
        return SAC.load(str(out / "final_model.zip")), json.loads(
            (out / "evaluations.json").read_text()
        )

    held, evals = run(tmp_path / "held", 10**6)
    # Evaluated at step 0 and at the end only: within the warm-up the actor is held.
    assert [e["num_timesteps"] for e in evals] == [0, 128]
    assert len({e["return_mean"] for e in evals}) == 1
    a, b = trained.actor.state_dict(), held.actor.state_dict()
    assert all(th.equal(a[k], b[k]) for k in a)
    assert th.equal(held.log_ent_coef, trained.log_ent_coef)
    critic = trained.critic.state_dict()
    assert not all(th.equal(critic[k], held.critic.state_dict()[k]) for k in critic)
    free, evals = run(tmp_path / "free", 0)
    assert not all(th.equal(a[k], free.actor.state_dict()[k]) for k in a)
    assert len(evals) >= 4  # every 32 steps
    # Shipped, the agent names the run it started from, at that model's step.
    from train.ship import ship

    meta = json.loads(ship(tmp_path / "held", "scratch", "final", tmp_path / "m")[1].read_text())
    parent = json.loads((tmp_path / "a" / "evaluations.json").read_text())[-1]
    lineage = meta["init_from"]
    assert lineage["run"] == str(tmp_path / "a") and lineage["model"] == "final_model.zip"
    assert lineage["model_timesteps"] == 192 and lineage["evaluation"] == parent
    assert lineage["config"]["n_timesteps"] == 192 and lineage["init_from"] is None
    with pytest.raises(ValueError, match="critic_warmup must be a whole number"):
        run(tmp_path / "bad", -1)
    assert not (tmp_path / "bad").exists()  # refused before the run folder is written
    c = tiny_config(env_id, "sac", critic_warmup=64)
    with pytest.raises(ValueError, match="it needs init_model"):
        Run(tmp_path / "bad2", env_id, "sac", config=c).train(progress=False)


def test_lineage_takes_the_configuration_in_force_at_the_models_step(tmp_path):
    # A parent run resumed with another configuration (its config.yml's history):
    # a child started from its best model records the configuration of the stage
    # in which that model was evaluated, and its grandparent in turn.
    from train.ship import _lineage

    def run_folder(name, config, evaluations, history=()):
        folder = tmp_path / name
        folder.mkdir()
        record = {"config": config, "history": list(history)}
        (folder / "config.yml").write_text(yaml.safe_dump(record))
        (folder / "evaluations.json").write_text(json.dumps(evaluations))
        (folder / "best_model.zip").write_bytes(b"")
        return folder

    grand = run_folder(
        "g", {"lr": 1}, [{"num_timesteps": 10, "return_mean": 1.0, "wall_time_s": 60}]
    )
    first = {"lr": 2, "init_model": str(grand / "best_model.zip")}
    later = dict(first, lr=3)

    def rows(best_step):
        steps = (50, 100, 150, 200)
        return [
            {"num_timesteps": s, "return_mean": float(s == best_step), "wall_time_s": 6 * s}
            for s in steps
        ]

    history = [{"until_timestep": 100, "config": first, "argv": []}]
    for best, config in ((50, first), (100, first), (150, later)):
        parent = run_folder(f"p{best}", later, rows(best), history)
        lineage = _lineage({"init_model": str(parent / "best_model.zip")})
        assert lineage["model_timesteps"] == best and lineage["config"] == config
        assert lineage["wall_time_min"] == round(6 * best / 60, 1)
        assert lineage["init_from"]["run"] == str(grand)
        assert lineage["init_from"]["config"] == {"lr": 1}
        assert lineage["init_from"]["init_from"] is None
    empty = run_folder("e", {"lr": 1}, [])
    with pytest.raises(ValueError, match="no evaluation of it"):
        _lineage({"init_model": str(empty / "best_model.zip")})
    assert _lineage({}) is None


def test_residual_runs_take_the_residual_section(tmp_path):
    cfg = tmp_path / "sac.yml"
    cfg.write_text(
        "default: {learning_rate: 1.0e-3}\n"
        "PendubotSwingUp-v0: {batch_size: 64}\n"
        "residual: {learning_rate: 3.0e-4, ent_coef: 0.01}\n"
        "PendubotSwingUp-v0 residual: {batch_size: 32}\n"
    )
    plain = load_config("PendubotSwingUp-v0", "sac", cfg)
    res = load_config("PendubotSwingUp-v0", "sac", cfg, residual=True)
    assert (plain["learning_rate"], plain["batch_size"]) == (1e-3, 64) and "ent_coef" not in plain
    assert (res["learning_rate"], res["batch_size"], res["ent_coef"]) == (3e-4, 32, 0.01)


def test_random_starts_cover_the_circle_and_are_seeded():
    import gymnasium as gym

    from train.shaping import RandomStarts

    def starts(seed, n=400):
        env = RandomStarts(gym.make("PendubotSwingUp-v0", dt=0.01), p=0.5)
        out = [env.reset(seed=seed)[1]["state"]]
        out += [env.reset()[1]["state"] for _ in range(n - 1)]
        return np.array(out)

    x = starts(3)
    np.testing.assert_array_equal(x, starts(3))
    hanging = np.all(np.abs(x - [-np.pi / 2, 0, 0, 0]) <= 0.05 + 1e-12, axis=1)
    # Binomial(400, 0.5): 200 +- 10; far outside +-60 would mean a wrong p.
    assert 140 < hanging.sum() < 260
    rand = x[~hanging]
    assert rand[:, :2].min() < -2.8 and rand[:, :2].max() > 2.8  # the whole circle
    assert np.abs(rand[:, 2:]).max() <= 2.0
    # An explicit start is never replaced.
    env = RandomStarts(gym.make("PendubotSwingUp-v0"), p=1.0)
    x0 = np.array([0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(env.reset(seed=0, options={"state": x0})[1]["state"], x0)


def test_random_starts_errors():
    import gymnasium as gym

    from train.shaping import RandomStarts

    with pytest.raises(ValueError, match="PendubotSwingUp-v0"):
        RandomStarts(gym.make("PendubotThrow-v0"), p=0.5)
    with pytest.raises(ValueError, match="probability"):
        RandomStarts(gym.make("PendubotSwingUp-v0"), p=1.5)


def test_fixed_start_starts_every_training_episode_there():
    from train.make_env import make_env

    hanging = [-np.pi / 2, 0.0, 0.0, 0.0]
    config = tiny_config(
        "PendubotSwingUp-v0",
        "sac",
        fixed_start=hanging,
        random_starts=0.0,
        target_starts=0.0,
        balance_first=0,
    )
    env = make_env("PendubotSwingUp-v0", config, False)
    for seed in (0, 1, None):
        np.testing.assert_array_equal(env.reset(seed=seed)[1]["state"], hanging)
    # The evaluation env keeps the env's own noisy start.
    ev = make_env("PendubotSwingUp-v0", config, False, training=False)
    assert np.abs(ev.reset(seed=0)[1]["state"] - hanging).max() > 1e-3
    with pytest.raises(ValueError, match="fixed_start must be 4 finite"):
        make_env("PendubotSwingUp-v0", dict(config, fixed_start=[0.0, 1.0]), False)
    with pytest.raises(ValueError, match="fixed_start must be 4 finite"):
        make_env("PendubotSwingUp-v0", dict(config, fixed_start="hanging"), False)
    with pytest.raises(ValueError, match="excludes random_starts"):
        make_env("PendubotSwingUp-v0", dict(config, random_starts=0.5), False)


def test_target_starts_are_near_the_target():
    import gymnasium as gym

    from train.shaping import RandomStarts

    env = RandomStarts(gym.make("PendubotSwingUp-v0"), p=0.0, p_target=1.0, spread=(0.2, 0.5))
    x = np.array([env.reset(seed=s)[1]["state"] for s in range(50)])
    d = x - [np.pi / 2, 0, 0, 0]
    assert np.abs(d[:, :2]).max() <= 0.2 and np.abs(d[:, 2:]).max() <= 0.5
    assert np.abs(d[:, :2]).max() > 0.15  # spread, not the target itself
    with pytest.raises(ValueError, match="<= 1"):
        RandomStarts(gym.make("PendubotSwingUp-v0"), p=0.6, p_target=0.6)


def test_balance_first_starts_every_episode_near_the_target_then_the_mixture():
    """balance_first = N: the run's first N steps (over all its envs) start near the
    target; a resumed env counts from the run's step count."""
    from train.make_env import make_env

    def starts(start_step, n_steps=400):
        config = tiny_config(
            "PendubotSwingUp-v0",
            "ppo",
            balance_first=400,
            target_starts=0.0,
            random_starts=0.0,
            n_envs=2,
        )
        env = make_env("PendubotSwingUp-v0", config, False, index=0, start_step=start_step)
        near, t = [], 0
        _, info = env.reset(seed=0)
        while t < n_steps:
            near.append((t, bool(np.abs(info["state"][0] - np.pi / 2) < 0.35)))
            for _ in range(25):  # 25 steps an episode
                env.step(env.action_space.sample())
                t += 1
            _, info = env.reset()
        return near

    # 2 envs: each balances for its first 200 steps, then starts hanging (target_starts 0).
    assert all(near for t, near in starts(0) if t < 200)
    assert not any(near for t, near in starts(0) if t >= 200)
    # Resumed at step 300 of the run: 50 more steps each.
    assert [near for t, near in starts(300) if t < 100] == [True, True, False, False]
    with pytest.raises(ValueError, match="balance_first"):
        make_env(
            "PendubotSwingUp-v0",
            tiny_config("PendubotSwingUp-v0", "ppo", balance_first="3e6"),
            False,
        )


def test_success_bonus_pays_exactly_the_successful_steps():
    """On SpringAcrobotBalance-v0 started at rest at its equilibrium (successful at
    once) and pushed off it by a full torque, the wrapper adds the weight on the
    steps the env calls successful and nothing on the others."""
    import gymnasium as gym

    from pendubot_gym.models.chains import SPRING_TWO_LINK_EQUILIBRIUM as QE
    from train.shaping import SuccessBonus

    x0 = np.concatenate([QE, [0.0, 0.0]])
    plain, wrapped = (gym.make("SpringAcrobotBalance-v0") for _ in range(2))
    wrapped = SuccessBonus(wrapped, 0.5)
    plain.reset(seed=0, options={"state": x0})
    wrapped.reset(seed=0, options={"state": x0})
    flags = []
    for k in range(40):
        a = np.array([0.0 if k < 10 else 1.0], np.float32)
        _, r0, *_, info = plain.step(a)
        _, r1, *_ = wrapped.step(a)
        flags.append(info["is_success"])
        assert r1 - r0 == pytest.approx(0.5 if info["is_success"] else 0.0, abs=1e-12)
    assert flags[:10] == [True] * 10 and not any(flags[20:])
    with pytest.raises(ValueError, match="success_bonus"):
        SuccessBonus(plain, -1.0)


def test_a_list_of_conditions_is_a_mixture_over_the_training_envs(tmp_path):
    from pendubot_gym.envs.hardware import IdealSensor
    from train.make_env import make_env

    config = tiny_config("PendubotSwingUp-v0", "ppo", condition=["nominal", "randomized"])
    sensors = [
        make_env("PendubotSwingUp-v0", config, False, index=i).unwrapped.sensor for i in range(4)
    ]
    assert [isinstance(s, IdealSensor) for s in sensors] == [True, False, True, False]
    # The evaluation env takes the last condition.
    assert not isinstance(
        make_env("PendubotSwingUp-v0", config, False).unwrapped.sensor, IdealSensor
    )


def test_top_bonus_peaks_at_rest_on_the_target():
    import gymnasium as gym

    from train.shaping import TopBonus

    def reward(wrapped, x0):
        env = (
            TopBonus(gym.make("PendubotSwingUp-v0"), 2.0)
            if wrapped
            else gym.make("PendubotSwingUp-v0")
        )
        env.reset(options={"state": x0})
        return env.step(np.zeros(1))[1]

    top, hanging = [np.pi / 2, 0, 0, 0], [-np.pi / 2, 0, 0, 0]
    # One 5 ms step from rest at the top stays within 1e-4 of it: the bonus is ~2.
    assert reward(True, top) - reward(False, top) == pytest.approx(2.0, abs=1e-3)
    assert reward(True, hanging) - reward(False, hanging) < 1e-10
    with pytest.raises(ValueError, match="PendubotSwingUp-v0"):
        TopBonus(gym.make("PendubotThrow-v0"), 1.0)


def test_energy_shaping_is_potential_based():
    """The shaped rewards differ from the env's by ``gamma Phi(x') - Phi(x)``: over a
    random episode their discounted sum telescopes to ``gamma^T Phi(x_T) - Phi(x_0)``;
    ``Phi`` is 0 at the top and ``-weight`` hanging at rest, where the energy gap of
    the model's parametrisation is ``2 (theta4 + theta5) g``."""
    import gymnasium as gym

    from train.shaping import EnergyShaping

    gamma, weight = 0.9, 3.0
    plain = gym.make("PendubotSwingUp-v0")
    shaped = EnergyShaping(gym.make("PendubotSwingUp-v0"), weight, gamma)
    p = plain.unwrapped.nominal_params
    assert shaped._gap.span == pytest.approx(2 * (p.theta4 + p.theta5) * p.g, rel=1e-12)
    assert shaped.potential([np.pi / 2, 0, 0, 0]) == pytest.approx(0.0, abs=1e-12)
    assert shaped.potential([-np.pi / 2, 0, 0, 0]) == pytest.approx(-weight, rel=1e-12)
    _, info = plain.reset(seed=4)
    shaped.reset(seed=4)
    phi0 = shaped.potential(info["state"])
    rng = np.random.default_rng(0)
    total, discount = 0.0, 1.0
    for _ in range(300):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        _, r0, term, trunc, info = plain.step(a)
        _, r1, *_ = shaped.step(a)
        total += discount * (r1 - r0)
        discount *= gamma
    expected = discount * shaped.potential(info["state"]) - phi0
    assert total == pytest.approx(expected, abs=1e-9)
    with pytest.raises(ValueError, match="energy_shaping"):
        EnergyShaping(gym.make("PendubotSwingUp-v0"), -1.0, gamma)
    with pytest.raises(ValueError, match="PendubotSwingUp-v0"):
        EnergyShaping(gym.make("PendubotThrow-v0"), 1.0, gamma)


def test_every_hp_override_applies_when_the_flag_repeats():
    from train.__main__ import parse

    _, _, config = parse(
        ["--env", "PendubotSwingUp-v0", "--algo", "ppo", "--residual"]
        + ["--hp", "residual_scale=1.0", "--hp", "residual_gate=swingup", "energy_shaping=2"]
        + ["--hp", "residual_scale=0.7"]
    )
    assert config["residual_scale"] == 0.7  # the last of a key wins
    assert config["residual_gate"] == "swingup" and config["energy_shaping"] == 2


def test_action_rate_penalty_prices_exactly_the_change_of_action():
    import gymnasium as gym

    from train.shaping import ActionRatePenalty

    plain = gym.make("PendubotSwingUp-v0")
    wrapped = ActionRatePenalty(gym.make("PendubotSwingUp-v0"), 0.25)
    for env in (plain, wrapped):
        env.reset(seed=2)
    actions = [0.5, 0.5, -1.0, 3.0, 0.0]  # 3.0 is applied, and priced, as 1.0
    expected = [0.0, 0.0, 0.25 * 1.5**2, 0.25 * 2.0**2, 0.25 * 1.0**2]
    for a, e in zip(actions, expected, strict=True):
        _, r0, *_ = plain.step(np.array([a], np.float32))
        _, r1, *_ = wrapped.step(np.array([a], np.float32))
        assert r0 - r1 == pytest.approx(e, abs=1e-12)
    wrapped.reset(seed=2)  # a new episode: no price on its first step
    plain.reset(seed=2)
    _, r0, *_ = plain.step(np.array([-1.0], np.float32))
    _, r1, *_ = wrapped.step(np.array([-1.0], np.float32))
    assert r1 == r0
    with pytest.raises(ValueError, match="action_rate_penalty"):
        ActionRatePenalty(plain, -0.1)


@pytest.mark.parametrize("residual", [False, True])
def test_every_shipped_hyperparameter_file_builds_its_envs(residual):
    # Every key of every file is one the runs take, and its env (with its wrapper's
    # kwargs) builds and steps: a typo in a recipe fails here, not an hour into a run.
    from train.make_env import make_env

    for path in sorted((ROOT / "baselines" / "hyperparams").glob("*.yml")):
        algo = path.stem if path.stem in ("sac", "td3", "ppo") else "sac"  # realaigym_sac*
        c = load_config("PendubotSwingUp-v0", algo, path, residual=residual)
        env = make_env("PendubotSwingUp-v0", c, residual, training=True)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs), path.name
        env.step(env.action_space.sample())
        env.close()


def test_policy_kwargs_name_the_activation(tmp_path):
    # YAML names the activation; the network is built with the torch.nn class, and
    # the run's config.yml keeps the name.
    import torch

    c = tiny_config(
        "PendubotSwingUp-v0", "ppo", policy_kwargs={"net_arch": [8], "activation_fn": "relu"}
    )
    model = Run(tmp_path / "relu", "PendubotSwingUp-v0", "ppo", config=c).build(False)
    layers = [type(m) for m in model.policy.mlp_extractor.policy_net]
    assert layers == [torch.nn.Linear, torch.nn.ReLU]
    assert c["policy_kwargs"]["activation_fn"] == "relu"


def test_action_noise_gives_td3_gaussian_exploration(tmp_path):
    # stable-baselines3's TD3 explores with no noise unless given one: the key
    # builds a NormalActionNoise of that std, and PPO refuses it.
    c = tiny_config("PendubotSwingUp-v0", "td3", action_noise=0.3)
    model = Run(tmp_path / "td3", "PendubotSwingUp-v0", "td3", config=c).build(False)
    draws = np.array([model.action_noise() for _ in range(4000)])
    assert draws.shape == (4000, 1) and abs(draws.std() - 0.3) < 0.02 and abs(draws.mean()) < 0.02
    plain = tiny_config("PendubotSwingUp-v0", "td3")
    model = Run(tmp_path / "p", "PendubotSwingUp-v0", "td3", config=plain).build(False)
    assert model.action_noise is None
    bad = tiny_config("PendubotSwingUp-v0", "ppo", action_noise=0.3)
    with pytest.raises(ValueError, match="action_noise"):
        Run(tmp_path / "ppo", "PendubotSwingUp-v0", "ppo", config=bad).build(False)


def test_select_by_realaigym_keeps_the_best_protocol_score(tmp_path):
    # With select_by realaigym every evaluation also scores the protocol's episode,
    # and best_model.zip is the model of the best score, as scoring it again shows.
    from stable_baselines3 import SAC

    from pendubot_gym.realaigym.scoring import score_agent

    wrapper = {
        "pendubot_gym.realaigym.torque_rate:TorqueRate": {
            "command": "torque",
            "max_rate": 60.0,
            "catch": True,
            "catch_horizon": 0.2,
        }
    }
    env_kwargs = {"params": "realaigym", "dt": 0.002, "substeps": 1, "torque_limit": 6.0}
    c = tiny_config("PendubotSwingUp-v0", "sac", select_by="realaigym", env_wrapper=wrapper)
    c.update(env_kwargs=dict(env_kwargs, episode_time=0.4), n_timesteps=256, eval_freq=128)
    run = Run(tmp_path / "ra", "PendubotSwingUp-v0", "sac", config=c)
    run.train(progress=False)
    rows = json.loads((tmp_path / "ra" / "evaluations.json").read_text())
    scores = [r["protocol_score"] for r in rows]
    assert len(rows) >= 3 and all(0.0 <= s <= 1.0 for s in scores)
    best = SAC.load(tmp_path / "ra" / "best_model.zip", device="cpu")
    meta = {"residual": False, "env_wrapper": wrapper}
    assert score_agent(best, meta)["score"] == max(scores)
    # Shipping it records the step of that evaluation, and each row its wall time.
    from train.ship import ship

    shipped = json.loads(ship(tmp_path / "ra", "scratch", "best", tmp_path / "m")[1].read_text())
    assert shipped["model_timesteps"] == rows[scores.index(max(scores))]["num_timesteps"]
    walls = [r["wall_time_s"] for r in rows]
    assert walls == sorted(walls) and walls[-1] > 0


@pytest.mark.parametrize(
    "over, match",
    [
        ({"select_by": "score"}, "select_by must be one of"),
        ({"select_by": "realaigym"}, "needs a TorqueRate"),
    ],
)
def test_select_by_errors_name_the_key(over, match):
    with pytest.raises(ValueError, match=match):
        load_config("PendubotSwingUp-v0", "sac", overrides=over)
