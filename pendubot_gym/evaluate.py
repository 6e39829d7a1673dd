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

Every output and every agent to run is checked before the work starts: ``--json``
must end in ``.json``, ``--gif`` in ``.gif``, ``--save-trajectory`` in ``.csv``, each
writable (not a folder, not under a file or ``/proc``), and an agent whose ``.zip``
does not fit its ``.json`` or its env is refused; these are usage errors (exit code
2, one line). A file that still fails at the end (a full disk) does not stop the
others: it is reported on stderr and the exit code is 1.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import pendubot_gym
from pendubot_gym import realaigym
from pendubot_gym.agents import (
    AGENTS,
    baselines_dir,
    load_agent,
    missing_agent,
    models_dir,
    shipped_agent_env,
    shipped_models,
)
from pendubot_gym.checks import episode_steps
from pendubot_gym.compare import compare, markdown_table, write_results
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import EvaluationResult, episode_row, evaluate_policy, run_episode
from pendubot_gym.io import atomic_path, check_writable, write_json_atomic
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


def gif_env(env_id: str, env_kwargs: dict, size: int = 320) -> gym.Env:
    """The env that renders a GIF's episode: ``rgb_array`` frames of ``size`` pixels."""
    env = gym.make(env_id, render_mode="rgb_array", **env_kwargs)
    env.unwrapped.render_size = size
    return env


def gif_episode(env: gym.Env, policy, seed: int, steps: int, fps: float = 25.0):
    """The episode ``seed`` of ``policy`` on ``env`` (:func:`gif_env`), rendered only at
    the frames a GIF of an episode of ``steps`` steps shows: ``(episode, frames)``, the
    GIF's frames (every :func:`gif_stride`-th and the last, held for a second), or
    None if the episode had another length."""
    skip = gif_stride(steps + 1, env.unwrapped.dt, fps)
    ep = run_episode(policy, env, seed=seed, render=True, render_every=skip)
    if ep["length"] != steps:
        return ep, None
    frames = ep["frames"]
    shown = frames if steps % skip == 0 else frames[:-1]  # the frames [::skip]
    return ep, shown + [frames[-1]] * int(fps)


def record_gif(
    env_id: str,
    env_kwargs: dict,
    policy_name: str,
    path: str | Path,
    seed: int = 0,
    fps: float = 25.0,
    size: int = 320,
    steps: int | None = None,
) -> Path:
    """Render one episode of a policy to a GIF at ``fps`` frames per second.

    Short episodes (a throw lasts a few tenths of a second) are slowed down to
    at least 30 frames, long ones (a balance of 40 s) sped up to at most 250
    frames, and the last frame is held for a second. Only the frames the GIF shows
    are rendered: the episode's length (``steps``, e.g. from an evaluation of the
    same seed; if None, or not this episode's, from a run without rendering) sets
    which.
    """
    env = gif_env(env_id, env_kwargs, size)
    try:
        if steps is None:
            steps = run_episode(make_policy(policy_name, env, seed), env, seed=seed)["length"]
        while True:
            ep, frames = gif_episode(env, make_policy(policy_name, env, seed), seed, steps, fps)
            if frames is not None:
                return write_gif(frames, path, fps=fps)
            steps = ep["length"]  # the length given was another episode's
    finally:
        env.close()


def gif_stride(n_frames: int, dt: float, fps: float) -> int:
    """Every how many of an episode's ``n_frames`` frames (one per control period of
    ``dt`` s, and the start) the GIF at ``fps`` shows one: real time, but at least 30
    frames (slowed down) and at most 250 (sped up)."""
    return max(1, min(round(1.0 / (fps * dt)), n_frames // 30), n_frames // 250)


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
    if args.policy in AGENTS:
        models = models_dir(args.models)
        try:
            loaded = load_agent(models, realaigym.MODELS_TASK, args.policy)
        except ValueError as e:  # a mismatched or wrongly tagged model
            ap.error(f"--policy {args.policy}: {e}")
        if loaded is None:
            ap.error(
                f"--policy {args.policy}: no agent {args.policy!r} for the protocol "
                + missing_agent(models / realaigym.MODELS_TASK, args.policy)
            )
        try:  # the protocol scores an agent that acts through TorqueRate only
            realaigym.torque_rate_wrapper(loaded[1].get("env_wrapper"))
        except ValueError as e:
            ap.error(
                f"--policy {args.policy}: {models / realaigym.MODELS_TASK}/{args.policy}.json: {e}"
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
    writes = []
    if args.save_trajectory:
        path = args.save_trajectory
        writes.append(
            (path, lambda: realaigym.write_trajectory_csv(path, out["T"], out["X"], out["U"]))
        )
    if args.json:
        data = {
            "protocol": args.protocol,
            "policy": args.policy,
            "criteria": c,
            "score": out["score"],
            "published": realaigym.PUBLISHED_SCORES,
        }
        writes.append((Path(args.json), lambda: write_json_atomic(args.json, data)))
    written, failed = write_outputs(writes)
    for path in written:
        print(f"wrote {path}")
    return report_failures(failed)


def write_outputs(writes) -> tuple[list, list[tuple[Any, OSError]]]:
    """Run each ``(path, write)`` in turn, going on after a failure (the outputs were
    checked before the work, so one fails only by what the check cannot foresee, e.g. a
    full disk): the paths written and the ``(path, error)`` of those that failed."""
    written, failed = [], []
    for path, write in writes:
        try:
            write()
        except OSError as e:
            failed.append((path, e))
        else:
            written.append(path)
    return written, failed


def report_failures(failed: list[tuple[Any, OSError]]) -> int:
    """One ``error:`` line on stderr per output that could not be written; the exit code
    (0 if none failed, else 1)."""
    for path, e in failed:
        print(f"error: could not write {path}: {e}", file=sys.stderr)
    return 1 if failed else 0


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
    except ValueError as e:  # a mismatched or wrongly tagged model (load_agent)
        ap.error(f"--policy {args.policy}: {e}")
    if row is None:
        ap.error(
            f"--policy {args.policy}: no agent {args.policy!r} is shipped for {args.env} "
            + missing_agent(models / args.env, args.policy)
        )
    return row


def run_controllers(ap: argparse.ArgumentParser, args, env_kwargs: dict):
    """The controller ``--policy`` on ``--env`` (with ``env_kwargs``) or, with ``--all``,
    on every demo variant: the table rows and the GIFs to write, ``(path, write)``.

    A run with a GIF (:func:`gif_runs`) plays its first episode on the GIF's env,
    rendered as the GIF shows it (:func:`first_episode_gif`), and the others through
    :func:`evaluate_policy`: the rows are the evaluation's, the GIF is
    :func:`record_gif`'s, and the episode is played once."""
    results, gifs = [], []
    paths = [path for _, _, path in gif_runs(args, env_kwargs)]
    for k, (env_id, label, kw) in enumerate(controller_runs(args, env_kwargs)):
        env = gym.make(env_id, **kw)
        n = (
            min(args.episodes, DEMO_EPISODES.get(env_id, args.episodes))
            if args.all
            else args.episodes
        )
        try:
            try:
                policy = make_policy(args.policy, env, args.seed)
            except ValueError as e:  # a policy that has no version for this env
                ap.error(f"--policy {args.policy} on {env_id}: {e}")
            first = None
            if k < len(paths):
                first, write = first_episode_gif(
                    env_id, kw, args.policy, policy, args.seed, paths[k]
                )
                gifs.append((paths[k], write))
            r = EvaluationResult(env_id=env.spec.id, env_kwargs=kw, policy=args.policy)
            if n > (first is not None):
                r = evaluate_policy(
                    policy,
                    env,
                    n_episodes=n - (first is not None),
                    seed=args.seed + (first is not None),
                    env_kwargs=kw,
                    policy_name=args.policy,
                    progress=True,
                )
            if first is not None:
                metrics = getattr(env.unwrapped, "episode_metrics", None)
                r.episodes.insert(0, episode_row(args.seed, first, metrics))
        finally:
            env.close()
        results.append((f"{env_id}" + (f" ({label})" if label else ""), r))
    if args.all:
        results += shipped_agent_results(models_dir(args.models), args.episodes, args.seed)
    return results, gifs


def first_episode_gif(env_id: str, env_kwargs: dict, policy_name: str, policy, seed: int, path):
    """The episode ``seed`` of ``policy`` (named ``policy_name``) on ``env_id``, played on
    the GIF's env (:func:`gif_env`) and rendered for its GIF: ``(episode, write)``,
    ``write()`` giving the GIF's path (:func:`record_gif`'s GIF) or raising the
    OSError that writing it met.

    The frames rendered are those of an episode of the env's whole ``episode_time``
    (the balancing envs' episodes): the GIF is written here, from them. An episode of
    another length is rendered again by ``write`` (:func:`record_gif`, its length
    given)."""
    env = gif_env(env_id, env_kwargs)
    try:
        base = env.unwrapped
        steps = None
        if hasattr(base, "episode_time"):
            steps = episode_steps(base.dt, base.episode_time)
        if steps is None:
            ep, frames = run_episode(policy, env, seed=seed), None
        else:
            ep, frames = gif_episode(env, policy, seed, steps)
    finally:
        env.close()
    if frames is None:
        n = ep["length"]
        return ep, lambda: record_gif(env_id, env_kwargs, policy_name, path, seed=seed, steps=n)
    try:
        write_gif(frames, path, fps=25.0)
    except OSError as e:  # reported with the other outputs' at the end
        error = e

        def failed():
            raise error

        return ep, failed
    return ep, lambda: Path(path)


def controller_runs(args, env_kwargs: dict) -> list[tuple[str, str, dict]]:
    """``(env_id, label, make kwargs)`` of each run of the controllers: ``--env`` with
    ``env_kwargs``, or with ``--all`` every demo variant."""
    if not args.all:
        return [(args.env, "", env_kwargs)]
    return [
        (env_id, label, kw)
        for env_id in pendubot_gym.ENV_IDS
        for label, kw in DEMO_VARIANTS.get(env_id, [("default", {})])
    ]


def gif_runs(args, env_kwargs: dict) -> list[tuple[str, dict, Path]]:
    """``(env_id, make kwargs, path)`` of each GIF the controllers' run writes: ``--gif``,
    or with ``--all`` (unless ``--no-gif``) one per demo variant under ``--out``."""
    if args.all and not args.no_gif:
        out = Path(args.out or "runs/demo")
        return [
            (env_id, kw, out / f"{env_id}-{label.replace(' ', '-')}.gif")
            for env_id, label, kw in controller_runs(args, env_kwargs)
        ]
    if args.gif and not args.all:
        return [(args.env, env_kwargs, Path(args.gif))]
    return []


def report(args, results, gifs: list[tuple[Path, Any]], t0: float) -> int:
    """Print the table (with ``--all`` also the RealAIGym scores), write the JSON
    (``--json``; with ``--all`` by default ``--out``/results.json), then the ``gifs``
    (``(path, write)``, :func:`run_controllers`'), print the time, and end with one
    ``wrote PATH`` line
    per file written; a file that fails does not stop the others (exit code 1)."""
    print(format_table(results))
    if args.all:
        scores = realaigym.agent_scores(models_dir(args.models))
        if scores:
            print("\nRealAIGym pendubot v2 protocol (one episode from exactly hanging):")
            for name, s in scores:
                print(f"  {name:<34} score {s:.4f}")
    writes = []
    json_path = output_json(args)
    if json_path is not None:
        data = {
            "pendubot_gym": pendubot_gym.__version__,
            "results": [{"label": lab, **r.to_dict()} for lab, r in results],
        }
        writes.append((json_path, lambda: write_json_atomic(json_path, data)))
    writes += gifs
    written, failed = write_outputs(writes)
    print(f"({time.perf_counter() - t0:.1f} s)")
    for path in written:
        print(f"wrote {path}")
    return report_failures(failed)


def output_json(args) -> Path | None:
    """The results' JSON of an evaluation: ``--json``, with ``--all`` by default
    ``--out``/results.json, else None."""
    if args.json:
        return Path(args.json)
    if args.all:
        return Path(args.out or "runs/demo") / "results.json"
    return None


def check_outputs(ap: argparse.ArgumentParser, args, env_kwargs: dict) -> None:
    """``ap.error`` for an output the command cannot write, before any work: each path
    (``--json``, ``--gif``, ``--save-trajectory``, the files of ``--out``) must end in
    the suffix of what is written there and be writable (:func:`check_writable`); a
    GIF needs Pillow; ``--suite compare`` merges into an ``--out``/results.json that
    must then hold a JSON object."""
    outputs: list[tuple[str, Path, str]] = []  # (argument, path, suffix)
    if args.suite:
        out = Path(args.out) if args.out is not None else baselines_dir()
        for name in ("results.json", "RESULTS.md", f"{args.env}.png"):
            outputs.append(("--out", out / name, Path(name).suffix))
    elif args.protocol:
        if args.save_trajectory:
            outputs.append(("--save-trajectory", Path(args.save_trajectory), ".csv"))
        if args.json:
            outputs.append(("--json", Path(args.json), ".json"))
    else:
        json_path = output_json(args)
        if json_path is not None:
            outputs.append(("--json" if args.json else "--out", json_path, ".json"))
        if args.policy not in AGENTS:
            for _, _, gif in gif_runs(args, env_kwargs):
                outputs.append(("--gif" if args.gif else "--out", gif, ".gif"))
    for arg, path, suffix in outputs:
        try:
            check_writable(path, suffix)
        except ValueError as e:
            ap.error(f"{arg}: {e}; choose another path")
        missing = [m for m in ("PIL", "pygame") if importlib.util.find_spec(m) is None]
        if missing and suffix == ".gif":
            ap.error(
                f"{arg}: recording a GIF needs Pillow and pygame ({', '.join(missing)} "
                "missing): pip install 'pendubot_gym[render]'"
                + (" or --no-gif" if args.all else "")
            )
    if args.suite:
        results = outputs[0][1]
        try:
            merged = json.loads(results.read_text()) if results.exists() else {}
        except (OSError, ValueError) as e:
            ap.error(f"--out: {results}, which the suite merges into, cannot be read ({e})")
        if not isinstance(merged, dict):
            ap.error(f"--out: {results}, which the suite merges into, is not a JSON object")


def check_agents(ap: argparse.ArgumentParser, models: Path, tasks) -> None:
    """``ap.error`` before any work for an agent in ``models`` (the folders ``tasks``:
    env ids or the RealAIGym task) that does not load: a mismatched or wrongly tagged
    model (:func:`load_agent`'s ValueError). Nothing is checked without
    stable-baselines3 (the agents are then skipped with a warning)."""
    if importlib.util.find_spec("stable_baselines3") is None:
        return
    for task in tasks:
        for name in AGENTS:
            try:
                load_agent(models, task, name)
            except ValueError as e:
                ap.error(f"--models {models}: {e}")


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
        choices=["reference", "reference-fast", "tvlqr", "zero", "random", *AGENTS],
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
    if args.gif and (args.all or args.suite or args.protocol):
        mode = "--all" if args.all else f"--suite {args.suite}" if args.suite else "--protocol"
        ap.error(
            f"--gif records one controller on --env ID; {mode} writes no such GIF"
            + (" (it writes one per variant under --out; --no-gif skips them)" if args.all else "")
        )
    if args.json and args.suite:
        ap.error(f"--json: --suite {args.suite} writes results.json under --out")
    if args.out and not (args.all or args.suite):
        ap.error("--out is the folder of --all and --suite compare; with --env give --json PATH")
    if args.suite and not args.env:
        ap.error(f"--suite {args.suite} needs --env ID")
    if args.save_trajectory and not args.protocol:
        ap.error("--save-trajectory needs --protocol")
    check_outputs(ap, args, env_kwargs)
    if args.suite:
        check_agents(ap, models_dir(args.models), [args.env])
        return run_compare(args, env_kwargs)
    if args.protocol:
        if args.env != "PendubotSwingUp-v0":
            ap.error("--protocol realaigym-v2 is defined for --env PendubotSwingUp-v0")
        return run_realaigym(ap, args)
    if args.all:
        check_agents(ap, models_dir(args.models), [*pendubot_gym.ENV_IDS, realaigym.MODELS_TASK])

    t0 = time.perf_counter()
    if args.policy in AGENTS:
        results, gifs = [run_agent(ap, args, env_kwargs)], []
    else:
        results, gifs = run_controllers(ap, args, env_kwargs)
    return report(args, results, gifs, t0)


if __name__ == "__main__":
    sys.exit(main())
