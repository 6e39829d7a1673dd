"""The comparison: the paper's controller, an agent from scratch and a residual agent,
on the nominal model and under each model-error condition.

``python -m pendubot_gym.evaluate --suite compare --env ID [--episodes N]`` runs
:func:`compare` and writes ``baselines/RESULTS.md`` (one table per env, merged
with the tables already there), ``baselines/results.json`` and
``baselines/<env>.png`` (success per condition, if matplotlib is installed).

Shipped agents live in ``baselines/models/<env>/``: ``<name>.zip`` (a
stable-baselines3 model) and ``<name>.json`` with at least ``algo`` (sac, td3,
ppo), ``residual`` (bool), ``residual_scale``, ``env_kwargs``; the training
condition, steps and wall-clock time are reported from it. ``scratch`` and
``residual`` are the names the comparison looks for.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from pendubot_gym.agents import AGENTS, baselines_dir, load_agent, shipped_agent_env
from pendubot_gym.agents import models_dir as models_dir_of
from pendubot_gym.control.reference import reference_policy
from pendubot_gym.episodes import evaluate_policy
from pendubot_gym.io import atomic_path, write_json_atomic
from pendubot_gym.metrics import format_value
from pendubot_gym.wrappers import CONDITIONS, make_condition_env
from pendubot_gym.wrappers.agent_env import resolve_wrapper

__all__ = ["compare", "markdown_table", "results_markdown", "write_results"]

log = logging.getLogger(__name__)


def compare(
    env_id: str,
    n_episodes: int = 100,
    seed: int = 0,
    models_dir: str | Path | None = None,
    conditions=CONDITIONS,
    env_kwargs: dict | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Evaluate the reference and the shipped agents of ``env_id`` on each condition.

    All policies meet the same env (``env_kwargs``, default: those the agents were
    trained with, else the env's defaults) and the same seeds. Returns
    ``{"env_id", "env_kwargs", "agents": {name: meta}, "rows": [...]}`` with one row
    per (policy, condition): success rate and 95 % interval, mean return and the
    env's metrics (means).
    """

    models_dir = models_dir_of(models_dir)
    agents = {}
    for name in AGENTS:
        loaded = load_agent(models_dir, env_id, name)
        if loaded is not None:
            agents[name] = loaded
    if env_kwargs is None:
        kws = [meta.get("env_kwargs", {}) for _, meta in agents.values()]
        env_kwargs = kws[0] if kws else {}
        if any(k != env_kwargs for k in kws):
            raise ValueError(f"the agents of {env_id} were trained on different env kwargs: {kws}")
    rows = []
    for condition in conditions:
        try:
            make_condition_env(env_id, condition, **env_kwargs).close()
        except ValueError as e:
            log.info("skipping %s: %s", condition, e)
            continue
        policies: list[tuple[str, Any, dict]] = [
            ("reference", lambda env: reference_policy(env), {})
        ]
        for name, (model, meta) in agents.items():
            policies.append((name, model, meta))
        for name, policy, meta in policies:
            env = shipped_agent_env(env_id, meta, condition, env_kwargs)
            result = evaluate_policy(
                policy, env, n_episodes=n_episodes, seed=seed, policy_name=name, progress=progress
            )
            env.close()
            s = result.summary()
            row = {
                "policy": name,
                "condition": condition,
                "episodes": s["episodes"],
                "success_rate": s["success_rate"],
                "success_ci95": s["success_ci95"],
                "return_mean": s["return"]["mean"],
            }
            for key, value in s.items():
                if isinstance(value, dict) and "mean" in value and key != "return":
                    row[key] = value["mean"]
            rows.append(row)
    return {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "episodes": n_episodes,
        "seed": seed,
        "agents": {name: meta for name, (_, meta) in agents.items()},
        "rows": rows,
    }


def _conditions(meta: dict) -> str:
    """The training condition(s) of an agent, e.g. "`randomized`" or a mixture."""
    c = meta.get("condition", "nominal")
    if isinstance(c, str):
        return f"`{c}`"
    counts = {name: c.count(name) for name in dict.fromkeys(c)}
    parts = [f"`{name}` ({k}/{len(c)} of the envs)" for name, k in counts.items()]
    return "a mixture of " + " and ".join(parts)


def markdown_table(result: dict) -> str:
    """The section of one env in RESULTS.md."""
    env_id = result["env_id"]
    lines = [f"## {env_id}", ""]
    lines.append(
        f"{result['episodes']} seeded episodes per cell (seeds {result['seed']}..."
        f"{result['seed'] + result['episodes'] - 1}), env kwargs `{result['env_kwargs']}`."
    )
    for name, meta in result["agents"].items():
        kind = meta.get("algo", "?").upper()
        if meta.get("residual"):
            gate = meta.get("residual_gate")
            kind += f" residual (scale {meta.get('residual_scale')}"
            kind += f", gate {gate})" if gate else ")"
            if meta.get("env_wrapper"):
                kind += f" through `{resolve_wrapper(meta['env_wrapper'])[0].__name__}`"
        lines.append(
            f"`{name}`: {kind}, trained on {_conditions(meta)} for "
            f"{meta.get('timesteps', '?')} steps in {format_value(meta.get('wall_time_min'))} min."
        )
    if not result["agents"]:
        lines.append("No trained agents are shipped for this env yet: the reference alone.")
    lines.append("")
    extra = sorted(
        {k for r in result["rows"] for k in r}
        - {"policy", "condition", "episodes", "success_rate", "success_ci95", "return_mean"}
    )
    head = ["condition", "policy", "success (95 % CI)", "mean return", *extra]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("| " + " | ".join("---" for _ in head) + " |")
    for r in result["rows"]:
        lo, hi = r["success_ci95"]
        cells = [
            r["condition"],
            r["policy"],
            f"{100 * r['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]",
            format_value(r["return_mean"]),
            *[format_value(r.get(k)) for k in extra],
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def results_markdown(data: dict) -> str:
    """``RESULTS.md``: a heading, the conventions and one table per env of ``data``
    (env id -> :func:`compare` result)."""
    md = [
        "# Results: the papers' controllers against learned agents",
        "",
        "Written by `python -m pendubot_gym.evaluate --suite compare --env ID`. Success",
        "rates with 95 % Wilson intervals; conditions as in",
        "`pendubot_gym.wrappers.model_error` (the plant changes, the reference keeps",
        "the nominal model). The targets, the shipped agents and what was tried are in",
        "the documentation (`docs/learning.md`, `docs/lessons.md`).",
        "",
    ]
    md += [markdown_table(data[env_id]) for env_id in sorted(data)]
    return "\n".join(md)


def write_results(result: dict, out_dir: str | Path | None = None) -> list[Path]:
    """Merge ``result`` into ``results.json`` and ``RESULTS.md`` under ``out_dir``
    (default ``baselines/``), and plot it; every file written atomically."""
    out = Path(out_dir) if out_dir is not None else baselines_dir()
    json_path = out / "results.json"
    data = json.loads(json_path.read_text()) if json_path.exists() else {}
    data[result["env_id"]] = result
    written = [write_json_atomic(json_path, data)]
    with atomic_path(out / "RESULTS.md") as tmp:
        Path(tmp).write_text(results_markdown(data))
    written.append(out / "RESULTS.md")
    try:
        written.append(_plot(result, out / f"{result['env_id']}.png"))
    except ImportError:
        log.warning("matplotlib is not installed: no plot (pip install 'pendubot_gym[lab]')")
    return written


def _plot(result: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(dict.fromkeys(r["condition"] for r in result["rows"]))
    policies = list(dict.fromkeys(r["policy"] for r in result["rows"]))
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(conditions), 3.2))
    width = 0.8 / len(policies)
    for k, name in enumerate(policies):
        rates, errs = [], [[], []]
        for c in conditions:
            r = next(
                (r for r in result["rows"] if r["policy"] == name and r["condition"] == c), None
            )
            p = r["success_rate"] if r else np.nan
            lo, hi = r["success_ci95"] if r else (np.nan, np.nan)
            rates.append(p)
            errs[0].append(max(p - lo, 0.0))  # Wilson bounds hug 0 and 1 to round-off
            errs[1].append(max(hi - p, 0.0))
        x = np.arange(len(conditions)) + (k - (len(policies) - 1) / 2) * width
        ax.bar(x, rates, width, yerr=errs, capsize=2, label=name)
    ax.set_xticks(np.arange(len(conditions)), conditions, rotation=30, ha="right")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(result["env_id"])
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
