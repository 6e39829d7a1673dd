"""Evaluate a policy on an env and print and save the task's metrics.

    python -m pendubot_gym.evaluate --env PendubotSwingUp-v0 [--policy reference]
        [--episodes N] [--seed S] [--env-kwargs JSON] [--json PATH] [--gif PATH]
    python -m pendubot_gym.evaluate --env PendubotSwingUp-v0 --policy scratch|residual
        [--models baselines/models] [--episodes N] [--seed S] [--json PATH]
    python -m pendubot_gym.evaluate --all [--out runs/demo] [--episodes N] [--models DIR]
    python -m pendubot_gym.evaluate --env PendubotSwingUp-v0 --protocol realaigym-v2
        [--policy reference] [--save-trajectory PATH.csv] [--json PATH]
    python -m pendubot_gym.evaluate --suite compare --env ID [--episodes N]
        [--models baselines/models] [--out baselines]

``--all`` evaluates the reference policy on every registered env (and each of
its demo variants), prints one table, and writes ``results.json`` and one GIF
per variant under ``--out``; the pivot-balancing envs run at most
``DEMO_EPISODES`` episodes there. ``--policy scratch`` or ``residual`` with
``--env`` evaluates the agent shipped for that env (``baselines/models/<env>/``)
on the env kwargs and wrappers it was trained with, as ``--all`` does.
``--suite compare`` writes ``RESULTS.md``, ``results.json`` and a plot under
``--out`` (default ``baselines/``).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import pendubot_gym
from pendubot_gym import realaigym
from pendubot_gym.agents import (
    AGENTS,
    load_agent,
    missing_agent,
    models_dir,
    shipped_agent_env,
    shipped_models,
)
from pendubot_gym.compare import compare, markdown_table, write_results
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import EvaluationResult, evaluate_policy, run_episode
from pendubot_gym.io import atomic_path, write_json_atomic
from pendubot_gym.metrics import format_value

log = logging.getLogger(__name__)

#: What ``--all`` runs: per env id, the variants (a label and make kwargs).
DEMO_VARIANTS: dict[str, list[tuple[str, dict]]] = {
    "PendubotSwingUp-v0": [("top", {"target": "top"}), ("mid", {"target": "mid"})],
    "PendubotThrow-v0": [("paper release", {}), ("analytic release", {"release": "agent"})],
    "ThreeLinkBalance-v0": [("balance", {}), ("knee bends", {"task": "knee_bends"})],
    "TwoLinkFlip-v0": [
        ("D.5", {"case": "D5"}),
        ("D.6", {"case": "D6"}),
        ("D.5 perturbed", {"case": "D5", "liftoff_noise": (0.02, 0.2)}),
    ],
}

#: ``--all`` runs at most this many episodes of the envs whose episodes are long
#: (40-80 s of simulated time at a 10 ms step, through numpy models).
DEMO_EPISODES: dict[str, int] = {
    "SpringAcrobotBalance-v0": 3,
    "ThreeLinkBalance-v0": 2,
    "TwoLinkFlip-v0": 10,
}


class ZeroPolicy:
    """Always the zero action (a baseline)."""

    def __init__(self, n_actions: int = 1):
        self.n_actions = int(n_actions)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        shape = (self.n_actions,) if obs.ndim == 1 else (obs.shape[0], self.n_actions)
        return np.zeros(shape, dtype=np.float32), state


class RandomPolicy:
    """Uniform random actions in [-1, 1] from a seeded generator (a baseline)."""

    def __init__(self, seed: int = 0, n_actions: int = 1):
        self.rng = np.random.default_rng(seed)
        self.n_actions = int(n_actions)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        shape = (self.n_actions,) if obs.ndim == 1 else (obs.shape[0], self.n_actions)
        return self.rng.uniform(-1, 1, size=shape).astype(np.float32), state


#: Shipped agents: with ``--env ID``, those of ``baselines/models/<ID>/``; with
#: ``--protocol realaigym-v2``, the RealAIGym agents of ``baselines/models/realaigym/``.
AGENT_POLICIES = AGENTS
REALAIGYM_TASK = realaigym.MODELS_TASK


def make_policy(name: str, env: gym.Env, seed: int = 0):
    """A policy by name: ``reference``, ``reference-fast``, ``tvlqr`` (the RealAIGym
    protocol's arm only: the optimised profile tracked by TVLQR), ``zero`` or ``random``."""
    if name == "reference":
        return reference_policy(env)
    if name in realaigym.POLICIES:
        return realaigym.POLICIES[name](env)
    n_actions = int(np.prod(env.action_space.shape))
    if name == "zero":
        return ZeroPolicy(n_actions)
    if name == "random":
        return RandomPolicy(seed, n_actions)
    raise ValueError(
        f"unknown policy {name!r}; choose reference, reference-fast, tvlqr, zero or random"
    )


def write_gif(frames, path: str | Path, fps: float) -> Path:
    """Write RGB frames (H, W, 3) uint8 as a looping GIF, atomically."""
    try:
        from PIL import Image
    except ImportError as e:  # pragma: no cover - depends on the install
        raise RuntimeError('writing a GIF needs Pillow: pip install "pendubot_gym[render]"') from e
    images = [
        Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=32) for f in frames
    ]
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(round(1000 / fps)),
            loop=0,
            optimize=True,
        )
    return Path(path)


def record_gif(
    env_id: str,
    env_kwargs: dict,
    policy_name: str,
    path: str | Path,
    seed: int = 0,
    fps: float = 25.0,
    size: int = 320,
) -> Path:
    """Render one episode of a policy to a GIF at ``fps`` frames per second.

    Short episodes (a throw lasts a few tenths of a second) are slowed down to
    at least 30 frames, long ones (a balance of 40 s) sped up to at most 250
    frames, and the last frame is held for a second.
    """
    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    try:
        policy = make_policy(policy_name, env, seed)
        base = env.unwrapped
        base.render_size = size
        ep = run_episode(policy, env, seed=seed, render=True)
        frames = ep["frames"]
        skip = max(1, min(round(1.0 / (fps * base.dt)), len(frames) // 30), len(frames) // 250)
        frames = frames[::skip] + [frames[-1]] * int(fps)
        return write_gif(frames, path, fps=fps)
    finally:
        env.close()


#: Short titles of the task metrics in the table; others are shown by their key.
TITLES = {
    "swingup_time": "t_up [s]",
    "max_abs_torque": "max|u|",
    "energy": "energy",
    "torque_cost": "int u^2",
    "torque_smoothness": "std du",
    "velocity_cost": "int dq^2",
    "objective": "objective",
    "landing_x": "landing x [m]",
    "apex_height": "apex [m]",
    "release_time": "t_release [s]",
    "release_speed": "v_release [m/s]",
    "final_error": "err [rad]",
    "settling_time": "t_settle [s]",
    "peak_torque": "max|u|",
    "touchdown_error_q0": "e_q0",
    "touchdown_error_q1": "e_q1",
    "touchdown_error_dq1": "e_dq1",
    "flight_time": "T [s]",
}


def format_table(results: list[tuple[str, EvaluationResult]]) -> str:
    """One table: env, policy, episodes, success (95 % CI) and the task's own metrics.

    Each metric is shown as ``title mean/median``; tasks differ in their metrics,
    so they follow the fixed columns as ``title=mean/median`` pairs.
    """
    head = (
        f"{'env':<42} {'policy':<10} {'ep':>4} {'success (95% CI)':>20}  task metrics (mean/median)"
    )
    lines = [head, "-" * len(head)]
    for label, r in results:
        s = r.summary()
        lo, hi = s["success_ci95"]
        row = (
            f"{label:<42} {r.policy:<10} {s['episodes']:>4} "
            f"{100 * s['success_rate']:>6.1f}% [{100 * lo:4.0f},{100 * hi:4.0f}]% "
        )
        for key, m in s.items():
            if key in ("episodes", "success_rate", "success_ci95", "return", "diverged"):
                continue
            mean, median = format_value(m["mean"]), format_value(m["median"])
            row += f" {TITLES.get(key, key)}={mean}/{median}"
        lines.append(row)
    return "\n".join(lines)


def run_realaigym(ap: argparse.ArgumentParser, args) -> int:
    """The RealAIGym v2 protocol: one episode, its criteria and score, the published scores."""
    if args.policy in AGENT_POLICIES:
        models = models_dir(args.models)
        loaded = load_agent(models, REALAIGYM_TASK, args.policy)
        if loaded is None:
            ap.error(
                f"--policy {args.policy}: no agent {args.policy!r} for the protocol "
                + missing_agent(models / REALAIGYM_TASK, args.policy)
            )
        out = realaigym.score_agent(*loaded)
    else:
        out = realaigym.run_protocol(lambda env: make_policy(args.policy, env, args.seed))
    c = out["criteria"]
    units = {
        "swingup_time": "s",
        "energy": "J",
        "torque_cost": "N^2 m^2 s",
        "torque_smoothness": "N m",
        "velocity_cost": "rad^2/s",
    }
    print(f"RealAIGym pendubot simulation v2, policy {args.policy}")
    print(f"  {'success':<18} {int(c['success'])}")
    for key in realaigym.CRITERIA:
        print(
            f"  {key:<18} {c[key]:10.4f} {units[key]:<10} "
            f"(normalisation {realaigym.NORMALIZATION[key]:g})"
        )
    print(f"  {'RealAI score':<18} {out['score']:10.4f}")
    print("  published: " + ", ".join(f"{k} {v}" for k, v in realaigym.PUBLISHED_SCORES.items()))
    if args.save_trajectory:
        realaigym.write_trajectory_csv(args.save_trajectory, out["T"], out["X"], out["U"])
        print(f"wrote {args.save_trajectory}")
    if args.json:
        path = write_json_atomic(
            args.json,
            {
                "protocol": args.protocol,
                "policy": args.policy,
                "criteria": c,
                "score": out["score"],
                "published": realaigym.PUBLISHED_SCORES,
            },
        )
        print(f"wrote {path}")
    return 0


def evaluate_agent(
    models: str | Path, env_id: str, name: str, episodes: int, seed: int
) -> tuple[str, EvaluationResult] | None:
    """The shipped agent ``name`` of ``env_id`` in ``models`` on its nominal env (the
    env kwargs and wrappers of its metadata), as a table row ``("<env> (<ALGO>
    <name>)", result)``; None if ``models`` holds no such agent."""
    loaded = load_agent(models, env_id, name)
    if loaded is None:
        return None
    model, meta = loaded
    env = shipped_agent_env(env_id, meta)
    try:
        r = evaluate_policy(
            model,
            env,
            n_episodes=episodes,
            seed=seed,
            env_kwargs=meta.get("env_kwargs"),
            policy_name=name,
            progress=True,
        )
    finally:
        env.close()
    return f"{env_id} ({meta['algo'].upper()} {name})", r


def shipped_agent_results(
    models: Path, episodes: int, seed: int
) -> list[tuple[str, EvaluationResult]]:
    """The agents shipped in ``models`` (``baselines/models/``) on their nominal envs,
    beside the references of ``--all`` (none if stable-baselines3 is not installed)."""
    models = shipped_models("*/*.zip", models)
    if models is None:
        return []
    out = []
    for env_id in pendubot_gym.ENV_IDS:
        for name in AGENTS:
            n = min(episodes, DEMO_EPISODES.get(env_id, episodes))
            row = evaluate_agent(models, env_id, name, n, seed)
            if row is not None:
                out.append(row)
    return out


def run_compare(args, env_kwargs: dict) -> int:
    """``--suite compare``: :func:`pendubot_gym.compare.compare`, printed and written."""
    result = compare(
        args.env,
        n_episodes=args.episodes,
        seed=args.seed,
        models_dir=args.models,
        env_kwargs=env_kwargs or None,
        progress=True,
    )
    print(markdown_table(result))
    for path in write_results(result, args.out):  # default (None): baselines/
        print(f"wrote {path}")
    return 0


def check_env_kwargs(env_id: str, env_kwargs: dict) -> str | None:
    """Why ``gym.make(env_id, **env_kwargs)`` fails (the env's own message), or None."""
    try:
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as e:
        # Gymnasium re-raises a TypeError of the env with its kwargs appended.
        return str(e.__cause__ or e)
    return None


def run_agent(ap: argparse.ArgumentParser, args, env_kwargs: dict) -> tuple[str, EvaluationResult]:
    """``--policy scratch|residual --env ID``: the agent shipped for ID (in ``--models``,
    default ``baselines/models/``) on the env it was trained on, as ``--all`` runs it;
    argument errors through ``ap.error``."""
    if args.all:
        ap.error(f"--policy {args.policy} needs --env ID (--all evaluates every shipped agent)")
    if env_kwargs:
        ap.error(
            f"--env-kwargs: --policy {args.policy} runs on the env kwargs it was trained "
            "with (its .json beside the .zip); --suite compare takes other env kwargs"
        )
    if args.gif:
        ap.error(f"--gif records the controllers, not the agent --policy {args.policy}")
    models = models_dir(args.models)
    try:
        row = evaluate_agent(models, args.env, args.policy, args.episodes, args.seed)
    except ImportError as e:
        ap.error(f"--policy {args.policy} needs stable-baselines3 ({e}): pip install '.[train]'")
    if row is None:
        ap.error(
            f"--policy {args.policy}: no agent {args.policy!r} is shipped for {args.env} "
            + missing_agent(models / args.env, args.policy)
        )
    return row


def run_controllers(ap: argparse.ArgumentParser, args, env_kwargs: dict):
    """The controller ``--policy`` on ``--env`` (with ``env_kwargs``) or, with ``--all``,
    on every demo variant, and their GIFs: the table rows and the files written."""
    if args.all:
        runs = [
            (env_id, label, kw)
            for env_id in pendubot_gym.ENV_IDS
            for label, kw in DEMO_VARIANTS.get(env_id, [("default", {})])
        ]
    else:
        runs = [(args.env, "", env_kwargs)]
    out = Path(args.out or "runs/demo")
    results, written = [], []
    for env_id, label, kw in runs:
        env = gym.make(env_id, **kw)
        episodes = min(args.episodes, DEMO_EPISODES.get(env_id, args.episodes))
        try:
            try:
                policy = make_policy(args.policy, env, args.seed)
            except ValueError as e:  # a policy that has no version for this env
                ap.error(f"--policy {args.policy} on {env_id}: {e}")
            r = evaluate_policy(
                policy,
                env,
                n_episodes=episodes if args.all else args.episodes,
                seed=args.seed,
                env_kwargs=kw,
                policy_name=args.policy,
                progress=True,
            )
        finally:
            env.close()
        results.append((f"{env_id}" + (f" ({label})" if label else ""), r))
        gif = None
        if args.all and not args.no_gif:
            gif = out / f"{env_id}-{label.replace(' ', '-')}.gif"
        elif args.gif:
            gif = Path(args.gif)
        if gif is not None:
            written.append(record_gif(env_id, kw, args.policy, gif, seed=args.seed))
    if args.all:
        results += shipped_agent_results(models_dir(args.models), args.episodes, args.seed)
    return results, written


def report(args, results, written: list[Path], t0: float) -> int:
    """Print the table (with ``--all`` also the RealAIGym scores) and the time, write
    the JSON (``--json``; with ``--all`` by default ``--out``/results.json), and end
    with one ``wrote PATH`` line per file written."""
    print(format_table(results))
    if args.all:
        scores = realaigym.agent_scores(models_dir(args.models))
        if scores:
            print("\nRealAIGym pendubot v2 protocol (one episode from exactly hanging):")
            for name, s in scores:
                print(f"  {name:<34} score {s:.4f}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    json_path = Path(args.json) if args.json else None
    if json_path is None and args.all:
        json_path = Path(args.out or "runs/demo") / "results.json"
    if json_path is not None:
        data = {
            "pendubot_gym": pendubot_gym.__version__,
            "results": [{"label": lab, **r.to_dict()} for lab, r in results],
        }
        written.insert(0, write_json_atomic(json_path, data))
    for path in written:
        print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pendubot_gym.evaluate",
        description="Evaluate a policy on a pendubot_gym env.",
    )
    ap.add_argument("--env", help="env id, e.g. PendubotSwingUp-v0")
    ap.add_argument(
        "--all", action="store_true", help="the reference policy on every registered env (the demo)"
    )
    ap.add_argument(
        "--policy",
        default="reference",
        choices=["reference", "reference-fast", "tvlqr", "zero", "random", *AGENT_POLICIES],
        help="reference (the paper's controller, default), reference-fast (PendubotSwingUp-v0 "
        "towards the top), tvlqr (the RealAIGym arm's optimised profile tracked by TVLQR), zero "
        "or random; scratch or residual: the agent shipped for --env in --models "
        "(baselines/models/<env>/), on the env kwargs it was trained with; with --protocol the "
        "shipped RealAIGym agents (baselines/models/realaigym/)",
    )
    ap.add_argument("--episodes", type=int, default=100, help="episodes per env (default 100)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    ap.add_argument(
        "--env-kwargs", default="{}", help='gym.make kwargs as JSON, e.g. \'{"target": "mid"}\''
    )
    ap.add_argument("--json", metavar="PATH", help="write results (summary and per-episode rows)")
    ap.add_argument("--gif", metavar="PATH", help="write an animation of the first episode")
    ap.add_argument(
        "--out",
        metavar="DIR",
        help="output folder: of --all (results.json and GIFs; default runs/demo); of --suite "
        "compare (RESULTS.md, results.json and the env's plot; default baselines/)",
    )
    ap.add_argument("--no-gif", action="store_true", help="with --all: skip the animations")
    ap.add_argument(
        "--protocol",
        choices=["realaigym-v2"],
        help="score one episode as the RealAIGym pendubot leaderboard (v2) does",
    )
    ap.add_argument(
        "--save-trajectory",
        metavar="PATH.csv",
        help="with --protocol: write time,pos1,pos2,vel1,vel2,tau1,tau2",
    )
    ap.add_argument(
        "--suite",
        choices=["compare"],
        help="compare: the reference and the shipped agents on every model-error condition",
    )
    ap.add_argument(
        "--models",
        metavar="DIR",
        help="folder of the shipped agents (default baselines/models), for --all, --suite compare, "
        "--protocol and --policy scratch|residual",
    )
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)

    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError as e:
        ap.error(f"--env-kwargs is not valid JSON: {e}")
    if not isinstance(env_kwargs, dict):
        ap.error("--env-kwargs must be a JSON object")

    if args.all == bool(args.env):
        ap.error("give either --env ID or --all")
    if args.all and env_kwargs:
        ap.error("--env-kwargs needs --env ID: --all runs each env's own demo variants")
    if args.env and args.env not in gym.registry:
        ap.error(f"unknown env id {args.env!r}; registered: {', '.join(pendubot_gym.ENV_IDS)}")
    if args.models and not Path(args.models).is_dir():
        ap.error(f"--models {args.models}: no such folder")
    if args.protocol and env_kwargs:
        ap.error(
            f"--env-kwargs cannot be combined with --protocol {args.protocol}: "
            "the protocol fixes its env (realaigym.ENV_KWARGS)"
        )
    if args.env and env_kwargs:
        why = check_env_kwargs(args.env, env_kwargs)
        if why is not None:
            ap.error(f"--env-kwargs {args.env_kwargs}: {why}")
    if args.suite:
        if not args.env:
            ap.error(f"--suite {args.suite} needs --env ID")
        return run_compare(args, env_kwargs)
    if args.protocol:
        if args.env != "PendubotSwingUp-v0":
            ap.error("--protocol realaigym-v2 is defined for --env PendubotSwingUp-v0")
        return run_realaigym(ap, args)
    if args.save_trajectory:
        ap.error("--save-trajectory needs --protocol")

    t0 = time.perf_counter()
    if args.policy in AGENT_POLICIES:
        results, written = [run_agent(ap, args, env_kwargs)], []
    else:
        results, written = run_controllers(ap, args, env_kwargs)
    return report(args, results, written, t0)


if __name__ == "__main__":
    sys.exit(main())
