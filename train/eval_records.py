"""A run's evaluations, ``evaluations.json``: one row per evaluation, and the row that
picks ``best_model.zip``.

A row holds ``num_timesteps`` (the run's step), ``wall_time_s`` (training
wall-clock time up to it, s), ``success_rate`` and ``return_mean`` (means over the
evaluation conditions; per condition under ``conditions`` when there are several),
``protocol_score`` with ``select_by: realaigym``, and ``superseded: true`` where a
resume from an earlier checkpoint evaluated that step again.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pendubot_gym.agents import NormalizedAgent, normalization_stats
from pendubot_gym.episodes import evaluate_policy
from pendubot_gym.io import write_json_atomic
from pendubot_gym.realaigym.scoring import score_agent
from train.monitor import plural

__all__ = [
    "EVAL_SEED",
    "best_row",
    "evaluation_row",
    "mark_superseded",
    "read_evaluations",
    "selection_key",
]

logger = logging.getLogger(__name__)

#: Seed of the first evaluation episode (the training envs use ``seed + i``).
EVAL_SEED = 10_000


def evaluation_row(
    model,
    eval_envs: dict,
    n_episodes: int,
    step: int,
    wall_time: Callable[[], float],
    config: dict,
    residual: bool,
) -> dict:
    """Evaluate ``model`` on each evaluation env ({condition: env}, the same seeds from
    :data:`EVAL_SEED`, ``n_episodes`` each): the row of step ``step``, its
    ``wall_time_s`` the run's training time ``wall_time()`` (s) once the episodes are
    played (before the protocol's score, if the row has one). A model behind
    VecNormalize acts on its current statistics; with ``select_by: realaigym`` the row
    also holds the protocol's score of the agent (``residual`` and ``config``'s
    ``env_wrapper`` describe it)."""
    venv = model.get_vec_normalize_env()
    policy = model if venv is None else NormalizedAgent(model, **normalization_stats(venv))
    rows = {}
    for name, env in eval_envs.items():
        s = evaluate_policy(policy, env, n_episodes=int(n_episodes), seed=EVAL_SEED).summary()
        rows[name] = {"success_rate": s["success_rate"], "return_mean": s["return"]["mean"]}
    row = {
        "num_timesteps": int(step),
        "wall_time_s": round(wall_time(), 1),
        "success_rate": float(np.mean([r["success_rate"] for r in rows.values()])),
        "return_mean": float(np.mean([r["return_mean"] for r in rows.values()])),
    }
    if len(rows) > 1:
        row["conditions"] = rows
    key = selection_key(config)
    if key == "protocol_score":
        meta = {"residual": residual, "env_wrapper": config["env_wrapper"]}
        row[key] = score_agent(model, meta)["score"]
    return row


def selection_key(config: dict) -> str:
    """The evaluation row's entry that picks ``best_model.zip`` (the first row with
    its largest value): ``protocol_score`` with ``select_by: realaigym``, else
    ``return_mean``."""
    return "protocol_score" if config.get("select_by") == "realaigym" else "return_mean"


def best_row(evaluations: list[dict], config: dict) -> dict | None:
    """The evaluation row that picked the run's ``best_model.zip`` (``select_by``): the
    first of the largest value among the rows not superseded (a resume puts back the
    checkpoint's best model, so the file is always the best of the live timeline's)."""
    key = selection_key(config)
    live = (e for e in evaluations if key in e and not e.get("superseded"))
    return max(live, key=lambda e: e[key], default=None)


def read_evaluations(run_dir: Path) -> list[dict]:
    """The run's ``evaluations.json`` rows ([] if it has none)."""
    path = Path(run_dir) / "evaluations.json"
    return json.loads(path.read_text()) if path.exists() else []


def mark_superseded(evaluations: list[dict], step: int, path: Path) -> None:
    """A run killed without its stop checkpoint (SIGKILL, a crash) resumes from an
    earlier checkpoint, at ``step``, and evaluates its later steps again. Its rows past
    ``step`` stay and get ``"superseded": true``; the rows without it are one
    timeline, a row per step."""
    late = [e for e in evaluations if e["num_timesteps"] > step and not e.get("superseded")]
    if late:
        logger.warning(
            "--resume from step %d: marked superseded, %s after it",
            step,
            plural(len(late), "evaluation"),
        )
        for e in late:
            e["superseded"] = True
        write_json_atomic(path, evaluations)
