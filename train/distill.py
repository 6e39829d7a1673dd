"""Distil a privileged residual teacher into a student that sees only observations (DAgger).

An experiment for the ``randomized`` residual target (docs/lessons.md, "Residuals
under randomized: the elbow friction"). The teacher is a PPO run
trained with :class:`train.shaping.PrivilegedResidual` (its observation ends
with the episode's elbow Coulomb friction) and, with ``--switch``, a latched
``SwitchResidual`` inside. The student is an MLP (two layers of 128, tanh) on
the last ``--history`` observations (``pendubot_gym.wrappers.ObservationHistory``,
newest first) and the reference's action, without the friction; it is fitted
by DAgger (Ross, Gordon and Bagnell 2011): iteration 0 on the teacher's own
episodes, iteration i on episodes in which the student acts at each step with
probability 1 - 0.5^i, every visited step labelled with the teacher's action.
Training episodes start within 0.05 rad and 0.2 rad/s of the top (``--episodes``
per condition and iteration; reset seeds from 20000) and, with
``--hanging-episodes``, hanging (the swing-up is the reference's; seeds from
10000), half nominal, half ``randomized``: a reset seed draws the episode's
plant, so none of these is a plant of the scored seeds.

Figures, teacher and student: episodes held of 20 from the study's starts at the
top (:func:`pendubot_gym.lab.randomized_balance.top_start`, seeds 1000-1019) and,
with ``--hanging``, successes of 50 from hanging on the comparison's seeds (0-49,
10 ms step).
Writes ``<RUN>-student<h>.pt`` (weights and input statistics) and
``<RUN>-student<h>.json`` (the figures)::

    python -m train distill runs/train/tl2q --switch --hanging
"""

from __future__ import annotations

import argparse
import io
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from pendubot_gym.agents import NormalizedAgent, normalization_stats
from pendubot_gym.episodes import run_episode
from pendubot_gym.io import atomic_path, write_json_atomic
from pendubot_gym.lab.randomized_balance import ENV_ID, ENV_KWARGS, held
from pendubot_gym.wrappers import ObservationHistory
from pendubot_gym.wrappers.agent_env import make_agent_env
from pendubot_gym.wrappers.model_error import make_condition_env
from train.checkpoints import latest_checkpoint
from train.run import versions
from train.shaping import PrivilegedResidual

TOP = np.array([np.pi / 2, 0.0, 0.0, 0.0])
SPREAD = (0.05, 0.2)  # rad, rad/s: the teacher's training starts
COMPARISON_KWARGS = {"dt": 0.01}  # baselines/results.json's env kwargs


class Student:
    """MLP from the combined observation without its last entry (the friction) to the
    teacher's action, inputs standardised by the training set's statistics."""

    def __init__(self, n_in: int, n_out: int) -> None:
        self.net = torch.nn.Sequential(
            torch.nn.Linear(n_in, 128),
            torch.nn.Tanh(),
            torch.nn.Linear(128, 128),
            torch.nn.Tanh(),
            torch.nn.Linear(128, n_out),
        )
        self.mean, self.std = np.zeros(n_in), np.ones(n_in)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = (np.asarray(obs[:-1]) - self.mean) / self.std
        with torch.no_grad():
            y = self.net(torch.as_tensor(x[None], dtype=torch.float32)).numpy()[0]
        return np.clip(y, -1.0, 1.0)

    def fit(self, X: np.ndarray, Y: np.ndarray, epochs: int = 30, seed: int = 0) -> float:
        """Least squares by Adam (lr 1e-3, batches of 512); returns the last batch's loss."""
        torch.manual_seed(seed)
        self.mean, self.std = X.mean(0), X.std(0) + 1e-3
        xt = torch.as_tensor((X - self.mean) / self.std, dtype=torch.float32)
        yt = torch.as_tensor(Y, dtype=torch.float32)
        opt = torch.optim.Adam(self.net.parameters(), 1e-3)
        for _ in range(epochs):
            perm = torch.randperm(len(xt))
            for i in range(0, len(xt), 512):
                j = perm[i : i + 512]
                loss = ((self.net(xt[j]) - yt[j]) ** 2).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
        return float(loss.detach())


class Teacher:
    """The teacher run's PPO policy (deterministic, its VecNormalize statistics) on its
    own observation: the current frame, the reference's action and the friction."""

    def __init__(self, run: Path, history: int) -> None:
        import stable_baselines3 as sb3

        ckpt = latest_checkpoint(run) or run / "checkpoint"
        model = sb3.PPO.load(str(ckpt / "model.zip"), device="cpu")
        with open(ckpt / "vecnormalize.pkl", "rb") as f:
            stats = normalization_stats(pickle.load(f))
        self.policy, self.h = NormalizedAgent(model, **stats), history

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        own = np.concatenate([obs[:6], obs[6 * self.h :]])
        return np.clip(self.policy.predict(own, deterministic=True)[0], -1.0, 1.0)


class AsPolicy:
    """A function of the observation under the stable-baselines3 ``predict`` contract."""

    def __init__(self, f) -> None:
        self.f = f

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.f(obs), None


def teacher_env(condition: str, history: int, switch, env_kwargs=None):
    """The teacher's env under ``condition``: the last ``history`` observations and the
    friction (:class:`~train.shaping.PrivilegedResidual`, the residual of scale 1 while
    balancing, ``switch``: a SwitchResidual's keyword arguments); default env kwargs:
    a 10 ms step and the study's 4 s episodes."""
    env = make_condition_env(ENV_ID, condition, **(env_kwargs or {"dt": 0.01, **ENV_KWARGS}))
    return PrivilegedResidual(
        ObservationHistory(env, history), scale=1.0, gate="balance", switch=switch
    )


class DaggerMix:
    """The policy of a DAgger episode: the teacher's action with probability ``beta``
    (always without a student), else the student's; it records the visited inputs
    (the observation without its last entry, the friction only the teacher sees)
    and the teacher's labels in ``X`` and ``Y``."""

    def __init__(self, teacher, student, beta: float, rng) -> None:
        self.teacher, self.student, self.beta, self.rng = teacher, student, beta, rng
        self.X, self.Y = [], []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        label = self.teacher(obs)
        self.X.append(obs[:-1])
        self.Y.append(label)
        use_teacher = self.student is None or self.rng.random() < self.beta
        return (label if use_teacher else self.student(obs)), state


def dagger_episode(env, teacher, student, beta: float, seed: int, rng, top: bool = True):
    """One episode from near the top (else from the env's own start, hanging); the
    visited inputs and the teacher's labels."""
    g = np.random.default_rng((seed, 11))
    x0 = TOP + np.concatenate(
        [g.uniform(-SPREAD[0], SPREAD[0], 2), g.uniform(-SPREAD[1], SPREAD[1], 2)]
    )
    mix = DaggerMix(teacher, student, beta, rng)
    run_episode(mix, env, seed=seed, options={"state": x0} if top else None)
    return mix.X, mix.Y


def figures(f, history: int, switch, hanging: bool) -> dict:
    out = {}
    for cond in ("nominal", "randomized"):
        env = teacher_env(cond, history, switch)
        out[f"top_{cond}_of_20"] = sum(held(env, AsPolicy(f), 1000 + s) for s in range(20))
    if hanging:
        for cond in ("nominal", "randomized"):
            env = teacher_env(cond, history, switch, COMPARISON_KWARGS)
            ok = sum(run_episode(AsPolicy(f), env, seed=s)["is_success"] for s in range(50))
            out[f"hanging_{cond}_of_50"] = ok
    return out


def write_run(
    out: Path,
    student: Student,
    teacher_run: Path,
    history: int,
    switch,
    steps,
    wall_s,
    argv: list[str] | None = None,
):
    """The student as a stable-baselines3 PPO (MlpPolicy 128x128, tanh; its input
    statistics folded into the first layer) in a run folder that ``python -m
    train ship`` ships: ``final_model.zip``, ``config.yml`` (the teacher's, with the
    student's ``env_wrapper``: a latched :class:`~pendubot_gym.wrappers.SwitchResidual`
    with ``history`` frames, no observation normalisation) and ``summary.json``
    (steps and wall time: the teacher's training and the DAgger episodes); ``argv``:
    the command line it records."""
    import stable_baselines3 as sb3
    import yaml

    cfg = yaml.safe_load((teacher_run / "config.yml").read_text())
    teacher_summary = json.loads((teacher_run / "summary.json").read_text())
    wrapper = {
        "pendubot_gym.wrappers:SwitchResidual": {
            "scale": 1.0,
            "gate": "balance",
            **switch,
            "history": history,
        }
    }
    c = dict(
        cfg["config"],
        env_wrapper=wrapper,
        normalize=False,
        residual_gate=None,
        residual_scale=1.0,
        condition=["nominal", "randomized"],  # the DAgger episodes'
        policy_kwargs={"net_arch": [128, 128], "log_std_init": -3.0},
    )
    env = make_agent_env(ENV_ID, c["env_kwargs"], True, env_wrapper=wrapper)
    model = sb3.PPO("MlpPolicy", env, policy_kwargs={"net_arch": [128, 128]}, device="cpu", seed=0)
    lin = [m for m in student.net if isinstance(m, torch.nn.Linear)]
    pi = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    obs_dim = env.observation_space.shape[0]
    if obs_dim != lin[0].in_features:
        raise ValueError(f"the student reads {lin[0].in_features} inputs, the env gives {obs_dim}")
    with torch.no_grad():
        inv = torch.as_tensor(1.0 / student.std, dtype=torch.float32)
        mean = torch.as_tensor(student.mean, dtype=torch.float32)
        pi[0].weight.copy_(lin[0].weight * inv)
        pi[0].bias.copy_(lin[0].bias - (lin[0].weight * inv) @ mean)
        pi[1].weight.copy_(lin[1].weight)
        pi[1].bias.copy_(lin[1].bias)
        model.policy.action_net.weight.copy_(lin[2].weight)
        model.policy.action_net.bias.copy_(lin[2].bias)
        model.policy.log_std.fill_(-3.0)
    out.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    model.save(buffer)
    with atomic_path(out / "final_model.zip") as tmp:
        Path(tmp).write_bytes(buffer.getvalue())
    run_cfg = dict(
        cfg,
        config=c,
        argv=sys.argv[1:] if argv is None else list(argv),
        versions=versions(),
        teacher=str(teacher_run),
        history=cfg.get("history", [])
        + [{"until_timestep": teacher_summary["num_timesteps"], "config": cfg["config"]}],
    )
    with atomic_path(out / "config.yml") as tmp:
        Path(tmp).write_text(yaml.safe_dump(run_cfg, sort_keys=False))
    summary = {
        "num_timesteps": int(teacher_summary["num_timesteps"] + steps),
        "wall_time_s": teacher_summary["wall_time_s"] + wall_s,
    }
    write_json_atomic(out / "summary.json", summary)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(
        prog="python -m train distill", description=__doc__.splitlines()[0]
    )
    ap.add_argument("run", type=Path, help="the teacher's run folder (runs/train/...)")
    ap.add_argument("--history", type=int, default=8)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=40, help="per condition and iteration")
    ap.add_argument(
        "--hanging-episodes", type=int, default=0, help="per condition and iteration, from hanging"
    )
    ap.add_argument("--switch", action="store_true", help="the teacher has a latched switch")
    ap.add_argument("--hanging", action="store_true", help="also score from hanging (slow)")
    ap.add_argument(
        "--out", type=Path, help="also write the student as a run folder (needs --switch)"
    )
    args = ap.parse_args(argv)
    if latest_checkpoint(args.run) is None:
        ap.error(f"{args.run} has no complete checkpoint")
    if args.out and not args.switch:
        ap.error("--out writes a SwitchResidual agent: it needs --switch")
    if args.history < 2:  # the env's own observation and at least one before it
        ap.error(f"--history must be >= 2 (observations the student sees), got {args.history}")
    if min(args.iterations, args.episodes) < 1 or args.hanging_episodes < 0:
        ap.error("--iterations and --episodes must be positive, --hanging-episodes >= 0")
    torch.set_num_threads(1)
    switch = {"open_above": -0.5, "latch": True} if args.switch else None
    teacher, rng, t0 = Teacher(args.run, args.history), np.random.default_rng(0), time.time()
    result = {"teacher": figures(teacher, args.history, switch, args.hanging), "iterations": []}
    X, Y, student, seed = [], [], None, 0
    envs = {c: teacher_env(c, args.history, switch) for c in ("nominal", "randomized")}
    hanging = {c: teacher_env(c, args.history, switch, COMPARISON_KWARGS) for c in envs}
    for it in range(args.iterations):
        beta = 0.5**it
        for _ in tqdm(range(2 * args.episodes), desc=f"DAgger iteration {it}, from the top"):
            cond = ("nominal", "randomized")[seed % 2]
            # seeds from 20000: no plant of the scored seeds (a seed draws the plant)
            x, y = dagger_episode(envs[cond], teacher, student, beta, 20000 + seed, rng)
            X, Y, seed = X + x, Y + y, seed + 1
        for _ in tqdm(range(2 * args.hanging_episodes), desc=f"DAgger iteration {it}, hanging"):
            cond = ("nominal", "randomized")[seed % 2]  # seeds from 10000: not the scored 0-49
            x, y = dagger_episode(hanging[cond], teacher, student, beta, 10000 + seed, rng, False)
            X, Y, seed = X + x, Y + y, seed + 1
        student = student or Student(len(X[0]), len(Y[0]))
        loss = student.fit(np.array(X), np.array(Y), seed=it)
        last = it == args.iterations - 1
        row = {"iteration": it, "samples": len(X), "loss": loss}
        row.update(figures(student, args.history, switch, args.hanging and last))
        result["iterations"].append(row)
    result.update(history=args.history, switch=switch, wall_time_s=round(time.time() - t0, 1))
    stem = f"{args.run}-student{args.history}"
    with atomic_path(stem + ".pt") as tmp:
        torch.save(
            {"state_dict": student.net.state_dict(), "mean": student.mean, "std": student.std}, tmp
        )
    write_json_atomic(stem + ".json", result)
    print(f"teacher {result['teacher']}\nstudent {result['iterations'][-1]}")
    print(f"wrote {stem}.pt and {stem}.json")
    if args.out:
        wall_s = result["wall_time_s"]
        write_run(args.out, student, args.run, args.history, switch, len(X), wall_s, argv)
        print(f"wrote {args.out}/ (final_model.zip, config.yml, summary.json); ship it with")
        print(f"python -m train ship {args.out} --name residual --model final")
    return 0


if __name__ == "__main__":
    sys.exit(main())
